"""N compiled closed loops stepped together: one compiled call per control period of all of them.

:class:`BatchedClosedLoop` is the batched twin of
:class:`~odquad_gym.fast.closed_loop.FastClosedLoop` (as RotorPy pairs ``SE3Control``
and ``BatchedSE3Control``): it takes N loops, stacks their kernel buffers into (N, ...)
arrays and points each loop's own arrays at its row, so everything a single loop does
(reset, noise changes, properties) keeps working and writes into the batch. One
:meth:`run` is then one call of :func:`loop_kernels.run_batch`, which runs every loop's
sensors, observer, controller, allocation, saturation and MuJoCo's C ``mj_step`` on its
own ``MjData``, the loops spread over the cores by Numba's threads (a batch of one
loop runs that loop's own :meth:`FastClosedLoop.run_input`: same results, no thread pool).

Per loop and period, Python only samples the reference and the sensor noise (each loop
from its own generators, so the streams are those of the single loop) and reacts to the
rare events: a grasp (welding the object, then the loop continues from the next step)
and a MuJoCo warning. ``tests/test_vector.py`` holds the batch equal to the single loops.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from odquad_gym.fast import loop_kernels as kernels
from odquad_gym.fast.closed_loop import FastClosedLoop
from odquad_gym.fast.mujoco_c import POINTERS, c_mj_step, pointer_row
from odquad_gym.plant import PlantInstabilityError

# the FastClosedLoop arrays that become rows of the batch's stacked buffers
_STACKED = ("packed_params", "constants", "state", "work", "scratch", "indices")


@dataclass
class BatchedPeriod:
    """What one :meth:`BatchedClosedLoop.run` did, per loop (arrays of length N).

    ``steps``: control steps completed (0 for a loop that was not active); ``failed``: a
    MuJoCo warning stopped the loop (after ``steps`` completed steps).
    """

    steps: np.ndarray
    failed: np.ndarray
    warnings: list[str]  # the warning summary of each failed loop ("" otherwise)


class BatchedClosedLoop:
    """N :class:`FastClosedLoop` stepped by one compiled call per period."""

    def __init__(self, loops: list[FastClosedLoop]) -> None:
        if not loops:
            raise ValueError("BatchedClosedLoop: expected at least one loop")
        self.loops = list(loops)
        self.size = len(self.loops)
        self._stack()
        self._status = np.zeros(self.size, dtype=np.int64)
        self._last_step = np.zeros(self.size, dtype=np.int64)

    def _stack(self) -> None:
        """Stack the loops' buffers (their values now) and point each loop at its row; find MuJoCo's C step."""
        for name in _STACKED:
            stacked = np.stack([getattr(loop, name) for loop in self.loops])
            setattr(self, name, stacked)
            for row, loop in zip(stacked, self.loops):
                setattr(loop, name, row)  # the loop now reads and writes its row of the batch
        rows = [pointer_row(loop.plant.model, loop.plant.data) for loop in self.loops]
        self._mj_step = c_mj_step()
        # one loop runs its own period (FastClosedLoop.run_input, the same results): the
        # threads of one compiled call of the batch only pay from two loops on
        self.compiled = self.size > 1 and self._mj_step is not None and all(row is not None for row in rows)
        self.pointers = np.stack(rows) if self.compiled else np.zeros((self.size, POINTERS.size), dtype=np.int64)

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        for name in ("_mj_step", "pointers", *_STACKED):  # a C function and addresses; rows that unpickle as copies
            state.pop(name)
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._stack()

    def run(self, n_steps: int, modes: np.ndarray, policy_inputs: np.ndarray, active: np.ndarray) -> BatchedPeriod:
        """``n_steps`` control steps of every ``active`` loop, loop e with input ``policy_inputs[e]``
        in mode ``modes[e]`` (``loop_kernels.MODE_*``). Like :meth:`FastClosedLoop.run`, but a
        MuJoCo warning is reported in the result instead of raised."""
        n = self.size
        steps = np.zeros(n, dtype=np.int64)
        failed = np.zeros(n, dtype=bool)
        warnings = [""] * n
        if not active.any():
            return BatchedPeriod(steps, failed, warnings)
        modes = np.ascontiguousarray(modes, dtype=np.int64)
        policy_inputs = np.ascontiguousarray(policy_inputs, dtype=np.float64)
        if not self.compiled:
            return self._run_each(n_steps, modes, policy_inputs, active, steps, failed, warnings)
        references = np.zeros((n, n_steps, kernels.REFERENCE_WIDTH))
        noise = np.ones((n, n_steps, kernels.NOISE_WIDTH))
        for e in np.flatnonzero(active):
            loop = self.loops[e]
            references[e] = loop.reference_rows(n_steps)
            noise[e] = loop.noise_rows(n_steps)
        for field in ("APPLIED_SUM", "WRENCH_SUM", "SATURATION_SUM"):
            self.state[active, kernels.STATE.window(field)] = 0.0
        start = np.where(active, 0, n_steps).astype(np.int64)
        while True:
            kernels.run_batch(
                self._mj_step, self.pointers, start, n_steps, noise, references, policy_inputs, modes,
                self.packed_params, self.constants, self.state, self.work, self.scratch, self.indices,
                self._status, self._last_step,
            )  # fmt: skip
            running = start < n_steps
            again = np.zeros(n, dtype=bool)
            for e in np.flatnonzero(running):
                status, k = self._status[e], self._last_step[e]
                loop = self.loops[e]
                if status == kernels.STATUS_WARNING:
                    failed[e], steps[e] = True, k
                    warnings[e] = loop.plant.warning_summary()
                elif status == kernels.STATUS_GRASP:
                    loop.plant.grasp()
                    loop.grasp_time = loop.time
                    again[e] = k + 1 < n_steps
                    steps[e] = n_steps
                else:
                    steps[e] = n_steps
            if not again.any():
                break
            start = np.where(again, self._last_step + 1, n_steps).astype(np.int64)
        return BatchedPeriod(steps, failed, warnings)

    def _run_each(self, n_steps, modes, policy_inputs, active, steps, failed, warnings) -> BatchedPeriod:
        """One loop, or where MuJoCo's C function cannot be reached: each loop's own run, one after another."""
        for e in np.flatnonzero(active):
            loop = self.loops[e]
            try:
                steps[e] = loop.run_input(n_steps, int(modes[e]), policy_inputs[e]).steps
            except PlantInstabilityError as error:
                failed[e], steps[e], warnings[e] = True, loop.last_period.steps, str(error)
        return BatchedPeriod(steps, failed, warnings)
