"""The end of a policy step, compiled and batched: observation, reward terms, true errors, termination.

One call of :func:`finish_steps` does, for N envs at once, what the docstrings of
``observation.py`` and ``reward.py`` specify: it is the one definition of each policy-rate
quantity. The single env calls it with N = 1, the vector env (:mod:`odquad_gym.vector`) with
all its envs; ``tests/test_vector.py`` holds it equal to a readable oracle that lives in the tests.

Each env keeps, between steps, the values its observation and info hold (the last
period's baseline and applied command, the observer's mean estimate, the saturation
shares, the previous action, the joint reference) in one float64 vector laid out by
:data:`HELD`; the vector env stacks them as it stacks the loops' buffers.
"""

from __future__ import annotations

from math import exp, isfinite, isnan, sqrt

import numpy as np

from odquad_gym.control.loop_layout import R, S, true_attitude, wrap
from odquad_gym.envs.observation import V0_BLOCKS, V0_SIZE
from odquad_gym.envs.reward import REWARD_TERMS, TERMINATION_REASONS
from odquad_gym.jit import kernel
from odquad_gym.layout import Field, Layout
from odquad_gym.model_kernel import platform_rotation
from odquad_gym.params import ODQuadParams

HELD = Layout("held", [
    Field("BASELINE", 6, "controller command at the end of the last period, N / N m"),
    Field("APPLIED", 6, "applied command at the end of the last period"),
    Field("WRENCH", 6, "observer estimate, mean over the last period"),
    Field("SATURATION", 6, "share of the last period's steps with each actuator's demand beyond its limits"),
    Field("PREVIOUS_ACTION", 6, "last clipped action"),
    Field("JOINT_REFERENCE", 2, "controller's filtered joint reference"),
])
H = HELD.at

# the env's configuration the kernel reads; filled by step_constants()
STEP_CONSTANTS = Layout("step constants", [
    Field("OBSERVATION_SCALE", V0_SIZE, "each observation value's scale"),
    Field("OBSERVATION_CLIP"),
    Field("POSITION_WEIGHT"), Field("POSITION_SCALE", doc="m"),
    Field("ATTITUDE_WEIGHT"), Field("ATTITUDE_SCALE", doc="rad"),
    Field("JOINT_WEIGHT"), Field("JOINT_SCALE", doc="rad"),
    Field("EFFORT_WEIGHT"), Field("RATE_WEIGHT"), Field("SIZE_WEIGHT"), Field("ALIVE_BONUS"),
    Field("TERMINATION_PENALTY"),
    Field("HOVER", 6, "hover command"), Field("SPAN", 6, "largest magnitude of each actuator"),
    Field("COMMAND_LOW", 6), Field("COMMAND_WIDTH", 6),
    Field("MIN_HEIGHT", doc="m"), Field("TERMINATE_ON_COLLISION"),
    Field("MAX_POSITION_ERROR", doc="m"), Field("MAX_ATTITUDE_ERROR", doc="rad"),
])
C = STEP_CONSTANTS.at

# observation block offsets of the v0 layout (the kernel writes the blocks by name)
O = Layout("observation", [Field(name.upper(), size) for name, size, *_ in V0_BLOCKS]).at

# reward term offsets, in REWARD_TERMS order (the kernel writes the terms by name)
T = Layout("reward terms", [Field(name.upper()) for name in REWARD_TERMS]).at

# errors row: position (3), attitude (3), joint (2), height, finite
ERRORS = Layout("errors", [Field("POSITION", 3), Field("ATTITUDE", 3), Field("JOINT", 2), Field("HEIGHT"),
                           Field("FINITE")])
E = ERRORS.at
# termination codes: 0 none, else 1 + the reason's index in TERMINATION_REASONS (the kernel names them)
CODE = Layout("termination codes", [Field("NONE"), *(Field(reason.upper()) for reason in TERMINATION_REASONS)]).at


def step_constants(config: dict, params: ODQuadParams, layout, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """The :data:`STEP_CONSTANTS` vector of one env's configuration."""
    k = np.zeros(STEP_CONSTANTS.size)
    values = {
        "OBSERVATION_SCALE": layout.scales, "OBSERVATION_CLIP": layout.clip,
        "POSITION_WEIGHT": config["reward_position_weight"], "POSITION_SCALE": config["reward_position_scale"],
        "ATTITUDE_WEIGHT": config["reward_attitude_weight"],
        "ATTITUDE_SCALE": np.radians(config["reward_attitude_scale_deg"]),
        "JOINT_WEIGHT": config["reward_joint_weight"], "JOINT_SCALE": np.radians(config["reward_joint_scale_deg"]),
        "EFFORT_WEIGHT": config["reward_effort_weight"], "RATE_WEIGHT": config["reward_action_rate_weight"],
        "SIZE_WEIGHT": config["reward_action_size_weight"],
        "ALIVE_BONUS": config["reward_alive_bonus"], "TERMINATION_PENALTY": config["reward_termination_penalty"],
        "HOVER": params.hover_command, "SPAN": params.actuator_upper,
        "COMMAND_LOW": lower, "COMMAND_WIDTH": upper - lower,
        "MIN_HEIGHT": config["min_height"], "TERMINATE_ON_COLLISION": float(config["terminate_on_collision"]),
        "MAX_POSITION_ERROR": config["max_position_error"],
        "MAX_ATTITUDE_ERROR": np.radians(config["max_attitude_error_deg"]),
    }
    for name, value in values.items():
        k[STEP_CONSTANTS.window(name)] = value
    return k


@kernel
def _norm3(a, b, c):
    value = sqrt(a * a + b * b + c * c)
    return value if isfinite(value) else np.inf


@kernel
def _to_platform(r0, v0, v1, v2, out, at):
    """out[at:at+3] = R0^T v (R0 row-major)."""
    out[at] = r0[0] * v0 + r0[3] * v1 + r0[6] * v2
    out[at + 1] = r0[1] * v0 + r0[4] * v1 + r0[7] * v2
    out[at + 2] = r0[2] * v0 + r0[5] * v1 + r0[8] * v2


@kernel
def true_errors(qpos, qvel, held, reference, errors):
    """The :data:`ERRORS` row of the true state (MuJoCo's qpos, qvel) against the reference row and the
    held joint reference; returns whether the state is finite."""
    rpy = true_attitude(qpos)
    finite = True
    for i in range(qpos.shape[0]):
        finite = finite and isfinite(qpos[i])
    for i in range(qvel.shape[0]):
        finite = finite and isfinite(qvel[i])
    for i in range(3):
        errors[E.POSITION + i] = reference[R.POSITION + i] - qpos[i]
        errors[E.ATTITUDE + i] = wrap(reference[R.ATTITUDE + i] - rpy[i])
    for i in range(2):
        errors[E.JOINT + i] = held[H.JOINT_REFERENCE + i] - qpos[7 + i]
    errors[E.HEIGHT] = qpos[2]
    errors[E.FINITE] = 1.0 if finite else 0.0
    return finite


@kernel
def _finish_one(qpos, qvel, state, held, steps, failed, reference, ahead, action, collision, k, raw, observation,
                terms, errors):
    """One env of :func:`finish_steps`; returns the termination code."""
    # --- the period's summary (as FastClosedLoop.last_period holds it), kept where the observation reads it
    updates = steps + 1 if failed else steps
    for i in range(6):
        applied = state[S.APPLIED + i]
        if steps > 0:
            held[H.BASELINE + i] = state[S.BASELINE + i]
            held[H.APPLIED + i] = applied
            held[H.WRENCH + i] = state[S.WRENCH_SUM + i] / updates
        held[H.SATURATION + i] = state[S.SATURATION_SUM + i] / updates if updates > 0 else 0.0
    for i in range(2):
        held[H.JOINT_REFERENCE + i] = state[S.JOINT_REFERENCE + i]

    # --- true errors, from MuJoCo's state
    finite = true_errors(qpos, qvel, held, reference, errors)
    height = errors[E.HEIGHT]
    position = _norm3(errors[E.POSITION], errors[E.POSITION + 1], errors[E.POSITION + 2])
    attitude = _norm3(errors[E.ATTITUDE], errors[E.ATTITUDE + 1], errors[E.ATTITUDE + 2])
    joint = sqrt(errors[E.JOINT] ** 2 + errors[E.JOINT + 1] ** 2)
    joint = joint if isfinite(joint) else np.inf

    # --- termination, the first that holds in TERMINATION_REASONS' order (reward.py)
    if failed:
        code = CODE.PLANT_INSTABILITY
    elif not finite:
        code = CODE.NON_FINITE_STATE
    elif height < k[C.MIN_HEIGHT]:
        code = CODE.CRASH
    elif collision and k[C.TERMINATE_ON_COLLISION] != 0.0:
        code = CODE.COLLISION
    elif position > k[C.MAX_POSITION_ERROR]:
        code = CODE.POSITION_ERROR
    elif attitude > k[C.MAX_ATTITUDE_ERROR]:
        code = CODE.ATTITUDE_ERROR
    else:
        code = CODE.NONE

    # --- reward terms (reward.py's formulas), in REWARD_TERMS order
    effort = 0.0
    rate = 0.0
    size = 0.0
    for i in range(6):
        mean_applied = state[S.APPLIED_SUM + i] - (state[S.APPLIED + i] if failed else 0.0)
        mean_applied = mean_applied / steps if steps > 0 else held[H.APPLIED + i]
        normalized = (mean_applied - k[C.HOVER + i]) / k[C.SPAN + i]
        effort += normalized * normalized
        change = action[i] - held[H.PREVIOUS_ACTION + i]
        rate += change * change
        size += action[i] * action[i]
    effort /= 6.0
    rate = rate / 6.0 / 4.0
    terms[T.POSITION] = k[C.POSITION_WEIGHT] * exp(-position / k[C.POSITION_SCALE])
    terms[T.ATTITUDE] = k[C.ATTITUDE_WEIGHT] * exp(-attitude / k[C.ATTITUDE_SCALE])
    terms[T.JOINT] = k[C.JOINT_WEIGHT] * exp(-joint / k[C.JOINT_SCALE])
    terms[T.EFFORT] = -k[C.EFFORT_WEIGHT] * min(effort, 1.0) if isfinite(effort) else -k[C.EFFORT_WEIGHT]
    terms[T.ACTION_RATE] = -k[C.RATE_WEIGHT] * rate
    terms[T.ACTION_SIZE] = -k[C.SIZE_WEIGHT] * (size / 6.0)
    terms[T.ALIVE] = k[C.ALIVE_BONUS]
    terms[T.TERMINATION] = -k[C.TERMINATION_PENALTY] if code != CODE.NONE else 0.0
    for i in range(6):
        held[H.PREVIOUS_ACTION + i] = action[i]

    # --- observation (observation.py's blocks, each / scale, clipped)
    write_observation(state, held, reference, ahead, k, raw, observation)
    return code


@kernel
def write_observation(state, held, reference, ahead, k, raw, observation):
    """The observation from the loop's measurement and the held values: raw SI blocks, scaled,
    non-finite values replaced (0 / +-clip), clipped, float32."""
    q = state[S.Q : S.Q + 8]
    qd = state[S.QD : S.QD + 8]
    r0, _ = platform_rotation(q)
    _to_platform(r0, reference[R.POSITION] - q[0], reference[R.POSITION + 1] - q[1], reference[R.POSITION + 2] - q[2],
                 raw, O.POS_ERROR)
    _to_platform(r0, reference[R.VELOCITY] - qd[0], reference[R.VELOCITY + 1] - qd[1], reference[R.VELOCITY + 2] - qd[2],
                 raw, O.VEL_ERROR)
    for i in range(3):
        raw[O.ATT_ERROR + i] = wrap(reference[R.ATTITUDE + i] - q[3 + i])
        raw[O.RATE_ERROR + i] = reference[R.ATTITUDE_RATE + i] - qd[3 + i]
        raw[O.LOOKAHEAD_ATT + i] = wrap(ahead[R.ATTITUDE + i] - reference[R.ATTITUDE + i])
    for i in range(2):
        raw[O.ROLL_PITCH + i] = q[3 + i]
        raw[O.JOINT_ANGLES + i] = q[6 + i]
        raw[O.JOINT_RATES + i] = qd[6 + i]
        raw[O.JOINT_REFERENCE + i] = held[H.JOINT_REFERENCE + i]
    p = R.POSITION
    _to_platform(r0, ahead[p] - reference[p], ahead[p + 1] - reference[p + 1], ahead[p + 2] - reference[p + 2], raw,
                 O.LOOKAHEAD_POS)
    _to_platform(r0, held[H.WRENCH], held[H.WRENCH + 1], held[H.WRENCH + 2], raw, O.WRENCH_FORCE)
    _to_platform(r0, held[H.WRENCH + 3], held[H.WRENCH + 4], held[H.WRENCH + 5], raw, O.WRENCH_MOMENT)
    for i in range(6):
        raw[O.BASELINE_COMMAND + i] = (
            2.0 * (held[H.BASELINE + i] - k[C.COMMAND_LOW + i]) / k[C.COMMAND_WIDTH + i] - 1.0
        )
        raw[O.PREVIOUS_ACTION + i] = held[H.PREVIOUS_ACTION + i]
    clip = k[C.OBSERVATION_CLIP]
    for i in range(raw.shape[0]):
        value = raw[i] / k[C.OBSERVATION_SCALE + i]
        if isnan(value):
            value = 0.0
        value = min(max(value, -clip), clip)
        observation[i] = np.float32(value)


# one thread: about a microsecond per env, less than waking a thread pool costs (and a single
# env, N = 1, must not leave pool threads spinning beside SB3's worker processes)
@kernel
def finish_steps(qpos, qvel, state, held, steps, failed, ran, references, ahead, actions, collision, constants,
                 observations, terms, errors, codes, rewards):
    """The end of one policy step of every env e with ``ran[e]`` (``qpos``/``qvel``: MuJoCo's, stacked): writes ``observations[e]``
    (float32), ``terms[e]`` (:data:`REWARD_TERMS` order), ``errors[e]`` (:data:`ERRORS`),
    ``codes[e]`` (0, or 1 + the index in :data:`TERMINATION_REASONS`) and ``rewards[e]``; updates ``held[e]``."""
    for e in range(state.shape[0]):
        if not ran[e]:
            continue
        raw = np.empty(observations.shape[1])
        codes[e] = _finish_one(
            qpos[e], qvel[e], state[e], held[e], steps[e], failed[e], references[e], ahead[e], actions[e], collision[e],
            constants, raw, observations[e], terms[e], errors[e],
        )
        # reward == sum(info["reward_terms"].values()) bit for bit: Python's sum, from 0, term by term in order
        reward = 0.0
        for i in range(terms.shape[1]):
            reward += terms[e, i]
        rewards[e] = reward

