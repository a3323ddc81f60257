"""Time one M + g + C evaluation: NumPy reference against the compiled fast path.

Run as ``python -m odquad_gym.fast.timing``. Each sample times a batch of calls with
``perf_counter_ns`` and divides by the batch size, so the timer's own resolution and
overhead vanish; the median over samples ignores scheduler hiccups.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from statistics import median

import numpy as np

from odquad_gym import cli
from odquad_gym import model_kernel as model_kernels
from odquad_gym.model import ODQuadModel
from odquad_gym.model_kernel import FastODQuadModel, dynamics_terms_into, make_work, warm_up
from odquad_gym.params import ODQuadParams

NS_PER_US = 1e3
SEED = 0
N_STATES = 16  # distinct states cycled through, so no branch predictor learns one input
ANGLE_BOUND = 1.2  # rad, attitude range of the test states (away from theta = pi/2)
JOINT_BOUND = 0.43  # rad, inside the default joint limit
REFERENCE_BATCH, REFERENCE_SAMPLES = 20, 50
FAST_BATCH, FAST_SAMPLES = 2000, 200


def _states(rng: np.random.Generator) -> list[tuple[np.ndarray, np.ndarray]]:
    states = []
    for _ in range(N_STATES):
        q = np.concatenate(
            [
                rng.uniform(-2, 2, 3),
                rng.uniform(-ANGLE_BOUND, ANGLE_BOUND, 3),
                rng.uniform(-JOINT_BOUND, JOINT_BOUND, 2),
            ]
        )
        states.append((q, rng.normal(size=8)))
    return states


def median_us(evaluate: Callable[[np.ndarray, np.ndarray], object], states: list, batch: int, samples: int) -> float:
    """Median over samples of the mean time per call within a batch, in microseconds."""
    for q, qd in states:  # warm caches and any lazy setup
        evaluate(q, qd)
    per_call = []
    for sample in range(samples):
        q, qd = states[sample % len(states)]
        start = time.perf_counter_ns()
        for _ in range(batch):
            evaluate(q, qd)
        per_call.append((time.perf_counter_ns() - start) / batch)
    return median(per_call) / NS_PER_US


def cache_state() -> str:
    """'cache' when every kernel loaded from Numba's on-disk cache, 'compiled' otherwise."""
    misses = sum(sum(kernel.stats.cache_misses.values()) for kernel in model_kernels.PUBLIC_KERNELS)
    return "compiled" if misses else "cache"


def main(argv: list[str] | None = None) -> None:
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fast-samples", type=int, default=FAST_SAMPLES)
    parser.add_argument("--reference-samples", type=int, default=REFERENCE_SAMPLES)
    args = parser.parse_args(argv)

    compile_s = warm_up()
    params = ODQuadParams.default()
    reference = ODQuadModel(params)
    fast = FastODQuadModel(params)
    states = _states(np.random.default_rng(SEED))

    def reference_terms(q: np.ndarray, qd: np.ndarray) -> None:
        reference.mass_matrix(q)
        reference.gravity_vector(q)
        reference.coriolis_matrix(q, qd)

    def fast_terms(q: np.ndarray, qd: np.ndarray) -> None:
        fast.mass_matrix(q)
        fast.gravity_vector(q)
        fast.coriolis_matrix(q, qd)

    work, mass, coriolis, gravity = make_work(), np.empty((8, 8)), np.empty((8, 8)), np.empty(8)
    packed = fast.packed_params

    def kernel_terms(q: np.ndarray, qd: np.ndarray) -> None:
        dynamics_terms_into(q, qd, packed, work, mass, coriolis, gravity)

    reference_us = median_us(reference_terms, states, REFERENCE_BATCH, args.reference_samples)
    rows = [
        ("NumPy reference (M, g, C methods)", reference_us),
        ("fast: M, g, C methods", median_us(fast_terms, states, FAST_BATCH, args.fast_samples)),
        ("fast: dynamics_terms (fused)", median_us(fast.dynamics_terms, states, FAST_BATCH, args.fast_samples)),
        ("fast: dynamics_terms_into (kernel)", median_us(kernel_terms, states, FAST_BATCH, args.fast_samples)),
    ]
    width = max(len(name) for name, _ in rows)
    print(f"{'M + g + C, one evaluation':<{width}}  {'median us':>10}  {'speed-up':>9}")
    for name, us in rows:
        print(f"{name:<{width}}  {us:>10.3f}  {reference_us / us:>8.1f}x")
    print(f"JIT warm-up: {compile_s:.3f} s ({cache_state()})")


if __name__ == "__main__":
    main()
