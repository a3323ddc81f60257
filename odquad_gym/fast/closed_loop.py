"""Compiled drop-in for :class:`odquad_gym.closed_loop.ClosedLoop` (same interface, same results).

Built from the same parts as the reference (plant, controller, observer, sensor,
trajectory, grasp rule), it reads their configuration once and then runs the
control period in :mod:`odquad_gym.fast.loop_kernels`: one compiled call per period,
the batch's own (``run_world`` of this loop as a batch of one), which calls
MuJoCo's C ``mj_step`` itself; where that function cannot be reached, Python calls
``mujoco.mj_step`` and the same kernels step by step. Per :meth:`run` it samples the
reference and the sensor noise for the whole period at once (the generator yields
the same stream as the reference's per-step draws).

The controller and observer objects given are used for their configuration only;
their own state is not updated: read ``joint_reference``, ``wrench_estimate`` and
``measurement`` from the loop instead.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from odquad_gym.closed_loop import ClosedLoop, PeriodSummary, StepRecord
from odquad_gym.control import ControllerConfig, MomentumObserver, TwoLoopController
from odquad_gym.fast import loop_kernels as kernels
from odquad_gym.fast.mujoco_c import c_mj_step, pointer_row
from odquad_gym.model_kernel import FastODQuadModel, make_work, pack_params
from odquad_gym.params import ODQuadParams
from odquad_gym.plant import GraspRule, ODQuadPlant, PlantInstabilityError, SceneGeometry
from odquad_gym.sensors import FAULT_DRAWS, Measurement, SensorModel, SensorNoise, fault_generator
from odquad_gym.trajectories import Hover, Reference, evaluate, sample

REFERENCE_CHUNK = 1000  # control steps of reference sampled at once (1 s)
NOISE_CHUNK = 1000  # control steps of sensor draws made at once
_ZERO_START = np.zeros(1, dtype=np.int64)  # a batch of one reads its rows from the first
_MODES = {mode: np.full(1, mode, dtype=np.int64) for mode in (kernels.MODE_BASELINE, kernels.MODE_CORRECTION,
                                                                kernels.MODE_COMMAND)}


class ReferenceSampler:
    """Reference rows (the trajectory-output order, :data:`loop_kernels.REFERENCE_WIDTH`) on the
    control-step grid from a time on, sampled ``REFERENCE_CHUNK`` steps at a time.

    The grid times are running sums of the control period (``np.add.accumulate``), the
    same sums as the loop's own clock, so a row is the reference at exactly the time the
    loop reaches; ``offset`` shifts every time (the observation's look-ahead). A plain
    callable (no vectorised ``sample``) is validated call by call: only the rows asked
    for are sampled, so a bad value raises at the policy step that meets it.

    The rows live in a table of ``REFERENCE_CHUNK`` rows (``times``, ``table`` and
    ``position`` = [cursor, rows held]), public so that a batch can stack the tables of N
    samplers and read every world's rows from the stacked arrays
    (:class:`~odquad_gym.fast.batch.BatchedClosedLoop`); a request longer than the table
    is sampled and returned without being kept.
    """

    def __init__(self, trajectory, period: float, offset: float = 0.0) -> None:
        self.period = float(period)
        self.offset = float(offset)
        self.times = np.zeros(REFERENCE_CHUNK)
        self.table = np.zeros((REFERENCE_CHUNK, kernels.REFERENCE_WIDTH))
        self.position = np.zeros(2, dtype=np.int64)  # [cursor, rows held]
        self.set_trajectory(trajectory)

    def set_trajectory(self, trajectory) -> None:
        """Sample ``trajectory`` from now on (the rows held are dropped; the table is kept)."""
        self.trajectory = trajectory
        self._vectorized = callable(getattr(trajectory, "sample", None))
        self.position[:] = 0

    def rows(self, time: float, n_steps: int, advance: bool = True) -> np.ndarray:
        """The rows at ``time``, ``time + period``, ... (``n_steps`` of them, plus ``offset``)."""
        start = self._locate(time)
        stop = start + n_steps
        if start < 0 or stop > self.position[1]:
            count = max(n_steps, REFERENCE_CHUNK) if self._vectorized else n_steps
            increments = np.full(count, self.period)
            increments[0] = time
            times = np.add.accumulate(increments)
            rows = np.hstack(sample(self.trajectory, times + self.offset if self.offset else times))
            if count > len(self.times):  # longer than the table: returned, not kept
                self.position[:] = 0
                return np.ascontiguousarray(rows[:n_steps])
            self.times[:count], self.table[:count] = times, rows
            self.position[1] = count
            start, stop = 0, n_steps
        self.position[0] = stop if advance else start
        return self.table[start:stop]

    def row(self, time: float) -> np.ndarray:
        """The row at ``time`` (:meth:`rows` of one, without advancing)."""
        index = self._locate(time)
        if index >= 0:
            self.position[0] = index
            return self.table[index]
        return self.rows(time, 1, advance=False)[0]

    def _locate(self, time: float) -> int:
        """The index of ``time`` among the rows held (the cursor, or the step the clock has moved
        on to since), or -1."""
        cursor, held = int(self.position[0]), int(self.position[1])
        if not held:
            return -1
        times = self.times
        if cursor < held and times[cursor] == time:
            return cursor
        cursor = min(cursor, held - 1)
        index = cursor + round((time - times[cursor]) / self.period)
        return index if 0 <= index < held and times[index] == time else -1


def loop_constants(plant: ODQuadPlant, controller: TwoLoopController, observer: MomentumObserver, sensor: SensorModel) -> np.ndarray:
    """The constant vector of :mod:`loop_kernels` from the reference parts' configuration."""
    return kernels.CONSTANTS.pack(kernels.LoopParts(plant, controller, observer, sensor))


class FastClosedLoop:
    """:class:`~odquad_gym.closed_loop.ClosedLoop` with the per-step math compiled."""

    def __init__(
        self,
        plant: ODQuadPlant,
        controller: TwoLoopController,
        observer: MomentumObserver,
        sensor: SensorModel,
        trajectory,
        grasp_rule: GraspRule | None = None,
        physics_substeps: int = 1,
        c_stepping: bool = True,
    ) -> None:
        """``c_stepping``: call MuJoCo's C ``mj_step`` from the compiled loop where it can be
        found (:mod:`odquad_gym.fast.mujoco_c`), else step from Python; the results are the same."""
        if physics_substeps != 1:
            raise ValueError(f"physics_substeps: the fast loop controls at the physics rate, got {physics_substeps}")
        if not np.isclose(controller.dt, plant.timestep) or not np.isclose(observer.dt, plant.timestep):
            raise ValueError(
                f"controller/observer dt must equal the plant timestep {plant.timestep} s, "
                f"got {controller.dt} and {observer.dt}"
            )
        self.plant = plant
        self.model = controller.model
        self.controller_config = controller.config
        self.sensor = sensor
        self.control_period = plant.timestep
        # the reference rows and the sensor draws made ahead: tables a BatchedClosedLoop stacks
        self.reference_sampler = ReferenceSampler(trajectory, self.control_period)
        self.noise_table = np.zeros((NOISE_CHUNK, kernels.NOISE_WIDTH))
        self.noise_position = np.zeros(2, dtype=np.int64)  # [next row, rows drawn]
        self.trajectory = trajectory  # the setter clears the cached reference
        self.grasp_rule = grasp_rule
        self.physics_substeps = 1
        self._check_latency(sensor.latency_samples)
        self.constants = loop_constants(plant, controller, observer, sensor)
        self.packed_params = pack_params(controller.params)
        self.state = np.zeros(kernels.STATE.size)
        # the kernels' working arrays (loop_kernels.BUFFERS); public so that a
        # BatchedClosedLoop can point them at its rows of the stacked buffers
        self.work = make_work()
        self.scratch = np.zeros((kernels.SCRATCH_ROWS, kernels.SCRATCH_WIDTH))
        self.indices = np.zeros(kernels.INDICES_SIZE, dtype=np.int64)
        self.indices[kernels.I_ACTUATORS : kernels.I_ACTUATORS + 6] = plant.actuator_ids
        self.indices[kernels.I_GRIPPER_SITE] = plant.gripper_site_id
        self.indices[kernels.I_GRASP_SITE] = plant.grasp_site_id
        self._parts = kernels.LoopParts(plant, controller, observer, sensor)
        self._lower = self.constants[kernels.K.LOWER : kernels.K.LOWER + 6].copy()
        self._upper = self.constants[kernels.K.UPPER : kernels.K.UPPER + 6].copy()
        self._zero_input = np.zeros(6)
        self.grasp_time: float | None = None
        self.last_period = PeriodSummary(0, np.zeros(6), np.zeros(6), np.zeros(6), np.zeros(6))
        self._c_stepping_requested = c_stepping
        self._bind_views()

    def _bind_views(self) -> None:
        # live views into MjData: the kernels read the state and write ctrl through them
        data = self.plant.data
        self._qpos, self._qvel, self._ctrl = data.qpos, data.qvel, data.ctrl
        self._warnings = data.warning.number
        self._physics = (data.qpos, data.qvel, data.ctrl, self._warnings, data.site_xpos)
        function = c_mj_step() if self._c_stepping_requested else None
        row = pointer_row(self.plant.model, data) if function is not None else None
        self._c_step, self._pointers = (function, row[None]) if row is not None else (None, None)
        self._one = None  # the buffers as a batch of one (_run_compiled)

    @property
    def buffers(self) -> tuple:
        """The kernels' buffer tuple (:data:`loop_kernels.BUFFERS`), views of this loop's arrays."""
        return (self.packed_params, self.constants, self.state, self.work, self.scratch, self.indices)

    @property
    def c_stepping(self) -> bool:
        """True when the compiled loop calls MuJoCo's C mj_step itself."""
        return self._c_step is not None

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        for name in ("_qpos", "_qvel", "_ctrl", "_warnings", "_physics", "_c_step", "_pointers", "_one"):
            state.pop(name)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._bind_views()

    # ------------------------------------------------------------ the interface of ClosedLoop
    @property
    def trajectory(self):
        return self._trajectory

    @trajectory.setter
    def trajectory(self, trajectory) -> None:
        self._trajectory = trajectory
        self.reference_sampler.set_trajectory(trajectory)

    @property
    def actuator_lower(self) -> np.ndarray:
        return self._lower

    @property
    def actuator_upper(self) -> np.ndarray:
        return self._upper

    @property
    def time(self) -> float:
        return float(self.state[kernels.S.TIME])

    def _state_copy(self, offset: int, size: int) -> np.ndarray:
        return self.state[offset : offset + size].copy()

    @property
    def measurement(self) -> Measurement:
        return Measurement(self._state_copy(kernels.S.Q, 8), self._state_copy(kernels.S.QD, 8))

    @property
    def joint_reference(self) -> np.ndarray:
        return self._state_copy(kernels.S.JOINT_REFERENCE, 2)

    @property
    def joint_reference_raw(self) -> np.ndarray:
        return self._state_copy(kernels.S.JOINT_REFERENCE_RAW, 2)

    @property
    def wrench_estimate(self) -> np.ndarray:
        return self._state_copy(kernels.S.WRENCH, 6)

    @property
    def generalized_estimate(self) -> np.ndarray:
        return self._state_copy(kernels.S.GENERALIZED, 8)

    def seed_sensor(self, seed: int) -> None:
        """Give the sensor model fresh generators (the env draws the seed per episode)."""
        self.sensor.reseed(seed)
        self.noise_position[:] = 0

    @staticmethod
    def _check_latency(samples: int) -> None:
        if samples > kernels.HISTORY_SAMPLES - 1:
            raise ValueError(f"sensor pose_latency: {samples} samples is more than the fast loop's "
                             f"{kernels.HISTORY_SAMPLES - 1}")

    def set_sensor_noise(self, noise: SensorNoise) -> None:
        """Change the noise levels, faults and latency (e.g. per episode, before reset)."""
        self._check_latency(noise.latency_samples(self.sensor.sample_period))
        self.sensor.set_noise(noise)
        kernels.CONSTANTS.fill(self.constants, self._parts, group="sensor")
        self.noise_position[:] = 0  # the fault draws may have changed

    @property
    def sensor_noise(self) -> SensorNoise:
        return self.sensor.noise

    def noise_rows(self, n_steps: int) -> np.ndarray:
        """The next ``n_steps`` rows of sensor draws (:data:`loop_kernels.NOISE_WIDTH` each), consumed."""
        if n_steps > len(self.noise_table):  # longer than the table: the rows held and fresh ones, returned
            start, held = self.noise_position
            rows = np.concatenate([self.noise_table[start:held], self._draw_noise(n_steps - (held - start))])
            self.noise_position[:] = 0
            return rows
        start = self.prepare_noise(n_steps)
        self.noise_position[0] = start + n_steps
        return self.noise_table[start : start + n_steps]

    def prepare_noise(self, n_steps: int) -> int:
        """Make sure the table holds ``n_steps`` rows not yet used (``n_steps`` <= NOISE_CHUNK);
        returns the first one's index. Drawn NOISE_CHUNK rows ahead: a generator's stream is the
        same drawn in one block or row by row, so the values are those of per-step draws."""
        start, held = (int(value) for value in self.noise_position)
        if held - start >= n_steps:
            return start
        left = held - start  # the unused rows move to the front, the fresh draws follow them
        self.noise_table[:left] = self.noise_table[start:held]
        self.noise_table[left:NOISE_CHUNK] = self._draw_noise(NOISE_CHUNK - left)
        self.noise_position[:] = (0, NOISE_CHUNK)
        return 0

    def _draw_noise(self, n_steps: int) -> np.ndarray:
        noise = np.empty((n_steps, kernels.NOISE_WIDTH))
        noise[:, : kernels.NORMAL_DRAWS] = self.sensor.rng.standard_normal((n_steps, kernels.NORMAL_DRAWS))
        if self.sensor.noise.has_faults:
            noise[:, kernels.NORMAL_DRAWS :] = self.sensor.fault_rng.random((n_steps, FAULT_DRAWS))
        else:
            noise[:, kernels.NORMAL_DRAWS :] = 1.0  # never below a probability
        return noise

    def reset(self, q: np.ndarray | None = None, qd: np.ndarray | None = None) -> Measurement:
        """Start at (q, qd), default: at rest at the reference's start, hover thrust."""
        if q is None:
            start = evaluate(self.trajectory, 0.0)
            q = np.concatenate([start.position, start.attitude, np.zeros(2)])
        self.plant.reset(q, qd)
        s = self.state
        s[:] = 0.0
        s[kernels.S.ROTOR : kernels.S.ROTOR + 4] = self.plant.applied_thrusts()
        s[kernels.S.LEAD_ROTOR : kernels.S.LEAD_ROTOR + 4] = self.plant.applied_thrusts()
        s[kernels.S.WARNINGS] = float(self._warnings.sum())
        rule = self.grasp_rule
        if rule is not None and self.plant.scene.with_object:
            s[kernels.S.GRASP_PENDING] = 1.0
            s[kernels.S.GRASP_EARLIEST] = rule.earliest
            s[kernels.S.GRASP_TOLERANCE] = rule.tolerance
        self.grasp_time = None
        _, true_qd = self.plant.state()
        s[kernels.S.JOINT_RATE : kernels.S.JOINT_RATE + 2] = true_qd[6:8]
        s[kernels.S.MOCAP_VELOCITY : kernels.S.MOCAP_VELOCITY + 3] = true_qd[0:3]
        kernels.measure(self._qpos, self._qvel, self.noise_rows(1)[0], self.constants, s)
        return self.measurement

    def reference_rows(self, n_steps: int) -> np.ndarray:
        """Reference rows (:data:`loop_kernels.REFERENCE_WIDTH`) of the next ``n_steps`` steps from
        the loop's time; the next call continues after them."""
        return self.reference_sampler.rows(self.time, n_steps)

    def reference_row(self) -> np.ndarray:
        """The reference row at the loop's current time (after a period: the next period's first row)."""
        return self.reference_sampler.row(self.time)

    def run(
        self, n_steps: int, correction: np.ndarray | None = None, command: np.ndarray | None = None
    ) -> PeriodSummary:
        """``n_steps`` control steps with the same input, as :meth:`ClosedLoop.run`.

        On a MuJoCo warning PlantInstabilityError propagates; ``last_period`` then holds the
        completed steps' mean command and the failing step's baseline and applied command.
        """
        if command is not None:
            return self.run_input(n_steps, kernels.MODE_COMMAND, command)
        if correction is not None:
            return self.run_input(n_steps, kernels.MODE_CORRECTION, correction)
        return self.run_input(n_steps, kernels.MODE_BASELINE, self._zero_input)

    def run_input(self, n_steps: int, mode: int, policy_input: np.ndarray) -> PeriodSummary:
        """:meth:`run` with the input as (``loop_kernels.MODE_*``, 6 values)."""
        policy_input = np.ascontiguousarray(policy_input, dtype=float)
        references = self.reference_rows(n_steps)
        noise = self.noise_rows(n_steps)
        if self._c_step is not None:
            self._run_compiled(n_steps, noise, references, policy_input, mode)
        else:
            self._run_in_python(n_steps, noise, references, policy_input, mode)
        self.last_period = self.period_summary(n_steps)
        return self.last_period

    def _react(self, status: int, k: int) -> None:
        """After step k: raise on a MuJoCo warning, weld the object when the grasp rule fired."""
        if status == kernels.STATUS_WARNING:
            self.last_period = self.period_summary(k, failed=True)
            raise PlantInstabilityError(self.plant.warning_summary())
        if status == kernels.STATUS_GRASP:
            self.weld_object()

    def weld_object(self) -> None:
        """The grasp rule fired: weld the object to the gripper, now (the kernel reported STATUS_GRASP)."""
        self.plant.grasp()
        self.grasp_time = self.time

    def _run_compiled(self, n_steps: int, noise: np.ndarray, references: np.ndarray, policy_input: np.ndarray,
                      mode: int) -> None:
        """The period as a batch of this one loop (``loop_kernels.run_world`` of loop 0 of a batch of one, the batch's own
        compiled path), MuJoCo's C ``mj_step`` called from the kernel."""
        start, status, last = np.zeros((3, 1), dtype=np.int64)
        buffers = self.buffers
        if self._one is None or any(one.base is not buffer for one, buffer in zip(self._one, buffers)):
            # views of this loop's arrays as a batch of one (again after a BatchedClosedLoop re-pointed them)
            self._one = tuple(buffer[None] for buffer in buffers)
        while True:
            kernels.run_world(
                0, self._c_step, self._pointers, start, n_steps, noise[None], _ZERO_START, references[None], _ZERO_START,
                policy_input[None], _MODES[mode], *self._one, status, last,
            )  # fmt: skip
            self._react(int(status[0]), int(last[0]))
            if status[0] != kernels.STATUS_GRASP or last[0] + 1 >= n_steps:
                return
            start[0] = last[0] + 1

    def _run_in_python(self, n_steps: int, noise: np.ndarray, references: np.ndarray, policy_input: np.ndarray,
                       mode: int) -> None:
        """Where MuJoCo's C function cannot be reached: ``mujoco.mj_step`` from Python, the same kernels."""
        kernels.start_period(self.state)
        kernels.control(references[0], policy_input, mode, self.buffers, self._ctrl)
        model, data = self.plant.model, self.plant.data
        last = n_steps - 1
        for k in range(n_steps):
            mujoco.mj_step(model, data)
            status = kernels.post_step_control(
                self._physics, noise[k], references[min(k + 1, last)], policy_input, mode, k < last, self.buffers
            )
            self._react(status, k)

    def period_summary(self, steps: int, failed: bool = False) -> PeriodSummary:
        """The summary of the period that ran last, ``steps`` steps of it completed (``failed``: the
        next one warned), from the sums the kernels keep: what :meth:`run` returns, and what a
        period run by a :class:`~odquad_gym.fast.batch.BatchedClosedLoop` amounts to (the batch
        leaves ``last_period`` as the loop's own last run left it)."""
        s = self.state
        applied = s[kernels.S.APPLIED : kernels.S.APPLIED + 6].copy()
        total = s[kernels.S.APPLIED_SUM : kernels.S.APPLIED_SUM + 6] - (applied if failed else 0.0)
        mean = total / steps if steps else np.zeros(6)
        # the estimate is updated in each completed step (and in a failing one, before mj_step)
        updates = steps + 1 if failed else steps
        wrench = s[kernels.S.WRENCH_SUM : kernels.S.WRENCH_SUM + 6] / updates if updates else self.wrench_estimate
        saturated = s[kernels.S.SATURATION_SUM : kernels.S.SATURATION_SUM + 6]
        saturation = saturated / updates if updates else np.zeros(6)
        return PeriodSummary(
            steps, mean, s[kernels.S.BASELINE : kernels.S.BASELINE + 6].copy(), applied, wrench, saturation
        )

    def step(self, correction: np.ndarray | None = None, command: np.ndarray | None = None) -> StepRecord:
        """One control period, returning the same record as :meth:`ClosedLoop.step`."""
        time, measurement = self.time, self.measurement
        reference: Reference = evaluate(self.trajectory, time)
        period = self.run(1, correction, command)
        return StepRecord(time, reference, measurement, period.baseline, period.applied)


def build_loop(
    trajectory,
    seed: int = 0,
    compensation: bool = True,
    scene: SceneGeometry | None = None,
    grasp_rule: GraspRule | None = None,
    noise: SensorNoise | None = None,
    controller_config: ControllerConfig | None = None,
    model=None,
    fast: bool = False,
    c_stepping: bool = True,
    *,
    params: ODQuadParams | None = None,
    motor_lag: bool = True,
) -> ClosedLoop | FastClosedLoop:
    """The one builder of the closed loop, for the envs, the case studies, the benchmark and the tests.

    Default parameters, scene, sensor noise and controller configuration unless given;
    the sensor's noise and fault streams from ``seed`` (an env reseeds them per episode);
    the controller-side model is the compiled :class:`~odquad_gym.fast.FastODQuadModel`
    (tested equal to :class:`odquad_gym.model.ODQuadModel` to 1e-12) unless ``model`` is
    given. ``fast`` gives the compiled :class:`FastClosedLoop`, else the readable
    :class:`~odquad_gym.closed_loop.ClosedLoop` it is tested equal to.
    """
    params = params if params is not None else ODQuadParams.default()
    plant = ODQuadPlant(params, scene if scene is not None else SceneGeometry(), motor_lag=motor_lag)
    model = model if model is not None else FastODQuadModel(params)
    config = controller_config if controller_config is not None else ControllerConfig.default()
    config = config.replace(wrench_compensation=compensation)
    dt = plant.timestep
    # the controller's model of the rotor lag: the vehicle's nominal one where the plant has a lag
    controller = TwoLoopController(model, config, dt, rotor_time_constant=params.motor_time_constant if motor_lag else 0.0)
    observer = MomentumObserver(model, config.observer, dt)
    sensor = SensorModel(
        noise if noise is not None else SensorNoise(), dt, np.random.default_rng(seed), fault_generator(seed)
    )
    if fast:
        return FastClosedLoop(plant, controller, observer, sensor, trajectory, grasp_rule, c_stepping=c_stepping)
    return ClosedLoop(plant, controller, observer, sensor, trajectory, grasp_rule=grasp_rule)


def warm_up() -> float:
    """Compile (or load from Numba's cache) every kernel of the loop; returns the seconds taken."""
    import time

    from odquad_gym.model_kernel import warm_up as warm_up_model

    start = time.perf_counter()
    warm_up_model()
    loop = build_loop(Hover(SceneGeometry().vehicle_start), grasp_rule=GraspRule(0.0), fast=True)
    loop.reset()
    for mode_input in ({}, {"correction": np.zeros(6)}, {"command": np.zeros(6)}):
        loop.run(2, **mode_input)
    return time.perf_counter() - start
