"""Compiled twin of :class:`odquad_gym.control.observer.MomentumObserver` (Numba), beside its reference.

The momentum-based observer of the paper's eqs. (49)-(53): nu = M(q) qd (49), the one-step
momentum residual and its first-order update (the integral form of (52)), h_C recovered
with the pseudo-inverse of J_C^T (52). ``tests/test_fast_loop.py`` holds the compiled loop
equal to the readable one (the wrench estimate to 1e-9 relative).
"""

from __future__ import annotations

from math import cos

from odquad_gym.control.loop_layout import B_CORIOLIS, B_VECTOR, K, S, delay_line
from odquad_gym.jit import kernel
from odquad_gym.model_kernel import P_CONTACT


@kernel
def contact_wrench(q, r0, pitch_axis, params, state):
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


@kernel
def observer_update(q, qd, eta, mass, gravity, r0, pitch_axis, params, constants, state, scratch):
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
        contact_wrench(q, r0, pitch_axis, params, state)
    delay = int(constants[K.OBSERVER_DELAY])
    if delay > 0:  # MomentumObserver's input delay: translational eta of min(delay, samples so far) samples ago
        read = delay_line(state, S.ETA_HISTORY, S.ETA_COUNT, 3, delay, eta)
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
