"""Soak test: random actions across every env id and both action modes, with resets.

    python -m odquad_gym.soak --steps 1000000 [--seed 0] [--chunk 500] [--episode-duration S] [--json PATH]

Makes one env per id x mode (``gym.make``, registry wrappers included) and runs them in
turn, ``--chunk`` policy steps each, until ``--steps`` policy steps are done in all. The
actions are uniform in [-1.2, 1.2]^6 (the out-of-range part exercises the clipping),
from a generator seeded by ``--seed``; each env's first reset is seeded (``seed + k``),
later ones continue its own generator. An env is reset whenever its episode ends.

Every step is checked: the observation is a finite float32 vector inside the
observation space, the reward a finite float, the ``info`` arrays finite and the
flags booleans. Nothing is caught silently: an exception is reported with its
traceback (the env is then reset and the run goes on, up to ``--max-problems``).
Memory: the resident set size now (``/proc/self/status``, Linux) and the peak
(``resource.getrusage``), at the start (envs built and reset), after the first round
over all envs (warm), and at the end; a growth of the current RSS from warm to end of
more than ``--max-rss-growth-mib`` is a problem. Exit status 0 when no problem was
found, 1 otherwise. ``--episode-duration`` shortens the episodes (more resets).
"""

from __future__ import annotations

import json
import resource
import sys
import time
import traceback
from collections import Counter
from dataclasses import asdict, dataclass, field

import numpy as np

import odquad_gym
from odquad_gym.cli import ArgumentParser, fail, float_in, int_in, output_file

MODES = ("residual", "full")
INFO_ARRAYS = (
    "pos_error", "att_error", "joint_error", "wrench_true", "wrench_estimate", "baseline_action", "applied_action",
)


def current_rss_mib() -> float | None:
    """Resident set size now, MiB (None where /proc is missing)."""
    try:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


def peak_rss_mib() -> float:
    """Peak resident set size so far, MiB (ru_maxrss is KiB on Linux, bytes on macOS)."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / (1024.0 * 1024.0) if sys.platform == "darwin" else peak / 1024.0


@dataclass
class MemorySample:
    current_mib: float | None
    peak_mib: float

    @classmethod
    def now(cls) -> MemorySample:
        return cls(current_rss_mib(), peak_rss_mib())


@dataclass
class SoakReport:
    steps: int = 0
    episodes: int = 0
    wall_s: float = 0.0
    steps_per_s: float = 0.0
    endings: dict = field(default_factory=dict)  # termination reason / "truncated" -> count
    steps_per_env: dict = field(default_factory=dict)
    memory_start: MemorySample | None = None
    memory_warm: MemorySample | None = None
    memory_end: MemorySample | None = None
    problems: list = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems


def check_step(env, observation, reward, terminated, truncated, info) -> list[str]:
    """What is wrong with one step's output (empty when nothing)."""
    wrong = []
    space = env.observation_space
    if not isinstance(observation, np.ndarray) or observation.dtype != np.float32 or observation.shape != space.shape:
        wrong.append(f"observation: expected float32 {space.shape}, got {type(observation).__name__} "
                     f"{getattr(observation, 'dtype', None)} {getattr(observation, 'shape', None)}")
    elif not np.all(np.isfinite(observation)):
        wrong.append(f"observation: non-finite values at {np.flatnonzero(~np.isfinite(observation)).tolist()}")
    elif not space.contains(observation):
        wrong.append("observation: outside the observation space")
    if not isinstance(reward, float) or not np.isfinite(reward):
        wrong.append(f"reward: expected a finite float, got {reward!r}")
    if not isinstance(terminated, bool) or not isinstance(truncated, bool):
        wrong.append(f"flags: expected bools, got {terminated!r}, {truncated!r}")
    for key in INFO_ARRAYS:
        value = np.asarray(info.get(key, np.nan), dtype=float)
        if not np.all(np.isfinite(value)):
            wrong.append(f"info[{key!r}]: non-finite {value.tolist()}")
    if terminated and not info.get("termination_reason"):
        wrong.append("terminated without info['termination_reason']")
    return wrong


def soak(
    steps: int,
    seed: int = 0,
    chunk: int = 500,
    episode_duration: float | None = None,
    env_ids: tuple[str, ...] = tuple(odquad_gym.ENVIRONMENTS),
    modes: tuple[str, ...] = MODES,
    max_problems: int = 10,
    max_rss_growth_mib: float = 100.0,
    log=print,
) -> SoakReport:
    import gymnasium as gym

    if steps < 1 or chunk < 1:
        raise ValueError(f"steps and chunk: expected integers >= 1, got {steps} and {chunk}")
    overrides = {} if episode_duration is None else {"episode_duration": episode_duration}
    envs = {}
    for env_id in env_ids:
        for mode in modes:
            envs[(env_id, mode)] = gym.make(odquad_gym.env_id_for_mode(env_id, mode), action_mode=mode, **overrides)
    report = SoakReport()
    endings: Counter = Counter()
    per_env: Counter = Counter()
    for k, env in enumerate(envs.values()):
        env.reset(seed=seed + k)
        report.episodes += 1
    rng = np.random.default_rng(seed)
    report.memory_start = MemorySample.now()
    log(f"soak: {steps} steps over {len(envs)} envs, chunks of {chunk}; RSS {_mib(report.memory_start)}")
    start = time.perf_counter()
    keys = list(envs)
    round_index = 0
    while report.steps < steps and len(report.problems) < max_problems:
        key = keys[round_index % len(keys)]
        env = envs[key]
        name = f"{key[0]}/{key[1]}"
        for _ in range(min(chunk, steps - report.steps)):
            action = rng.uniform(-1.2, 1.2, 6).astype(np.float32)
            try:
                observation, reward, terminated, truncated, info = env.step(action)
                wrong = check_step(env, observation, reward, terminated, truncated, info)
            except Exception:  # noqa: BLE001  (reported with its traceback; the run then fails)
                wrong, terminated, truncated = [f"exception:\n{traceback.format_exc()}"], True, False
                info = {"termination_reason": "exception"}
            report.steps += 1
            per_env[name] += 1
            for text in wrong:
                problem = f"{name} step {per_env[name]}: {text}"
                report.problems.append(problem)
                log(f"PROBLEM {problem}")
            if terminated or truncated:
                endings[info.get("termination_reason") or "truncated"] += 1
                env.reset()
                report.episodes += 1
            if len(report.problems) >= max_problems:
                break
        round_index += 1
        if round_index == len(keys):
            report.memory_warm = MemorySample.now()
    report.wall_s = time.perf_counter() - start
    report.steps_per_s = report.steps / report.wall_s if report.wall_s > 0 else 0.0
    report.memory_end = MemorySample.now()
    report.memory_warm = report.memory_warm or report.memory_end
    report.endings = dict(endings)
    report.steps_per_env = dict(per_env)
    warm, end = report.memory_warm.current_mib, report.memory_end.current_mib
    if warm is not None and end is not None and end - warm > max_rss_growth_mib:
        report.problems.append(f"memory: RSS grew {end - warm:.1f} MiB from warm ({warm:.1f}) to end ({end:.1f})")
    for env in envs.values():
        env.close()
    log(
        f"soak: {report.steps} steps, {report.episodes} episodes in {report.wall_s:.1f} s "
        f"({report.steps_per_s:.0f} steps/s); endings {report.endings}"
    )
    log(f"soak: RSS start {_mib(report.memory_start)}, warm {_mib(report.memory_warm)}, end {_mib(report.memory_end)}")
    log(f"soak: {'OK' if report.ok else f'{len(report.problems)} PROBLEM(S)'}")
    return report


def _mib(sample: MemorySample) -> str:
    now = "n/a" if sample.current_mib is None else f"{sample.current_mib:.1f}"
    return f"{now} MiB (peak {sample.peak_mib:.1f} MiB)"


MAX_SEED = 2**31 - 1  # env seeds: seed + k for k envs stays a valid numpy seed
MAX_EPISODE_SECONDS = 3600.0  # the env schema's bound of episode_duration


def main(argv: list[str] | None = None) -> int:
    parser = ArgumentParser(prog="python -m odquad_gym.soak", description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int_in(1), required=True, help="policy steps in all")
    parser.add_argument("--seed", type=int_in(0, MAX_SEED), default=0,
                        help="seed of the actions and of each env's first reset")
    parser.add_argument("--chunk", type=int_in(1), default=500, help="policy steps per env before moving to the next")
    parser.add_argument("--episode-duration", type=float_in(0.0, MAX_EPISODE_SECONDS, low_open=True), default=None,
                        help="every env's episode length, s")
    parser.add_argument("--ids", nargs="+", default=list(odquad_gym.ENVIRONMENTS), choices=list(odquad_gym.ENVIRONMENTS),
                        metavar="ID", help=f"env ids (default: all of {list(odquad_gym.ENVIRONMENTS)})")
    parser.add_argument("--modes", nargs="+", default=list(MODES), choices=MODES, help="action modes (default: both)")
    parser.add_argument("--max-problems", type=int_in(1), default=10, help="stop after this many problems")
    parser.add_argument("--max-rss-growth-mib", type=float_in(0.0, float("inf")), default=100.0,
                        help="allowed RSS growth, warm to end")
    parser.add_argument("--json", type=output_file, default=None, help="also write the report here")
    args = parser.parse_args(argv)
    report = soak(args.steps, args.seed, args.chunk, args.episode_duration, tuple(args.ids), tuple(args.modes),
                  args.max_problems, args.max_rss_growth_mib)
    if args.json is not None:
        try:
            args.json.parent.mkdir(parents=True, exist_ok=True)
            args.json.write_text(json.dumps({**asdict(report), "ok": report.ok}, indent=2))
        except OSError as error:
            return fail(parser.prog, f"{args.json}: {error.strerror or error}")
    return 0 if report.ok else 1


if __name__ == "__main__":
    sys.exit(main())
