"""The compiled closed loop's layout, written once: state, constants, scratch rows, the reference row.

What the compiled twins of the sensor model (:mod:`odquad_gym.sensors_kernel`), the observer
(:mod:`odquad_gym.control.observer_kernel`) and the controller
(:mod:`odquad_gym.control.controller_kernel`) keep between calls and read: one flat float64
vector each, declared as a field list (:data:`STATE`, :data:`CONSTANTS`,
:mod:`odquad_gym.layout`), so that offsets ``S.<NAME>`` / ``K.<NAME>`` and the packing of
the constants from the reference parts follow from it; scratch matrices in one 2-D buffer
(rows ``B_*``). The kernels take a loop's arrays as one tuple (:data:`BUFFERS`). Also the
small helpers the three twins share (angle wrap, clip, delay line, filtered difference,
the true attitude of MuJoCo's quaternion).
"""

from __future__ import annotations

from math import asin, atan2, pi, sqrt
from typing import Any, NamedTuple

from odquad_gym.jit import kernel
from odquad_gym.layout import Field, Layout
from odquad_gym.model_kernel import N_COORDS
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
@kernel
def wrap(angle):
    return (angle + pi) % (2.0 * pi) - pi


@kernel
def clip(value, low, high):
    return min(max(value, low), high)


@kernel
def delay_line(state, start, counter, width, delay, values):
    """Write ``values`` (``width`` of them) into the ring at ``state[start:]`` whose write count
    is ``state[counter]``; returns the offset of the entry min(delay, samples so far) samples ago."""
    count = int(state[counter])
    write = count % HISTORY_SAMPLES
    for i in range(width):
        state[start + width * write + i] = values[i]
    state[counter] = count + 1.0
    return start + width * ((write - min(delay, count)) % HISTORY_SAMPLES)


@kernel
def filtered_difference(state, sample, previous, rate, output, size, blend, period):
    """sensors.filtered_difference on ``size`` state entries from offset ``sample``: the rates at
    ``rate`` advance (from the second sample on, ``S.HAVE_PREVIOUS``), ``previous`` keeps the
    sample, ``output`` reports the rates."""
    for i in range(size):
        value = state[sample + i]
        if state[S.HAVE_PREVIOUS] != 0.0:
            state[rate + i] = state[rate + i] + blend * ((value - state[previous + i]) / period - state[rate + i])
        state[previous + i] = value
        state[output + i] = state[rate + i]


@kernel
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
    return atan2(r21, r22), -asin(clip(r20, -1.0, 1.0)), atan2(r10, r00)
