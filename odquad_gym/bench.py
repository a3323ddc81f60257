"""Speed benchmark of the simulator stack: ``python -m odquad_gym.bench [--json FILE] [--quick]``.

Measures on this machine, in one run, and prints a table (medians over repeats):

* ``mujoco_step_us``: bare ``mj_step`` from the states the case study visits (the floor);
* ``control_step_us``: one compiled controller + observer + allocation update, and
  ``reference_control_step_us``, the readable Python ClosedLoop step minus its mj_step;
* ``closed_loop_step_us`` / ``closed_loop_rtf``: the compiled loop (sensor noise, observer,
  controller, MuJoCo) on the grasp-transport case study for 60 simulated seconds;
* ``env_steps_per_s``: one ``ODQuad-GraspTransport-v0``, residual mode, random actions;
* ``vec_env_steps_per_s``: the fastest of the SB3 vectorized set-ups tried (named);
* ``ppo_steps_per_s``: SB3 PPO training on the default config (configs/ppo_residual_grasp.yaml),
  with the split between collecting rollouts and the gradient updates;
* ``compile_s``: Numba compile time of every kernel on a cold cache, and from the cache.

Nothing here is a test: the machines are shared, so read the medians and the ratios.
This is the one module of the package that imports ``agents`` (for the PPO row), lazily;
without the repository's ``agents`` package the row is skipped and says so.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from statistics import median
from typing import Any

import numpy as np

from odquad_gym.cli import ArgumentParser, input_file, output_file
from odquad_gym.config import CONFIG_DIR

SIMULATED_SECONDS = 60.0
ENV_ID = "ODQuad-GraspTransport-v0"
DEFAULT_PPO_CONFIG = CONFIG_DIR / "ppo_residual_grasp.yaml"
TARGETS = {  # issue #6
    "closed_loop_rtf": ">= 100",
    "closed_loop_step_us": "<= 10",
    "env_steps_per_s": ">= 5000",
    "compile_s_cold": "<= 30",
}


def _median_per_call(function: Callable[[], Any], batch: int, repeats: int) -> float:
    """Median over repeats of the mean seconds per call within a batch."""
    function()
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(batch):
            function()
        samples.append((time.perf_counter() - start) / batch)
    return median(samples)


def _grasp_loop(fast: bool = True, seed: int = 0):
    from odquad_gym.scenarios.grasp_transport import build_case_study_loop

    loop = build_case_study_loop(seed, fast=fast)
    loop.reset()
    return loop


def mujoco_step_us(repeats: int, seconds: float) -> dict[str, float]:
    """Bare mj_step from the states the closed loop visits (one per simulated second).

    The cost depends on the contacts (the object resting on the table costs more than
    the object held), so the floor is the mean over the scenario's own states.
    """
    import mujoco

    loop = _grasp_loop()
    model, data = loop.plant.model, loop.plant.data
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    states = []
    for _ in range(round(seconds)):
        loop.run(1000)
        state = np.empty(mujoco.mj_stateSize(model, spec))
        mujoco.mj_getState(model, data, state, spec)
        states.append(state)
    batch = 20
    per_state = []
    for state in states:
        def steps(state=state) -> None:
            mujoco.mj_setState(model, data, state, spec)
            for _ in range(batch):
                mujoco.mj_step(model, data)

        per_state.append(1e6 * _median_per_call(steps, 1, repeats) / batch)
    return {"mujoco_step_us": float(np.mean(per_state)), "mujoco_step_us_min": float(np.min(per_state)),
            "mujoco_step_us_max": float(np.max(per_state))}


def control_step_us(repeats: int) -> dict[str, float]:
    from odquad_gym.fast import loop_kernels as kernels

    loop = _grasp_loop()
    loop.run(200)
    references = loop._references(1)
    args = (
        references[0], np.zeros(6), kernels.MODE_BASELINE, loop.packed_params, loop.constants, loop.state,
        loop._work, loop._scratch, np.zeros(6), loop._actuator_index,
    )  # fmt: skip
    fast = 1e6 * _median_per_call(lambda: kernels.control(*args), 2000, repeats)
    measure_args = (loop._qpos, loop._qvel, np.zeros(kernels.NOISE_WIDTH), loop.constants, loop.state)
    measure = 1e6 * _median_per_call(lambda: kernels.measure(*measure_args), 2000, repeats)

    import mujoco

    reference = _grasp_loop(fast=False)
    reference.run(50)
    model, data = reference.plant.model, reference.plant.data
    step = 1e6 * _median_per_call(reference.step, 200, repeats)
    physics = 1e6 * _median_per_call(lambda: mujoco.mj_step(model, data), 200, repeats)
    return {
        "control_step_us": fast,
        "sensor_step_us": measure,
        "reference_control_step_us": step - physics,
    }


def closed_loop(repeats: int, seconds: float) -> dict[str, float]:
    walls = []
    steps = round(seconds * 1000)
    for _ in range(repeats):
        loop = _grasp_loop()
        start = time.perf_counter()
        for _ in range(steps // 1000):
            loop.run(1000)
        walls.append(time.perf_counter() - start)
    wall = median(walls)
    return {"closed_loop_step_us": 1e6 * wall / steps, "closed_loop_rtf": seconds / wall}


def env_steps_per_s(repeats: int, steps: int) -> float:
    import gymnasium as gym

    import odquad_gym  # noqa: F401 - registers the ids

    env = gym.make(ENV_ID, action_mode="residual")
    env.reset(seed=0)
    env.action_space.seed(0)
    rates = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(steps):
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            if terminated or truncated:
                env.reset()
        rates.append(steps / (time.perf_counter() - start))
    env.close()
    return median(rates)


def _make_env():
    import gymnasium as gym

    import odquad_gym  # noqa: F401

    return gym.make(ENV_ID, action_mode="residual")


def vec_env_steps_per_s(steps: int) -> dict[str, Any]:
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    setups = {
        "DummyVecEnv x1": lambda: DummyVecEnv([_make_env]),
        "SubprocVecEnv x2": lambda: SubprocVecEnv([_make_env] * 2),
        "SubprocVecEnv x4": lambda: SubprocVecEnv([_make_env] * 4),
    }
    rates = {}
    for name, build in setups.items():
        venv = build()
        venv.seed(0)
        venv.reset()
        actions = np.random.default_rng(0).uniform(-1, 1, (steps, venv.num_envs, 6)).astype(np.float32)
        venv.step(actions[0])
        start = time.perf_counter()
        for action in actions:
            venv.step(action)
        rates[name] = steps * venv.num_envs / (time.perf_counter() - start)
        venv.close()
    best = max(rates, key=rates.get)
    return {"vec_env_steps_per_s": rates[best], "vec_env_setup": best, "vec_env_all": rates}


def ppo_steps_per_s(config_path: Path, rollouts: int) -> dict[str, Any]:
    """PPO.learn for ``rollouts`` rollouts of the default config; time split by a callback."""
    try:
        from agents.config import load_config
        from agents.ppo import build_ppo, make_training_env
    except ImportError as error:
        return {"ppo_skipped": f"agents package not importable ({error}); run from the repository root"}
    from stable_baselines3.common.callbacks import BaseCallback

    class RolloutTimer(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.rollout_s = 0.0
            self._start = 0.0

        def _on_rollout_start(self) -> None:
            self._start = time.perf_counter()

        def _on_rollout_end(self) -> None:
            self.rollout_s += time.perf_counter() - self._start

        def _on_step(self) -> bool:
            return True

    config = load_config(config_path)
    venv = make_training_env(config, seed=0)
    model = build_ppo(config, venv, seed=0)
    timer = RolloutTimer()
    steps = rollouts * config["n_steps"] * config["n_envs"]
    start = time.perf_counter()
    model.learn(total_timesteps=steps, callback=timer, progress_bar=False)
    wall = time.perf_counter() - start
    venv.close()
    return {
        "ppo_steps_per_s": steps / wall,
        "ppo_config": str(config_path.name),
        "ppo_rollout_fraction": timer.rollout_s / wall,
        "ppo_collect_steps_per_s": steps / timer.rollout_s,
        "ppo_update_s_per_rollout": (wall - timer.rollout_s) / rollouts,
    }


_WARM_UP = (
    "import time; t = time.perf_counter(); "
    "from odquad_gym.fast.closed_loop import warm_up; warm_up(); "
    "print(time.perf_counter() - t)"
)


def compile_seconds() -> dict[str, float]:
    """Kernel compile time in fresh interpreters: cold cache, then from that cache."""
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        times = [
            float(subprocess.run([sys.executable, "-c", _WARM_UP], env=env, check=True, capture_output=True,
                                 text=True).stdout.split()[-1])
            for _ in range(2)
        ]  # fmt: skip
    return {"compile_s_cold": times[0], "compile_s_cached": times[1]}


def format_table(results: dict[str, Any]) -> str:
    rows = [
        ("mujoco_step_us", "bare mj_step over the scenario's states (the floor)"),
        ("mujoco_step_us_min", "  cheapest state (object held, no contact)"),
        ("mujoco_step_us_max", "  dearest state (object resting on the table)"),
        ("sensor_step_us", "compiled sensor model, one sample"),
        ("control_step_us", "compiled controller + observer + allocation"),
        ("reference_control_step_us", "Python ClosedLoop step minus mj_step"),
        ("closed_loop_step_us", "compiled loop, all-in, per 1 kHz step"),
        ("closed_loop_rtf", f"real-time factor, grasp-transport, {SIMULATED_SECONDS:g} s, noise on"),
        ("loop_over_mujoco", "closed_loop_step_us / mujoco_step_us"),
        ("env_steps_per_s", f"{ENV_ID} residual, random actions, single env"),
        ("vec_env_steps_per_s", f"fastest vectorized: {results.get('vec_env_setup', '-')}"),
        ("ppo_steps_per_s", f"SB3 PPO learn, {results.get('ppo_config', '-')}"),
        ("ppo_collect_steps_per_s", "  of which: rollout collection rate"),
        ("ppo_rollout_fraction", "  share of PPO wall time collecting rollouts (env + policy forward)"),
        ("ppo_env_fraction", "  share of PPO wall time inside env.step (ppo / env steps per s)"),
        ("compile_s_cold", "Numba compile, cold cache (s)"),
        ("compile_s_cached", "Numba load from cache (s)"),
    ]
    lines = [f"{'metric':<27} {'median':>10}  {'target':>8}  what", "-" * 92]
    for key, text in rows:
        if key in results:
            value = results[key]
            lines.append(f"{key:<27} {value:>10.3g}  {TARGETS.get(key, ''):>8}  {text}")
    if "ppo_skipped" in results:
        lines.append(f"ppo_steps_per_s: skipped: {results['ppo_skipped']}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = ArgumentParser(prog="python -m odquad_gym.bench", description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=output_file, help="also write the results to this JSON file")
    parser.add_argument("--quick", action="store_true", help="fewer repeats and steps (a smoke run)")
    parser.add_argument("--ppo-config", type=input_file, default=DEFAULT_PPO_CONFIG)
    parser.add_argument("--skip", nargs="*", default=[], choices=["compile", "vec", "ppo"],
                        help="leave out the slow parts")
    args = parser.parse_args(argv)
    repeats = 3 if args.quick else 7
    results: dict[str, Any] = {"machine": f"{os.cpu_count()} CPUs, {sys.platform}", "quick": args.quick}
    if "compile" not in args.skip:
        results.update(compile_seconds())
    from odquad_gym.fast.closed_loop import warm_up

    warm_up()
    seconds = SIMULATED_SECONDS if not args.quick else 10.0
    results.update(mujoco_step_us(repeats, seconds))
    results.update(control_step_us(repeats))
    results.update(closed_loop(3 if not args.quick else 1, seconds))
    results["loop_over_mujoco"] = results["closed_loop_step_us"] / results["mujoco_step_us"]
    results["env_steps_per_s"] = env_steps_per_s(repeats, 200 if args.quick else 1000)
    if "vec" not in args.skip:
        results.update(vec_env_steps_per_s(100 if args.quick else 500))
    if "ppo" not in args.skip:
        results.update(ppo_steps_per_s(args.ppo_config, 1 if args.quick else 3))
        if "ppo_steps_per_s" in results:
            # time inside env.step per PPO step is 1 / env_steps_per_s: its share of the PPO wall time
            results["ppo_env_fraction"] = results["ppo_steps_per_s"] / results["env_steps_per_s"]
    print(format_table(results))
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        temporary = args.json.with_suffix(args.json.suffix + ".tmp")
        temporary.write_text(json.dumps(results, indent=2))
        temporary.replace(args.json)
    return results


if __name__ == "__main__":
    main()
