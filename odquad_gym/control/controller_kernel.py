"""Compiled twin of :class:`odquad_gym.control.controller.TwoLoopController` (Numba), beside its reference.

:func:`control` is one control step at the current measurement, as the reference computes
it: the outer loop, eqs. (18)-(20); the joint references from the force direction and their
filter, (21)-(26); the inner loop, (27)-(29); the allocation, (28)-(31) (with the rotor-lag
lead, the priority of roll/pitch over collective thrust over yaw, and the servos' reaction
to the achieved moment, each a config switch); the policy input and the saturation; then
the observer (:mod:`odquad_gym.control.observer_kernel`) with the thrust acting now.
Exact rewrites of the reference that keep its results (``tests/test_fast_loop.py``, 1e-12):

* q's rotations are computed once per step and shared by the model terms, the joint
  references, the allocation and the observer; M(q) and g(q) at the measured q serve
  controller and observer.
* T(phi)^-1 and T(phi)^-T are written out in closed form (T is a rotation times
  diag(cos theta, 1, 1) up to a shear) instead of a general 3x3 solve.
* The observer's h_C = pinv(J_C^T) r is J6^-T r[0:6] in closed form (J_C = [J6, 0], J6 square).
"""

from __future__ import annotations

from math import asin, atan2, cos, sqrt

from odquad_gym.control.loop_layout import (
    B_CORIOLIS,
    B_GRAVITY,
    B_MASS,
    B_VECTOR,
    I_ACTUATORS,
    MODE_BASELINE,
    MODE_COMMAND,
    MODE_CORRECTION,
    K,
    R,
    S,
    clip,
    wrap,
)
from odquad_gym.control.observer_kernel import observer_update
from odquad_gym.jit import kernel
from odquad_gym.model_kernel import (
    coriolis_matrix_into,
    generalized_force_of,
    mass_gravity_of,
    q_rotations,
)


@kernel
def pid_term(i, gamma, error, error_rate, constants, state):
    """gamma + K.D e' + K.P e + K.I int(e) of coordinate i."""
    return (
        gamma[i]
        + constants[K.KD + i] * error_rate[i]
        + constants[K.KP + i] * error[i]
        + constants[K.KI + i] * state[S.INTEGRAL + i]
    )


@kernel
def prioritized_thrusts_into(inverse, wrench_rotor, max_thrust, thrusts, scratch4):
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


@kernel
def control(reference, policy_input, mode, buffers, ctrl):
    """One control step at the current measurement: controller, saturation, observer; writes ctrl.

    ``buffers``: the loop's (params, constants, state, work, scratch, indices), see :data:`BUFFERS`."""
    params, constants, state, work, scratch, indices = buffers
    q = state[S.Q : S.Q + 8]
    qd = state[S.QD : S.QD + 8]
    mass = scratch[B_MASS : B_MASS + 8]
    gravity = scratch[B_GRAVITY]
    # q's rotations, once per step: the model terms, the joint references, the allocation and the observer
    r0, pitch_axis, r1, r2 = q_rotations(q)  # row-major tuples
    mass_gravity_of(r0, pitch_axis, r1, r2, params, work, mass, gravity)
    bias = scratch[B_VECTOR]
    for i in range(8):  # element by element: a slice copy compiles its shape checks (seconds)
        bias[i] = gravity[i]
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
        pid[i] = pid_term(i, gamma, error, error_rate, constants, state)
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
    raw0 = clip(atan2(-fp[1], fp[2]), -limit, limit)
    raw1 = clip(asin(clip(fp[0] / safe_thrust, -1.0, 1.0)), -limit, limit)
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
            state[S.INTEGRAL + i] = clip(state[S.INTEGRAL + i], -bound, bound)
    gamma_full = scratch[B_VECTOR + 5]
    for i in range(8):
        gamma_full[i] = pid_term(i, gamma, error, error_rate, constants, state)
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
        prioritized_thrusts_into(inverse, wrench_rotor, max_thrust, baseline, scratch[B_VECTOR + 10 : B_VECTOR + 12, 0:4])
    for i in range(4):
        baseline[i] = clip(baseline[i], 0.0, max_thrust)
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
    baseline[4] = clip(torque0, -max_torque, max_torque)
    baseline[5] = clip(torque1, -max_torque, max_torque)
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
            value = clip(value, constants[K.LOWER + i], constants[K.UPPER + i])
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
    observer_update(q, qd, eta, mass, gravity, r0, pitch_axis, params, constants, state, scratch)

    for i in range(6):
        ctrl[indices[I_ACTUATORS + i]] = applied[i]
