"""Compiled twin of :class:`odquad_gym.sensors.SensorModel` (Numba), beside its reference.

:func:`measure` is ``SensorModel.measure`` on MuJoCo's qpos/qvel, with one row of the
sensor draws (:data:`~odquad_gym.control.loop_layout.NOISE_WIDTH`): the noisy motion-capture
pose (late by its latency), the encoders, the gyro, the filtered rates, dropout and outliers.
``tests/test_fast_loop.py`` holds the compiled loop equal to the readable one to 1e-12.
"""

from __future__ import annotations

from math import cos

from odquad_gym.control.loop_layout import K, S, delay_line, filtered_difference, true_attitude
from odquad_gym.jit import kernel
from odquad_gym.model_kernel import platform_rotation


@kernel
def measure(qpos, qvel, noise, constants, state):
    """SensorModel.measure on MuJoCo's vehicle qpos/qvel, with one row of standard normals."""
    true_rpy = true_attitude(qpos)
    pose = (qpos[0], qpos[1], qpos[2], true_rpy[0], true_rpy[1], true_rpy[2], qvel[0], qvel[1], qvel[2])
    latency = int(constants[K.LATENCY_SAMPLES])
    if latency > 0:  # as SensorModel.measure delays it: the pose of min(latency, samples so far) samples ago
        read = delay_line(state, S.POSE_HISTORY, S.HISTORY_COUNT, 9, latency, pose)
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
        filtered_difference(state, S.Q, S.PREVIOUS_POSITION, S.MOCAP_VELOCITY, S.QD, 3, velocity_blend, period)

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

    filtered_difference(state, S.Q + 6, S.PREVIOUS_JOINTS, S.JOINT_RATE, S.QD + 6, 2, constants[K.RATE_BLEND], period)
    state[S.HAVE_PREVIOUS] = 1.0
