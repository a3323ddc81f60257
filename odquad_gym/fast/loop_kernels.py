"""Compiled fast path of one control period: sensor model, observer, controller, allocation.

The definitions are :class:`odquad_gym.sensors.SensorModel`,
:class:`odquad_gym.control.MomentumObserver` and
:class:`odquad_gym.control.TwoLoopController`, composed by
:class:`odquad_gym.closed_loop.ClosedLoop`. :func:`post_step_control` does, after one
``mj_step``, exactly what that reference does between two steps, reading MuJoCo's
``qpos``/``qvel``/``warning``/``site_xpos`` and writing ``ctrl`` through the live
array views, so Python's only per-step work is that call and ``mj_step`` itself.
``tests/test_fast_loop.py`` holds the two equal to 1e-12 over whole episodes.

State lives in one flat float64 vector, constants in another, each declared once as a
field list (:data:`STATE`, :data:`CONSTANTS`, :mod:`odquad_gym.fast.layout`): offsets
``S.<NAME>`` / ``K.<NAME>`` and the packing of the constants from the reference parts
follow from it; scratch matrices in one 2-D buffer (rows ``B_*``). The kernels take the
loop's arrays as one tuple (:data:`BUFFERS`). Adding a controller term takes three
edits: its key in ``ControllerConfig`` (and ``configs/controller/paper.yaml``), its math
in ``TwoLoopController``, and here its math plus one ``Field`` line (with the source
that reads the key) in :data:`CONSTANTS`; the switch then joins ``SWITCHES`` in
``tests/test_fast_loop.py``. Exact rewrites of the reference that keep the results:

* M(q) and g(q) at the measured q are computed once and serve controller and observer.
* T(phi)^-1 and T(phi)^-T are written out in closed form (T is a rotation times
  diag(cos theta, 1, 1) up to a shear) instead of a general 3x3 solve.
* The observer's least-squares h_C = pinv(J_C^T) r uses the normal equations
  (J_C J_C^T) h = J_C r; J_C has full row rank away from theta = +-pi/2.
"""

from __future__ import annotations

from math import asin, atan2, cos, pi, sqrt
from typing import Any, NamedTuple

from numba import njit, prange

from odquad_gym.fast.layout import Field, Layout
from odquad_gym.fast.model_kernels import (
    N_COORDS,
    P_CONTACT,
    coriolis_matrix_into,
    generalized_force_of,
    joint_rotations,
    mass_gravity_of,
    platform_rotation,
)
from odquad_gym.fast.mujoco_c import P, physics_views
from odquad_gym.sensors import MAX_POSE_LATENCY

# samples the motion-capture latency ring holds: the latency bound at 1 kHz, plus the current one
HISTORY_SAMPLES = round(MAX_POSE_LATENCY / 1e-3) + 1

# ------------------------------------------------------------ state layout
# What the kernels keep between calls; FastClosedLoop zeroes it at reset.
STATE = Layout("state", [
    Field("Q", 8, "measured q"),
    Field("QD", 8, "measured qd"),
    Field("INTEGRAL", 8, "PID integrals"),
    Field("FILTER", 6, "joint-reference filter: value (2), rate (2), acceleration (2)"),
    Field("FILTER_STARTED", 1, "1 once the filter holds a value"),
    Field("ROTOR", 4, "controller-side rotor-lag estimate of the thrusts acting"),
    Field("LEAD_ROTOR", 4, "the same lag model on the controller's own commands (the lead's x)"),
    Field("RESIDUAL", 8, "observer residual r"),
    Field("WRENCH", 6, "h_C estimate"),
    Field("GENERALIZED", 8, "J_C^T h_C estimate"),
    Field("MOMENTUM", 8, "M qd at the previous sample"),
    Field("MODEL_RATE", 8, "eta - g (+ C^T qd) at the previous sample"),
    Field("HAVE_MOMENTUM", 1, "1 once the observer has a previous sample"),
    Field("PREVIOUS_JOINTS", 2, "last encoder sample"),
    Field("JOINT_RATE", 2, "filtered joint rate"),
    Field("HAVE_PREVIOUS", 1, "1 once the encoder has a previous sample"),
    Field("PREVIOUS_POSITION", 3, "last measured position, for the motion-capture velocity"),
    Field("MOCAP_VELOCITY", 3, "filtered difference of the measured positions"),
    Field("JOINT_REFERENCE", 2, "filtered joint reference of the last step"),
    Field("JOINT_REFERENCE_RAW", 2, "unfiltered joint reference of the last step"),
    Field("FORCE_WORLD", 3, "f0 of the last step"),
    Field("DESIRED", 8, "desired generalized force of the last step"),
    Field("BASELINE", 6, "controller command of the last step"),
    Field("APPLIED", 6, "applied command of the last step"),
    Field("APPLIED_SUM", 6, "sum of applied commands since the period began"),
    Field("TIME", 1, "s"),
    Field("GRASP_PENDING", 1, "1 while the grasp rule may still fire"),
    Field("GRASP_EARLIEST", 1, "s"),
    Field("GRASP_TOLERANCE", 1, "m"),
    Field("WARNINGS", 1, "MuJoCo warning count after the last checked step"),
    Field("PREVIOUS_POSE", 6, "last reported pose, for sensor dropout"),
    Field("HAVE_POSE", 1, "1 once a pose was reported"),
    Field("WRENCH_SUM", 6, "sum of h_C estimates since the period began"),
    Field("SATURATION_SUM", 6, "control steps since the period began with each actuator's demand beyond its limits"),
    Field("POSE_HISTORY", 9 * HISTORY_SAMPLES, "ring of true (position, attitude, linear velocity) for the latency"),
    Field("HISTORY_COUNT", 1, "samples written into the ring since reset"),
    Field("ETA_HISTORY", 3 * HISTORY_SAMPLES, "ring of the observer's translational eta, for its input delay"),
    Field("ETA_COUNT", 1, "samples written into that ring since reset"),
])
S = STATE.at


# --------------------------------------------------------- constant layout
# Each constant's source is a function of the loop's parts (LoopParts); group "sensor"
# is refilled when the noise changes.
def _sensor_noise(field: str):
    return lambda parts: getattr(parts.sensor.noise, field)


CONSTANTS = Layout("constants", [
    Field("KP", 8, "proportional gains", lambda p: p.controller.kp),
    Field("KD", 8, "derivative gains", lambda p: p.controller.kd),
    Field("KI", 8, "integral gains", lambda p: p.controller.ki),
    Field("INTEGRAL_LIMIT", 8, "anti-windup bounds", lambda p: p.controller.integral_limit),
    Field("ANTI_WINDUP", 1, "1: clip the integrals", lambda p: p.controller.config.anti_windup),
    Field("CORIOLIS", 1, "1: C(q, qd) qd in the controller", lambda p: p.controller.config.coriolis),
    Field("COMPENSATION", 1, "1: subtract the observer's estimate", lambda p: p.controller.config.wrench_compensation),
    Field("OBSERVER_CORIOLIS", 1, "1: C^T qd in the observer", lambda p: p.observer.config.coriolis),
    Field("DT", 1, "control period, s", lambda p: p.controller.dt),
    Field("JOINT_REFERENCE_LIMIT", 1, "rad", lambda p: p.controller.joint_reference_limit),
    Field("FILTER_TRANSITION", 9, "joint filter, 3x3 row-major", lambda p: p.controller.joint_filter.transition),
    Field("FILTER_INPUT", 3, "joint filter input gain", lambda p: p.controller.joint_filter.input_gain),
    Field("ALLOCATION_INVERSE", 16, "N^-1, 4x4 row-major", lambda p: p.controller.params.allocation_inverse),
    Field("MAX_THRUST", 1, "N", lambda p: p.controller.params.max_thrust),
    Field("MAX_TORQUE", 1, "N m", lambda p: p.controller.params.max_joint_torque),
    Field("OBSERVER_BLEND", 8, "observer gains as blends", lambda p: p.observer.blend),
    Field("OBSERVER_DELAY", 1, "observer translational input delay, samples", lambda p: p.observer.delay_samples),
    Field("ROTOR_BLEND", 1, "rotor-lag estimate blend", lambda p: p.controller.rotor_lag_model().blend),
    Field("NOISE_STD", 5, "position, attitude, joint angle, linear velocity, angular velocity", lambda p: [
        p.sensor.noise.position_std, p.sensor.noise.attitude_std, p.sensor.noise.joint_angle_std,
        p.sensor.noise.linear_velocity_std, p.sensor.noise.angular_velocity_std,
    ], "sensor"),
    Field("RATE_BLEND", 1, "encoder rate filter blend", lambda p: p.sensor.rate_blend, "sensor"),
    Field("VELOCITY_BLEND", 1, "motion-capture velocity filter blend; 0: the estimator model",
          lambda p: p.sensor.velocity_blend, "sensor"),
    Field("SAMPLE_PERIOD", 1, "s", lambda p: p.sensor.sample_period, "sensor"),
    Field("LOWER", 6, "actuator lower limits", lambda p: p.controller.params.actuator_lower),
    Field("UPPER", 6, "actuator upper limits", lambda p: p.controller.params.actuator_upper),
    Field("SENSOR_FAULTS", 1, "1 when dropout or outliers are on", _sensor_noise("has_faults"), "sensor"),
    Field("DROPOUT_PROBABILITY", 1, "per sample", _sensor_noise("dropout_probability"), "sensor"),
    Field("OUTLIER_PROBABILITY", 1, "per sample", _sensor_noise("outlier_probability"), "sensor"),
    Field("OUTLIER_MAGNITUDE", 1, "m", _sensor_noise("outlier_magnitude"), "sensor"),
    Field("LATENCY_SAMPLES", 1, "motion-capture latency, samples", lambda p: p.sensor.latency_samples, "sensor"),
    Field("ALLOCATION", 16, "N, 4x4 row-major", lambda p: p.controller.params.allocation_matrix),
    Field("ALLOCATION_PRIORITY", 1, "1: roll/pitch, collective thrust, then drag moment",
          lambda p: p.controller.config.allocation_priority),
    Field("SERVO_ACHIEVED_MOMENT", 1, "1: servos react the saturated rotors' moment",
          lambda p: p.controller.config.servo_achieved_moment),
    Field("LEAD_GAIN", 1, "g of the rotor-lag lead sigma + g (sigma - x); 0: off", lambda p: p.controller.lag_lead_gain),
])
K = CONSTANTS.at


class LoopParts(NamedTuple):
    """The reference parts a loop's constants come from."""

    plant: Any
    controller: Any
    observer: Any
    sensor: Any


# ----------------------------------------------------------- scratch rows
SCRATCH = Layout("scratch rows", [
    Field("MASS", N_COORDS, "M(q), 8 x 8"),
    Field("CORIOLIS", N_COORDS, "C(q, qd), 8 x 8"),
    Field("GRAVITY", 1, "g(q)"),
    Field("VECTOR", 12, "spare vectors, one per row"),
])
B_MASS, B_CORIOLIS, B_GRAVITY, B_VECTOR = SCRATCH.at
SCRATCH_ROWS = SCRATCH.size
SCRATCH_WIDTH = N_COORDS

# noise row: 14 standard normals in the order SensorModel.measure draws them, then the
# sensor model's FAULT_DRAWS uniforms (dropout, outlier, outlier axis, outlier sign)
NORMAL_DRAWS = 14
NOISE_WIDTH = NORMAL_DRAWS + 4
# a reference row: the trajectory-output order (odquad_gym.trajectories.Reference)
REFERENCE = Layout("reference", [
    Field("POSITION", 3, "p_d, m"), Field("VELOCITY", 3, "v_d, m/s"), Field("ACCELERATION", 3, "a_d, m/s^2"),
    Field("ATTITUDE", 3, "phi_d, rad"), Field("ATTITUDE_RATE", 3, "phid_d, rad/s"),
    Field("ATTITUDE_ACCELERATION", 3, "phidd_d, rad/s^2"),
])
R = REFERENCE.at
REFERENCE_WIDTH = REFERENCE.size

# the loop's kernel buffers, one tuple: (params, constants, state, work, scratch, indices);
# indices (int64) holds the actuator ids of [rotor 1-4, servo alpha, beta] in MuJoCo's ctrl,
# then the gripper and grasp-point site ids
BUFFERS = ("params", "constants", "state", "work", "scratch", "indices")
I_ACTUATORS = 0
I_GRIPPER_SITE = 6
I_GRASP_SITE = 7
INDICES_SIZE = 8

# modes of the policy input
MODE_BASELINE = 0
MODE_CORRECTION = 1
MODE_COMMAND = 2

# post_step_control status
STATUS_OK = 0
STATUS_WARNING = 1
STATUS_GRASP = 2


# the compiled twin of odquad_gym.rotations.wrap_angle, which njit code cannot call; tests/test_fast_loop.py
# holds the two equal
@njit(cache=True, fastmath=False)
def wrap(angle):
    return (angle + pi) % (2.0 * pi) - pi


@njit(cache=True, fastmath=False)
def _clip(value, low, high):
    return min(max(value, low), high)


@njit(cache=True, fastmath=False)
def _pid(i, gamma, error, error_rate, constants, state):
    """gamma + K.D e' + K.P e + K.I int(e) of coordinate i."""
    return (
        gamma[i]
        + constants[K.KD + i] * error_rate[i]
        + constants[K.KP + i] * error[i]
        + constants[K.KI + i] * state[S.INTEGRAL + i]
    )


@njit(cache=True, fastmath=False)
def _delay_line(state, start, counter, width, delay, values):
    """Write ``values`` (``width`` of them) into the ring at ``state[start:]`` whose write count
    is ``state[counter]``; returns the offset of the entry min(delay, samples so far) samples ago."""
    count = int(state[counter])
    write = count % HISTORY_SAMPLES
    for i in range(width):
        state[start + width * write + i] = values[i]
    state[counter] = count + 1.0
    return start + width * ((write - min(delay, count)) % HISTORY_SAMPLES)


@njit(cache=True, fastmath=False)
def _filtered_difference(state, sample, previous, rate, output, size, blend, period):
    """sensors.filtered_difference on ``size`` state entries from offset ``sample``: the rates at
    ``rate`` advance (from the second sample on, ``S.HAVE_PREVIOUS``), ``previous`` keeps the
    sample, ``output`` reports the rates."""
    for i in range(size):
        value = state[sample + i]
        if state[S.HAVE_PREVIOUS] != 0.0:
            state[rate + i] = state[rate + i] + blend * ((value - state[previous + i]) / period - state[rate + i])
        state[previous + i] = value
        state[output + i] = state[rate + i]


@njit(cache=True, fastmath=False)
def true_attitude(qpos):
    """True RPY from the free joint's quaternion, as quat_to_rpy (normalized first)."""
    w, x, y, z = qpos[3], qpos[4], qpos[5], qpos[6]
    norm = sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / norm, x / norm, y / norm, z / norm
    r20 = 2.0 * (x * z - w * y)
    r21 = 2.0 * (y * z + w * x)
    r22 = 1.0 - 2.0 * (x * x + y * y)
    r10 = 2.0 * (x * y + w * z)
    r00 = 1.0 - 2.0 * (y * y + z * z)
    return atan2(r21, r22), -asin(_clip(r20, -1.0, 1.0)), atan2(r10, r00)


@njit(cache=True, fastmath=False)
def measure(qpos, qvel, noise, constants, state):
    """SensorModel.measure on MuJoCo's vehicle qpos/qvel, with one row of standard normals."""
    true_rpy = true_attitude(qpos)
    pose = (qpos[0], qpos[1], qpos[2], true_rpy[0], true_rpy[1], true_rpy[2], qvel[0], qvel[1], qvel[2])
    latency = int(constants[K.LATENCY_SAMPLES])
    if latency > 0:  # as SensorModel.measure delays it: the pose of min(latency, samples so far) samples ago
        read = _delay_line(state, S.POSE_HISTORY, S.HISTORY_COUNT, 9, latency, pose)
        pose = (state[read], state[read + 1], state[read + 2], state[read + 3], state[read + 4], state[read + 5],
                state[read + 6], state[read + 7], state[read + 8])

    sp, sa, sj = constants[K.NOISE_STD], constants[K.NOISE_STD + 1], constants[K.NOISE_STD + 2]
    sv, sw = constants[K.NOISE_STD + 3], constants[K.NOISE_STD + 4]
    for i in range(3):
        state[S.Q + i] = pose[i] + sp * noise[i]
        state[S.Q + 3 + i] = pose[3 + i] + sa * noise[3 + i]
        state[S.QD + i] = pose[6 + i] + sv * noise[8 + i]
    for i in range(2):
        state[S.Q + 6 + i] = qpos[7 + i] + sj * noise[6 + i]
    if constants[K.SENSOR_FAULTS] != 0.0:
        if noise[15] < constants[K.OUTLIER_PROBABILITY]:
            magnitude = constants[K.OUTLIER_MAGNITUDE]
            state[S.Q + int(3.0 * noise[16])] += magnitude if noise[17] < 0.5 else -magnitude
        if noise[14] < constants[K.DROPOUT_PROBABILITY] and state[S.HAVE_POSE] != 0.0:
            for i in range(6):
                state[S.Q + i] = state[S.PREVIOUS_POSE + i]
        for i in range(6):
            state[S.PREVIOUS_POSE + i] = state[S.Q + i]
        state[S.HAVE_POSE] = 1.0

    period = constants[K.SAMPLE_PERIOD]
    velocity_blend = constants[K.VELOCITY_BLEND]
    if velocity_blend != 0.0:  # SensorModel's velocity from the motion capture
        _filtered_difference(state, S.Q, S.PREVIOUS_POSITION, S.MOCAP_VELOCITY, S.QD, 3, velocity_blend, period)

    # gyro: MuJoCo's qvel[3:6] is the platform-frame rate, the reference's E(q) qd
    b0 = qvel[3] + sw * noise[11]
    b1 = qvel[4] + sw * noise[12]
    b2 = qvel[5] + sw * noise[13]
    r0, pitch_axis = platform_rotation(state[S.Q : S.Q + 8])
    w0 = r0[0] * b0 + r0[1] * b1 + r0[2] * b2
    w1 = r0[3] * b0 + r0[4] * b1 + r0[5] * b2
    w2 = r0[6] * b0 + r0[7] * b1 + r0[8] * b2
    # RPY rates = T(phi_meas)^-1 omega_world; sin(theta), sin(psi), cos(psi) as R0 holds them
    ct, st, cp, sp_ = cos(state[S.Q + 4]), -r0[6], pitch_axis[1], -pitch_axis[0]
    roll_rate = (cp * w0 + sp_ * w1) / ct
    state[S.QD + 3] = roll_rate
    state[S.QD + 4] = -sp_ * w0 + cp * w1
    state[S.QD + 5] = w2 + st * roll_rate

    _filtered_difference(state, S.Q + 6, S.PREVIOUS_JOINTS, S.JOINT_RATE, S.QD + 6, 2, constants[K.RATE_BLEND], period)
    state[S.HAVE_PREVIOUS] = 1.0


@njit(cache=True, fastmath=False)
def _prioritized_thrusts(inverse, wrench_rotor, max_thrust, thrusts, scratch4):
    """odquad_gym.control.controller.prioritized_thrusts: roll/pitch, then the collective
    thrust (only lowered), then the drag moment; writes thrusts (4), ``scratch4`` (2, 4) is scratch."""
    ratio, tilt = scratch4[0], scratch4[1]
    thrust = wrench_rotor[0]
    for i in range(4):
        tilt[i] = inverse[4 * i + 1] * wrench_rotor[1] + inverse[4 * i + 2] * wrench_rotor[2]
        ratio[i] = tilt[i] / inverse[4 * i]
    k = 1.0
    for i in range(4):
        if ratio[i] < 0.0:
            k = min(k, max(thrust, 0.0) / -ratio[i])
        for j in range(4):
            slope = ratio[j] - ratio[i]
            if slope > 0.0:
                k = min(k, (max_thrust / inverse[4 * j]) / slope)
    k = max(k, 0.0)
    collective = thrust
    floor = 0.0
    for i in range(4):
        collective = min(collective, max_thrust / inverse[4 * i] - k * ratio[i])
        floor = max(floor, -k * ratio[i])
    collective = max(collective, floor)
    for i in range(4):
        thrusts[i] = collective * inverse[4 * i] + k * tilt[i]
    step = 1.0  # largest_step of the drag moment's thrusts
    for i in range(4):
        slope = inverse[4 * i + 3] * wrench_rotor[3]
        if slope > 0.0:
            step = min(step, (max_thrust - thrusts[i]) / slope)
        elif slope < 0.0:
            step = min(step, -thrusts[i] / slope)
    step = max(step, 0.0)
    for i in range(4):
        thrusts[i] += step * inverse[4 * i + 3] * wrench_rotor[3]


@njit(cache=True, fastmath=False)
def control(reference, policy_input, mode, buffers, ctrl):
    """One control step at the current measurement: controller, saturation, observer; writes ctrl.

    ``buffers``: the loop's (params, constants, state, work, scratch, indices), see :data:`BUFFERS`."""
    params, constants, state, work, scratch, indices = buffers
    q = state[S.Q : S.Q + 8]
    qd = state[S.QD : S.QD + 8]
    mass = scratch[B_MASS : B_MASS + 8]
    gravity = scratch[B_GRAVITY]
    # q's rotations, once per step: the model terms, the joint references, the allocation and the observer
    r0, pitch_axis = platform_rotation(q)  # row-major tuples
    r1, r2 = joint_rotations(r0, q[6], q[7])
    mass_gravity_of(r0, pitch_axis, r1, r2, params, work, mass, gravity)
    bias = scratch[B_VECTOR]
    bias[:] = gravity
    if constants[K.CORIOLIS] != 0.0 or constants[K.OBSERVER_CORIOLIS] != 0.0:
        coriolis = scratch[B_CORIOLIS : B_CORIOLIS + 8]
        coriolis_matrix_into(q, qd, params, work, coriolis)
    if constants[K.CORIOLIS] != 0.0:
        for i in range(8):
            acc = 0.0
            for j in range(8):
                acc += scratch[B_CORIOLIS + i, j] * qd[j]
            bias[i] += acc
    use_compensation = constants[K.COMPENSATION] != 0.0
    dt = constants[K.DT]

    # --- outer loop: position (and attitude feedforward into f0)
    error = scratch[B_VECTOR + 1]
    error_rate = scratch[B_VECTOR + 2]
    gamma = scratch[B_VECTOR + 3]
    for i in range(3):
        error[i] = reference[R.POSITION + i] - q[i]
        error[3 + i] = wrap(reference[R.ATTITUDE + i] - q[3 + i])
        error_rate[i] = reference[R.VELOCITY + i] - qd[i]
        error_rate[3 + i] = reference[R.ATTITUDE_RATE + i] - qd[3 + i]
        gamma[i] = reference[R.ACCELERATION + i]
        gamma[3 + i] = reference[R.ATTITUDE_ACCELERATION + i]
    for i in range(6):
        state[S.INTEGRAL + i] += error[i] * dt
    pid = scratch[B_VECTOR + 4]
    for i in range(6):
        pid[i] = _pid(i, gamma, error, error_rate, constants, state)
    force = scratch[B_VECTOR + 8]
    for i in range(3):
        acc = 0.0
        for j in range(3):
            acc += mass[i, j] * pid[j]
        acc2 = 0.0
        for j in range(3):
            acc2 += mass[i, 3 + j] * pid[3 + j]
        force[i] = acc + acc2 + bias[i]
        if use_compensation:
            force[i] -= state[S.GENERALIZED + i]
        state[S.FORCE_WORLD + i] = force[i]

    # --- joint references from the force direction
    fp = (
        r0[0] * force[0] + r0[3] * force[1] + r0[6] * force[2],
        r0[1] * force[0] + r0[4] * force[1] + r0[7] * force[2],
        r0[2] * force[0] + r0[5] * force[1] + r0[8] * force[2],
    )  # R0^T f0
    thrust_total = sqrt(force[0] * force[0] + force[1] * force[1] + force[2] * force[2])
    safe_thrust = max(thrust_total, 1e-6)
    limit = constants[K.JOINT_REFERENCE_LIMIT]
    raw0 = _clip(atan2(-fp[1], fp[2]), -limit, limit)
    raw1 = _clip(asin(_clip(fp[0] / safe_thrust, -1.0, 1.0)), -limit, limit)
    state[S.JOINT_REFERENCE_RAW] = raw0
    state[S.JOINT_REFERENCE_RAW + 1] = raw1
    f = S.FILTER
    if state[S.FILTER_STARTED] == 0.0:
        for i in range(6):
            state[f + i] = 0.0
        state[f] = raw0
        state[f + 1] = raw1
        state[S.FILTER_STARTED] = 1.0
    joint_ref = (state[f], state[f + 1])
    joint_rate = (state[f + 2], state[f + 3])
    joint_acc = (state[f + 4], state[f + 5])
    phi = constants[K.FILTER_TRANSITION : K.FILTER_TRANSITION + 9]
    gain = constants[K.FILTER_INPUT : K.FILTER_INPUT + 3]
    raw = (raw0, raw1)
    for column in range(2):
        x0, x1, x2 = joint_ref[column], joint_rate[column], joint_acc[column]
        for row in range(3):
            state[f + 2 * row + column] = (
                phi[3 * row] * x0 + phi[3 * row + 1] * x1 + phi[3 * row + 2] * x2 + gain[row] * raw[column]
            )
    state[S.JOINT_REFERENCE] = joint_ref[0]
    state[S.JOINT_REFERENCE + 1] = joint_ref[1]

    # --- inner loop: attitude and joints
    for i in range(2):
        error[6 + i] = joint_ref[i] - q[6 + i]
        error_rate[6 + i] = joint_rate[i] - qd[6 + i]
        gamma[6 + i] = joint_acc[i]
        state[S.INTEGRAL + 6 + i] += error[6 + i] * dt
    if constants[K.ANTI_WINDUP] != 0.0:
        for i in range(8):
            bound = constants[K.INTEGRAL_LIMIT + i]
            state[S.INTEGRAL + i] = _clip(state[S.INTEGRAL + i], -bound, bound)
    gamma_full = scratch[B_VECTOR + 5]
    for i in range(8):
        gamma_full[i] = _pid(i, gamma, error, error_rate, constants, state)
    desired = state[S.DESIRED : S.DESIRED + 8]
    for i in range(8):
        acc = 0.0
        for j in range(8):
            acc += mass[i, j] * gamma_full[j]
        desired[i] = acc + bias[i]
        if use_compensation:
            desired[i] -= state[S.GENERALIZED + i]
    for i in range(3):
        desired[i] = force[i]

    # --- allocation: mu_w = T^-T eta_phi; tau_c = eta_delta - [x0, y1]^T mu_w; sigma = N^-1 [f_z; R2^T mu_w]
    ct, st, cp, sp = cos(q[4]), -r0[6], pitch_axis[1], -pitch_axis[0]  # sin(theta), psi's as R0 holds them
    m2 = desired[5]
    along = (desired[3] + st * m2) / ct
    moment = (cp * along - sp * desired[4], sp * along + cp * desired[4], m2)
    wrench_rotor = (
        thrust_total,
        r2[0] * moment[0] + r2[3] * moment[1] + r2[6] * moment[2],
        r2[1] * moment[0] + r2[4] * moment[1] + r2[7] * moment[2],
        r2[2] * moment[0] + r2[5] * moment[1] + r2[8] * moment[2],
    )
    max_thrust, max_torque = constants[K.MAX_THRUST], constants[K.MAX_TORQUE]
    inverse = constants[K.ALLOCATION_INVERSE : K.ALLOCATION_INVERSE + 16]
    allocation = constants[K.ALLOCATION : K.ALLOCATION + 16]
    lead = constants[K.LEAD_GAIN]
    wrench_acting = scratch[B_VECTOR + 9, 0:4]
    if lead > 0.0:  # rotor-lag lead: w + g (w - N x), x the lead's lag model (TwoLoopController.allocate)
        for i in range(4):
            acc = 0.0
            for j in range(4):
                acc += allocation[4 * i + j] * state[S.LEAD_ROTOR + j]
            wrench_acting[i] = acc
        wrench_rotor = (
            wrench_rotor[0] + lead * (wrench_rotor[0] - wrench_acting[0]),
            wrench_rotor[1] + lead * (wrench_rotor[1] - wrench_acting[1]),
            wrench_rotor[2] + lead * (wrench_rotor[2] - wrench_acting[2]),
            wrench_rotor[3] + lead * (wrench_rotor[3] - wrench_acting[3]),
        )
    baseline = state[S.BASELINE : S.BASELINE + 6]
    feasible = True
    for i in range(4):
        acc = 0.0
        for j in range(4):
            acc += inverse[4 * i + j] * wrench_rotor[j]
        baseline[i] = acc
        inside = 0.0 <= acc <= max_thrust
        feasible = feasible and inside
        if not inside:
            state[S.SATURATION_SUM + i] += 1.0
    if constants[K.ALLOCATION_PRIORITY] != 0.0 and not feasible:
        _prioritized_thrusts(inverse, wrench_rotor, max_thrust, baseline, scratch[B_VECTOR + 10 : B_VECTOR + 12, 0:4])
    for i in range(4):
        baseline[i] = _clip(baseline[i], 0.0, max_thrust)
    if constants[K.SERVO_ACHIEVED_MOMENT] != 0.0:
        # the rotor-frame moment N[1:4] sigma of the saturated thrusts (the lead undone), to world: R2 mu2
        rotor_moment = scratch[B_VECTOR + 9, 4:7]
        for i in range(3):
            acc = 0.0
            for j in range(4):
                acc += allocation[4 * (i + 1) + j] * baseline[j]
            if lead > 0.0:
                acc = (acc + lead * wrench_acting[i + 1]) / (1.0 + lead)
            rotor_moment[i] = acc
        moment = (
            r2[0] * rotor_moment[0] + r2[1] * rotor_moment[1] + r2[2] * rotor_moment[2],
            r2[3] * rotor_moment[0] + r2[4] * rotor_moment[1] + r2[5] * rotor_moment[2],
            r2[6] * rotor_moment[0] + r2[7] * rotor_moment[1] + r2[8] * rotor_moment[2],
        )
    # world axes of alpha (x0 = R0 e_x) and beta (y1 = R1 e_y)
    torque0 = desired[6] - (r0[0] * moment[0] + r0[3] * moment[1] + r0[6] * moment[2])
    torque1 = desired[7] - (r1[1] * moment[0] + r1[4] * moment[1] + r1[7] * moment[2])
    baseline[4] = _clip(torque0, -max_torque, max_torque)
    baseline[5] = _clip(torque1, -max_torque, max_torque)
    if abs(torque0) > max_torque:
        state[S.SATURATION_SUM + 4] += 1.0
    if abs(torque1) > max_torque:
        state[S.SATURATION_SUM + 5] += 1.0

    # --- policy input and saturation
    applied = state[S.APPLIED : S.APPLIED + 6]
    for i in range(6):
        if mode == MODE_CORRECTION:
            value = baseline[i] + policy_input[i]
        elif mode == MODE_COMMAND:
            value = policy_input[i]
        else:
            value = baseline[i]
        if mode != MODE_BASELINE:
            value = _clip(value, constants[K.LOWER + i], constants[K.UPPER + i])
        applied[i] = value
        state[S.APPLIED_SUM + i] += value

    # the lead's lag model advances with the controller's own thrusts, or with the command that
    # replaced them (TwoLoopController.advance_lead)
    rotor_blend = constants[K.ROTOR_BLEND]
    for i in range(4):
        own = applied[i] if mode == MODE_COMMAND else baseline[i]
        state[S.LEAD_ROTOR + i] = state[S.LEAD_ROTOR + i] + rotor_blend * (own - state[S.LEAD_ROTOR + i])

    # --- observer, with the thrust acting now (controller-side rotor-lag estimate)
    thrusts_acting = scratch[B_VECTOR + 9, 0:4]
    for i in range(4):
        thrusts_acting[i] = state[S.ROTOR + i]
        state[S.ROTOR + i] = state[S.ROTOR + i] + rotor_blend * (applied[i] - state[S.ROTOR + i])
    eta = scratch[B_VECTOR + 6]
    generalized_force_of(r0, pitch_axis, r1, r2, thrusts_acting, applied[4:6], params, eta)
    _observer_update(q, qd, eta, mass, gravity, r0, pitch_axis, params, constants, state, scratch)

    for i in range(6):
        ctrl[indices[I_ACTUATORS + i]] = applied[i]


@njit(cache=True, fastmath=False)
def _contact_wrench(q, r0, pitch_axis, params, state):
    """h_C = pinv(J_C^T) r and J_C^T h_C (MomentumObserver.update's least squares, the pseudo-inverse of paper eq. (52)),
    from the residual r in the state, in closed form.

    J_C = [J6, 0] (the gimbal joints move no platform-fixed contact point), J6 = [[I, B], [0, T]]
    with T = [x0, R_z(psi) e_y, e_z] the RPY rate axes and B's column j = t_j x p, p = R0 r_c. J6
    is square and invertible away from the RPY singularity, so pinv(J_C^T) r = J6^-T r[0:6]:
    f = r[0:3], and T^T mu = r[3:6] - B^T f, whose row j is t_j . mu = r[3 + j] - t_j . (p x f),
    solved as the controller's mu_w = T^-T eta_phi; and J_C^T h_C = [r[0:6]; 0, 0]. ``r0``,
    ``pitch_axis``: :func:`platform_rotation` of q."""
    rc0, rc1, rc2 = params[P_CONTACT], params[P_CONTACT + 1], params[P_CONTACT + 2]
    p0 = r0[0] * rc0 + r0[1] * rc1 + r0[2] * rc2
    p1 = r0[3] * rc0 + r0[4] * rc1 + r0[5] * rc2
    p2 = r0[6] * rc0 + r0[7] * rc1 + r0[8] * rc2
    f0, f1, f2 = state[S.RESIDUAL], state[S.RESIDUAL + 1], state[S.RESIDUAL + 2]
    c0, c1, c2 = p1 * f2 - p2 * f1, p2 * f0 - p0 * f2, p0 * f1 - p1 * f0  # p x f
    v0 = state[S.RESIDUAL + 3] - (r0[0] * c0 + r0[3] * c1 + r0[6] * c2)  # t_0 = x0, column 0 of R0
    v1 = state[S.RESIDUAL + 4] - (pitch_axis[0] * c0 + pitch_axis[1] * c1)
    mz = state[S.RESIDUAL + 5] - c2  # t_2 = e_z
    sp, cp = -pitch_axis[0], pitch_axis[1]
    along = (v0 - r0[6] * mz) / cos(q[4])  # r0[6] = -sin(theta)
    wrench = (f0, f1, f2, cp * along - sp * v1, sp * along + cp * v1, mz)
    for i in range(6):
        state[S.WRENCH + i] = wrench[i]
        state[S.WRENCH_SUM + i] += wrench[i]
        state[S.GENERALIZED + i] = state[S.RESIDUAL + i]
    state[S.GENERALIZED + 6] = 0.0
    state[S.GENERALIZED + 7] = 0.0


@njit(cache=True, fastmath=False)
def _observer_update(q, qd, eta, mass, gravity, r0, pitch_axis, params, constants, state, scratch):
    """MomentumObserver.update with eta applied during [k, k+1)."""
    dt = constants[K.DT]
    momentum = scratch[B_VECTOR + 7]
    for i in range(8):
        acc = 0.0
        for j in range(8):
            acc += mass[i, j] * qd[j]
        momentum[i] = acc
    if state[S.HAVE_MOMENTUM] != 0.0:
        for i in range(8):
            innovation = (momentum[i] - state[S.MOMENTUM + i]) / dt - state[S.MODEL_RATE + i]
            residual = state[S.RESIDUAL + i]
            state[S.RESIDUAL + i] = residual + constants[K.OBSERVER_BLEND + i] * (innovation - residual)
        _contact_wrench(q, r0, pitch_axis, params, state)
    delay = int(constants[K.OBSERVER_DELAY])
    if delay > 0:  # MomentumObserver's input delay: translational eta of min(delay, samples so far) samples ago
        read = _delay_line(state, S.ETA_HISTORY, S.ETA_COUNT, 3, delay, eta)
        for i in range(3):
            eta[i] = state[read + i]
    for i in range(8):
        state[S.MOMENTUM + i] = momentum[i]
        state[S.MODEL_RATE + i] = eta[i] - gravity[i]
    if constants[K.OBSERVER_CORIOLIS] != 0.0:
        for j in range(8):
            acc = 0.0
            for i in range(8):
                acc += scratch[B_CORIOLIS + i, j] * qd[i]
            state[S.MODEL_RATE + j] += acc
    state[S.HAVE_MOMENTUM] = 1.0


@njit(cache=True, fastmath=False)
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


@njit(cache=True, fastmath=False)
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


@njit(cache=True, fastmath=False)
def start_period(state):
    """Zero the sums of a period's summary (mean command, mean wrench estimate, saturation shares)."""
    for i in range(6):
        state[S.APPLIED_SUM + i] = 0.0
        state[S.WRENCH_SUM + i] = 0.0
        state[S.SATURATION_SUM + i] = 0.0


@njit(cache=True, fastmath=False)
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


@njit(cache=True, fastmath=False, parallel=True, nogil=True)
def run_batch(mj_step, pointers, start, n_steps, noise, noise_start, references, reference_start, policy_input, mode,
              params, constants, state, work, scratch, indices, status, last_step):
    """:func:`run_world` of N loops at once, spread over the cores (each loop's data is its own;
    MuJoCo's C ``mj_step`` runs without the GIL)."""
    for e in prange(pointers.shape[0]):
        run_world(e, mj_step, pointers, start, n_steps, noise, noise_start, references, reference_start, policy_input,
                  mode, params, constants, state, work, scratch, indices, status, last_step)


@njit(cache=True, fastmath=False)
def run_batch_serial(mj_step, pointers, start, n_steps, noise, noise_start, references, reference_start, policy_input,
                     mode, params, constants, state, work, scratch, indices, status, last_step):
    """:func:`run_batch` in this thread, one loop after another: a batch of one pays no thread pool."""
    for e in range(pointers.shape[0]):
        run_world(e, mj_step, pointers, start, n_steps, noise, noise_start, references, reference_start, policy_input,
                  mode, params, constants, state, work, scratch, indices, status, last_step)


@njit(cache=True, fastmath=False)
def table_rows(rows, time, offset, span, advance, position, times, starts, found, table, out, gather):
    """The rows a batch reads from its loops' reference tables (``ReferenceSampler``'s ``times`` and
    ``position`` = [cursor, rows held], stacked over N), without a Python call per loop.

    For each loop e of ``rows``: index = cursor + ``offset``; where the table holds ``span`` rows
    from it and its time is the loop's ``time[e]`` (the sampler's own check), ``found[e]``,
    ``starts[e]`` = index, the cursor moves to index + ``advance`` and (``gather``) ``out[e]`` =
    the row; elsewhere ``found[e]`` is False and the caller asks the loop's sampler. Returns the
    number of loops not found."""
    missing = 0
    for e in rows:
        index = position[e, 0] + offset
        found[e] = index + span <= position[e, 1] and times[e, index] == time[e]
        if not found[e]:
            missing += 1
            continue
        starts[e] = index
        position[e, 0] = index + advance
        if gather:
            out[e, :] = table[e, index]
    return missing


@njit(cache=True, fastmath=False)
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
