"""The batch-first core under both envs: N worlds of one task, reset and stepped as one batch.

:class:`ODQuadCore` owns N :class:`World` (each with its own MuJoCo plant and ``MjData``,
compiled closed loop, task episode, faults, wind and generators), their loops' kernel
buffers stacked by one :class:`~odquad_gym.fast.batch.BatchedClosedLoop`, and the values
each world's observation and info hold between steps (one (N, :data:`HELD`) array). Its
:meth:`~ODQuadCore.step` is the one definition of a policy step, for any N:

1. the plant-side changes of the period (faults, wind), in Python only for the worlds
   where one is due (:meth:`World.apply_plant_events`), and the action mapping of every
   world at once (the action mode's ``loop_inputs``);
2. the control period of every world: one :meth:`BatchedClosedLoop.run` (sensors,
   observer, controller, allocation, saturation and ``mj_step``, the worlds spread over
   the cores; at N = 1 in the calling thread), reading each world's reference rows and
   sensor draws from the tables its loop fills ahead;
3. observation, reward terms, true errors and termination of every world: one
   :func:`~odquad_gym.envs.step_kernel.finish_steps`;
4. the info of every world: one builder, :meth:`ODQuadCore.infos`, arrays with the world
   axis first.

:class:`~odquad_gym.envs.odquad_env.ODQuadEnv` is a ``gymnasium.Env`` over a core of
N = 1 (its info is row 0 of the batched info, :func:`row_info`) and
:class:`~odquad_gym.vector.ODQuadVectorEnv` a ``VectorEnv`` over a core of N; so world e
of a vector env seeded s + e is the single env seeded s + e, bit for bit
(``tests/test_vector.py``).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from odquad_gym import POLICY_RATE_HZ, check_mode_of_id, check_task_of_id
from odquad_gym.envs import step_kernel
from odquad_gym.envs.action_modes import check_action_mode, make_action_mode
from odquad_gym.envs.env_config import CONTROL_RATE_HZ, load_env_config
from odquad_gym.envs.observation import default_layout
from odquad_gym.envs.reward import REWARD_TERMS, TERMINATION_REASONS
from odquad_gym.envs.step_kernel import ERRORS, HELD
from odquad_gym.fast import loop_kernels as kernels
from odquad_gym.fast.batch import SAMPLER_STACKED, BatchedClosedLoop, stack_rows
from odquad_gym.fast.closed_loop import ReferenceSampler, build_loop
from odquad_gym.faults import FaultInjector
from odquad_gym.params import ODQuadParams
from odquad_gym.plant.plant import VEHICLE_BODIES
from odquad_gym.tasks import TASKS
from odquad_gym.trajectories import Hover

# the info's keys: (per-world shape, dtype); reward_terms is a dict of (N,) arrays besides
INFO_FIELDS: dict[str, tuple[tuple[int, ...], Any]] = {
    "pos_error": ((3,), np.float64), "att_error": ((3,), np.float64), "joint_error": ((2,), np.float64),
    "wrench_true": ((6,), np.float64), "wrench_estimate": ((6,), np.float64), "baseline_action": ((6,), np.float64),
    "applied_action": ((6,), np.float64), "baseline_saturation": ((6,), np.float64), "time": ((), np.float64),
    "termination_reason": ((), object), "grasped": ((), bool), "shielded": ((), bool), "faults": ((), object),
    "mismatch": ((), object),
}  # the single env's order, with reward_terms after time
# how row_info reads each key's row: a view of the (k,) array, a Python scalar, or the object itself
_ROW_KINDS = tuple((key, "scalar" if not shape and dtype is not object else "as is")
                   for key, (shape, dtype) in INFO_FIELDS.items())
REASON_NAMES = np.array(["", *TERMINATION_REASONS], dtype=object)  # by termination code (step_kernel)


def vehicle_collision_geoms(plant) -> np.ndarray:
    """(ngeom,) bool: the vehicle's colliding geoms (they collide with the ground and the table only)."""
    model = plant.model
    bodies = [model.body(name).id for name in VEHICLE_BODIES]
    return np.isin(model.geom_bodyid, bodies) & (model.geom_contype != 0)


def plain_copy(value: Any) -> Any:
    """A copy of nested dicts and lists of plain values (what ``copy.deepcopy`` gives for them, ~10x faster)."""
    if isinstance(value, dict):
        return {key: plain_copy(item) for key, item in value.items()}
    if isinstance(value, list):
        return [plain_copy(item) for item in value]
    return value


class World:
    """One world of a core: a task's plant, compiled loop and action mode, and its episode's draws.

    Built from the env's arguments (``task``, ``action_mode``, ``trajectory``, ``env_id``,
    the config ``overrides``; see :class:`~odquad_gym.envs.odquad_env.ODQuadEnv`), each
    validated here, so both envs refuse the same arguments with the same messages.
    A vector env's ``envs`` are its worlds (SB3's ``get_attr`` reads them).
    """

    render_mode = None  # a world does not render (the single env renders its world)

    def __init__(self, task: str, action_mode: str, trajectory=None, env_id: str | None = None,
                 overrides: dict[str, Any] | None = None) -> None:
        if task not in TASKS:
            raise ValueError(f"task: {task!r} is not one of {sorted(TASKS)}")
        check_task_of_id(env_id, task, action_mode)
        if trajectory is not None and not callable(trajectory):
            raise ValueError(f"trajectory: expected None or a callable t -> 6 arrays, got {trajectory!r}")
        self.task = TASKS[task]()
        self.task_name = task
        self.config = load_env_config(task, self.task.schema, dict(overrides or {}), where=f"ODQuad {task!r}")
        self.task.check_config(self.config)
        self.user_trajectory = trajectory
        self.params = ODQuadParams.default()
        self.scene = self.task.scene(self.config)
        # the compiled loop, with a placeholder trajectory; reset() sets the episode's trajectory and sensor seed
        self.loop = build_loop(
            Hover(self.scene.vehicle_start), compensation=self.config["wrench_compensation"], scene=self.scene,
            noise=self.config["sensor_noise"], controller_config=self.config["controller"], fast=True,
            params=self.params, motor_lag=self.config["motor_lag"],
        )
        self.plant = self.loop.plant
        if not np.isclose(self.plant.timestep, 1.0 / CONTROL_RATE_HZ):
            raise ValueError(f"plant timestep: the envs run physics and control at {CONTROL_RATE_HZ} Hz, "
                             f"got {self.plant.timestep} s")
        lower, upper = self.loop.actuator_lower, self.loop.actuator_upper
        # None: the action mode's default; the resolved rate is what the config records
        self.config["policy_rate_hz"] = self.config["policy_rate_hz"] or POLICY_RATE_HZ[check_action_mode(action_mode)]
        self.action_mode = None  # the core's one action mode of every world (ODQuadCore sets it)
        self.layout = default_layout(self.params, self.config["observation_clip"])
        self.step_constants = step_kernel.step_constants(self.config, self.params, self.layout, lower, upper)
        self.policy_rate_hz = self.config["policy_rate_hz"]
        self.control_steps_per_action = CONTROL_RATE_HZ // self.policy_rate_hz
        self.episode_duration = self.task.duration(self.config)
        self.max_episode_steps = max(1, round(self.episode_duration * self.policy_rate_hz))
        check_mode_of_id(env_id, action_mode, self.max_episode_steps, self.policy_rate_hz)
        # what the observation and info hold between steps (step_kernel.HELD); the core
        # points it at this world's row of its stacked array
        self.held = np.zeros(HELD.size)
        self._vehicle_geoms = vehicle_collision_geoms(self.plant)
        self.episode = None  # EpisodeSetup of the current episode, after reset()
        self._mismatch_info: dict = {}
        self._faults: FaultInjector | None = None
        # the reference at the observation's look-ahead; the core stacks its table with the other worlds'
        self.lookahead = ReferenceSampler(self.loop.trajectory, self.plant.timestep, self.config["lookahead"])
        self._gust_on = False
        self._wind_applied = False
        self._failed = ""

    @property
    def dt(self) -> float:
        """Policy period, s."""
        return 1.0 / self.policy_rate_hz

    @property
    def model(self):
        """The world's ``mujoco.MjModel``."""
        return self.plant.model

    @property
    def data(self):
        """The world's ``mujoco.MjData``."""
        return self.plant.data

    @property
    def failure(self) -> str:
        """Why the episode cannot continue ("" while it can): a plant instability or a bad trajectory output."""
        return self._failed

    def mark_failed(self, why: str) -> None:
        """End the episode for ``why``: the env refuses to step it until reset."""
        self._failed = why

    def reset(self, np_random: np.random.Generator) -> None:
        """Draw a new episode from ``np_random`` (the env's generator, the only source of the draws)."""
        self.episode = None  # a reset that raises (bad user trajectory) leaves no episode to step
        setup = self.task.sample_episode(np_random, self.config, self.params, self.scene, self.user_trajectory)
        loop = self.loop
        loop.trajectory = setup.trajectory
        loop.grasp_rule = setup.grasp_rule
        loop.seed_sensor(setup.sensor_seed)
        low, high = self.config["sensor_noise_scale_range"]
        scale = 1.0 if low == high == 1.0 else float(np_random.uniform(low, high))
        noise = self.config["sensor_noise"].scaled(scale)
        loop.set_sensor_noise(noise if setup.mismatch is None else setup.mismatch.sensor_noise(noise))
        setup.configure_model(self.plant)
        loop.reset(setup.initial_q, setup.initial_qd)
        setup.place_objects(self.plant)
        self._faults = FaultInjector(self.plant, setup.faults)
        self._mismatch_info = {} if setup.mismatch is None else setup.mismatch.info()
        self._faults.update(loop.time)  # faults with onset 0 act from the first step
        self._gust_on = False
        self._wind_applied = False
        self.episode = setup
        self._failed = ""
        self.lookahead.set_trajectory(setup.trajectory)
        held = self.held
        held[:] = 0.0
        # the gimbal angles that point the thrust up at the initial attitude, which is
        # where the controller's joint-reference filter starts at the first step
        HELD.view(held, "JOINT_REFERENCE")[:] = setup.initial_q[6:8]
        HELD.view(held, "BASELINE")[:] = self.params.hover_command
        HELD.view(held, "APPLIED")[:] = self.params.hover_command
        HELD.view(held, "WRENCH")[:] = loop.wrench_estimate

    def apply_plant_events(self) -> float:
        """The plant-side changes due at the start of this policy period (faults starting, the
        gust starting or ending), made in the MuJoCo model/data before the loop runs; returns the
        time of the next one (inf: none). Between the two nothing changes, so the core calls
        this only when the loop's time has reached it."""
        time = self.loop.time
        if self._faults.pending:
            self._faults.update(time)
        wind = self.episode.wind
        gust_on = wind.gust_active(time)
        if gust_on != self._gust_on or not self._wind_applied:
            # the force only changes when the gust starts or ends (reset clears it in MjData)
            self.plant.set_platform_disturbance(wind.force(time))
            self._wind_applied = True
        self._gust_on = gust_on
        # gust_active is gust_start <= t < gust_end
        gust_change = wind.gust_end if gust_on else (wind.gust_start if time < wind.gust_start else np.inf)
        return min(self._faults.next_onset, gust_change)

    def references(self) -> tuple[np.ndarray, np.ndarray]:
        """The reference row at the loop's time and at the look-ahead (the trajectory-output order)."""
        return self.loop.reference_row(), self.lookahead.row(self.loop.time)

    def vehicle_in_contact(self) -> bool:
        """Whether a vehicle collision geom touches anything now (the ``"collision"`` check)."""
        data = self.plant.data
        return bool(data.ncon and self._vehicle_geoms[data.contact.geom[: data.ncon]].any())

    def active_faults(self) -> dict:
        """``info["faults"]``: the faults acting in the period that just ran, name -> parameters."""
        if not (self._faults.active or self._gust_on):  # the common case: nothing to copy
            return {}
        faults = self._faults.info()
        if self._gust_on:  # the gust acted during the period that just ran
            wind = self.episode.wind
            faults["gust"] = {"force": float(np.linalg.norm(wind.gust)), "start": wind.gust_start, "end": wind.gust_end}
        return faults

    def mismatch_info(self) -> dict:
        """``info["mismatch"]``: the episode's plant (a fresh copy, so that no two infos share it), ``{}`` when off."""
        return plain_copy(self._mismatch_info) if self._mismatch_info else {}


class CoreStep(NamedTuple):
    """What one :meth:`ODQuadCore.step` returns, arrays over the N worlds (a world that did not
    step keeps its last observation, reward 0, both flags False, every info mask False)."""

    observations: np.ndarray  # (N, observation_history x size) float32, the core's own buffer (copy it to keep it)
    rewards: np.ndarray  # (N,)
    terminated: np.ndarray  # (N,) bool
    truncated: np.ndarray  # (N,) bool: the world's own episode length reached (not on a terminating step)
    infos: dict[str, Any]  # the batched info (ODQuadCore.infos)


def blank_infos(n: int) -> dict[str, Any]:
    """Every info key with room for ``n`` worlds, every Gymnasium mask (``"_" + key``) False."""
    infos: dict[str, Any] = {}
    for key, (shape, dtype) in INFO_FIELDS.items():
        infos[key] = np.full((n, *shape), "" if key == "termination_reason" else None, dtype=object) if dtype is object \
            else np.zeros((n, *shape), dtype=dtype)
        infos[f"_{key}"] = np.zeros(n, dtype=bool)
    terms: dict[str, Any] = {}
    for name in REWARD_TERMS:
        terms[name], terms[f"_{name}"] = np.zeros(n), np.zeros(n, dtype=bool)
    infos["reward_terms"], infos["_reward_terms"] = terms, np.zeros(n, dtype=bool)
    return infos


def copy_info_rows(target: dict[str, Any], source: dict[str, Any], rows: np.ndarray) -> None:
    """Rows ``rows`` of the batched info ``source`` (values and masks) into ``target``."""
    for key in INFO_FIELDS:
        target[key][rows] = source[key][rows]
        target[f"_{key}"][rows] = source[f"_{key}"][rows]
    target["_reward_terms"][rows] = source["_reward_terms"][rows]
    for name in REWARD_TERMS:
        for key in (name, f"_{name}"):
            target["reward_terms"][key][rows] = source["reward_terms"][key][rows]


def row_info(infos: dict[str, Any], e: int) -> dict[str, Any]:
    """World e's info as the single env returns it, out of a batched info: (k,) arrays, Python
    scalars, the objects, and ``reward_terms`` a dict of floats (after ``time``)."""
    # every batched info is built afresh per step, so row views need no copy
    info: dict[str, Any] = {}
    for key, kind in _ROW_KINDS:
        value = infos[key][e]
        info[key] = value.item() if kind == "scalar" else value
        if key == "time":
            terms = infos["reward_terms"]
            info["reward_terms"] = {name: float(terms[name][e]) for name in REWARD_TERMS}
    return info


class ODQuadCore:
    """N worlds of one task (same arguments, each with its own state and generators), batch-first.

    ``name`` is the env named in error messages ("ODQuadEnv", "ODQuadVectorEnv").
    """

    def __init__(self, num_worlds: int, task: str = "hover", action_mode: str = "residual", trajectory=None,
                 env_id: str | None = None, name: str = "ODQuadCore", masks: bool = True, **overrides: Any) -> None:
        self.name = name
        # Gymnasium's "_key" masks of the batched info: a vector env's; a single env reads its row only
        self.masks = masks
        self.worlds = [World(task, action_mode, trajectory, env_id, overrides) for _ in range(num_worlds)]
        self.size = len(self.worlds)
        first = self.worlds[0]
        # the same arguments give every world the same configuration
        self.layout = first.layout
        self.step_constants = first.step_constants
        self.policy_rate_hz = first.policy_rate_hz
        self.control_steps_per_action = first.control_steps_per_action
        self.max_episode_steps = first.max_episode_steps
        # one action mode maps every world's action (each world's filter state a row of it)
        self.action_mode = make_action_mode(action_mode, first.config, first.loop.actuator_lower,
                                            first.loop.actuator_upper, self.size)
        for world in self.worlds:
            world.action_mode = self.action_mode
        self.batch = BatchedClosedLoop([world.loop for world in self.worlds])
        self._bind_rows()
        # the observation of the latest policy step (what the step kernel writes), and what the envs
        # return: the latest observation_history of them, newest first (the same array when 1)
        self.history = first.config["observation_history"]
        self.frames = np.zeros((self.size, self.layout.size), dtype=np.float32)
        self.observations = self.frames if self.history == 1 else np.tile(self.frames, self.history)
        self.episode_steps = np.zeros(self.size, dtype=np.int64)  # policy steps of each world's episode
        # when each world's next plant-side change is due (World.apply_plant_events); -inf: at once
        self.next_plant_event = np.full(self.size, -np.inf)
        # which worlds may step: reset, and not failed since (World.episode and World.failure, as an array)
        self.ready = np.zeros(self.size, dtype=bool)

    def _bind_rows(self) -> None:
        # each world's observation and info read its row of held; the look-ahead tables are stacked
        # as the batch stacks the loops' own (the values as they are now)
        stack_rows(self.worlds, ("held",), self)
        stack_rows([world.lookahead for world in self.worlds], SAMPLER_STACKED, self, "ahead_")

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._bind_rows()  # a pickled view comes back as a copy

    # ------------------------------------------------------------------ reset
    def reset(self, rows, generators) -> dict[str, Any]:
        """A new episode in each world e of ``rows``, drawn from ``generators[e]``; returns the
        batched info (only ``rows`` reported) and leaves the first observations in ``observations``."""
        errors = np.zeros((self.size, ERRORS.size))
        raw = np.empty(self.layout.size)
        rows = np.asarray(rows, dtype=np.int64)
        self.action_mode.reset(rows)
        self.next_plant_event[rows] = -np.inf
        for e in rows:
            world = self.worlds[e]
            self.ready[e] = False  # a reset that raises leaves no episode to step
            world.reset(generators[e])
            self.ready[e] = True
            self.episode_steps[e] = 0
            reference, ahead = world.references()
            step_kernel.write_observation(world.loop.state, world.held, reference, ahead, self.step_constants, raw,
                                          self.frames[e])
            if self.history > 1:  # no steps yet: the first observation stands for the ones before it
                self.observations[e] = np.tile(self.frames[e], self.history)
            step_kernel.true_errors(world.data.qpos, world.data.qvel, world.held, reference, errors[e])
        return self.infos(rows, errors, np.zeros((self.size, len(REWARD_TERMS))), np.zeros(self.size, np.int64))

    # ------------------------------------------------------------------- step
    def step(self, actions: np.ndarray, active: np.ndarray) -> CoreStep:
        """One policy step of every world e with ``active[e]``, with the validated ``actions[e]``.

        A trajectory callable that raises during the period or the look-ahead ends the
        episode of every active world (the error propagates; a ``ValueError`` gets the time
        and the hint).
        """
        n = self.size
        rows = np.flatnonzero(active)
        for e in rows[self.batch.time[rows] >= self.next_plant_event[rows]]:
            self.next_plant_event[e] = self.worlds[e].apply_plant_events()
        modes, inputs = self.action_mode.loop_inputs(actions, rows, self.frames)  # the shield reads the frames
        collision = np.zeros(n, dtype=bool)
        try:
            period = self.batch.run(self.control_steps_per_action, modes, inputs, active)
            for e in rows[period.failed[rows]]:
                self.worlds[e].mark_failed(f"plant instability: {period.warnings[e]}")
                self.ready[e] = False
            references, ahead = self.references(rows)
            for e in rows:
                collision[e] = self.worlds[e].vehicle_in_contact()
        except BaseException as error:
            # A trajectory callable returned a bad value (ValueError) or raised anything
            # else (its own bug, KeyboardInterrupt) during the period or the look-ahead:
            # time has advanced but the step is not counted, so the episode stops here,
            # consistently (the env refuses to step until reset). The error propagates
            # unchanged in kind; a ValueError gets the time and the hint.
            for e in rows:
                self.worlds[e].mark_failed(f"bad trajectory output ({type(error).__name__}: {error})")
            self.ready[rows] = False
            if isinstance(error, ValueError):
                time = self.worlds[rows[0]].loop.time
                raise ValueError(f"{self.name}.step at t={time:.3f} s: {error}; call reset()") from error
            raise
        terms = np.zeros((n, len(REWARD_TERMS)))
        errors = np.zeros((n, ERRORS.size))
        codes = np.zeros(n, dtype=np.int64)
        rewards = np.zeros(n)  # 0 for the worlds that did not step
        if n == 1:  # MuJoCo's own arrays, without a copy
            qpos, qvel = self.worlds[0].data.qpos[None], self.worlds[0].data.qvel[None]
        else:
            qpos, qvel = self.batch.states()
        step_kernel.finish_steps(
            qpos, qvel, self.batch.state, self.held, period.steps, period.failed, active, references, ahead, actions,
            collision, self.step_constants, self.frames, terms, errors, codes, rewards,
        )  # fmt: skip
        if self.history > 1:  # shift the stacked observations one step back, the newest in front
            width = self.layout.size
            self.observations[rows, width:] = self.observations[rows, :-width]
            self.observations[rows, :width] = self.frames[rows]
        terminated = active & (codes != step_kernel.CODE.NONE)
        self.episode_steps += active
        truncated = active & ~terminated & (self.episode_steps >= self.max_episode_steps)
        return CoreStep(self.observations, rewards, terminated, truncated, self.infos(rows, errors, terms, codes))

    def references(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, REFERENCE_WIDTH) reference rows of the worlds ``rows`` at their loops' time and at the
        look-ahead (zeros elsewhere): :meth:`World.references` of each, answered by the compiled
        ``table_rows`` where the stacked tables hold the row (Python only where one is refilled)."""
        batch, n = self.batch, self.size
        references = np.zeros((n, kernels.REFERENCE_WIDTH))
        ahead = np.zeros((n, kernels.REFERENCE_WIDTH))
        starts, found = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=bool)
        # the loop's cursor points at the next period's first row
        if kernels.table_rows(rows, batch.state, 0, 1, 0, batch.reference_position, batch.reference_times, starts,
                              found, batch.reference_table, references, True):
            for e in rows[~found[rows]]:
                references[e] = self.worlds[e].loop.reference_row()
        # the look-ahead's cursor is at the last period's end: the clock has moved one period on
        if kernels.table_rows(rows, batch.state, self.control_steps_per_action, 1, 0, self.ahead_position,
                              self.ahead_times, starts, found, self.ahead_table, ahead, True):
            for e in rows[~found[rows]]:
                world = self.worlds[e]
                ahead[e] = world.lookahead.row(world.loop.time)
        return references, ahead

    # ------------------------------------------------------------------- info
    def infos(self, rows: np.ndarray, errors: np.ndarray, terms: np.ndarray, codes: np.ndarray) -> dict[str, Any]:
        """The one info builder: the batched info of the worlds ``rows`` (their masks True) from
        their true errors (:data:`~odquad_gym.envs.step_kernel.ERRORS` rows), reward terms
        (:data:`REWARD_TERMS` order), termination codes and held values. Each key of the
        single env's info is an array with the world axis first (``"pos_error"`` (N, 3)),
        ``reward_terms`` a dict of (N,) arrays, ``termination_reason``, ``faults`` and
        ``mismatch`` object arrays."""
        n = self.size
        reported = np.zeros(n, dtype=bool)
        reported[rows] = True
        state, held = self.batch.state, self.held
        # the rows of errors, terms and codes of the other worlds are zeros; the state's and
        # the held values are masked
        infos: dict[str, Any] = {
            "pos_error": ERRORS.view(errors, "POSITION").copy(),
            "att_error": ERRORS.view(errors, "ATTITUDE").copy(),
            "joint_error": ERRORS.view(errors, "JOINT").copy(),
            "wrench_true": np.zeros((n, 6)),
            "wrench_estimate": kernels.STATE.view(state, "WRENCH").copy(),
            "baseline_action": HELD.view(held, "BASELINE").copy(),
            "applied_action": HELD.view(held, "APPLIED").copy(),
            "baseline_saturation": HELD.view(held, "SATURATION").copy(),
            "time": state[:, kernels.S.TIME].copy(),
            "termination_reason": REASON_NAMES[codes],
            "grasped": np.zeros(n, dtype=bool),
            "shielded": self.action_mode.shielded & reported,
            "faults": np.empty(n, dtype=object),  # None where not reported
            "mismatch": np.empty(n, dtype=object),
        }
        if len(rows) < n:
            for key in ("wrench_estimate", "baseline_action", "applied_action", "baseline_saturation", "time"):
                infos[key][~reported] = 0.0
        worlds = [self.worlds[e] for e in rows]
        infos["grasped"][rows] = grasped = [world.plant.grasped for world in worlds]
        for e, world, holds in zip(rows, worlds, grasped):
            if holds:  # one mj_forward, only where the weld holds the object
                infos["wrench_true"][e] = world.plant.contact_wrench()
        for key, values in (("faults", [world.active_faults() for world in worlds]),
                            ("mismatch", [world.mismatch_info() for world in worlds])):
            column = infos[key]
            for e, value in zip(rows, values):
                column[e] = value  # element by element: NumPy would read a list of dicts as a 2-D array
        columns = terms.T.copy()
        if not self.masks:
            infos["reward_terms"] = dict(zip(REWARD_TERMS, columns))
            return infos
        # Gymnasium's masks, each its own array (rows of one), as each term's values
        masks = np.repeat(reported[None], len(INFO_FIELDS) + len(REWARD_TERMS), axis=0)
        for i, key in enumerate(INFO_FIELDS):
            infos[f"_{key}"] = masks[i]
        reward_terms: dict[str, np.ndarray] = {}
        for i, name in enumerate(REWARD_TERMS):
            reward_terms[name], reward_terms[f"_{name}"] = columns[i], masks[len(INFO_FIELDS) + i]
        infos["reward_terms"], infos["_reward_terms"] = reward_terms, reported
        return infos
