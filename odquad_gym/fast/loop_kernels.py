"""Compiled closed-loop period: after each ``mj_step``, the sensor model, the observer and the controller.

The definitions are :class:`odquad_gym.sensors.SensorModel`,
:class:`odquad_gym.control.MomentumObserver` and
:class:`odquad_gym.control.TwoLoopController`, composed by
:class:`odquad_gym.closed_loop.ClosedLoop`; their compiled twins sit beside them
(:mod:`odquad_gym.sensors_kernel`, :mod:`odquad_gym.control.observer_kernel`,
:mod:`odquad_gym.control.controller_kernel`, the shared layout in
:mod:`odquad_gym.control.loop_layout`, whose names this module re-exports).
:func:`post_step_control` does, after one ``mj_step``, exactly what that reference does
between two steps, reading MuJoCo's ``qpos``/``qvel``/``warning``/``site_xpos`` and writing
``ctrl`` through live array views; :func:`run_world` runs a whole period of one loop of a
batch, calling MuJoCo's C ``mj_step`` itself, and :func:`run_batch` runs N of them over the
cores. ``tests/test_fast_loop.py`` holds the compiled loop equal to the reference to 1e-12
over whole episodes.

Adding a controller term takes three edits: its key in ``ControllerConfig`` (and
``configs/controller/paper.yaml``), its math in ``TwoLoopController``, and its math in
``control()`` plus one ``Field`` line (with the source that reads the key) in
:data:`~odquad_gym.control.loop_layout.CONSTANTS`; the switch then joins ``SWITCHES`` in
``tests/test_fast_loop.py``.
"""

from __future__ import annotations

from math import sqrt

from numba import int64, njit, prange

from odquad_gym.control.controller_kernel import control
from odquad_gym.control.loop_layout import (  # noqa: F401 - re-exported: the loop's layout, one import for its users
    BUFFERS,
    CONSTANTS,
    HISTORY_SAMPLES,
    I_ACTUATORS,
    I_GRASP_SITE,
    I_GRIPPER_SITE,
    INDICES_SIZE,
    MODE_BASELINE,
    MODE_COMMAND,
    MODE_CORRECTION,
    NOISE_WIDTH,
    NORMAL_DRAWS,
    REFERENCE,
    REFERENCE_WIDTH,
    SCRATCH,
    SCRATCH_ROWS,
    SCRATCH_WIDTH,
    STATE,
    STATUS_GRASP,
    STATUS_OK,
    STATUS_WARNING,
    K,
    LoopParts,
    R,
    S,
    true_attitude,
    wrap,
)
from odquad_gym.fast.mujoco_c import P, physics_views
from odquad_gym.jit import KERNEL_OPTIONS, kernel
from odquad_gym.sensors_kernel import measure


@kernel
def post_step_control(physics, noise, reference, policy_input, mode, control_next, buffers):
    """After one mj_step: warning check, time, grasp rule, measurement, and (if
    ``control_next``) the next step's control. ``physics``: MuJoCo's (qpos, qvel, ctrl,
    warning counts, site_xpos) of this loop's data. Returns a STATUS_* code; on
    STATUS_WARNING nothing else was done."""
    qpos, qvel, ctrl, warnings, site_xpos = physics
    constants, state, indices = buffers[1], buffers[2], buffers[5]
    count = 0.0
    for i in range(warnings.shape[0]):
        count += warnings[i]
    if count != state[S.WARNINGS]:
        state[S.WARNINGS] = count
        return STATUS_WARNING
    state[S.TIME] += constants[K.DT]
    status = STATUS_OK
    if state[S.GRASP_PENDING] != 0.0 and state[S.TIME] >= state[S.GRASP_EARLIEST]:
        gripper, grasp = indices[I_GRIPPER_SITE], indices[I_GRASP_SITE]
        d0 = site_xpos[gripper, 0] - site_xpos[grasp, 0]
        d1 = site_xpos[gripper, 1] - site_xpos[grasp, 1]
        d2 = site_xpos[gripper, 2] - site_xpos[grasp, 2]
        if sqrt(d0 * d0 + d1 * d1 + d2 * d2) <= state[S.GRASP_TOLERANCE]:
            state[S.GRASP_PENDING] = 0.0
            status = STATUS_GRASP
    measure(qpos, qvel, noise, constants, state)
    if control_next:
        control(reference, policy_input, mode, buffers, ctrl)
    return status


@kernel
def run_steps(mj_step, model_address, data_address, start, n_steps, physics, noise, references, policy_input, mode,
              buffers):
    """Steps ``start`` .. ``n_steps - 1`` of a period, ``mj_step`` called from here (a ctypes
    function of MuJoCo's C library on the given mjModel/mjData addresses).

    The period's first control must have been computed. Returns (status, k): STATUS_OK
    with k = n_steps - 1 when the period is done, or the status of step k (STATUS_WARNING:
    nothing after the step was done; STATUS_GRASP: measured and controlled, the caller
    welds the object and calls again from k + 1).
    """
    last = n_steps - 1
    for k in range(start, n_steps):
        mj_step(model_address, data_address)
        status = post_step_control(
            physics, noise[k], references[min(k + 1, last)], policy_input, mode, k < last, buffers
        )
        if status != STATUS_OK:
            return status, k
    return STATUS_OK, last


@kernel
def start_period(state):
    """Zero the sums of a period's summary (mean command, mean wrench estimate, saturation shares)."""
    for i in range(6):
        state[S.APPLIED_SUM + i] = 0.0
        state[S.WRENCH_SUM + i] = 0.0
        state[S.SATURATION_SUM + i] = 0.0


@kernel
def run_world(e, mj_step, pointers, start, n_steps, noise, noise_start, references, reference_start, policy_input,
              mode, params, constants, state, work, scratch, indices, status, last_step):
    """:func:`run_steps` of loop e of a batch (:func:`run_batch`), its arrays row e of the stacked buffers.

    Loop e runs steps ``start[e]`` .. ``n_steps - 1`` (none when ``start[e] >= n_steps``),
    starting the period (:func:`start_period`, its first control) when ``start[e] == 0``; its sensor draws are rows
    ``noise_start[e]`` on of ``noise[e]``, its reference rows ``reference_start[e]`` on of
    ``references[e]`` (the stacked tables the loops draw ahead), its MjData the
    :data:`~odquad_gym.fast.mujoco_c.POINTERS` row e. Writes ``status[e]`` and ``last_step[e]``
    as :func:`run_steps` returns them.
    """
    if start[e] >= n_steps:
        return
    row = pointers[e]
    physics = physics_views(row)
    buffers = (params[e], constants[e], state[e], work[e], scratch[e], indices[e])
    draws = noise[e, noise_start[e] : noise_start[e] + n_steps]
    rows = references[e, reference_start[e] : reference_start[e] + n_steps]
    if start[e] == 0:
        start_period(state[e])
        control(rows[0], policy_input[e], mode[e], buffers, physics[2])
    result, k = run_steps(mj_step, row[P.MODEL], row[P.DATA], start[e], n_steps, physics, draws, rows,
                          policy_input[e], mode[e], buffers)
    status[e] = result
    last_step[e] = k


@njit(**KERNEL_OPTIONS, parallel=True, nogil=True)
def run_batch(mj_step, pointers, start, n_steps, noise, noise_start, references, reference_start, policy_input, mode,
              params, constants, state, work, scratch, indices, status, last_step):
    """:func:`run_world` of N loops at once, spread over the cores (each loop's data is its own;
    MuJoCo's C ``mj_step`` runs without the GIL). A batch of one calls :func:`run_world` itself
    (no thread pool)."""
    for e in prange(pointers.shape[0]):
        # prange's index is unsigned: as int64, run_world is the one a batch of one compiled
        run_world(int64(e), mj_step, pointers, start, n_steps, noise, noise_start, references, reference_start,
                  policy_input, mode, params, constants, state, work, scratch, indices, status, last_step)


@kernel
def table_rows(rows, state, offset, span, advance, position, times, starts, found, table, out, gather):
    """The rows a batch reads from its loops' reference tables (``ReferenceSampler``'s ``times`` and
    ``position`` = [cursor, rows held], stacked over N), without a Python call per loop.

    For each loop e of ``rows``: index = cursor + ``offset``; where the table holds ``span`` rows
    from it and its time is the loop's clock ``state[e, S.TIME]`` (the sampler's own check), ``found[e]``,
    ``starts[e]`` = index, the cursor moves to index + ``advance`` and (``gather``) ``out[e]`` =
    the row; elsewhere ``found[e]`` is False and the caller asks the loop's sampler. Returns the
    number of loops not found."""
    missing = 0
    for e in rows:
        index = position[e, 0] + offset
        found[e] = index + span <= position[e, 1] and times[e, index] == state[e, S.TIME]
        if not found[e]:
            missing += 1
            continue
        starts[e] = index
        position[e, 0] = index + advance
        if gather:
            for j in range(out.shape[1]):  # element by element: a slice copy compiles its shape checks (seconds)
                out[e, j] = table[e, index, j]
    return missing


@kernel
def noise_rows(rows, n_steps, position, starts, found):
    """:func:`table_rows` for the sensor-draw tables (``position`` = [next row, rows drawn]):
    where loop e holds ``n_steps`` unused draws, ``found[e]``, ``starts[e]`` = the first, and
    they are consumed. Returns the number of loops not found (the caller refills them)."""
    missing = 0
    for e in rows:
        found[e] = position[e, 1] - position[e, 0] >= n_steps
        if not found[e]:
            missing += 1
            continue
        starts[e] = position[e, 0]
        position[e, 0] += n_steps
    return missing


@kernel
def copy_states(pointers, qpos, qvel):
    """MuJoCo's qpos and qvel of every loop of a batch (their POINTERS rows) into the stacked (N, nq), (N, nv)."""
    for e in range(pointers.shape[0]):
        physics = physics_views(pointers[e])
        for j in range(qpos.shape[1]):  # element by element, as in table_rows
            qpos[e, j] = physics[0][j]
        for j in range(qvel.shape[1]):
            qvel[e, j] = physics[1][j]
