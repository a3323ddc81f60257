"""Speed benchmark of the simulator stack: ``python -m odquad_gym.bench [--json FILE] [--quick]``.

Measures on this machine, in one run, and prints a table (medians over repeats):

* ``mujoco_step_us``: bare ``mj_step`` from the states the case study visits (the floor);
* ``control_step_us``: one compiled controller + observer + allocation update, and
  ``reference_control_step_us``, the readable Python ClosedLoop step minus its mj_step;
* ``closed_loop_step_us`` / ``closed_loop_rtf``: the compiled loop (sensor noise, observer,
  controller, MuJoCo) on the grasp-transport case study for 60 simulated seconds;
* ``env_steps_per_s``: one ``ODQuad-GraspTransport-v0``, residual mode, random actions;
* ``single``: one ``gym.make`` env per id of :data:`SINGLE_IDS` (residual grasp, full hover), zero
  actions, beside its one-thread floor measured in the same run: the policy period's bare
  ``mj_step`` calls on copies of the env's own MjData;
* ``vec_env_steps_per_s``: the fastest of the SB3 vectorized set-ups tried (named);
* ``vector``: the batched vector env (``odquad_gym.vector``) per id at N = 1, 4, 16, 64, 256 (the
  residual tasks and full-action Hover),
  each beside its physics floor measured in the same run on the states it visits:
  ``floor_steps_per_s`` = N policy steps over the time of the N x 20 bare ``mj_step`` calls
  of one policy period, spread over the cores by the same threads (``floor_ideal_steps_per_s``:
  one thread's ``mj_step`` x cores, the limit of perfect scaling);
* ``compile_s``: Numba compile time of every kernel on a cold cache, and from the cache.

Nothing here is a test: the machines are shared, so read the medians and the ratios.
The PPO row (``ppo_steps_per_s``) belongs to the agents layer: ``python -m agents.bench``
runs everything here and adds it (this module imports nothing above the envs).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from statistics import median
from typing import Any

import numpy as np
from numba import njit, prange

from odquad_gym.cli import ArgumentParser, output_file
from odquad_gym.fast.mujoco_c import P

SIMULATED_SECONDS = 60.0
ENV_ID = "ODQuad-GraspTransport-v0"
SKIPPABLE = ("compile", "vec", "vector")  # the slow parts --skip can leave out
VECTOR_TASKS = ("ODQuad-Hover-v0", "ODQuad-Track-v0", "ODQuad-GraspTransport-v0", "ODQuad-Hover-Full-v0")
SINGLE_IDS = ("ODQuad-GraspTransport-v0", "ODQuad-Hover-Full-v0")
VECTOR_SIZES = (1, 4, 16, 64, 256)
FLOOR_EVERY = 10  # policy steps between two floor samples (copies of every env's MjData)
TARGETS = {  # issue #6 (the real-time factor: issue #22)
    "closed_loop_rtf": ">= 120",
    "closed_loop_step_us": "<= 10",
    "env_steps_per_s": ">= 5000",
    "compile_s_cold": "<= 30",
}
VECTOR_TARGETS = {  # issue #12, N = 16
    "ODQuad-Hover-v0": 20000, "ODQuad-Track-v0": 20000, "ODQuad-GraspTransport-v0": 10000,
}
OF_FLOOR_TARGETS = {  # issue #22: the vector env's share of its floor at N = 16 (and 64 for the grasp)
    "ODQuad-Hover-v0": 0.6, "ODQuad-GraspTransport-v0": 0.7, "ODQuad-Hover-Full-v0": 0.35,
}
SINGLE_TARGETS = {"ODQuad-GraspTransport-v0": 0.5, "ODQuad-Hover-Full-v0": 0.1}  # issue #22, of the one-thread floor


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
    references = loop.reference_rows(1)
    args = (references[0], np.zeros(6), kernels.MODE_BASELINE, loop.buffers, np.zeros(loop.plant.model.nu))
    fast = 1e6 * _median_per_call(lambda: kernels.control(*args), 2000, repeats)
    measure_args = (loop.plant.data.qpos, loop.plant.data.qvel, np.zeros(kernels.NOISE_WIDTH), loop.constants, loop.state)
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


def env_steps_per_s(repeats: int, steps: int, env_id: str = ENV_ID) -> float:
    """One ``gym.make`` env (with its wrappers), residual mode, random actions, resets included."""
    import gymnasium as gym

    import odquad_gym  # noqa: F401 - registers the ids

    env = gym.make(env_id, action_mode="residual")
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


@njit(parallel=True, nogil=True)
def _bare_steps(mj_step, pointers, n_steps):
    """``n_steps`` mj_step calls of every MjData in ``pointers`` (``mujoco_c.POINTERS`` rows), over the cores."""
    for e in prange(pointers.shape[0]):
        for _ in range(n_steps):
            mj_step(pointers[e, P.MODEL], pointers[e, P.DATA])


@njit(nogil=True)
def _bare_steps_one_thread(mj_step, pointers, n_steps):
    for e in range(pointers.shape[0]):
        for _ in range(n_steps):
            mj_step(pointers[e, P.MODEL], pointers[e, P.DATA])


def _floor_sample(envs, n_steps: int) -> tuple[float, float]:
    """Seconds for ``n_steps`` bare mj_step calls of copies of every env's MjData (the env's states
    stay untouched): over the cores, then on one thread from the same states."""
    import copy

    from odquad_gym.fast.mujoco_c import c_mj_step, pointer_row

    times = []
    for kernel in (_bare_steps, _bare_steps_one_thread):
        copies = [(env.plant.model, copy.copy(env.plant.data)) for env in envs]
        rows = np.stack([pointer_row(model, data) for model, data in copies])
        start = time.perf_counter()
        kernel(c_mj_step(), rows, n_steps)
        times.append(time.perf_counter() - start)
    return times[0], times[1]


def vector_env_rates(env_id: str, n: int, steps: int, repeats: int) -> dict[str, float]:
    """The batched vector env's policy steps/s (residual, random actions, autoreset) and its floor."""
    import gymnasium as gym

    import odquad_gym

    mode = odquad_gym.id_task_and_mode(env_id)[1]
    vector = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", action_mode=mode)
    vector.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1.0, 1.0, (steps, n, 6))
    for action in actions[:5]:
        vector.step(action)
    _floor_sample(vector.envs, 1)  # compile
    period = vector.control_steps_per_action
    rates, parallel, single = [], [], []
    for _ in range(repeats):
        wall = 0.0
        for k, action in enumerate(actions):
            start = time.perf_counter()
            vector.step(action)
            wall += time.perf_counter() - start
            if k % FLOOR_EVERY == 0:
                over_cores, one_thread = _floor_sample(vector.envs, period)
                parallel.append(over_cores)
                single.append(one_thread)
        rates.append(steps * n / wall)
    vector.close()
    cores = numba_threads()
    floor = n / median(parallel)
    ideal = cores * n / median(single)
    rate = median(rates)
    return {"steps_per_s": rate, "floor_steps_per_s": floor, "floor_ideal_steps_per_s": ideal,
            "of_floor": rate / floor, "of_ideal_floor": rate / ideal,
            "mj_step_us": 1e6 * median(single) / (n * period)}


def single_env_rates(env_id: str, steps: int, repeats: int) -> dict[str, float]:
    """One ``gym.make(env_id)``'s policy steps/s (zero actions, resets included) and its one-thread
    floor: the period's bare ``mj_step`` calls on copies of the env's MjData, sampled as it flies."""
    import gymnasium as gym

    import odquad_gym  # noqa: F401 - registers the ids

    env = gym.make(env_id)
    env.reset(seed=0)
    action = np.zeros(env.action_space.shape, dtype=np.float32)
    world = env.unwrapped.world
    period = env.unwrapped.control_steps_per_action
    _floor_sample([world], 1)  # compile
    rates, single = [], []
    for _ in range(repeats):
        wall = 0.0
        for k in range(steps):
            start = time.perf_counter()
            _, _, terminated, truncated, _ = env.step(action)
            wall += time.perf_counter() - start
            if terminated or truncated:
                env.reset()
            if k % FLOOR_EVERY == 0:
                single.append(_floor_sample([world], period)[1])
        rates.append(steps / wall)
    env.close()
    rate, floor = median(rates), 1.0 / median(single)
    return {"steps_per_s": rate, "floor_steps_per_s": floor, "of_floor": rate / floor}


def format_single_table(rows: dict[str, Any]) -> str:
    header = f"{'single env (policy steps/s)':<36} {'median':>9} {'1-thread floor':>14} {'of floor':>8} {'target':>7}"
    lines = [header, "-" * 78]
    for env_id, row in rows.items():
        target = SINGLE_TARGETS.get(env_id)
        lines.append(f"{env_id:<36} {row['steps_per_s']:>9.0f} {row['floor_steps_per_s']:>14.0f} "
                     f"{row['of_floor']:>8.2f} {('>= ' + str(target)) if target else '':>7}")
    return "\n".join(lines)


def numba_threads() -> int:
    import numba

    return numba.get_num_threads()


def vector_table(steps: int, repeats: int, sizes: Sequence[int] = VECTOR_SIZES) -> dict[str, Any]:
    results: dict[str, Any] = {}
    for env_id in VECTOR_TASKS:
        for n in sizes:
            results[f"{env_id} N={n}"] = vector_env_rates(env_id, n, max(steps // n, 20), repeats)
    return results


def format_vector_table(rows: dict[str, Any]) -> str:
    header = (f"{'vector env (policy steps/s)':<36} {'median':>9} {'floor':>9} {'of floor':>8} {'ideal':>9} "
              f"{'of ideal':>8} {'target':>7} {'of floor':>8}")
    lines = [header, "-" * 101]
    for name, row in rows.items():
        env_id, size = name.split(" N=")
        target = VECTOR_TARGETS.get(env_id) if size == "16" else None
        share = OF_FLOOR_TARGETS.get(env_id) if size == "16" or (size == "64" and "Grasp" in env_id) else None
        lines.append(
            f"{name:<36} {row['steps_per_s']:>9.0f} {row['floor_steps_per_s']:>9.0f} {row['of_floor']:>8.2f} "
            f"{row['floor_ideal_steps_per_s']:>9.0f} {row['of_ideal_floor']:>8.2f} "
            f"{('>= ' + str(target)) if target else '':>7} {('>= ' + str(share)) if share else '':>8}"
        )
    return "\n".join(lines)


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


def format_table(results: dict[str, Any], extra_rows: Sequence[tuple[str, str]] = ()) -> str:
    """The results as text; ``extra_rows`` (key, what) are appended (the agents layer's PPO rows)."""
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
        *extra_rows,
        ("compile_s_cold", "Numba compile, cold cache (s)"),
        ("compile_s_cached", "Numba load from cache (s)"),
    ]
    lines = [f"{'metric':<27} {'median':>10}  {'target':>8}  what", "-" * 92]
    for key, text in rows:
        if key in results:
            value = results[key]
            lines.append(f"{key:<27} {value:>10.3g}  {TARGETS.get(key, ''):>8}  {text}")
    return "\n".join(lines)


def build_parser(skippable: Sequence[str] = SKIPPABLE) -> argparse.ArgumentParser:
    parser = ArgumentParser(prog="python -m odquad_gym.bench", description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=output_file, help="also write the results to this JSON file")
    parser.add_argument("--quick", action="store_true", help="fewer repeats and steps (a smoke run)")
    parser.add_argument("--skip", nargs="*", default=[], choices=list(skippable), help="leave out the slow parts")
    return parser


def machine() -> str:
    return f"{os.cpu_count()} CPUs, {sys.platform}"


def measure(args: argparse.Namespace) -> dict[str, Any]:
    """Every simulator-side row, as ``build_parser`` parsed them."""
    repeats = 3 if args.quick else 7
    results: dict[str, Any] = {"machine": machine(), "quick": args.quick}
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
    results["single"] = {env_id: single_env_rates(env_id, 200 if args.quick else 1000, repeats) for env_id in SINGLE_IDS}
    if "vec" not in args.skip:
        results.update(vec_env_steps_per_s(100 if args.quick else 500))
    if "vector" not in args.skip:
        sizes = (1, 16) if args.quick else VECTOR_SIZES
        results["vector"] = vector_table(400 if args.quick else 6400, 1 if args.quick else 3, sizes)
        results["numba_threads"] = numba_threads()
    return results


def report(results: dict[str, Any], json_path: Path | None, extra_rows: Sequence[tuple[str, str]] = ()) -> None:
    """Print the table; write the JSON (atomically) if asked."""
    print(format_table(results, extra_rows))
    if "single" in results:
        print()
        print(format_single_table(results["single"]))
    if "vector" in results:
        print()
        print(format_vector_table(results["vector"]))
    if json_path is not None:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        temporary = json_path.with_suffix(json_path.suffix + ".tmp")
        temporary.write_text(json.dumps(results, indent=2))
        temporary.replace(json_path)
        print(f"wrote {json_path.resolve()}")


def main(argv: list[str] | None = None) -> dict[str, Any]:
    args = build_parser().parse_args(argv)
    results = measure(args)
    report(results, args.json)
    return results


if __name__ == "__main__":
    main()
