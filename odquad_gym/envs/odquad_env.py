"""The ODQuad Gymnasium environment: plant + baseline controller + observer + sensors + task + action mode."""

from __future__ import annotations

# MUJOCO_GL: ``odquad_gym/__init__.py`` (which always runs before this module) sets
# MUJOCO_GL=egl on a headless Linux machine unless the user set it; MuJoCo reads the
# variable once, at its first import, which any odquad_gym submodule may trigger.
import copy
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from odquad_gym import POLICY_RATE_HZ, check_mode_of_id, check_task_of_id
from odquad_gym.config import integer, optional
from odquad_gym.envs import step_kernel
from odquad_gym.envs.action_modes import action_space, make_action_mode, validate_action
from odquad_gym.envs.env_config import CONTROL_RATE_HZ, load_env_config
from odquad_gym.envs.observation import default_layout
from odquad_gym.envs.rendering import RENDERERS
from odquad_gym.envs.reward import REWARD_TERMS, TERMINATION_REASONS
from odquad_gym.envs.step_kernel import HELD, H
from odquad_gym.fast.closed_loop import ReferenceSampler, build_loop
from odquad_gym.faults import FaultInjector
from odquad_gym.params import ODQuadParams
from odquad_gym.plant import PlantInstabilityError
from odquad_gym.plant.plant import VEHICLE_BODIES
from odquad_gym.tasks import TASKS
from odquad_gym.trajectories import Hover

# ``reset(seed=...)``: None or a non-negative integer (a numpy integer too), never a bool,
# a float or a string (Gymnasium's seeding takes True as 1 and refuses numpy integers)
SEED = optional(integer(0))


def vehicle_collision_geoms(plant) -> np.ndarray:
    """(ngeom,) bool: the vehicle's colliding geoms (they collide with the ground and the table only)."""
    model = plant.model
    bodies = [model.body(name).id for name in VEHICLE_BODIES]
    return np.isin(model.geom_bodyid, bodies) & (model.geom_contype != 0)


def short_time_limit(time_limit: int | None, episode_steps: int) -> str:
    """Why a TimeLimit would end every episode before its own length ("" when it does not).

    E.g. ``gym.make("ODQuad-Hover-v0", episode_duration=20.0)``: the id's limit (500 steps)
    ends the 1000-step episode at 10 s. The vector env warns with it; ``agents`` refuses such
    a run. (A single env cannot see the TimeLimit that ``gym.make`` wraps around it; an
    ``action_mode`` or ``task`` override that the id's limit does not fit is refused by the
    env itself: ``odquad_gym.check_mode_of_id`` / ``check_task_of_id``.)"""
    if time_limit is None or time_limit >= episode_steps:
        return ""
    return (f"the TimeLimit ({time_limit} steps) ends episodes before their {episode_steps} steps "
            f"(episode_duration x policy_rate_hz): pass max_episode_steps={episode_steps}, "
            "or use an ODQuad-*-Full-v0 id for full actions")


class ODQuadEnv(gym.Env):
    """ODQuad omnidirectional quadrotor (2-axis gimbal, +-25 deg) flying a task with a learned command.

    Registered as ``ODQuad-Hover-v0``, ``ODQuad-Track-v0`` and ``ODQuad-GraspTransport-v0``::

        env = gym.make("ODQuad-GraspTransport-v0", action_mode="residual", trajectory=None,
                       render_mode=None, **config_overrides)

    **Composition.** One control period (1 kHz) is the closed loop
    (``odquad_gym.fast.closed_loop.FastClosedLoop``, the compiled form of
    ``odquad_gym.closed_loop.ClosedLoop``, same results): true state -> sensor model ->
    measurement -> momentum observer -> two-loop baseline controller (+ residual
    correction, or the policy's full command) -> saturation -> MuJoCo plant (rotor lag, joint friction, hard stops, wind, faults). The *task*
    (``odquad_gym.tasks``) draws the reference and the randomization at reset; the *action
    mode* (``odquad_gym.envs.action_modes``) maps the action to the loop's input; the
    observation layout, reward and termination are in ``observation.py`` and ``reward.py``.

    **Timing.** Physics and controller at 1 kHz (plant timestep 1e-3 s); the policy acts
    at ``policy_rate_hz`` (must divide 1000; ``None``, the default, is the action mode's
    rate, ``odquad_gym.POLICY_RATE_HZ``: 50 Hz residual, 500 Hz full: a full-mode policy
    is the stabilizing controller; with the baseline before the rotor-lag lead, the analytic
    controller driven through the full-action interface completed 10 % of Hover episodes at
    50 Hz and 100 % of Hover and GraspTransport at 500 Hz; with the lead it completes 85 %
    of GraspTransport at 500 Hz, 100 % with ``rotor_lag_compensation`` off). ``env.unwrapped.dt`` is the policy period (0.02 s
    residual, 0.002 s full). The action is held for the ``1000 / policy_rate_hz`` control
    steps of the period; the baseline controller and the observer run at every one.
    The wind force is updated, and faults start, at the start of each policy period.
    Full actions have their own ids, ``ODQuad-<Task>-Full-v0`` (``action_mode="full"``,
    the time limit counted at 500 Hz).

    **Action** ``Box(-1, 1, (6,), float32)``, both modes:

    ======  ===================  ==========================================================
    index   actuator             residual (default)       /  full
    ======  ===================  ==========================================================
    0-3     rotor thrust 1-4     + a * s * 12 N              0 + (a + 1) / 2 * 12 N
    4-5     servo torque a, b    + a * s * 7 N m            -7 + (a + 1) / 2 * 14 N m
    ======  ===================  ==========================================================

    ``s`` = ``residual_scale`` (default 0.1). Residual: the correction is added to the
    baseline command, then saturated to [0, 12] N, [-7, 7] N m; an all-zero action is the
    baseline bit for bit. Full: the command replaces the baseline (which still computes and
    is observed). Finite values outside [-1, 1] are clipped; NaN/inf or a shape other than
    (6,) raise ``ValueError``.

    **Observation** ``Box(-10, 10, (44,), float32)``: measured quantities (never the true
    state), each block divided by its scale and clipped to +-``observation_clip``. Errors
    are desired minus measured; "platform frame" is R0^T of the measured attitude.
    ``env.unwrapped.layout.slices[name]`` gives each range.

    =====  ================  =====  =========  ==================================================
    index  name              size   scale      meaning
    =====  ================  =====  =========  ==================================================
    0-2    pos_error         3      0.2 m      R0^T (p_d - p), platform frame
    3-5    vel_error         3      0.5 m/s    R0^T (v_d - v), platform frame
    6-8    att_error         3      0.2 rad    wrap(phi_d - phi), roll/pitch/yaw
    9-11   rate_error        3      1 rad/s    phid_d - phid (Euler rates)
    12-13  roll_pitch        2      0.5 rad    measured roll, pitch
    14-15  joint_angles      2      25 deg     measured gimbal angles alpha, beta
    16-17  joint_rates       2      2 rad/s    measured (filtered) gimbal rates
    18-19  joint_reference   2      25 deg     baseline's filtered joint reference (at reset: the
                                               gimbal angles that point the thrust up)
    20-22  lookahead_pos     3      0.3 m      R0^T (p_d(t + lookahead) - p_d(t)), lookahead 0.5 s
    23-25  lookahead_att     3      0.2 rad    wrap(phi_d(t + lookahead) - phi_d(t))
    26-28  wrench_force      3      10 N       R0^T f_hat, observer's contact-force estimate
    29-31  wrench_moment     3      1 N m      R0^T mu_hat, observer's moment about the gripper
                                               (both the mean of the 1 kHz estimates over the
                                               policy period: about 0.2 N, 1 sigma, per force
                                               axis at the default noise, 1.1 N per sample)
    32-37  baseline_command  6      1          baseline command mapped to [-1, 1] over the
                                               actuator range (hover command at reset)
    38-43  previous_action   6      1          last clipped action (zeros at reset)
    =====  ================  =====  =========  ==================================================

    **Reward** (per policy step, TRUE state at its end; weights/scales are config keys;
    ``reward == sum(info["reward_terms"].values())`` exactly):

    ===========  ===================================================  ===========
    term         value                                                default max
    ===========  ===================================================  ===========
    position     w_pos * exp(-|p_d - p| / s_pos)                      1.0 (s 0.1 m)
    attitude     w_att * exp(-|wrap(phi_d - phi)| / s_att)            0.5 (s 5 deg)
    joint        w_joint * exp(-|delta_ref - delta| / s_joint)        0.25 (s 5 deg)
    effort       -w_effort * mean(((u - u_hover) / span)^2)           0 ... -0.05
    action_rate  -w_rate * mean((a_t - a_t-1)^2) / 4                  0 ... -0.05
    alive        alive_bonus                                          0.1
    termination  -termination_penalty on a terminating step           0
    ===========  ===================================================  ===========

    u is the applied command averaged over the period, u_hover = [hover thrust x4, 0, 0],
    span = [12 N x4, 7 N m x2].

    **Episode end.** ``terminated`` (``info["termination_reason"]``, "" otherwise), checked
    on the true state at the end of every policy step, first match: ``"plant_instability"``
    (MuJoCo warned: the warning ends the episode, it is never ignored; step() then
    refuses until reset), ``"non_finite_state"``, ``"crash"``
    (platform z < ``min_height`` 0.05 m), ``"collision"`` (a vehicle collision geom touches
    the ground or the table; ``terminate_on_collision``), ``"position_error"`` (|p_d - p| >
    ``max_position_error`` 1 m), ``"attitude_error"`` (|wrap(phi_d - phi)| >
    ``max_attitude_error_deg`` 45 deg). ``truncated`` only from the time limit: the
    registry's TimeLimit (``max_episode_steps`` = default duration x default policy rate:
    500, 1000, 2150 for the residual ids, 5000, 10000, 21500 for the Full ids) and, so that ``episode_duration`` / ``policy_rate_hz`` overrides take
    effect, the env itself after ``round(episode_duration * policy_rate_hz)`` steps
    (pass ``max_episode_steps=`` to ``gym.make`` when an override makes episodes longer:
    ``short_time_limit``). ``action_mode="full"`` on a residual id, whose limit would end the
    episode early (1 s of Hover's 10 s), is a ``ValueError`` naming the ``-Full-v0`` id, and a
    ``task`` other than the id's is a ``ValueError`` naming the task's id.
    A trajectory callable that returns a bad value (wrong shape, non-finite) raises
    ``ValueError`` at reset (probed over the episode) or at the step that meets it; the
    episode is then over (step() raises ``RuntimeError`` until reset).

    **Faults** (``odquad_gym.faults``; all off by default, each with a probability per
    episode and uniform parameter ranges, drawn at reset from ``self.np_random``, so they
    double as domain randomization): a rotor losing a fraction of its thrust from an onset
    time (``fault_rotor_*``), a stuck or weak gimbal servo (``fault_servo_*``), a gust of up
    to ``gust_force_max`` N (<= 20 N, 0.9 x the vehicle's weight; ``gust_*``; the default
    randomization already has a gust of up to 1 N in half the episodes) and, for the
    grasp task, a heavier-than-expected object up to the carried limit, 1.25 kg
    (``fault_object_*``; ``python -m odquad_gym.scenarios.payload`` measures it); motion-capture dropout and position outliers per 1 kHz sample
    (``sensor_noise: {dropout_probability, outlier_probability, outlier_magnitude}``,
    ``odquad_gym.sensors``). A fault is either survived or ends the episode through one of
    the reasons above.

    **info** (every step, SI units, TRUE values unless named): ``pos_error`` (3,) m and
    ``att_error`` (3,) rad (desired - true, world frame / wrapped RPY), ``joint_error``
    (2,) rad, ``wrench_true`` (6,) (weld force, moment about the gripper, world; zeros when
    nothing is grasped), ``wrench_estimate`` (6,) (observer, same convention),
    ``baseline_action`` (6,) and ``applied_action`` (6,) (last command of the period, N and
    N m), ``baseline_saturation`` (6,) (share of the period's control steps in which the
    baseline's demand for each rotor / servo was beyond its limit, before the allocation's
    priority and the clip), ``time`` s, ``reward_terms`` dict, ``termination_reason`` str, ``grasped`` bool,
    ``faults`` dict of the active faults, name -> parameters (``{}`` without any), e.g.
    ``{"rotor": {"rotor": 2, "loss": 0.3, "start": 4.0}, "gust": {"force": 3.1, "start": ...,
    "end": ...}, "servo": {"joint": "beta", "stuck": True, "angle": 0.05, "start": ...},
    "heavy_object": {"mass": 1.8}}``, ``mismatch`` dict of the episode's plant (see below).

    **Arguments.** ``task``: "hover" | "track" | "grasp_transport" (set by the registry;
    ``env_id``, also set by the registry, is the id made, whose task and time limit the
    ``task`` and ``action_mode`` must fit; None when the env is made directly);
    ``action_mode``: "residual" | "full"; ``trajectory``: None (the task draws one) or any
    callable ``t -> (p_d, v_d, a_d, phi_d, phid_d, phidd_d)`` of (3,) arrays, validated at
    reset and at every use (``ValueError``, see above); ``render_mode``: None |
    "rgb_array" (``render()`` returns a (render_height, render_width, 3) uint8 image from
    camera ``render_camera``) | "human" (mujoco passive viewer); ``**overrides``: any
    top-level key of ``configs/env/<task>.yaml`` (an unknown key, a value of the wrong type
    or out of range -> ``ValueError`` naming the key and what it allows; the same for the
    YAML files).

    **Model mismatch** (``model_mismatch``, off by default; ``odquad_gym.mismatch``,
    ``docs/mismatch.md``): per episode the plant's masses, inertias and CoM, each rotor's
    thrust gain, drag ratio and time constant, each servo's gain, the motion capture's
    latency and a linear drag differ from the nominal vehicle, which the controller and
    observer keep; ``info["mismatch"]`` gives the episode's values (``{}`` when off).

    **Vector env.** ``gym.make_vec(id, num_envs=N)`` gives ``odquad_gym.vector.ODQuadVectorEnv``:
    N of these envs stepped by one compiled call, env e equal to this env with seed s + e.

    **Randomization** at reset, from ``self.np_random`` only (``reset(seed=s)`` reproduces
    an episode, on a fresh or a used env): the task's reference (hover pose; sum-of-sines
    parameters; object position, mass 0.2-1 kg and CoM offset), the initial pose offset,
    the joint friction, the steady wind and the gust, the sensor-noise level
    (``sensor_noise_scale_range``, off by default) and stream, and the faults. See ``odquad_gym.tasks`` and ``configs/env/*.yaml``.

    **Version history.**

    * v0: first release (44-value observation, 7 reward terms, residual and full action
      modes, hover / track / grasp-transport tasks, optional faults). Later additions that
      leave every v0 episode unchanged: ``model_mismatch`` and ``sensor_noise.pose_latency``
      (off by default), ``info["mismatch"]``, the vector entry point. One change: the
      full mode's default policy rate is 500 Hz (was 50 Hz, at which the analytic
      controller itself loses 90 % of Hover episodes through the interface;
      ``policy_rate_hz=50`` restores it), with the ``-Full-v0`` ids. A run folder of a
      full-mode policy trained at 50 Hz is refused at another rate ("trained at 50 Hz,
      evaluated at 500 Hz").
    """

    metadata: ClassVar[dict] = {"render_modes": ["human", "rgb_array"], "render_fps": 50}

    def __init__(
        self,
        task: str = "hover",
        action_mode: str = "residual",
        trajectory=None,
        render_mode: str | None = None,
        env_id: str | None = None,
        **overrides: Any,
    ) -> None:
        if task not in TASKS:
            raise ValueError(f"task: {task!r} is not one of {sorted(TASKS)}")
        check_task_of_id(env_id, task, action_mode)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode: {render_mode!r} is not one of {self.metadata['render_modes']} or None")
        if trajectory is not None and not callable(trajectory):
            raise ValueError(f"trajectory: expected None or a callable t -> 6 arrays, got {trajectory!r}")
        if render_mode is not None:
            RENDERERS[render_mode].check_available()
        self.task = TASKS[task]()
        self.task_name = task
        self.config = load_env_config(task, self.task.schema, overrides, where=f"ODQuad {task!r}")
        self.task.check_config(self.config)
        self.user_trajectory = trajectory
        self.render_mode = render_mode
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
        self.action_mode = make_action_mode(action_mode, self.config, lower, upper)
        self.layout = default_layout(self.params, self.config["observation_clip"])
        clip = self.layout.clip
        self.observation_space = spaces.Box(-clip, clip, (self.layout.size,), np.float32)
        self.action_space = action_space()
        self.step_constants = step_kernel.step_constants(self.config, self.params, self.layout, lower, upper)
        # None: the action mode's default; the resolved rate is what the config records
        self.config["policy_rate_hz"] = self.config["policy_rate_hz"] or POLICY_RATE_HZ[action_mode]
        self.policy_rate_hz = self.config["policy_rate_hz"]
        self.control_steps_per_action = CONTROL_RATE_HZ // self.policy_rate_hz
        self.episode_duration = self.task.duration(self.config)
        self.max_episode_steps = max(1, round(self.episode_duration * self.policy_rate_hz))
        check_mode_of_id(env_id, action_mode, self.max_episode_steps, self.policy_rate_hz)
        self.metadata = {**type(self).metadata, "render_fps": self.policy_rate_hz}
        self._hover_command = self.params.hover_command
        # what the observation and info hold between steps (step_kernel.HELD); a vector env
        # points it at its row of the batch
        self.held = np.zeros(HELD.size)
        self._vehicle_geoms = vehicle_collision_geoms(self.plant)
        self._renderer = None
        self.episode = None  # EpisodeSetup of the current episode, after reset()
        self._mismatch_info: dict = {}
        self._faults: FaultInjector | None = None
        self._gust_on = False
        self._failed = ""

    @property
    def failure(self) -> str:
        """Why the episode cannot continue ("" while it can): a plant instability or a bad trajectory output."""
        return self._failed

    def mark_failed(self, why: str) -> None:
        """End the episode for ``why`` (step() then refuses until reset)."""
        self._failed = why

    @property
    def dt(self) -> float:
        """Policy period, s."""
        return 1.0 / self.policy_rate_hz

    # --------------------------------------------------------------- gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Draw a new episode from ``self.np_random`` (seeded by ``seed``, :data:`SEED`); ``options`` is unused."""
        super().reset(seed=SEED("seed", seed))
        self.episode = None  # a reset that raises (bad user trajectory) leaves no episode to step
        setup = self.task.sample_episode(self.np_random, self.config, self.params, self.scene, self.user_trajectory)
        loop = self.loop
        loop.trajectory = setup.trajectory
        loop.grasp_rule = setup.grasp_rule
        loop.seed_sensor(setup.sensor_seed)
        low, high = self.config["sensor_noise_scale_range"]
        scale = 1.0 if low == high == 1.0 else float(self.np_random.uniform(low, high))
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
        self._steps = 0
        self._lookahead = ReferenceSampler(setup.trajectory, self.plant.timestep, self.config["lookahead"])
        held = self.held
        held[:] = 0.0
        # the gimbal angles that point the thrust up at the initial attitude, which is
        # where the controller's joint-reference filter starts at the first step
        HELD.view(held, "JOINT_REFERENCE")[:] = setup.initial_q[6:8]
        HELD.view(held, "BASELINE")[:] = self._hover_command
        HELD.view(held, "APPLIED")[:] = self._hover_command
        HELD.view(held, "WRENCH")[:] = loop.wrench_estimate
        reference, ahead = self.references()
        observation = np.empty(self.layout.size, dtype=np.float32)
        step_kernel.write_observation(
            loop.state, held, reference, ahead, self.step_constants, np.empty(self.layout.size), observation
        )
        errors = np.zeros(step_kernel.ERRORS.size)
        step_kernel.true_errors(self.plant.data.qpos, self.plant.data.qvel, held, reference, errors)
        return observation, self._info(errors, dict.fromkeys(REWARD_TERMS, 0.0), "")

    def references(self) -> tuple[np.ndarray, np.ndarray]:
        """The reference row at the loop's time and at the look-ahead (the trajectory-output order)."""
        time = self.loop.time
        return self.loop.reference_row(), self._lookahead.row(time)

    def step(self, action):
        if self.episode is None:
            raise RuntimeError("ODQuadEnv: call reset() before step()")
        if self._failed:
            raise RuntimeError(f"ODQuadEnv: the episode cannot continue ({self._failed}); call reset()")
        action = validate_action(action)
        mode, policy_input = self.begin_period(action)
        loop = self.loop
        failed = False
        try:
            try:
                period = loop.run_input(self.control_steps_per_action, mode, policy_input)
            except PlantInstabilityError as error:
                failed = True
                self._failed = f"plant instability: {error}"
                period = loop.last_period
            reference, ahead = self.references()
        except BaseException as error:
            # A trajectory callable returned a bad value (ValueError) or raised anything
            # else (its own bug, KeyboardInterrupt) during the period or the look-ahead:
            # time has advanced but the step is not counted, so the episode stops here,
            # consistently (step() refuses until reset). The error propagates unchanged in
            # kind; a ValueError gets the time and the hint.
            self._failed = f"bad trajectory output ({type(error).__name__}: {error})"
            if isinstance(error, ValueError):
                raise ValueError(f"ODQuadEnv.step at t={loop.time:.3f} s: {error}; call reset()") from error
            raise
        one = np.ones(1, dtype=bool)
        observation = np.empty((1, self.layout.size), dtype=np.float32)
        terms = np.empty((1, len(REWARD_TERMS)))
        errors = np.empty((1, step_kernel.ERRORS.size))
        codes = np.zeros(1, dtype=np.int64)
        data = self.plant.data
        step_kernel.finish_steps(
            data.qpos[None], data.qvel[None], loop.state[None], self.held[None], np.array([period.steps]),
            np.array([failed]), one, reference[None], ahead[None], action[None],
            np.array([self.vehicle_in_contact()]), self.step_constants, observation, terms, errors, codes,
        )  # fmt: skip
        reason = TERMINATION_REASONS[codes[0] - 1] if codes[0] else ""
        terminated = bool(reason)
        reward_terms = dict(zip(REWARD_TERMS, terms[0].tolist()))
        reward = float(sum(reward_terms.values()))
        self._steps += 1
        truncated = not terminated and self._steps >= self.max_episode_steps
        info = self._info(errors[0], reward_terms, reason)
        if self.render_mode == "human":
            self.render()
        return observation[0], reward, terminated, truncated, info

    def begin_period(self, action: np.ndarray) -> tuple[int, np.ndarray]:
        """The plant-side changes of this policy period (faults, wind), made in the MuJoCo model/data
        before the loop runs; returns the loop's (mode, input) for the validated ``action``."""
        time = self.loop.time
        if self._faults.pending:
            self._faults.update(time)
        gust_on = self.episode.wind.gust_active(time)
        if gust_on != self._gust_on or not self._wind_applied:
            # the force only changes when the gust starts or ends (reset clears it in MjData)
            self.plant.set_platform_disturbance(self.episode.wind.force(time))
            self._wind_applied = True
        self._gust_on = gust_on
        return self.action_mode.loop_input(action)

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("ODQuadEnv.render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        if self._renderer is None:
            c = self.config
            self._renderer = RENDERERS[self.render_mode](
                self.plant.model, self.plant.data, c["render_width"], c["render_height"], c["render_camera"]
            )
        return self._renderer.render()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # ------------------------------------------------------------- pickling
    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_renderer"] = None  # GL contexts and viewers do not pickle; recreated on render()
        return state

    # -------------------------------------------------------------- helpers
    def vehicle_in_contact(self) -> bool:
        """Whether a vehicle collision geom touches anything now (the ``"collision"`` check)."""
        data = self.plant.data
        return bool(data.ncon and self._vehicle_geoms[data.contact.geom[: data.ncon]].any())

    def active_faults(self) -> dict:
        """``info["faults"]``: the faults acting in the period that just ran, name -> parameters."""
        faults = self._faults.info()
        if self._gust_on:  # the gust acted during the period that just ran
            wind = self.episode.wind
            faults["gust"] = {"force": float(np.linalg.norm(wind.gust)), "start": wind.gust_start, "end": wind.gust_end}
        return faults

    def mismatch_info(self) -> dict:
        """``info["mismatch"]``: the episode's plant (a fresh copy, so that no two infos share it), ``{}`` when off."""
        return copy.deepcopy(self._mismatch_info) if self._mismatch_info else {}

    def _info(self, errors: np.ndarray, terms: dict, reason: str) -> dict:
        """The step's info from the true errors (``step_kernel.ERRORS`` row) and the held values."""
        held = self.held
        return {
            "pos_error": step_kernel.ERRORS.view(errors, "POSITION").copy(),
            "att_error": step_kernel.ERRORS.view(errors, "ATTITUDE").copy(),
            "joint_error": step_kernel.ERRORS.view(errors, "JOINT").copy(),
            "wrench_true": self.plant.contact_wrench(),
            "wrench_estimate": self.loop.wrench_estimate,
            "baseline_action": held[H.BASELINE : H.BASELINE + 6].copy(),
            "applied_action": held[H.APPLIED : H.APPLIED + 6].copy(),
            "baseline_saturation": held[H.SATURATION : H.SATURATION + 6].copy(),
            "time": float(self.loop.time),
            "reward_terms": terms,
            "termination_reason": reason,
            "grasped": self.plant.grasped,
            "faults": self.active_faults(),
            "mismatch": self.mismatch_info(),
        }
