"""The test protocol: three disjoint episode ranges, named plant conditions, and the paired row every result reports.

**Episode ranges.** A held-out episode is ``reset(seed=s)`` of the env; the ranges below never overlap:

* *training*: the training envs' own episodes (``reset(seed=seed + e)`` of the ``n_envs`` envs, then their
  generators);
* *validation*, seeds :data:`VALIDATION`: every choice of a config, a pilot or a knob is made here, the
  ``EvalCallback``'s choice of ``best_policy.pt`` too (``eval.seed + i``, 10000 by default), and train.py's
  final comparison (``comparison.seed``) runs here;
* *test*, seeds :data:`TEST`: only the reported rows, after every choice. A training config whose seeds, eval or
  comparison episodes reach into it is refused (:func:`check_training_seeds`).

**Conditions** (``configs/conditions.yaml``): named plants a row is flown on. A condition first sets every plant key
of the file's ``neutral`` block (the nominal plant: no mismatch, no faults), then its own keys, so a row's plant is
the condition's alone, whatever the runs were trained on; keys the env does not have are dropped from ``neutral``,
and a condition that needs one is not applicable to that env.

**The row** (:func:`aggregate`), over S training seeds x E episodes, each policy episode paired with the
controller's on the same plant and seed:

* ``success``: the percent of episodes flown to the time limit, mean and interval;
* ``regressions``: the episodes a policy loses that the controller flies (count, share, interval);
* ``d_pos_rms_pct``, ``d_att_rms_pct``: IQM of the paired per-episode changes ``100 (x - x_controller) / x_controller``
  on the episodes every agent flew past the skipped start; ``worst_decile_pos_pct`` / ``_att_pct``: their 90th
  percentile (a tenth of the episodes are worse);
* ``p_improve_pos`` / ``_att``: the share of those episodes in which the policy's error is smaller (ties 1/2);
* ``pos_rms_mm``, ``att_rms_deg``: IQMs of the errors, with the controller's.

Every interval is the 95 % two-level bootstrap (:func:`agents.statistics.two_level_bootstrap_ci`): the training
seeds resampled, then the episodes within each.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from odquad_gym.config import CONFIG_DIR, check_keys, is_number, load_yaml, printable, quote

from . import statistics as st

# seeds of reset(seed=...) of held-out episodes, [start, stop)
VALIDATION = range(1_000, 100_000)
TEST = range(100_000, 1_000_000)
SPLITS = {"validation": VALIDATION, "test": TEST}
CONDITIONS_FILE = CONFIG_DIR / "conditions.yaml"
PROTOCOL_FILE = "protocol.json"  # agents.evaluate --condition: every condition's row
ANALYTIC_AGENT = "analytic"
ERROR_METRICS = ("pos_rms_mm", "att_rms_deg")  # lower is better; paired against the controller


# ------------------------------------------------------------------ ranges
def split_of(seed: int, episodes: int) -> str:
    """The range that episodes ``seed .. seed + episodes - 1`` lie in: "validation", "test", or "other"
    (training's, or across two ranges)."""
    last = seed + episodes - 1
    return next((name for name, seeds in SPLITS.items() if seed in seeds and last in seeds), "other")


def check_split(split: str | None, seed: int | None, episodes: int) -> int:
    """The first episode seed of an evaluation: ``seed`` (default :data:`VALIDATION`'s start), and with ``split``
    named, every episode inside that range (a ValueError naming ``seed`` otherwise)."""
    if split is None:
        return VALIDATION.start if seed is None else seed
    if split not in SPLITS:
        raise ValueError(f"split: {quote(split)} is not one of {sorted(SPLITS)}")
    seeds = SPLITS[split]
    first = seeds.start if seed is None else seed
    if first not in seeds or first + episodes - 1 not in seeds:
        raise ValueError(f"seed: episodes {first}..{first + episodes - 1} are not all in the {split} range "
                         f"{seeds.start}..{seeds.stop - 1}")
    return first


def _overlaps(start: int, count: int, seeds: range) -> bool:
    return count > 0 and start < seeds.stop and start + count > seeds.start


def check_training_seeds(config: Mapping[str, Any]) -> None:
    """A ValueError naming the key if a training config's episodes reach into the test range: its training envs'
    seeds, its ``eval`` episodes or its final ``comparison`` episodes."""
    uses = (("seed", config.get("seed"), config.get("n_envs")),
            ("eval.seed", (config.get("eval") or {}).get("seed"), (config.get("eval") or {}).get("episodes")),
            ("comparison.seed", (config.get("comparison") or {}).get("seed"),
             (config.get("comparison") or {}).get("episodes")))
    for key, start, count in uses:
        if isinstance(start, int) and isinstance(count, int) and _overlaps(start, count, TEST):
            raise ValueError(f"{key}: episodes {start}..{start + count - 1} reach into the test range "
                             f"{TEST.start}..{TEST.stop - 1}, which only reported rows may fly (agents.protocol)")


# ------------------------------------------------------------------ conditions
def load_conditions(path=CONDITIONS_FILE) -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
    """``(neutral, conditions)`` of a conditions file (``configs/conditions.yaml``)."""
    raw = load_yaml(path)
    check_keys(raw, {"neutral": None, "conditions": None}, str(path), required=("neutral", "conditions"))
    neutral, conditions = raw["neutral"], raw["conditions"]
    if not isinstance(neutral, dict) or not isinstance(conditions, dict) or not conditions:
        raise ValueError(f"{path}: neutral and conditions must be mappings (conditions not empty)")
    for name, overrides in conditions.items():
        if not isinstance(overrides, dict):
            raise ValueError(f"{path}: conditions.{name}: expected a mapping of env keys, got {quote(overrides)}")
    return neutral, conditions


def env_keys(env_id: str) -> set[str]:
    """The config keys of ``env_id``'s task."""
    from odquad_gym import id_task_and_mode
    from odquad_gym.envs.env_config import COMMON_SCHEMA
    from odquad_gym.tasks import TASKS

    return {*COMMON_SCHEMA, *TASKS[id_task_and_mode(env_id)[0]]().schema}


def any_env_keys() -> set[str]:
    """The config keys of every task."""
    from odquad_gym.envs.env_config import COMMON_SCHEMA
    from odquad_gym.tasks import TASKS

    return {*COMMON_SCHEMA, *(key for task in TASKS.values() for key in task().schema)}


class NotApplicable(ValueError):
    """A condition that needs a key the env does not have (a heavy object on Hover)."""


def condition_overrides(name: str, env_id: str, path=CONDITIONS_FILE) -> dict[str, Any]:
    """The env overrides of condition ``name`` on ``env_id``: a ValueError naming ``condition`` for an unknown
    name, :class:`NotApplicable` for one that needs a key ``env_id`` lacks."""
    neutral, conditions = load_conditions(path)
    if name not in conditions:
        raise ValueError(f"condition: {quote(name)} is not one of {sorted(conditions)} ({path})")
    keys = env_keys(env_id)
    own = conditions[name]
    if unknown := sorted(set(own) - any_env_keys()):
        raise ValueError(f"{path}: conditions.{name}.{unknown[0]}: not an env config key of any task")
    if missing := sorted(set(own) - keys):
        raise NotApplicable(f"condition {name!r} is not applicable to {env_id} (it has no {', '.join(missing)})")
    return {**{k: v for k, v in neutral.items() if k in keys}, **own}


def condition_names(names: Sequence[str], path=CONDITIONS_FILE) -> list[str]:
    """``names`` with ``all`` expanded to every condition of the file, each checked and listed once."""
    _, conditions = load_conditions(path)
    chosen: list[str] = []
    for name in names:
        for one in (list(conditions) if name == "all" else [name]):
            if one not in conditions:
                raise ValueError(f"condition: {quote(one)} is not one of {['all', *conditions]} ({path})")
            if one not in chosen:
                chosen.append(one)
    return chosen


# ------------------------------------------------------------------ the row
def _scores(comparison: Mapping[str, Any], names: Sequence[str], key: str) -> np.ndarray:
    """(agents, episodes) matrix of ``key`` from compare()'s per-episode records (success in %)."""
    return np.array([[100.0 * float(e["success"]) if key == "success" else e[key]
                      for e in comparison["agents"][n]["episodes"]] for n in names], dtype=float)


def _flown_by_all(comparison: Mapping[str, Any], names: Sequence[str], key: str) -> tuple[np.ndarray, np.ndarray]:
    """The (seeds, episodes) policy scores and the controller's (1, episodes) on the episodes every agent flew
    past the skipped start, so that the pairs stay pairs."""
    policy, reference = _scores(comparison, names, key), _scores(comparison, [ANALYTIC_AGENT], key)
    flown = np.all(np.isfinite(policy), axis=0) & np.all(np.isfinite(reference), axis=0)
    return policy[:, flown], reference[:, flown]


def regression_matrix(policy_success, controller_success) -> np.ndarray:
    """100 where a policy (seeds, episodes) loses an episode that the controller (episodes,) flies, else 0."""
    policy = np.asarray(policy_success, dtype=bool)
    controller = np.asarray(controller_success, dtype=bool).reshape(-1)
    if policy.ndim != 2 or policy.shape[1] != controller.shape[0]:
        raise ValueError(f"policy_success: expected (seeds, {controller.shape[0]}) episodes, got {policy.shape}")
    return 100.0 * (controller[None, :] & ~policy)


def aggregate(comparison: Mapping[str, Any], policy_names: Sequence[str], reps: int = st.BOOTSTRAP_REPS,
              seed: int = 0) -> dict[str, Any]:
    """The protocol's row (module docstring) of the policies ``policy_names`` (one per training seed) of one
    compare() result against its ``analytic`` agent."""
    def ci(scores: np.ndarray, statistic: str) -> dict[str, float]:
        return st.two_level_bootstrap_ci(scores, statistic, reps, seed=seed).to_json()

    names = list(policy_names)
    success = _scores(comparison, names, "success")
    controller_success = _scores(comparison, [ANALYTIC_AGENT], "success")[0] > 0
    lost = regression_matrix(success > 0, controller_success)
    episode_seeds = comparison.get("seeds") or []
    losses = np.argwhere(lost > 0)
    row: dict[str, Any] = {
        "seeds": len(names), "episodes": comparison["episodes"],
        "split": split_of(episode_seeds[0], len(episode_seeds)) if episode_seeds else "other",
        "interval": "95 % two-level bootstrap: training seeds, then episodes within each",
        "success": ci(success, "mean"), "success_iqm": ci(success.mean(axis=1, keepdims=True), "iqm"),
        "analytic_success": float(100.0 * controller_success.mean()),
        "regressions": {"count": len(losses), "of": int(len(names) * controller_success.sum()),
                        "rate_pct": ci(lost, "mean"),
                        "where": [{"run": names[r], "seed": int(episode_seeds[e]) if episode_seeds else int(e)}
                                  for r, e in losses]},
        "per_seed": {"success": success.mean(axis=1).tolist(), "regressions": (lost > 0).sum(axis=1).tolist()},
        "paired_pct": {},
    }
    for key in ERROR_METRICS:
        short = key.split("_")[0]
        policy, reference = _flown_by_all(comparison, names, key)
        row[f"{key}_episodes"] = policy.shape[1]
        if policy.shape[1] == 0 or np.any(reference == 0):  # no pairs, or a controller error of 0: no change
            row.update({key: None, f"analytic_{key}": None, f"p_improve_{short}": None, f"d_{short}_rms_pct": None,
                        f"worst_decile_{short}_pct": None})
            row["paired_pct"][key], row["per_seed"][key], row["per_seed"][f"d_{short}_rms_pct"] = [], [], []
            continue
        delta = st.paired_percent_difference(policy, reference[0])
        better = (policy < reference) + 0.5 * (policy == reference)  # ties count half
        row[key], row[f"analytic_{key}"] = ci(policy, "iqm"), float(st.iqm(reference))
        row[f"d_{short}_rms_pct"] = ci(delta, "iqm")
        row[f"worst_decile_{short}_pct"] = ci(delta, "worst_decile")
        row[f"p_improve_{short}"] = ci(better, "mean")
        row["paired_pct"][key] = delta.tolist()
        row["per_seed"][key] = policy.mean(axis=1).tolist()
        row["per_seed"][f"d_{short}_rms_pct"] = st.iqm(delta, axis=1).tolist()
    return row


# ------------------------------------------------------------------ text
def cell(estimate: Mapping[str, float] | None, decimals: int, unit: str = "", markdown: bool = False) -> str:
    """``value [low, high] unit``; a dash for none or NaN (a JSON file may hold NaN): never "nan" in a table."""
    if not isinstance(estimate, Mapping) or not all(is_number(estimate.get(k)) for k in ("value", "ci_low", "ci_high")):
        return "–" if markdown else "-"
    sign = "+" if unit == "%" else ""
    value, low, high = (f"{estimate[k]:{sign}.{decimals}f}" for k in ("value", "ci_low", "ci_high"))
    text = f"{value} [{low}, {high}]{' ' + unit if unit else ''}"
    return text.replace("-", "−") if markdown else text


def regressions_cell(row: Mapping[str, Any], markdown: bool = False) -> str:
    """The episodes lost of those the controller flew, e.g. ``2/500``; a dash where the row has none."""
    regressions = row.get("regressions")
    counts = [regressions.get(key) for key in ("count", "of")] if isinstance(regressions, Mapping) else []
    if len(counts) != 2 or not all(isinstance(c, int) and not isinstance(c, bool) for c in counts):
        return "–" if markdown else "-"
    return f"{counts[0]}/{counts[1]}"


PROTOCOL_COLUMNS = ("success % (controller)", "regressions", "dpos % (IQM)", "dpos worst decile %", "datt % (IQM)",
                    "datt worst decile %", "P(pos better)")


def protocol_cells(row: Mapping[str, Any], markdown: bool = False) -> list[str]:
    """The row's cells in :data:`PROTOCOL_COLUMNS`' order."""
    controller = row.get("analytic_success")
    shown = f"{controller:.0f}" if is_number(controller) else ("–" if markdown else "-")
    return [f"{cell(row.get('success'), 0, markdown=markdown)} ({shown})", regressions_cell(row, markdown),
            cell(row.get("d_pos_rms_pct"), 1, "%", markdown), cell(row.get("worst_decile_pos_pct"), 1, "%", markdown),
            cell(row.get("d_att_rms_pct"), 1, "%", markdown), cell(row.get("worst_decile_att_pct"), 1, "%", markdown),
            cell(row.get("p_improve_pos"), 2, markdown=markdown)]


def align(rows: list[list[str]], rule_at: int) -> list[str]:
    """Text columns: the first left-aligned, the others right-aligned; a rule of dashes before row ``rule_at``."""
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(zip(row, widths))).rstrip()
             for row in rows]
    lines.insert(rule_at, "  ".join("-" * w for w in widths))
    return lines


def format_rows(rows: Mapping[str, Mapping[str, Any]], label: str = "condition") -> str:
    """Text table: a line per row name (condition or config)."""
    lines = [[label, "seeds x episodes", *PROTOCOL_COLUMNS]]
    lines += [[printable(name), f"{row.get('seeds')} x {row.get('episodes')}", *protocol_cells(row)]
              for name, row in rows.items()]
    return "\n".join(align(lines, 1))


__all__ = ["SPLITS", "TEST", "VALIDATION", "NotApplicable", "aggregate", "align", "cell", "check_split", "check_training_seeds", "condition_names",
           "condition_overrides", "format_rows", "load_conditions", "protocol_cells", "regression_matrix", "split_of"]
