"""The ODQuad Gymnasium environment: plant + baseline controller + observer + sensors + task + action mode.

A thin ``gymnasium.Env`` over a :class:`~odquad_gym.envs.core.ODQuadCore` of one world:
the core resets and steps it and builds its info (row 0 of the batched info), as it does
for the N worlds of :class:`~odquad_gym.vector.ODQuadVectorEnv`.
"""

from __future__ import annotations

# MUJOCO_GL: ``odquad_gym/__init__.py`` (which always runs before this module) sets
# MUJOCO_GL=egl on a headless Linux machine unless the user set it; MuJoCo reads the
# variable once, at its first import, which any odquad_gym submodule may trigger.
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from odquad_gym.config import integer, optional
from odquad_gym.envs.action_modes import action_space, validate_action
from odquad_gym.envs.core import ODQuadCore, row_info
from odquad_gym.envs.rendering import RENDERERS

# ``reset(seed=...)``: None or a non-negative integer (a numpy integer too), never a bool,
# a float or a string (Gymnasium's seeding takes True as 1 and refuses numpy integers)
SEED = optional(integer(0))
_ONE = np.ones(1, dtype=bool)  # the core's active mask of the one world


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
    The env is one world of ``odquad_gym.envs.core.ODQuadCore``, which the vector env
    shares; ``env.unwrapped.model`` and ``env.unwrapped.data`` are its MuJoCo model and data.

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
    4-5     servo torque a, b    + a * s_servo * 7 N m      -7 + (a + 1) / 2 * 14 N m
    ======  ===================  ==========================================================

    ``s`` = ``residual_scale`` (default 0.1), ``s_servo`` = ``residual_servo_scale`` (default
    null: ``s``); ``a`` is low-passed first when ``residual_filter_time_constant`` > 0 (one
    first-order step per policy period, 0 at reset; default 0: off), then gated by ``residual_deadband`` d
    (each entry ``sign(a) max(|a| - d, 0) / (1 - d)``, default 0: off). The run-time shield hands the period to
    the controller alone (the baseline bit for bit) while the *measured* attitude-error norm of the observation the
    policy acted on exceeds ``residual_shield_attitude_deg`` or its position-error norm ``residual_shield_position``
    (0: that test off, the default), and for ``residual_shield_hold`` s after (default 1 s); ``info["shielded"]``
    says when. Residual: the correction is added to the
    baseline command, then saturated to [0, 12] N, [-7, 7] N m; an all-zero action is the
    baseline bit for bit. Full: the command replaces the baseline (which still computes and
    is observed). Finite values outside [-1, 1] are clipped; NaN/inf or a shape other than
    (6,) raise ``ValueError``.

    **Observation** ``Box(-10, 10, (44,), float32)``: measured quantities (never the true
    state), each block divided by its scale and clipped to +-``observation_clip``. Errors
    are desired minus measured; "platform frame" is R0^T of the measured attitude.
    ``env.unwrapped.layout.slices[name]`` gives each range. With ``observation_history`` k > 1
    (default 1) the observation is the last k of these, newest first (``Box(-10, 10, (44 k,))``;
    at reset the first one fills all k), for policies that identify an episode's plant from how it
    answers the commands (docs/results.md: at 1M steps, k = 4 made the mismatch residual worse).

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
    action_size  -w_size * mean(a_t^2), the action's (residual's) size  0 (w_size 0)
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
    ``shielded`` bool (the residual shield gave the period to the controller; False in full mode),
    ``faults`` dict of the active faults, name -> parameters (``{}`` without any), e.g.
    ``{"rotor": {"rotor": 2, "loss": 0.3, "start": 4.0}, "gust": {"force": 3.1, "start": ...,
    "end": ...}, "servo": {"joint": "beta", "stuck": True, "angle": 0.05, "start": ...},
    "heavy_object": {"mass": 1.2}}``, ``mismatch`` dict of the episode's plant (see below).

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
    a core of N such worlds stepped by one compiled call, env e equal to this env with seed
    s + e (its ``models`` and ``datas`` are the worlds' MuJoCo models and data).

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
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode: {render_mode!r} is not one of {self.metadata['render_modes']} or None")
        if render_mode is not None:
            RENDERERS[render_mode].check_available()
        self.core = ODQuadCore(1, task, action_mode, trajectory, env_id, name="ODQuadEnv", masks=False, **overrides)
        self.render_mode = render_mode
        self.world = world = self.core.worlds[0]
        # the world's parts and configuration, as env.unwrapped.<name>
        self.task, self.task_name, self.config = world.task, world.task_name, world.config
        self.params, self.scene, self.loop, self.plant = world.params, world.scene, world.loop, world.plant
        self.user_trajectory, self.action_mode, self.layout = world.user_trajectory, world.action_mode, world.layout
        self.step_constants, self.policy_rate_hz = world.step_constants, world.policy_rate_hz
        self.control_steps_per_action = world.control_steps_per_action
        self.episode_duration, self.max_episode_steps = world.episode_duration, world.max_episode_steps
        clip = self.layout.clip
        self.observation_space = spaces.Box(-clip, clip, (self.core.observations.shape[1],), np.float32)
        self.action_space = action_space()
        self.metadata = {**type(self).metadata, "render_fps": self.policy_rate_hz}
        self._renderer = None

    @property
    def dt(self) -> float:
        """Policy period, s."""
        return self.world.dt

    @property
    def model(self):
        """The ``mujoco.MjModel`` of the plant (as in Gymnasium's MuJoCo envs)."""
        return self.world.model

    @property
    def data(self):
        """The ``mujoco.MjData`` of the plant (as in Gymnasium's MuJoCo envs)."""
        return self.world.data

    @property
    def episode(self):
        """The current episode's ``EpisodeSetup`` (None before a reset, or after one that raised)."""
        return self.world.episode

    # --------------------------------------------------------------- gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Draw a new episode from ``self.np_random`` (seeded by ``seed``, :data:`SEED`); ``options`` is unused."""
        super().reset(seed=SEED("seed", seed))
        infos = self.core.reset([0], [self.np_random])
        return self.core.observations[0].copy(), row_info(infos, 0)

    def step(self, action):
        world = self.world
        if world.episode is None:
            raise RuntimeError("ODQuadEnv: call reset() before step()")
        if world.failure:
            raise RuntimeError(f"ODQuadEnv: the episode cannot continue ({world.failure}); call reset()")
        result = self.core.step(validate_action(action)[None], _ONE)
        info = row_info(result.infos, 0)
        if self.render_mode == "human":
            self.render()
        return (result.observations[0].copy(), float(result.rewards[0]), bool(result.terminated[0]),
                bool(result.truncated[0]), info)

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("ODQuadEnv.render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        if self._renderer is None:
            c = self.config
            self._renderer = RENDERERS[self.render_mode](
                self.model, self.data, c["render_width"], c["render_height"], c["render_camera"]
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
