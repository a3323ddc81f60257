"""How a policy action in [-1, 1]^6 becomes the actuator command of one control period.

Both modes share one interface and one action space, ``Box(-1, 1, (6,), float32)``,
ordered ``[sigma_1, sigma_2, sigma_3, sigma_4, tau_alpha, tau_beta]`` (rotor thrusts,
gimbal servo torques; docs/model.md §4). The actuator range is ``[0, max_thrust]`` N per rotor
and ``[-max_joint_torque, max_joint_torque]`` N m per servo.

* :class:`ResidualActionMode` (``"residual"``): the baseline two-loop controller runs
  and the action adds ``action * scale * span`` to its command, ``span`` =
  ``[max_thrust] * 4 + [max_joint_torque] * 2``, ``scale`` = ``residual_scale`` for the rotors and
  ``residual_servo_scale`` (``residual_scale`` if null) for the servos, after an optional
  low-pass (``residual_filter_time_constant``) and an optional dead band (``residual_deadband``);
  the sum is saturated. An all-zero action (or one inside the dead band) runs the loop in its
  baseline mode: exactly the baseline, bit for bit. An optional run-time shield
  (``residual_shield_attitude_deg``, ``residual_shield_position``, ``residual_shield_hold``) hands
  the whole authority back to the controller while the *measured* error is large.
* :class:`FullActionMode` (``"full"``): the action is the command itself,
  ``lower + (action + 1) / 2 * (upper - lower)``. The baseline still computes (its
  output is observed, not applied) and the observer keeps running on what is applied.

:data:`ACTION_MODES` maps the ``action_mode`` argument to a factory.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from gymnasium import spaces

from odquad_gym.config import quote
from odquad_gym.envs.observation import V0_BLOCKS
from odquad_gym.fast.loop_kernels import MODE_BASELINE, MODE_COMMAND, MODE_CORRECTION

ACTION_SIZE = 6
ROTORS, SERVOS = 4, 2  # the action's first 4 entries are rotor thrusts, the last 2 servo torques
ACTION_NAMES = ("thrust_1", "thrust_2", "thrust_3", "thrust_4", "torque_alpha", "torque_beta")


def _block(name: str) -> tuple[slice, float]:
    """Index range and scale of the v0 observation block ``name`` (the newest frame of a stacked observation)."""
    start = 0
    for block, size, scale, *_ in V0_BLOCKS:
        if block == name:
            return slice(start, start + size), float(scale)
        start += size
    raise KeyError(name)


# what the shield reads: the measured errors of the observation the policy acted on
ATTITUDE_ERROR, POSITION_ERROR = _block("att_error"), _block("pos_error")


def action_space() -> spaces.Box:
    return spaces.Box(-1.0, 1.0, (ACTION_SIZE,), np.float32)


def validate_action(action: Any, batch: int | None = None) -> np.ndarray:
    """A float64 (6,) copy clipped to [-1, 1], or (batch, 6) for a vector env's actions;
    ValueError on a wrong shape or a non-real or non-finite value.

    Finite values outside [-1, 1] are clipped silently (SB3 policies with unsquashed
    Gaussians produce them all the time).
    """
    key, shape = ("action", (ACTION_SIZE,)) if batch is None else ("actions", (batch, ACTION_SIZE))
    count = f"{ACTION_SIZE}" if batch is None else f"{batch} x {ACTION_SIZE}"
    try:
        raw = np.asarray(action)
    except (TypeError, ValueError):
        raise ValueError(f"{key}: expected {count} numbers, got {quote(action)}") from None
    # the one type rule of the configs (odquad_gym.config.as_array): real numbers only, so
    # that a complex action loses no imaginary part and True/"0.5" are not read as numbers
    if raw.dtype.kind not in "iuf":
        raise ValueError(f"{key}: expected {count} numbers (real), got {quote(action)} (dtype {raw.dtype})")
    array = raw.astype(np.float64)  # a copy: the caller's action is never modified
    if array.shape != shape:
        shown = f": {array.tolist()}" if array.size <= ACTION_SIZE else ""
        raise ValueError(f"{key}: expected shape {shape}, got shape {array.shape}{shown}")
    finite = np.isfinite(array)
    if not finite.all():
        where = array.tolist() if batch is None else f"env(s) {np.flatnonzero(~finite.all(axis=1))[:8].tolist()}"
        raise ValueError(f"{key}: values must be finite, got {where}")
    return np.clip(array, -1.0, 1.0)


class BatchedActionMode:
    """What both modes share: ``loop_inputs(actions, rows)`` maps N worlds' actions; ``loop_input`` is its
    view for one action (6,), as world 0 (a single env's mode)."""

    def loop_inputs(self, actions: np.ndarray, rows: np.ndarray,
                    observations: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def loop_input(self, action: np.ndarray, observation: np.ndarray | None = None) -> tuple[int, np.ndarray]:
        """:meth:`loop_inputs` of world 0 alone, for one action (6,) (and the observation it acted on)."""
        modes, inputs = self.loop_inputs(np.asarray(action, dtype=float)[None], np.zeros(1, dtype=np.int64),
                                         None if observation is None else np.asarray(observation)[None])
        return int(modes[0]), inputs[0]


class ResidualActionMode(BatchedActionMode):
    """Correction on top of the baseline: ``action * scale * span``, saturated with it; ``servo_scale``
    (None: ``scale``) scales the two servo torques.

    ``filter_time_constant`` > 0 low-passes the action first, one first-order step per policy
    period (``policy_period`` s): ``r += (1 - exp(-period / tau)) * (action - r)``, ``r`` = 0 at reset.
    A residual that corrects a constant model error passes, its step-to-step jitter (driven by the
    observation noise) is damped; docs/results.md measures what that does to the residual's harm
    on a plant with nothing to correct.

    ``deadband`` d in [0, 1) gates the (filtered) action entry by entry, ``sign(a) max(|a| - d, 0) / (1 - d)``:
    a policy output within +-d is exactly the baseline, beyond it the residual grows continuously from 0
    and still reaches the whole range at |a| = 1. A policy that acts on noisy observations moves its
    output with the noise; inside the band that motion reaches no actuator, so on a plant with nothing
    to correct a policy that keeps its output small flies the controller itself (docs/results.md).

    The shield (``shield_attitude`` rad, ``shield_position`` m; 0: that test off) is a run-time layer that
    a trained policy does not need to know: when the measured attitude-error or position-error norm of
    the observation the policy acted on exceeds its threshold, the world flies the controller alone (the
    baseline mode, bit for bit) for ``shield_hold`` s (whole policy periods) after the last such observation. A residual that
    is wrong for the plant at hand can then push the vehicle only as far as the threshold before the
    controller, which flies that plant, takes over; inside the thresholds the residual acts as trained.
    ``shielded`` (N,) tells which worlds flew the controller in the latest period.

    Batch-first: one mode maps the actions of ``num_worlds`` worlds, each with its own filter and shield state."""

    name = "residual"

    def __init__(self, scale: float, lower: np.ndarray, upper: np.ndarray, servo_scale: float | None = None,
                 filter_time_constant: float = 0.0, policy_period: float = 1.0, num_worlds: int = 1,
                 deadband: float = 0.0, shield_attitude: float = 0.0, shield_position: float = 0.0,
                 shield_hold: float = 0.0) -> None:
        self.scale = float(scale)
        self.deadband = float(deadband)
        self.servo_scale = self.scale if servo_scale is None else float(servo_scale)
        span = np.maximum(np.abs(lower), np.abs(upper))  # max_thrust (x4), max_joint_torque (x2)
        self.gain = np.array([self.scale] * ROTORS + [self.servo_scale] * SERVOS) * span
        # the filter's step per policy period; 1: no filter, the action itself
        self.filter_step = 1.0 if filter_time_constant == 0.0 else 1.0 - np.exp(-policy_period / filter_time_constant)
        self.filtered = np.zeros((num_worlds, ACTION_SIZE))
        self.shield_attitude, self.shield_position = float(shield_attitude), float(shield_position)
        # the hold in whole policy periods (rounded), so that it does not drift with floating-point sums
        self.shield_hold_periods = round(float(shield_hold) / float(policy_period))
        self.shield_left = np.zeros(num_worlds, dtype=np.int64)  # policy periods of controller authority left
        self.shielded = np.zeros(num_worlds, dtype=bool)

    @property
    def shield_enabled(self) -> bool:
        return self.shield_attitude > 0.0 or self.shield_position > 0.0

    def reset(self, rows=slice(None)) -> None:
        """A new episode in the worlds ``rows`` (default: all): their filters restart from 0, their shields open."""
        self.filtered[rows] = 0.0
        self.shield_left[rows] = 0
        self.shielded[rows] = False

    def _update_shield(self, rows: np.ndarray, observations: np.ndarray) -> np.ndarray:
        """(len(rows),) bool: the worlds ``rows`` that fly the controller alone in this period."""
        def error_norm(block: tuple[slice, float]) -> np.ndarray:
            window, scale = block
            return np.linalg.norm(observations[rows, window].astype(np.float64) * scale, axis=1)

        tripped = np.zeros(len(rows), dtype=bool)
        if self.shield_attitude > 0.0:
            tripped |= error_norm(ATTITUDE_ERROR) > self.shield_attitude
        if self.shield_position > 0.0:
            tripped |= error_norm(POSITION_ERROR) > self.shield_position
        # the hold counts from the last tripping observation: that period and the next shield_hold_periods
        held = ~tripped & (self.shield_left[rows] > 0)
        self.shield_left[rows] = np.where(tripped, self.shield_hold_periods, self.shield_left[rows] - held)
        return tripped | held

    def loop_inputs(self, actions: np.ndarray, rows: np.ndarray,
                    observations: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The loops' (modes (N,), inputs (N, 6)) for the whole policy period of the worlds ``rows``
        (``FastClosedLoop.run_input`` of each), from their validated ``actions`` (N, 6) and, for the
        shield, the (N, ...) observations they acted on; the other worlds get the baseline mode and zeros."""
        modes = np.full(len(actions), MODE_BASELINE, dtype=np.int64)
        inputs = np.zeros((len(actions), ACTION_SIZE))
        action = actions[rows]
        if self.filter_step < 1.0:
            self.filtered[rows] += self.filter_step * (action - self.filtered[rows])
            action = self.filtered[rows]
        if self.deadband > 0.0:
            action = np.sign(action) * np.maximum(np.abs(action) - self.deadband, 0.0) / (1.0 - self.deadband)
        correcting = action.any(axis=1)  # an all-zero action is the baseline mode, bit for bit
        if self.shield_enabled and observations is not None:
            self.shielded[rows] = shielded = self._update_shield(rows, observations)
            correcting &= ~shielded
        modes[rows[correcting]] = MODE_CORRECTION
        inputs[rows[correcting]] = self.gain * action[correcting]
        return modes, inputs


class FullActionMode(BatchedActionMode):
    """The action spans the actuator range affinely; the baseline is not applied."""

    name = "full"

    def __init__(self, lower: np.ndarray, upper: np.ndarray, num_worlds: int = 1) -> None:
        self.lower = np.array(lower, dtype=float)
        self.width = np.array(upper, dtype=float) - self.lower
        self.shielded = np.zeros(num_worlds, dtype=bool)  # no shield in full mode

    def reset(self, rows=slice(None)) -> None:
        """Nothing to reset: the command is the action's alone."""

    def loop_inputs(self, actions: np.ndarray, rows: np.ndarray,
                    observations: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """As :meth:`ResidualActionMode.loop_inputs`: the command mode with the actions mapped (no shield)."""
        modes = np.full(len(actions), MODE_BASELINE, dtype=np.int64)
        inputs = np.zeros((len(actions), ACTION_SIZE))
        modes[rows] = MODE_COMMAND
        inputs[rows] = self.lower + 0.5 * (actions[rows] + 1.0) * self.width
        return modes, inputs


ActionModeFactory = Callable[[dict[str, Any], np.ndarray, np.ndarray, int], Any]

ACTION_MODES: dict[str, ActionModeFactory] = {
    "residual": lambda config, lower, upper, num_worlds: ResidualActionMode(
        config["residual_scale"], lower, upper, config["residual_servo_scale"],
        config["residual_filter_time_constant"], 1.0 / config["policy_rate_hz"], num_worlds,
        config["residual_deadband"], np.radians(config["residual_shield_attitude_deg"]),
        config["residual_shield_position"], config["residual_shield_hold"]),
    "full": lambda config, lower, upper, num_worlds: FullActionMode(lower, upper, num_worlds),
}


def make_action_mode(name: Any, config: dict[str, Any], lower: np.ndarray, upper: np.ndarray, num_worlds: int = 1):
    """The action mode ``name`` of ``num_worlds`` worlds (ValueError naming ``action_mode`` if unknown)."""
    return ACTION_MODES[check_action_mode(name)](config, lower, upper, num_worlds)


def check_action_mode(name: Any) -> str:
    """``name`` if it names an action mode, else a ValueError naming ``action_mode``."""
    if not isinstance(name, str) or name not in ACTION_MODES:
        raise ValueError(f"action_mode: {name!r} is not one of {sorted(ACTION_MODES)}")
    return name
