"""The comparison: learned policies against the analytic controller on the same held-out episodes.

The library behind ``python -m agents.evaluate`` and train.py's final table; its rows, reward and
metrics are described in docs/training.md, "Compare with the analytic controller". Metrics are per
episode over its policy steps after ``skip_seconds`` (:data:`METRICS`), then means over episodes.
"""

from __future__ import annotations

import contextlib
import sys
import textwrap
import time
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from odquad_gym.config import as_float, as_int, printable, quote
from odquad_gym.outputs import check_writable, save_figure, write_json

from . import protocol
from . import run_folder as rf
from . import statistics as st
from .baseline import BaselineAgent
from .config import env_id as check_env_id
from .protocol import align

ANALYTIC, ANALYTIC_NO_COMP, ANALYTIC_FULL = "analytic", "analytic_no_comp", "analytic_full_io"
# key, title, unit, decimals
METRICS = (
    ("success", "success", "%", 0), ("pos_rms_mm", "pos RMS", "mm", 2), ("pos_max_mm", "pos max", "mm", 1),
    ("att_rms_deg", "att RMS", "deg", 3), ("att_max_deg", "att max", "deg", 2),
    ("joint_rms_deg", "joint RMS", "deg", 3), ("joint_max_deg", "joint max", "deg", 2),
    ("energy_Ns", "energy", "N s", 1), ("return", "return", "", 1),
)
DEFINITIONS = {
    "success": "percent of episodes that reached the time limit without termination",
    "pos_rms_mm": "RMS over time of |p_d - p| (norm), mm; 6-DoF tracking error, position part",
    "att_rms_deg": "RMS over time of |wrap(phi_d - phi)| (norm of roll/pitch/yaw error), deg; attitude part",
    "pos_max_mm": "max over time of |p_d - p|, mm",
    "att_max_deg": "max over time of the attitude error norm, deg",
    "joint_rms_deg": "RMS over time of |delta_ref - delta| (2 joints), deg",
    "joint_max_deg": "max over time of the joint error norm, deg",
    "energy_Ns": "sum over policy steps of the 4 applied rotor thrusts x dt, N s",
    "return": "sum of env rewards",
    "aggregate": "mean over episodes (_std: standard deviation over episodes)",
    "delta_vs_analytic_pct": "100 (x - x_analytic) / |x_analytic|",
}
DELTA_METRICS = ("pos_rms_mm", "att_rms_deg")
# the printed table (units on a line of their own); the attitude and joint maxima stay in the JSON and the plot
TABLE_COLUMNS = (("success", "success"), ("pos_rms_mm", "pos RMS"), ("pos_max_mm", "pos max"),
                 ("att_rms_deg", "att RMS"), ("joint_rms_deg", "jnt RMS"), ("energy_Ns", "energy"),
                 ("return", "return"))
TABLE_WIDTH = 120  # characters, the widest line of format_table
AGENT_NAME_WIDTH = 36  # longer run names are shortened in the middle (comparison.json keeps them)
REWARD_PREFIX = "reward_"  # the env config keys of the reward
REWARD_SOURCES = ("run", "env")
EVAL_VEC_ENVS = ("batched", "dummy")  # batched: num_envs episodes at a time; dummy: one at a time
DEFAULT_EVAL_ENVS = 16
OBSERVED_ONLY = ("controller",)  # env keys that in full mode change only the observed baseline command


def shared_reward(manifests: Sequence[Mapping[str, Any]], scenario: Mapping[str, Any],
                  source: str = "run") -> tuple[dict[str, Any], str]:
    """The reward overrides every agent is scored with, and a sentence saying which reward that is."""
    if source not in REWARD_SOURCES:
        raise ValueError(f"reward: expected one of {REWARD_SOURCES}, got {source!r}")

    def keys(overrides: Mapping[str, Any]) -> dict[str, Any]:
        return {key: value for key, value in overrides.items() if key.startswith(REWARD_PREFIX)}

    def listed(values: Mapping[str, Any]) -> str:
        return ", ".join(f"{key}={value}" for key, value in values.items())

    explicit = keys(scenario)
    if source == "run" and manifests:
        trained = keys(manifests[0].get("env_overrides") or {})
        origin = f"the training config of run {manifests[0].get('config_name', '?')!r}"
    else:
        trained, origin = {}, "the env's defaults (configs/env/*.yaml)"
    reward = {**trained, **explicit}
    text = f"reward for every row: {origin}" + (f": {listed(reward)}, env defaults for the other reward_* keys"
                                                  if reward else "")
    if changed := {key: value for key, value in explicit.items() if trained.get(key) != value}:
        text += f" ({listed(changed)} set for this comparison)"
    if others := [m.get("config_name", "?") for m in manifests[1:]
                  if {**keys(m.get("env_overrides") or {}), **explicit} != reward]:
        text += f" (runs {others} were trained with another reward)"
    return reward, text


# ------------------------------------------------------------------ episodes
@dataclass
class EpisodeResult:
    seed: int
    steps: int
    duration_s: float
    success: bool
    termination_reason: str
    pos_rms_mm: float
    pos_max_mm: float
    att_rms_deg: float
    att_max_deg: float
    joint_rms_deg: float
    joint_max_deg: float
    energy_Ns: float
    ret: float
    pos_axis_rms_mm: list[float] = field(default_factory=list)
    att_axis_max_deg: list[float] = field(default_factory=list)
    trace: dict[str, list[float]] | None = None

    def metric(self, key: str) -> float:
        if key in ("return", "success"):
            return self.ret if key == "return" else 100.0 * float(self.success)
        return float(getattr(self, key))

    def to_json(self) -> dict[str, Any]:
        data = asdict(self)
        data["return"] = data.pop("ret")
        data.pop("trace")
        return data


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else float("nan")


def _max(x: np.ndarray) -> float:
    return float(np.max(x)) if x.size else float("nan")


@dataclass
class _EpisodeRecord:
    """The per-step values of one episode."""

    total: float = 0.0
    steps: list = field(default_factory=list)  # (time, pos error, att error, joint error, thrust)

    def result(self, seed: int, dt: float, terminated: bool, reason: str, skip_seconds: float,
               trace: bool) -> EpisodeResult:
        times, *errors, thrust = (np.array(column) for column in zip(*self.steps))
        keep = times > skip_seconds + 1e-9
        pos, att, joint = (x.reshape(len(times), -1)[keep] for x in errors)
        pos_norm, att_norm, joint_norm = (np.linalg.norm(x, axis=1) if x.size else x for x in (pos, att, joint))
        deg = np.degrees
        return EpisodeResult(
            seed=int(seed), steps=len(times), duration_s=len(times) * dt, success=not terminated,
            termination_reason=reason or ("terminated" if terminated else ""),
            pos_rms_mm=1e3 * _rms(pos_norm), pos_max_mm=1e3 * _max(pos_norm),
            att_rms_deg=deg(_rms(att_norm)), att_max_deg=deg(_max(att_norm)),
            joint_rms_deg=deg(_rms(joint_norm)), joint_max_deg=deg(_max(joint_norm)),
            energy_Ns=float(np.sum(thrust[keep]) * dt), ret=self.total,
            pos_axis_rms_mm=[1e3 * _rms(pos[:, i]) for i in range(3)] if pos.size else [],
            att_axis_max_deg=[deg(_max(np.abs(att[:, i]))) for i in range(3)] if att.size else [],
            trace={"time": times[keep].tolist(), "pos_error_mm": (1e3 * pos_norm).tolist(),
                   "att_error_deg": deg(att_norm).tolist()} if trace else None,
        )


def evaluate_agent(vector_env, agent, episodes: int, seed: int, skip_seconds: float = 0.0,
                   trace_first: bool = True) -> list[EpisodeResult]:
    """Episodes ``reset(seed=seed + i)`` of ``agent``, ``vector_env.num_envs`` at a time on an
    :class:`odquad_gym.vector.ODQuadVectorEnv` (autoreset DISABLED): each env of a round runs its episode
    from its own reset exactly as a single env would; the policy acts on the batch of observations."""
    n, dt = vector_env.num_envs, float(vector_env.envs[0].dt)
    results: list[EpisodeResult] = []
    for first in range(0, episodes, n):
        seeds = [seed + i for i in range(first, min(first + n, episodes))]
        observations, _ = vector_env.reset(seed=seeds + [seed + first] * (n - len(seeds)))
        records = [_EpisodeRecord() for _ in seeds]
        done = np.arange(n) >= len(seeds)  # padding envs of the last round: stepped, never recorded
        ends: dict[int, tuple[bool, str]] = {}
        while not done.all():
            actions, _ = agent.predict(observations, deterministic=True)
            observations, rewards, terminated, truncated, infos = vector_env.step(np.asarray(actions).reshape(n, -1))
            thrust = infos["applied_action"][:, :4].sum(axis=1)
            for e in np.flatnonzero(infos["_time"] & ~done):
                records[e].total += float(rewards[e])
                records[e].steps.append((float(infos["time"][e]), infos["pos_error"][e], infos["att_error"][e],
                                         infos["joint_error"][e], float(thrust[e])))
                if terminated[e] or truncated[e]:
                    done[e] = True
                    ends[e] = (bool(terminated[e]), str(infos["termination_reason"][e]) if terminated[e] else "")
        results += [records[e].result(s, dt, *ends[e], skip_seconds, trace_first and first + e == 0)
                    for e, s in enumerate(seeds)]
    return results


def summarize(results: Sequence[EpisodeResult]) -> dict[str, Any]:
    summary: dict[str, Any] = {"episodes": len(results)}
    for key, *_ in METRICS:
        values = np.array([r.metric(key) for r in results], dtype=float)
        summary[key] = float(np.nanmean(values)) if values.size else float("nan")
        summary[f"{key}_std"] = float(np.nanstd(values)) if values.size else float("nan")
    for key in ("pos_max_mm", "att_max_deg"):
        summary[f"{key}_worst"] = float(np.nanmax([r.metric(key) for r in results]))
    summary["terminations"] = dict(Counter(r.termination_reason for r in results if r.termination_reason))
    return summary


def percent_change(value: float, reference: float) -> float | None:
    if reference is None or not np.isfinite(reference) or reference == 0 or not np.isfinite(value):
        return None
    return 100.0 * (value - reference) / abs(reference)


# ------------------------------------------------------------------ agents
@dataclass
class AgentSpec:
    name: str
    kind: str  # analytic | policy
    action_mode: str
    overrides: dict[str, Any]
    agent: Any = None  # a BaselineAgent, or the policy's rf.LoadedRun


def check_skip(env, skip_seconds: float) -> None:
    """``skip_seconds`` must leave part of the longest episode ``env`` runs (its step limits times dt)."""
    base = env.unwrapped
    limits = [base.max_episode_steps]
    if env.spec is not None:  # gymnasium's TimeLimit: gym.make records its limit in the spec
        limits.append(env.spec.max_episode_steps)
    duration = min(limit for limit in limits if limit is not None) * float(base.dt)
    if skip_seconds >= duration:
        raise ValueError(f"skip_seconds: {skip_seconds} s skips the whole {duration:g} s episode; it must be < the "
                         "episode length")


def compare(runs: Sequence[str | Path] = (), env_id: str | None = None, episodes: int = 20, seed: int = 1000,
            overrides: Mapping[str, Any] | None = None, max_episode_steps: int | None = None,
            out: str | Path | None = None, full_baseline: bool | None = None, best: bool = False,
            skip_seconds: float = 0.0, plots: bool = True, stream=None, trust_pickle: bool = False,
            reward: str = "run", vec_env: str = "batched", num_envs: int = DEFAULT_EVAL_ENVS,
            condition: str | None = None, reps: int = st.BOOTSTRAP_REPS,
            conditions_file: str | Path = protocol.CONDITIONS_FILE) -> dict[str, Any]:
    """Run the analytic agents and every run on the same seeds; print the table; write the outputs to ``out``.

    ``condition`` names a plant of ``conditions_file`` (default ``configs/conditions.yaml``; :mod:`agents.protocol`) that every row flies
    (``overrides`` on top of it; :class:`agents.protocol.NotApplicable` if the env lacks one of its keys). With
    runs, ``comparison["protocol"]`` is the test protocol's row of all of them as one set of training seeds
    (success, regressions, paired changes with their two-level intervals of ``reps`` replicates), printed under
    the table.

    ``vec_env`` "batched" runs ``num_envs`` episodes at a time, "dummy" one at a time (the same episodes).
    Returns the ``comparison.json`` content. A missing, corrupt or incompatible run, a run of another task
    and an ``out`` that cannot be written are a ValueError before any episode runs; nothing is unpickled
    unless ``trust_pickle`` (:func:`agents.run_folder.load_run`)."""
    from gymnasium.vector import AutoresetMode

    from .ppo import make_env
    from .vec_env import make_vector

    stream = sys.stdout if stream is None else stream  # resolved per call: sys.stdout may be replaced
    scenario = dict(overrides or {})
    episodes, num_envs = as_int("episodes", episodes, 1), as_int("num_envs", num_envs, 1)
    if vec_env not in EVAL_VEC_ENVS:
        raise ValueError(f"vec_env: {quote(vec_env)} is not one of {list(EVAL_VEC_ENVS)}")
    skip_seconds = as_float("skip_seconds", skip_seconds, 0.0)
    if out is not None:
        check_writable(out)  # before the episodes: a bad ODQUAD_OUTPUT_DIR or --out fails at once
    manifests = [rf.read_manifest(path) for path in runs]
    if env_id is None:
        ids = sorted({m["env_id"] for m in manifests})
        if len(ids) > 1:
            raise ValueError(f"the runs were trained on different envs {ids}: pass --env")
        env_id = check_env_id(f"{rf.MANIFEST_FILE} env_id", ids[0]) if ids else "ODQuad-GraspTransport-v0"
    else:
        env_id = check_env_id("env_id", env_id)
    rf.env_version(env_id)
    if condition is not None:
        scenario = {**protocol.condition_overrides(condition, env_id, conditions_file), **scenario}
    reward_overrides, reward_text = shared_reward(manifests, scenario, reward)
    shared = {**reward_overrides, **scenario}

    def own_overrides(manifest: Mapping[str, Any]) -> dict[str, Any]:
        """A run's env overrides other than the reward: the plant and task it was trained on."""
        return {k: v for k, v in (manifest.get("env_overrides") or {}).items() if not k.startswith(REWARD_PREFIX)}

    def plant(overrides: Mapping[str, Any]) -> dict[str, Any]:
        """The overrides without the compensation switch, which the controller rows set themselves."""
        return {k: v for k, v in overrides.items() if k != "wrench_compensation" and not k.startswith(REWARD_PREFIX)}

    # the controller flies the plant and task of the (first) run, so that every change is paired on one episode;
    # a full-mode run's controller settings only shape the command it observes (and analytic_full_io replays):
    # the controller rows fly the default controller
    trained = plant(own_overrides(manifests[0])) if manifests else {}
    observed_only = OBSERVED_ONLY if manifests and manifests[0]["action_mode"] == "full" else ()
    baseline = {**{k: v for k, v in trained.items() if k not in observed_only}, **shared}
    specs = [AgentSpec(ANALYTIC, "analytic", "residual", {**baseline, "wrench_compensation": True}),
             AgentSpec(ANALYTIC_NO_COMP, "analytic", "residual", {**baseline, "wrench_compensation": False})]
    if full_baseline or (full_baseline is None and any(m["action_mode"] == "full" for m in manifests)):
        specs.append(AgentSpec(ANALYTIC_FULL, "analytic", "full", {**trained, **shared, "wrench_compensation": True}))
    names, messages = {spec.name for spec in specs}, []
    for path, manifest in zip(runs, manifests):  # every run loaded first: a bad folder fails before the episodes
        own = own_overrides(manifest)
        if plant(own) != trained and condition is None:  # a condition sets the plant of every row
            messages.append(f"{path}: trained on other env overrides than {runs[0]}; the controller rows fly "
                            f"{runs[0]}'s ({quote(trained)})")
        with make_env(env_id, manifest["action_mode"], {**own, **shared}, max_episode_steps) as env:
            check_skip(env, skip_seconds)
            loaded, warnings = rf.load_run(path, env, env_id, best=best, trust_pickle=trust_pickle)
        messages += warnings
        name = loaded.name
        while name in names:
            name += "'"
        names.add(name)
        specs.append(AgentSpec(name, "policy", manifest["action_mode"], {**own, **shared}, loaded))
    for spec in (spec for spec in specs if spec.kind == "analytic"):
        with make_env(env_id, spec.action_mode, spec.overrides, max_episode_steps) as env:
            check_skip(env, skip_seconds)
            spec.agent = BaselineAgent.from_env(env)
    for message in messages:
        print(f"warning: {message}", file=sys.stderr)

    results: dict[str, list[EpisodeResult]] = {}
    timings: dict[str, float] = {}
    batch = num_envs if vec_env == "batched" else 1
    for spec in specs:
        start = time.perf_counter()
        # as many envs as make the rounds even
        with contextlib.closing(make_vector(env_id, spec.action_mode, spec.overrides, max_episode_steps,
                                            -(-episodes // -(-episodes // batch)), AutoresetMode.DISABLED)) as vector:
            results[spec.name] = evaluate_agent(vector, spec.agent, episodes, seed, skip_seconds)
        timings[spec.name] = time.perf_counter() - start

    summaries = {name: summarize(r) for name, r in results.items()}
    comparison: dict[str, Any] = {
        "env_id": env_id, "episodes": episodes, "seeds": [seed + i for i in range(episodes)],
        "scenario_overrides": scenario, "plant_overrides": plant(baseline), "max_episode_steps": max_episode_steps,
        "observed_controller": {k: trained[k] for k in observed_only if k in trained},
        "skip_seconds": skip_seconds, "condition": condition, "split": protocol.split_of(seed, episodes),
        "reference": ANALYTIC, "reward": {"source": reward, "overrides": reward_overrides, "description": reward_text},
        "definitions": DEFINITIONS, "agents": {},
    }
    for spec in specs:
        summary = summaries[spec.name]
        entry = {"kind": spec.kind, "action_mode": spec.action_mode, "env_overrides": spec.overrides,
                 "summary": summary,
                 "delta_vs_analytic_pct": {key: percent_change(summary[key], summaries[ANALYTIC][key])
                                           for key, *_ in METRICS},
                 "episodes": [r.to_json() for r in results[spec.name]], "wall_time_s": timings[spec.name]}
        if spec.kind == "policy":
            entry.update(run=str(spec.agent.path), num_timesteps=spec.agent.manifest.get("num_timesteps"))
        comparison["agents"][spec.name] = entry
    table = format_table(comparison)
    if policies := [spec.name for spec in specs if spec.kind == "policy"]:
        comparison["protocol"] = protocol.aggregate(comparison, policies, reps=reps)
        table += (f"\n\nthe test protocol, the {len(policies)} runs as one set of training seeds "
                  f"(episodes of the {comparison['split']} range; 95 % two-level bootstrap intervals):\n"
                  + protocol.format_rows({condition or "as trained": comparison["protocol"]}))
    print(table, file=stream, flush=True)
    if out is not None:
        out = Path(out)
        comparison["table"] = table
        write_json(out / "comparison.json", comparison)
        if plots:
            write_plots(comparison, results, out)
        print(f"wrote {out.resolve() / 'comparison.json'}" + (" and PNG plots" if plots else ""), file=stream)
    return comparison


# ------------------------------------------------------------------ output
def _short(name: str, width: int = AGENT_NAME_WIDTH) -> str:
    name = printable(name)  # a run folder's name reaches the terminal: no newline or ANSI escape of it
    head = (width - 1) // 2
    return name if len(name) <= width else f"{name[:head]}~{name[len(name) - (width - 1 - head):]}"


def format_table(comparison: Mapping[str, Any]) -> str:
    """The comparison as text: a title, the reward line, then one row per agent (at most TABLE_WIDTH wide)."""
    units = {key: (unit, places) for key, _, unit, places in METRICS}
    rows = [["agent", *(title for _, title in TABLE_COLUMNS), *(f"d{k.split('_')[0]} RMS" for k in DELTA_METRICS)],
            ["", *(units[key][0] for key, _ in TABLE_COLUMNS), *["%"] * len(DELTA_METRICS)]]
    for name, entry in comparison["agents"].items():
        deltas = [entry["delta_vs_analytic_pct"][key] for key in DELTA_METRICS]
        rows.append([_short(name), *(f"{entry['summary'][key]:.{units[key][1]}f}" for key, _ in TABLE_COLUMNS),
                     *("-" if name == comparison["reference"] or d is None else f"{d:+.1f}" for d in deltas)])
    seeds = comparison["seeds"]
    skip = comparison.get("skip_seconds") or 0.0
    title = (f"{comparison['env_id']}: {comparison['episodes']} episodes, seeds {seeds[0]}..{seeds[-1]}, means over "
             f"episodes ({f'after the first {skip:g} s' if skip else 'whole episodes'}); d: change vs analytic"
             if seeds else comparison["env_id"])
    def listed(values: Mapping[str, Any]) -> str:
        return ", ".join(f"{k}={printable(v)}" for k, v in values.items())

    # what every row flies besides the reward: the plant and task the runs were trained on, and --override's
    plant = comparison.get("plant_overrides") or {}
    flown = "every row flies the same episodes of the env " + (f"with {listed(plant)}" if plant else "at its defaults")
    if observed := comparison.get("observed_controller"):  # a full-mode run's controller settings
        flown += f"; the full-mode rows observe the command of a controller with {listed(observed)}"
    reward = comparison.get("reward", {}).get("description")
    return "\n".join([*(line for text in (title, flown, reward) if text
                        for line in textwrap.wrap(text, TABLE_WIDTH, subsequent_indent="  ")), *align(rows, 2)])


def write_plots(comparison: Mapping[str, Any], results: Mapping[str, Sequence[EpisodeResult]], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(comparison["agents"])
    cycle = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    colors = [cycle[i % len(cycle)] for i in range(len(names))]
    summaries = [comparison["agents"][n]["summary"] for n in names]
    figure, axes = plt.subplots(3, 3, figsize=(13, 10))
    for axis, (key, title, unit, _) in zip(axes.flat, METRICS):
        axis.bar(range(len(names)), [s[key] for s in summaries], yerr=[s[f"{key}_std"] for s in summaries],
                 color=colors, capsize=3)
        axis.set_xticks(range(len(names)), names, rotation=20, ha="right", fontsize=8)
        axis.set_title(f"{title} ({unit})" if unit else title)
        axis.grid(axis="y", alpha=0.3)
    figure.suptitle(f"{comparison['env_id']}, {comparison['episodes']} episodes (mean, std over episodes)")
    figure.tight_layout()
    save_figure(figure, out / "comparison.png")

    figure, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    for axis, key, label in zip(axes, ("pos_error_mm", "att_error_deg"), ("|p_d - p| (mm)", "attitude error norm (deg)")):
        for name, color in zip(names, colors):
            if trace := (results[name][0].trace if results[name] else None):
                axis.plot(trace["time"], trace[key], label=name, color=color, lw=1)
        axis.set_ylabel(label)
        axis.grid(alpha=0.3)
    axes[1].set_xlabel("time (s)")
    axes[0].legend(fontsize=8)
    figure.suptitle(f"{comparison['env_id']}, seed {comparison['seeds'][0] if comparison['seeds'] else '-'}")
    figure.tight_layout()
    save_figure(figure, out / "errors_first_episode.png")


__all__ = ["EpisodeResult", "compare", "evaluate_agent", "format_table", "summarize"]
