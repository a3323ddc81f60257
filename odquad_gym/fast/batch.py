"""N compiled closed loops stepped together: one compiled call per control period of all of them.

:class:`BatchedClosedLoop` is the batched twin of
:class:`~odquad_gym.fast.closed_loop.FastClosedLoop` (as RotorPy pairs ``SE3Control``
and ``BatchedSE3Control``): it takes N loops, stacks their kernel buffers into (N, ...)
arrays and points each loop's own arrays at its row, so everything a single loop does
(reset, noise changes, properties) keeps working and writes into the batch. One
:meth:`run` is then one call of :func:`loop_kernels.run_batch`, which runs every loop's
sensors, observer, controller, allocation, saturation and MuJoCo's C ``mj_step`` on its
own ``MjData``, the loops spread over the cores by Numba's threads (a batch of one loop
runs in the calling thread, ``loop_kernels.run_world`` of its loop 0: same results, no thread pool).

The loops' reference rows and sensor draws, made ahead in tables of a second of control
steps, are stacked too: the compiled call reads each loop's rows where its cursor points,
and Python only refills a loop's table when it runs out (once a second of simulated time,
each loop from its own trajectory and generators, so the streams are those of the single
loop) and reacts to the rare events: a grasp (welding the object, then the loop continues
from the next step) and a MuJoCo warning. ``tests/test_vector.py`` holds the batch equal
to the single loops.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from odquad_gym.fast import loop_kernels as kernels
from odquad_gym.fast.closed_loop import NOISE_CHUNK, FastClosedLoop
from odquad_gym.fast.mujoco_c import POINTERS, c_mj_step, pointer_row
from odquad_gym.plant import PlantInstabilityError

# the FastClosedLoop arrays that become rows of the batch's stacked buffers
_STACKED = ("packed_params", "constants", "state", "work", "scratch", "indices", "noise_table", "noise_position")
_NO_ROWS = np.zeros((0, kernels.REFERENCE_WIDTH))  # table_rows' output when it gathers none
# and those of each loop's reference sampler (fast.closed_loop.ReferenceSampler)
SAMPLER_STACKED = ("times", "table", "position")


def stack_rows(objects: list, names: tuple[str, ...], owner=None, prefix: str = "") -> None:
    """Stack each array attribute ``name`` of ``objects`` into one (N, ...) array, set as
    ``prefix + name`` on ``owner``, and point every object's attribute at its row (the object
    then reads and writes its row of the stack)."""
    for name in names:
        stacked = np.stack([getattr(item, name) for item in objects])
        if owner is not None:
            setattr(owner, prefix + name, stacked)
        for row, item in zip(stacked, objects):
            setattr(item, name, row)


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
        """Stack the loops' buffers and tables (their values now) and point each loop at its row; find MuJoCo's C step."""
        stack_rows(self.loops, _STACKED, self)
        stack_rows([loop.reference_sampler for loop in self.loops], SAMPLER_STACKED, self, "reference_")
        rows = [pointer_row(loop.plant.model, loop.plant.data) for loop in self.loops]
        self._mj_step = c_mj_step()
        self.compiled = self._mj_step is not None and all(row is not None for row in rows)
        self.pointers = np.stack(rows) if self.compiled else np.zeros((self.size, POINTERS.size), dtype=np.int64)
        # the threads of one compiled call only pay from two loops on: a batch of one is run_world(0, ...)
        self._kernel = kernels.run_batch if self.size > 1 else functools.partial(kernels.run_world, 0)

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        for name in ("_mj_step", "_kernel", "pointers", *_STACKED, *("reference_" + n for n in SAMPLER_STACKED)):
            state.pop(name)  # a C function and addresses; rows that unpickle as copies
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._stack()

    @property
    def time(self) -> np.ndarray:
        """(N,) each loop's time, s (a view)."""
        return self.state[:, kernels.S.TIME]

    def states(self) -> tuple[np.ndarray, np.ndarray]:
        """(N, nq) and (N, nv): every loop's MuJoCo qpos and qvel now, stacked (one compiled copy)."""
        if not self.compiled:
            return (np.stack([loop.plant.data.qpos for loop in self.loops]),
                    np.stack([loop.plant.data.qvel for loop in self.loops]))
        model = self.loops[0].plant.model
        qpos, qvel = np.empty((self.size, model.nq)), np.empty((self.size, model.nv))
        kernels.copy_states(self.pointers, qpos, qvel)
        return qpos, qvel

    def run(self, n_steps: int, modes: np.ndarray, policy_inputs: np.ndarray, active: np.ndarray) -> BatchedPeriod:
        """``n_steps`` (at most ``NOISE_CHUNK``) control steps of every ``active`` loop, loop e with input
        ``policy_inputs[e]`` in mode ``modes[e]`` (``loop_kernels.MODE_*``). Like :meth:`FastClosedLoop.run`,
        but a MuJoCo warning is reported in the result instead of raised."""
        n = self.size
        steps = np.zeros(n, dtype=np.int64)
        failed = np.zeros(n, dtype=bool)
        warnings = [""] * n
        if not active.any():
            return BatchedPeriod(steps, failed, warnings)
        if n_steps > NOISE_CHUNK:
            raise ValueError(f"n_steps: a batch runs periods of at most {NOISE_CHUNK} control steps, got {n_steps}")
        modes = np.ascontiguousarray(modes, dtype=np.int64)
        policy_inputs = np.ascontiguousarray(policy_inputs, dtype=np.float64)
        if not self.compiled:
            return self._run_each(n_steps, modes, policy_inputs, active, steps, failed, warnings)
        reference_start, noise_start = self._take_rows(n_steps, active)
        start = np.where(active, 0, n_steps).astype(np.int64)
        while True:
            self._kernel(
                self._mj_step, self.pointers, start, n_steps, self.noise_table, noise_start, self.reference_table,
                reference_start, policy_inputs, modes, self.packed_params, self.constants, self.state, self.work,
                self.scratch, self.indices, self._status, self._last_step,
            )  # fmt: skip
            running = start < n_steps
            steps[running] = n_steps
            again = np.zeros(n, dtype=bool)
            for e in np.flatnonzero(running & (self._status != kernels.STATUS_OK)):
                status, k = self._status[e], self._last_step[e]
                loop = self.loops[e]
                if status == kernels.STATUS_WARNING:
                    failed[e], steps[e] = True, k
                    warnings[e] = loop.plant.warning_summary()
                else:  # STATUS_GRASP
                    loop.weld_object()
                    again[e] = k + 1 < n_steps
            if not again.any():
                break
            start = np.where(again, self._last_step + 1, n_steps).astype(np.int64)
        return BatchedPeriod(steps, failed, warnings)

    def _take_rows(self, n_steps: int, active: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The first reference row and sensor draw of this period in each active loop's table, the
        loops' cursors moved past them: :meth:`FastClosedLoop.reference_rows` and ``noise_rows``,
        answered by one compiled call where the tables hold the rows (a Python call only for a
        loop whose table is refilled, once a second)."""
        rows = np.flatnonzero(active)
        reference_start = np.zeros(self.size, dtype=np.int64)
        noise_start = np.zeros(self.size, dtype=np.int64)
        found = np.zeros(self.size, dtype=bool)
        if kernels.table_rows(rows, self.state, 0, n_steps, n_steps, self.reference_position, self.reference_times,
                              reference_start, found, self.reference_table, _NO_ROWS, False):
            for e in rows[~found[rows]]:  # a new chunk, or the loop's clock moved otherwise
                self.loops[e].reference_rows(n_steps)
                reference_start[e] = self.reference_position[e, 0] - n_steps
        if kernels.noise_rows(rows, n_steps, self.noise_position, noise_start, found):
            for e in rows[~found[rows]]:
                noise_start[e] = self.loops[e].prepare_noise(n_steps)
                self.noise_position[e, 0] += n_steps
        return reference_start, noise_start

    def _run_each(self, n_steps, modes, policy_inputs, active, steps, failed, warnings) -> BatchedPeriod:
        """Where MuJoCo's C function cannot be reached: each loop's own run, one after another."""
        for e in np.flatnonzero(active):
            loop = self.loops[e]
            try:
                steps[e] = loop.run_input(n_steps, int(modes[e]), policy_inputs[e]).steps
            except PlantInstabilityError as error:
                failed[e], steps[e], warnings[e] = True, loop.last_period.steps, str(error)
        return BatchedPeriod(steps, failed, warnings)
