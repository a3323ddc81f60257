"""The comparison: learned policies against the analytic controller, on the same held-out episodes.

The library behind ``python -m agents.evaluate`` (:mod:`agents.evaluate`, the command line) and
train.py's final table.

::

    python -m agents.evaluate --runs runs/ppo_residual_grasp-20250101-120000 [DIR ...] \\
        --env ODQuad-GraspTransport-v0 --episodes 20 --seed 1000 [--out DIR]

Agents, each on its own env, every one over the episodes ``env.reset(seed=seed + i)``,
i = 0 .. episodes-1 (the same references, objects, wind and noise for all of them):

* ``analytic``: the two-loop controller with wrench compensation (residual mode, zero
  action, ``wrench_compensation=True``); the reference row of the "vs analytic" columns;
* ``analytic_no_comp``: the same with ``wrench_compensation=False``;
* ``analytic_full_io`` (with ``--full-baseline``, or automatically when a run uses full
  actions): :class:`~agents.baseline.BaselineAgent` in full mode, i.e. the controller's
  command replayed through the full-action interface with a one-period hold;
* every run given: its model, its saved VecNormalize statistics (frozen, raw rewards),
  its own action mode and env overrides, deterministic actions.

Scenario overrides (``--override key=value``, YAML values; train.py passes the run's
``env_overrides``) apply to every agent, on top of a run's own overrides; the analytic
agents set ``wrench_compensation`` themselves.

**One reward for every row.** Returns are comparable only under one reward, so the
``reward_*`` keys are the same for all agents: by default (``reward="run"``) those of the
first run's training config (``env_overrides``), with the env's defaults for the keys it
does not set; ``reward="env"`` takes the env's defaults for all of them; a
``--override reward_...`` wins over both. The table's second line and
``comparison.json["reward"]`` say which reward was used. A run trained with another
reward is scored with this one (the line names it). So ``python -m agents.evaluate --runs
RUN`` gives the analytic rows the same returns as train.py's final table of ``RUN``.

Metrics, per episode over its policy steps (after ``--skip`` seconds), then averaged
over episodes (``comparison.json`` also keeps every episode and the worst one):

==================  ======  ===============================================================
success             1       episode ran to its time limit (no termination of any kind)
pos_rms / pos_max   mm      RMS / max over time of |p_d - p| (Euclidean norm, true state)
att_rms / att_max   deg     RMS / max over time of |wrap(phi_d - phi)| (norm of the RPY error)
joint_rms / max     deg     RMS / max over time of |delta_ref - delta| (both gimbal joints)
energy              N s     sum over steps of (sigma_1 + .. + sigma_4) * dt, sigma = applied
                            rotor thrusts of info["applied_action"] (last command of each
                            policy period, held over it), dt = env.unwrapped.dt
return              1       sum of env rewards (un-normalized)
==================  ======  ===============================================================

The **RMS 6-DoF tracking error** is the pair (pos_rms mm, att_rms deg); the table gives
both and their change vs ``analytic`` in percent (negative = smaller error). Episodes
that terminate early count with the steps they flew (and as failures in ``success``).

Outputs in ``--out`` (default ``runs/comparison-<timestamp>`` under the output root, see
:mod:`odquad_gym.outputs`): ``comparison.json``,
``comparison.png`` (bar charts of the metrics, mean and standard deviation over
episodes) and ``errors_first_episode.png`` (position and attitude error norms over time
on the first seed). A missing, corrupt or incompatible run folder is refused with a
message (exit status 2), see :mod:`agents.run_folder`.
"""

from __future__ import annotations

import io
import sys
import textwrap
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from odquad_gym.config import as_float, as_int, printable, quote
from odquad_gym.outputs import check_writable

from . import run_folder as rf
from .baseline import BaselineAgent
from .config import env_id as check_env_id

ANALYTIC = "analytic"
ANALYTIC_NO_COMP = "analytic_no_comp"
ANALYTIC_FULL = "analytic_full_io"

# key, column title, unit, decimals
METRICS = (
    ("success", "success", "%", 0),
    ("pos_rms_mm", "pos RMS", "mm", 2),
    ("pos_max_mm", "pos max", "mm", 1),
    ("att_rms_deg", "att RMS", "deg", 3),
    ("att_max_deg", "att max", "deg", 2),
    ("joint_rms_deg", "joint RMS", "deg", 3),
    ("joint_max_deg", "joint max", "deg", 2),
    ("energy_Ns", "energy", "N s", 1),
    ("return", "return", "", 1),
)
DELTA_METRICS = ("pos_rms_mm", "att_rms_deg")
# the printed table: key, short title (units on a line of their own); the max attitude and joint errors stay in
# comparison.json and comparison.png, so that the table fits a 120-column terminal
TABLE_COLUMNS = (
    ("success", "success"),
    ("pos_rms_mm", "pos RMS"),
    ("pos_max_mm", "pos max"),
    ("att_rms_deg", "att RMS"),
    ("joint_rms_deg", "jnt RMS"),
    ("energy_Ns", "energy"),
    ("return", "return"),
)
TABLE_WIDTH = 120  # characters, the widest line of format_table
AGENT_NAME_WIDTH = 36  # characters; longer run names are shortened in the middle (comparison.json keeps them)

REWARD_PREFIX = "reward_"  # the env config keys of the reward (configs/env/*.yaml, "--- reward")
REWARD_SOURCES = ("run", "env")
# the config schema's kinds (agents.config.VEC_ENVS) that run the episodes in this process: "batched" on the
# vector env, "dummy" one env, episode after episode (subprocesses would add nothing to one env)
EVAL_VEC_ENVS = ("batched", "dummy")
DEFAULT_EVAL_ENVS = 16  # episodes run at once on the vector env


def reward_keys(overrides: Mapping[str, Any]) -> dict[str, Any]:
    """The reward part of a set of env overrides."""
    return {key: value for key, value in overrides.items() if key.startswith(REWARD_PREFIX)}


def shared_reward(
    manifests: Sequence[Mapping[str, Any]], scenario: Mapping[str, Any], source: str = "run"
) -> tuple[dict[str, Any], str]:
    """The reward overrides every agent is scored with, and a sentence saying which reward that is."""
    if source not in REWARD_SOURCES:
        raise ValueError(f"reward: expected one of {REWARD_SOURCES}, got {source!r}")
    explicit = reward_keys(scenario)
    if source == "run" and manifests:
        trained = reward_keys(manifests[0].get("env_overrides") or {})
        origin = f"the training config of run {manifests[0].get('config_name', '?')!r}"
    else:
        trained, origin = {}, "the env's defaults (configs/env/*.yaml)"
    reward = {**trained, **explicit}
    text = f"reward for every row: {origin}"
    if explicit:
        text += f", overridden by {_format_keys(explicit)}"
    if reward:
        text += f"; {_format_keys(reward)}, env defaults for the other reward_* keys"
    others = [
        m.get("config_name", "?")
        for m in manifests[1:]
        if {**reward_keys(m.get("env_overrides") or {}), **explicit} != reward
    ]
    if others:
        text += f" (runs {others} were trained with another reward)"
    return reward, text


def _format_keys(values: Mapping[str, Any]) -> str:
    return ", ".join(f"{key}={value}" for key, value in values.items())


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
        if key == "return":
            return self.ret
        if key == "success":
            return 100.0 * float(self.success)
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


def run_episode(env, agent, seed: int, skip_seconds: float = 0.0, trace: bool = False) -> EpisodeResult:
    """One episode of ``agent`` on ``env`` from ``env.reset(seed=seed)``; metrics as in the module docstring."""
    observation, info = env.reset(seed=seed)
    record = _EpisodeRecord()
    while True:
        action, _ = agent.predict(observation, deterministic=True)
        observation, reward, terminated, truncated, info = env.step(np.asarray(action).reshape(-1))
        record.add(float(reward), info["time"], info["pos_error"], info["att_error"], info["joint_error"],
                   float(np.sum(info["applied_action"][:4])))
        if terminated or truncated:
            reason = info.get("termination_reason", "") if terminated else ""
            return record.result(seed, float(env.unwrapped.dt), terminated, reason, skip_seconds, trace)


@dataclass
class _EpisodeRecord:
    """The per-step values an EpisodeResult is computed from."""

    total: float = 0.0
    times: list = field(default_factory=list)
    pos: list = field(default_factory=list)
    att: list = field(default_factory=list)
    joint: list = field(default_factory=list)
    thrust: list = field(default_factory=list)

    def add(self, reward: float, time: float, pos, att, joint, thrust: float) -> None:
        self.total += reward
        self.times.append(time)
        self.pos.append(pos)
        self.att.append(att)
        self.joint.append(joint)
        self.thrust.append(thrust)

    def result(self, seed: int, dt: float, terminated: bool, reason: str, skip_seconds: float,
               trace: bool) -> EpisodeResult:
        steps = len(self.times)
        times = np.asarray(self.times)
        keep = times > skip_seconds + 1e-9
        pos, att, joint = (np.asarray(x).reshape(steps, -1)[keep] for x in (self.pos, self.att, self.joint))
        pos_norm, att_norm, joint_norm = (np.linalg.norm(x, axis=1) if x.size else x for x in (pos, att, joint))
        deg = np.degrees
        return EpisodeResult(
            seed=int(seed),
            steps=steps,
            duration_s=steps * dt,
            success=not terminated,
            termination_reason=reason or ("" if not terminated else "terminated"),
            pos_rms_mm=1e3 * _rms(pos_norm),
            pos_max_mm=1e3 * _max(pos_norm),
            att_rms_deg=deg(_rms(att_norm)),
            att_max_deg=deg(_max(att_norm)),
            joint_rms_deg=deg(_rms(joint_norm)),
            joint_max_deg=deg(_max(joint_norm)),
            energy_Ns=float(np.sum(np.asarray(self.thrust)[keep]) * dt),
            ret=self.total,
            pos_axis_rms_mm=[1e3 * _rms(pos[:, i]) for i in range(3)] if pos.size else [],
            att_axis_max_deg=[deg(_max(np.abs(att[:, i]))) for i in range(3)] if att.size else [],
            trace={
                "time": times[keep].tolist(),
                "pos_error_mm": (1e3 * pos_norm).tolist(),
                "att_error_deg": deg(att_norm).tolist(),
            }
            if trace
            else None,
        )


def evaluate_agent(
    env, agent, episodes: int, seed: int, skip_seconds: float = 0.0, trace_first: bool = True
) -> list[EpisodeResult]:
    """``episodes`` episodes with seeds ``seed + i``, one after another on ``env``."""
    return [run_episode(env, agent, seed + i, skip_seconds, trace=trace_first and i == 0) for i in range(episodes)]


def evaluate_agent_batched(
    vector_env, agent, episodes: int, seed: int, skip_seconds: float = 0.0, trace_first: bool = True
) -> list[EpisodeResult]:
    """The same episodes as :func:`evaluate_agent`, ``vector_env.num_envs`` at a time on an
    :class:`odquad_gym.vector.ODQuadVectorEnv` (autoreset DISABLED): env e of a round runs the
    episode of seed ``seed + i`` from its own reset, exactly as a single env would; the policy
    acts on the whole batch of observations at once."""
    n = vector_env.num_envs
    dt = float(vector_env.envs[0].dt)
    results: list[EpisodeResult] = []
    for first in range(0, episodes, n):
        seeds = [seed + i for i in range(first, min(first + n, episodes))]
        observations, _ = vector_env.reset(seed=seeds + [seed + first] * (n - len(seeds)))
        records = [_EpisodeRecord() for _ in seeds]
        done = np.zeros(n, dtype=bool)
        done[len(seeds):] = True  # padding envs of the last round: stepped, never recorded
        ends: dict[int, tuple[bool, str]] = {}
        while not done.all():
            actions, _ = agent.predict(observations, deterministic=True)
            observations, rewards, terminated, truncated, infos = vector_env.step(np.asarray(actions).reshape(n, -1))
            thrust = infos["applied_action"][:, :4].sum(axis=1)
            for e in np.flatnonzero(infos["_time"] & ~done):
                records[e].add(float(rewards[e]), float(infos["time"][e]), infos["pos_error"][e],
                               infos["att_error"][e], infos["joint_error"][e], float(thrust[e]))
                if terminated[e] or truncated[e]:
                    done[e] = True
                    ends[e] = (bool(terminated[e]), str(infos["termination_reason"][e]) if terminated[e] else "")
        for e, episode_seed in enumerate(seeds):
            terminated_e, reason = ends[e]
            trace = trace_first and first + e == 0
            results.append(records[e].result(episode_seed, dt, terminated_e, reason, skip_seconds, trace))
    return results


def make_vector_env(env_id: str, action_mode: str, overrides: Mapping[str, Any], max_episode_steps: int | None,
                    episodes: int, num_envs: int):
    """The batched evaluation env: as many envs as make the rounds even (at most ``num_envs``)."""
    import gymnasium as gym
    from gymnasium.vector import AutoresetMode

    rounds = -(-episodes // num_envs)
    kwargs: dict[str, Any] = {"action_mode": action_mode, **dict(overrides)}
    if max_episode_steps is not None:
        kwargs["max_episode_steps"] = int(max_episode_steps)
    import odquad_gym

    return gym.make_vec(odquad_gym.env_id_for_mode(env_id, action_mode), num_envs=-(-episodes // rounds), vectorization_mode="vector_entry_point",
                        autoreset_mode=AutoresetMode.DISABLED, **kwargs)


def summarize(results: Sequence[EpisodeResult]) -> dict[str, Any]:
    summary: dict[str, Any] = {"episodes": len(results)}
    for key, *_ in METRICS:
        values = np.array([r.metric(key) for r in results], dtype=float)
        summary[key] = float(np.nanmean(values)) if values.size else float("nan")
        summary[f"{key}_std"] = float(np.nanstd(values)) if values.size else float("nan")
    summary["pos_max_mm_worst"] = float(np.nanmax([r.pos_max_mm for r in results]))
    summary["att_max_deg_worst"] = float(np.nanmax([r.att_max_deg for r in results]))
    summary["terminations"] = {
        r.termination_reason: sum(x.termination_reason == r.termination_reason for x in results)
        for r in results
        if r.termination_reason
    }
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
    agent: Any = None
    run: rf.LoadedRun | None = None


def episode_seconds(env) -> float:
    """The longest episode ``env`` runs, s (its step limit, the TimeLimit wrapper's if tighter, times dt)."""
    base = env.unwrapped
    limits = [base.max_episode_steps]
    if env.spec is not None and env.spec.max_episode_steps is not None:
        limits.append(env.spec.max_episode_steps)
    limit = getattr(env, "_max_episode_steps", None)  # gymnasium's TimeLimit (max_episode_steps=...)
    if limit is not None:
        limits.append(limit)
    return min(limits) * float(base.dt)


def check_skip(env, skip_seconds: float) -> None:
    """``skip_seconds`` must leave part of every episode to measure."""
    duration = episode_seconds(env)
    if skip_seconds >= duration:
        raise ValueError(
            f"skip_seconds: {skip_seconds} s skips the whole {duration:g} s episode; it must be < the episode length"
        )


def _make(env_id: str, action_mode: str, overrides: Mapping[str, Any], max_episode_steps: int | None):
    from .ppo import make_env

    return make_env(env_id, action_mode, overrides, max_episode_steps)


def compare(
    runs: Sequence[str | Path] = (),
    env_id: str | None = None,
    episodes: int = 20,
    seed: int = 1000,
    overrides: Mapping[str, Any] | None = None,
    max_episode_steps: int | None = None,
    out: str | Path | None = None,
    full_baseline: bool | None = None,
    best: bool = False,
    skip_seconds: float = 0.0,
    plots: bool = True,
    stream=None,
    trust_pickle: bool = False,
    reward: str = "run",
    vec_env: str = "batched",
    num_envs: int = DEFAULT_EVAL_ENVS,
) -> dict[str, Any]:
    """Run the analytic agents and every run on the same seeds; print the table; write outputs to ``out``.

    ``vec_env``: "batched" runs ``num_envs`` episodes at a time on the vector env
    (:func:`evaluate_agent_batched`), "dummy" one after another on one env; the episodes are the same.

    ``reward`` ("run" or "env") picks the one reward all rows are scored with (module docstring).

    Returns the ``comparison.json`` content. Raises :class:`~agents.run_folder.RunFolderError`
    (a ``ValueError``) for a missing, corrupt or incompatible run, a run of another task than
    ``env_id``'s, and a ValueError for an ``out`` that cannot be written, before any episode runs.
    Nothing is unpickled unless ``trust_pickle`` (see :func:`agents.run_folder.load_run`).
    """
    stream = sys.stdout if stream is None else stream  # resolved per call: sys.stdout may be replaced
    scenario = dict(overrides or {})
    episodes = as_int("episodes", episodes, 1)
    num_envs = as_int("num_envs", num_envs, 1)
    if vec_env not in EVAL_VEC_ENVS:
        raise ValueError(f"vec_env: {quote(vec_env)} is not one of {list(EVAL_VEC_ENVS)}")
    skip_seconds = as_float("skip_seconds", skip_seconds, 0.0)
    if out is not None:
        check_writable(out)  # before the episodes: a bad ODQUAD_OUTPUT_DIR or --out fails at once, not at the end
    manifests = [rf.read_manifest(path) for path in runs]
    if env_id is None:
        ids = sorted({m["env_id"] for m in manifests})
        if len(ids) > 1:
            raise ValueError(f"the runs were trained on different envs {ids}: pass --env")
        env_id = check_env_id(f"{rf.MANIFEST_FILE} env_id", ids[0]) if ids else "ODQuad-GraspTransport-v0"
    else:
        env_id = check_env_id("env_id", env_id)
    rf.env_version(env_id)
    reward_overrides, reward_text = shared_reward(manifests, scenario, reward)

    # load every run first: a bad folder fails before hours of episodes
    specs: list[AgentSpec] = []
    envs: dict[str, Any] = {}
    names: set[str] = set()
    messages: list[str] = []
    for path, manifest in zip(runs, manifests):
        own = {k: v for k, v in dict(manifest.get("env_overrides") or {}).items() if not k.startswith(REWARD_PREFIX)}
        run_overrides = {**own, **reward_overrides, **scenario}
        env = _make(env_id, manifest["action_mode"], run_overrides, max_episode_steps)
        try:
            check_skip(env, skip_seconds)
            loaded, warnings = rf.load_run(path, env, env_id, best=best, trust_pickle=trust_pickle)
        except BaseException:
            env.close()
            raise
        messages += warnings
        name = loaded.name
        while name in names:
            name += "'"
        names.add(name)
        specs.append(AgentSpec(name, "policy", manifest["action_mode"], run_overrides, loaded, loaded))
        envs[name] = env
    if full_baseline is None:
        full_baseline = any(m["action_mode"] == "full" for m in manifests)
    shared = {**reward_overrides, **scenario}
    analytic = [
        AgentSpec(ANALYTIC, "analytic", "residual", {**shared, "wrench_compensation": True}),
        AgentSpec(ANALYTIC_NO_COMP, "analytic", "residual", {**shared, "wrench_compensation": False}),
    ]
    if full_baseline:
        analytic.append(AgentSpec(ANALYTIC_FULL, "analytic", "full", {**shared, "wrench_compensation": True}))
    for spec in analytic:
        env = _make(env_id, spec.action_mode, spec.overrides, max_episode_steps)
        envs[spec.name] = env
        try:
            check_skip(env, skip_seconds)
        except ValueError:
            for made in envs.values():
                made.close()
            raise
        spec.agent = BaselineAgent.from_env(env)
    specs = analytic + specs
    for message in messages:
        print(f"warning: {message}", file=sys.stderr)

    results: dict[str, list[EpisodeResult]] = {}
    timings: dict[str, float] = {}
    try:
        for spec in specs:
            start = time.perf_counter()
            if vec_env == "batched":
                vector = make_vector_env(env_id, spec.action_mode, spec.overrides, max_episode_steps, episodes,
                                         num_envs)
                try:
                    results[spec.name] = evaluate_agent_batched(vector, spec.agent, episodes, seed, skip_seconds)
                finally:
                    vector.close()
            else:
                results[spec.name] = evaluate_agent(envs[spec.name], spec.agent, episodes, seed, skip_seconds)
            timings[spec.name] = time.perf_counter() - start
    finally:
        for env in envs.values():
            env.close()

    summaries = {name: summarize(r) for name, r in results.items()}
    reference = summaries[ANALYTIC]
    comparison: dict[str, Any] = {
        "env_id": env_id,
        "episodes": episodes,
        "seeds": [seed + i for i in range(episodes)],
        "scenario_overrides": scenario,
        "max_episode_steps": max_episode_steps,
        "skip_seconds": skip_seconds,
        "reference": ANALYTIC,
        "reward": {"source": reward, "overrides": reward_overrides, "description": reward_text},
        "definitions": {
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
        },
        "agents": {},
    }
    for spec in specs:
        summary = summaries[spec.name]
        entry = {
            "kind": spec.kind,
            "action_mode": spec.action_mode,
            "env_overrides": spec.overrides,
            "summary": summary,
            "delta_vs_analytic_pct": {key: percent_change(summary[key], reference[key]) for key, *_ in METRICS},
            "episodes": [r.to_json() for r in results[spec.name]],
            "wall_time_s": timings[spec.name],
        }
        if spec.run is not None:
            entry["run"] = str(spec.run.path)
            entry["num_timesteps"] = spec.run.manifest.get("num_timesteps")
        comparison["agents"][spec.name] = entry
    table = format_table(comparison)
    print(table, file=stream, flush=True)
    if out is not None:
        out = Path(out)
        comparison["table"] = table
        rf.atomic_write_json(out / "comparison.json", comparison)
        if plots:
            write_plots(comparison, results, out)
        print(f"wrote {out.resolve() / 'comparison.json'}" + (" and PNG plots" if plots else ""), file=stream)
    return comparison


# ------------------------------------------------------------------ output
def _short(name: str, width: int = AGENT_NAME_WIDTH) -> str:
    name = printable(name)  # a run folder's name reaches the terminal: no newline or ANSI escape of it
    if len(name) <= width:
        return name
    head = (width - 1) // 2
    return f"{name[:head]}~{name[len(name) - (width - 1 - head):]}"


def format_table(comparison: Mapping[str, Any]) -> str:
    """The comparison as text: a title, the reward line, then one row per agent (at most TABLE_WIDTH wide)."""
    units = {key: unit for key, _, unit, _ in METRICS}
    decimals = {key: places for key, _, _, places in METRICS}
    header = ["agent"] + [title for _, title in TABLE_COLUMNS] + [f"d{k.split('_')[0]} RMS" for k in DELTA_METRICS]
    unit_row = [""] + [units[key] for key, _ in TABLE_COLUMNS] + ["%"] * len(DELTA_METRICS)
    rows = [header, unit_row]
    for name, entry in comparison["agents"].items():
        summary = entry["summary"]
        row = [_short(name)] + [f"{summary[key]:.{decimals[key]}f}" for key, _ in TABLE_COLUMNS]
        for key in DELTA_METRICS:
            delta = entry["delta_vs_analytic_pct"][key]
            row.append("-" if name == comparison["reference"] or delta is None else f"{delta:+.1f}")
        rows.append(row)
    widths = [max(len(r[i]) for r in rows) for i in range(len(header))]
    lines = [
        "  ".join(cell.rjust(w) if i else cell.ljust(w) for i, (cell, w) in enumerate(zip(row, widths))).rstrip()
        for row in rows
    ]
    lines.insert(2, "  ".join("-" * w for w in widths))
    title = (
        f"{comparison['env_id']}: {comparison['episodes']} episodes, seeds {comparison['seeds'][0]}.."
        f"{comparison['seeds'][-1]}, means over episodes; 6-DoF RMS error = pos RMS + att RMS; d: change vs analytic"
        if comparison["seeds"]
        else comparison["env_id"]
    )
    reward = comparison.get("reward", {}).get("description")
    reward_lines = textwrap.wrap(reward, TABLE_WIDTH, subsequent_indent="  ") if reward else []
    return "\n".join([*textwrap.wrap(title, TABLE_WIDTH, subsequent_indent="  "), *reward_lines, *lines])


def png_bytes(figure) -> bytes:
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=110)
    return buffer.getvalue()


def write_plots(comparison: Mapping[str, Any], results: Mapping[str, Sequence[EpisodeResult]], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(comparison["agents"])
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    figure, axes = plt.subplots(3, 3, figsize=(13, 10))
    for axis, (key, title, unit, _) in zip(axes.flat, METRICS):
        means = [comparison["agents"][n]["summary"][key] for n in names]
        stds = [comparison["agents"][n]["summary"][f"{key}_std"] for n in names]
        axis.bar(
            range(len(names)), means, yerr=stds, color=[colors[i % len(colors)] for i in range(len(names))], capsize=3
        )
        axis.set_xticks(range(len(names)), names, rotation=20, ha="right", fontsize=8)
        axis.set_title(f"{title} ({unit})" if unit else title)
        axis.grid(axis="y", alpha=0.3)
    figure.suptitle(f"{comparison['env_id']}, {comparison['episodes']} episodes (mean, std over episodes)")
    figure.tight_layout()
    rf.atomic_write(out / "comparison.png", png_bytes(figure))
    plt.close(figure)

    figure, (top, bottom) = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    for i, name in enumerate(names):
        trace = results[name][0].trace if results[name] else None
        if not trace:
            continue
        top.plot(trace["time"], trace["pos_error_mm"], label=name, color=colors[i % len(colors)], lw=1)
        bottom.plot(trace["time"], trace["att_error_deg"], label=name, color=colors[i % len(colors)], lw=1)
    top.set_ylabel("|p_d - p| (mm)")
    bottom.set_ylabel("attitude error norm (deg)")
    bottom.set_xlabel("time (s)")
    top.legend(fontsize=8)
    for axis in (top, bottom):
        axis.grid(alpha=0.3)
    seeds = comparison["seeds"]
    figure.suptitle(f"{comparison['env_id']}, seed {seeds[0] if seeds else '-'}")
    figure.tight_layout()
    rf.atomic_write(out / "errors_first_episode.png", png_bytes(figure))
    plt.close(figure)


__all__ = ["EpisodeResult", "compare", "evaluate_agent", "format_table", "run_episode", "summarize"]
