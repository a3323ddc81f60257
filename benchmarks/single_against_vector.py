"""The single env against the vector env at N = 1, interleaved, so that the host's drift falls on both.

    python benchmarks/single_against_vector.py [--rounds 7] [--steps 500]

Each round steps ``gym.make(id)`` and then ``gym.make_vec(id, num_envs=1)`` for ``--steps``
GraspTransport policy steps with zero actions; prints each round's steps/s and the medians.
A benchmark, not a test.
"""

from __future__ import annotations

import time
from statistics import median

import gymnasium as gym
import numpy as np

import odquad_gym  # noqa: F401 - registers the ids
from odquad_gym.cli import ArgumentParser, int_in

ENV_ID = "ODQuad-GraspTransport-v0"
WARM_UP_STEPS = 200  # compiled kernels loaded and the caches warm before the first timed round


def steps_per_s(step, steps: int) -> float:
    start = time.perf_counter()
    for _ in range(steps):
        step()
    return steps / (time.perf_counter() - start)


def main() -> None:
    parser = ArgumentParser(prog="python benchmarks/single_against_vector.py", description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int_in(1, 100), default=7)
    parser.add_argument("--steps", type=int_in(1, 100_000), default=500)
    args = parser.parse_args()
    single = gym.make(ENV_ID)
    single.reset(seed=0)
    vector = gym.make_vec(ENV_ID, num_envs=1)  # autoreset: a finished episode starts again by itself
    vector.reset(seed=0)
    action, actions = np.zeros(6, np.float32), np.zeros((1, 6), np.float32)

    def single_step() -> None:
        *_, terminated, truncated, _ = single.step(action)
        if terminated or truncated:
            single.reset()

    def vector_step() -> None:
        vector.step(actions)

    steps_per_s(single_step, WARM_UP_STEPS)
    steps_per_s(vector_step, WARM_UP_STEPS)
    rounds: dict[str, list[float]] = {"single": [], "vector N=1": []}
    for _ in range(args.rounds):
        rounds["single"].append(steps_per_s(single_step, args.steps))
        rounds["vector N=1"].append(steps_per_s(vector_step, args.steps))
    for name, values in rounds.items():
        print(f"{name}: rounds {[round(v) for v in values]}, median {median(values):.0f} steps/s")


if __name__ == "__main__":
    main()
