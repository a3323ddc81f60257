"""Compiled fast path of :class:`odquad_gym.model.ODQuadModel` (Numba).

The NumPy model stays the definition; every kernel here computes the same quantity
and ``tests/test_fast_model.py`` holds them equal to 1e-12. The kernels write into
arrays the caller preallocates, so a control loop calling them every step allocates
nothing: parameters are packed once into a flat float64 vector (:func:`pack_params`)
and scratch space is one float64 array (:func:`make_work`).

How the kernels differ from the reference, all exact rewrites of the same sums:

* Bodies are nested: a rotational coordinate j moves every body i >= first(j), where
  first = 0 for (phi, theta, psi), 1 for alpha, 2 for beta. Per-body sums therefore
  collapse onto composite (tail) sums, h_b = sum_{i>=b} m_i rho_i and
  Theta_b = sum_{i>=b} [R_i I_i R_i^T + m_i (|rho_i|^2 1 - rho_i rho_i^T)], the
  inertia of bodies b.. about O. Then M[t, j] = (a_j x h_first(j))_t and
  M[j, l] = a_j . Theta_max(first j, first l) a_l.
* dTheta_b/dq_k = [S(a_k), Theta_max(b, first k)] and da_j/dq_k = a_k x a_j when k is
  upstream of j (the identity the reference uses), so dM/dq_k needs no per-body loop.
* g(q)[j] = g0 (a_j x h_first(j))_z, the potential-energy gradient.
"""

from __future__ import annotations

import time
from math import cos, sin

import numpy as np

from odquad_gym.jit import kernel
from odquad_gym.layout import Field, Layout
from odquad_gym.params import ODQuadParams

N_COORDS = 8
N_BODIES = 3
N_ROTORS = 4
N_JOINTS = 2
N_ROT = 5  # rotational coordinates phi, theta, psi, alpha, beta = q[3:8]
FIRST_ROT = 3  # index in q of the first rotational coordinate
CONTACT_ROWS = 6

# Body moved first by rotational coordinate q[FIRST_ROT + r]: every body i >= FIRST_BODY[r] moves.
_FIRST_BODY = (0, 0, 0, 1, 2)
# Position of q[FIRST_ROT + r] in the chain psi -> theta -> phi -> alpha -> beta (outermost 0).
_CHAIN_RANK = (2, 1, 0, 3, 4)

# ------------------------------------------------------------ packed parameters
# Layout of the flat parameter vector (pack_params fills it); the offsets are module
# constants, taken from the field list, so Numba folds them.
PARAMS = Layout("packed parameters", [
    Field("MASS", N_BODIES, "kg, each body's (ODQuadParams.mass)"),
    Field("COM", 3 * N_BODIES, "m, each body's centre of mass (ODQuadParams.com, row-major)"),
    Field("INERTIA", 9 * N_BODIES, "kg m^2, each body's inertia (ODQuadParams.inertia, row-major)"),
    Field("ARM", doc="m, rotor distance from O2"),
    Field("DRAG", doc="m, c = gamma_d / gamma_t"),
    Field("GRAVITY", doc="m/s^2"),
    Field("CONTACT", 3, "m, contact point in the platform frame (ODQuadParams.contact_offset)"),
])
P_MASS, P_COM, P_INERTIA, P_ARM, P_DRAG, P_GRAVITY, P_CONTACT = PARAMS.at
N_PARAMS = PARAMS.size

# ------------------------------------------------------------------ work layout
# One 2-D scratch array, WORK_WIDTH wide, cut into row blocks inside the kernels. Row
# slices are free views; reshaping a flat buffer instead costs a runtime call per view,
# which measured as a quarter of a fused evaluation. 3-vectors use the first 3 columns.
WORK_WIDTH = N_COORDS
WORK = Layout("work rows", [
    Field("ROT", 3 * N_BODIES, "3 rows per body: R0, R1, R2"),
    Field("AXES", N_ROT, "row r: world axis a_j of q[FIRST_ROT + r]"),
    Field("H", N_BODIES, "row b: composite first moment h_b"),
    Field("THETA", 3 * N_BODIES, "3 rows per body: composite inertia about O, Theta_b"),
    Field("THETA_AXES", N_BODIES * N_ROT, "row N_ROT b + r: Theta_b a_j"),
    Field("DM", N_ROT * N_COORDS, "8 rows per rotational k: dM/dq_k"),
    Field("DM_QD", N_ROT, "row k: (dM/dq_k) qd"),
    Field("C", N_COORDS, "8 rows: C scratch for bias_forces_into"),
])
_W_ROT, _W_AXES, _W_H, _W_THETA, _W_THETA_AXES, _W_DM, _W_DM_QD, _W_C = WORK.at
WORK_ROWS = WORK.size


def pack_params(params: ODQuadParams) -> np.ndarray:
    """The flat float64 parameter vector (length N_PARAMS) every kernel reads."""
    packed = np.empty(N_PARAMS)
    packed[P_MASS : P_MASS + N_BODIES] = params.mass
    packed[P_COM : P_COM + 3 * N_BODIES] = np.asarray(params.com).ravel()
    packed[P_INERTIA : P_INERTIA + 9 * N_BODIES] = np.asarray(params.inertia).ravel()
    packed[P_ARM] = params.arm_length
    packed[P_DRAG] = params.drag_ratio
    packed[P_GRAVITY] = params.gravity
    packed[P_CONTACT : P_CONTACT + 3] = params.contact_offset
    return packed


def make_work() -> np.ndarray:
    """Scratch space for the kernels that take ``work``; one per thread of use."""
    return np.zeros((WORK_ROWS, WORK_WIDTH))


# ------------------------------------------------------------------ kinematics
@kernel
def platform_rotation(q):
    """R0 = Rz(psi) Ry(theta) Rx(phi) row-major, and the world theta axis Rz(psi) e_y."""
    cf, sf = cos(q[3]), sin(q[3])
    ct, st = cos(q[4]), sin(q[4])
    cp, sp = cos(q[5]), sin(q[5])
    r0 = (
        cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf,
        sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf,
        -st, ct * sf, ct * cf,
    )  # fmt: skip
    return r0, (-sp, cp, 0.0)


@kernel
def joint_rotations(r0, alpha, beta):
    """R1 = R0 Rx(alpha), R2 = R1 Ry(beta), row-major.

    Rx(alpha) keeps column 0 and turns columns 1, 2 in their plane; Ry(beta) keeps
    column 1 and turns columns 0, 2.
    """
    ca, sa = cos(alpha), sin(alpha)
    cb, sb = cos(beta), sin(beta)
    r1 = (
        r0[0], ca * r0[1] + sa * r0[2], ca * r0[2] - sa * r0[1],
        r0[3], ca * r0[4] + sa * r0[5], ca * r0[5] - sa * r0[4],
        r0[6], ca * r0[7] + sa * r0[8], ca * r0[8] - sa * r0[7],
    )  # fmt: skip
    r2 = (
        cb * r1[0] - sb * r1[2], r1[1], cb * r1[2] + sb * r1[0],
        cb * r1[3] - sb * r1[5], r1[4], cb * r1[5] + sb * r1[3],
        cb * r1[6] - sb * r1[8], r1[7], cb * r1[8] + sb * r1[6],
    )  # fmt: skip
    return r1, r2


@kernel
def q_rotations(q):
    """(R0, the world theta axis, R1, R2) of q: :func:`platform_rotation` and :func:`joint_rotations`,
    the rotations every kernel of one q shares (computed once per control step)."""
    r0, pitch_axis = platform_rotation(q)
    r1, r2 = joint_rotations(r0, q[6], q[7])
    return r0, pitch_axis, r1, r2


@kernel
def _dot_rows(a, i, b, j):
    """a[i, :3] . b[j, :3] without a temporary."""
    return a[i, 0] * b[j, 0] + a[i, 1] * b[j, 1] + a[i, 2] * b[j, 2]


@kernel
def _dot_row(x0, x1, x2, b, j):
    """(x0, x1, x2) . b[j, :3] without a temporary."""
    return x0 * b[j, 0] + x1 * b[j, 1] + x2 * b[j, 2]


@kernel
def _views(work):
    return (
        work[_W_ROT:_W_AXES],
        work[_W_AXES:_W_H],
        work[_W_H:_W_THETA],
        work[_W_THETA:_W_THETA_AXES],
        work[_W_THETA_AXES:_W_DM],
        work[_W_DM:_W_DM_QD],
        work[_W_DM_QD:_W_C],
        work[_W_C:WORK_ROWS],
    )


@kernel
def _kinematics(q, params, rot, axes, h, theta, theta_axes):
    """Rotations, world axes, composite first moments and inertias, Theta_b a_j."""
    _kinematics_of(*q_rotations(q), params, rot, axes, h, theta, theta_axes)


@kernel
def _kinematics_of(r0, pitch_axis, r1, r2, params, rot, axes, h, theta, theta_axes):
    """:func:`_kinematics` from the rotations (:func:`platform_rotation`, :func:`joint_rotations` of q)."""
    for i in range(3):
        for j in range(3):
            rot[i, j] = r0[3 * i + j]
            rot[3 + i, j] = r1[3 * i + j]
            rot[6 + i, j] = r2[3 * i + j]
    # a_phi = a_alpha = x0 (alpha turns about the platform x axis), a_theta = Rz(psi) e_y,
    # a_psi = e_z, a_beta = y1.
    for i in range(3):
        axes[0, i] = r0[3 * i]
        axes[1, i] = pitch_axis[i]
        axes[2, i] = 0.0
        axes[3, i] = r0[3 * i]
        axes[4, i] = r1[3 * i + 1]
    axes[2, 2] = 1.0

    # Tail sums, innermost body first: h_b and Theta_b include bodies b..2.
    for body in range(N_BODIES - 1, -1, -1):
        m = params[P_MASS + body]
        com = P_COM + 3 * body
        inertia = P_INERTIA + 9 * body
        row = 3 * body
        rho = (
            rot[row, 0] * params[com] + rot[row, 1] * params[com + 1] + rot[row, 2] * params[com + 2],
            rot[row + 1, 0] * params[com] + rot[row + 1, 1] * params[com + 1] + rot[row + 1, 2] * params[com + 2],
            rot[row + 2, 0] * params[com] + rot[row + 2, 1] * params[com + 1] + rot[row + 2, 2] * params[com + 2],
        )
        rho_sq = rho[0] * rho[0] + rho[1] * rho[1] + rho[2] * rho[2]
        inner = body + 1 < N_BODIES
        for i in range(3):
            h[body, i] = m * rho[i] + (h[body + 1, i] if inner else 0.0)
        for i in range(3):
            # row i of R_i I_i, reused for every column of R_i I_i R_i^T
            ri0, ri1, ri2 = rot[row + i, 0], rot[row + i, 1], rot[row + i, 2]
            b0 = ri0 * params[inertia] + ri1 * params[inertia + 3] + ri2 * params[inertia + 6]
            b1 = ri0 * params[inertia + 1] + ri1 * params[inertia + 4] + ri2 * params[inertia + 7]
            b2 = ri0 * params[inertia + 2] + ri1 * params[inertia + 5] + ri2 * params[inertia + 8]
            for j in range(i, 3):
                value = b0 * rot[row + j, 0] + b1 * rot[row + j, 1] + b2 * rot[row + j, 2] - m * rho[i] * rho[j]
                if i == j:
                    value += m * rho_sq
                if inner:
                    value += theta[row + 3 + i, j]
                theta[row + i, j] = value
                theta[row + j, i] = value

    for body in range(N_BODIES):
        for r in range(N_ROT):
            for i in range(3):
                theta_axes[N_ROT * body + r, i] = _dot_rows(theta, 3 * body + i, axes, r)


# -------------------------------------------------------------------- assembly
@kernel
def _assemble_mass(params, axes, h, theta_axes, out):
    total_mass = params[P_MASS] + params[P_MASS + 1] + params[P_MASS + 2]
    for i in range(3):
        for j in range(3):
            out[i, j] = total_mass if i == j else 0.0
    for r in range(N_ROT):
        b = _FIRST_BODY[r]
        col = FIRST_ROT + r
        # a_j x h_b: the summed linear momentum lever of every body that q_j moves
        v0 = axes[r, 1] * h[b, 2] - axes[r, 2] * h[b, 1]
        v1 = axes[r, 2] * h[b, 0] - axes[r, 0] * h[b, 2]
        v2 = axes[r, 0] * h[b, 1] - axes[r, 1] * h[b, 0]
        out[0, col] = v0
        out[1, col] = v1
        out[2, col] = v2
        out[col, 0] = v0
        out[col, 1] = v1
        out[col, 2] = v2
    for r in range(N_ROT):
        for s in range(r, N_ROT):
            b = max(_FIRST_BODY[r], _FIRST_BODY[s])
            value = _dot_rows(axes, r, theta_axes, N_ROT * b + s)
            out[FIRST_ROT + r, FIRST_ROT + s] = value
            out[FIRST_ROT + s, FIRST_ROT + r] = value


@kernel
def _assemble_gravity(params, axes, h, out):
    g0 = params[P_GRAVITY]
    out[0] = 0.0
    out[1] = 0.0
    out[2] = g0 * (params[P_MASS] + params[P_MASS + 1] + params[P_MASS + 2])
    for r in range(N_ROT):
        b = _FIRST_BODY[r]
        out[FIRST_ROT + r] = g0 * (axes[r, 0] * h[b, 1] - axes[r, 1] * h[b, 0])


@kernel
def _mass_derivatives(axes, h, theta_axes, dm):
    """dm[k] = dM/dq_(3+k); the derivatives along the positions are zero and not stored."""
    for k in range(N_ROT):
        ak0, ak1, ak2 = axes[k, 0], axes[k, 1], axes[k, 2]
        first_k = _FIRST_BODY[k]
        for i in range(3):
            for j in range(3):
                dm[N_COORDS * k + i, j] = 0.0
        for r in range(N_ROT):
            col = FIRST_ROT + r
            first_r = _FIRST_BODY[r]
            ar0, ar1, ar2 = axes[r, 0], axes[r, 1], axes[r, 2]
            # d(a_r x h_b) = (da_r) x h_b + a_r x (a_k x h_c): h_b only turns with the bodies k moves
            hb0, hb1, hb2 = h[first_r, 0], h[first_r, 1], h[first_r, 2]
            c = max(first_r, first_k)
            hk0 = ak1 * h[c, 2] - ak2 * h[c, 1]
            hk1 = ak2 * h[c, 0] - ak0 * h[c, 2]
            hk2 = ak0 * h[c, 1] - ak1 * h[c, 0]
            v0 = ar1 * hk2 - ar2 * hk1
            v1 = ar2 * hk0 - ar0 * hk2
            v2 = ar0 * hk1 - ar1 * hk0
            if _CHAIN_RANK[k] < _CHAIN_RANK[r]:
                da0 = ak1 * ar2 - ak2 * ar1
                da1 = ak2 * ar0 - ak0 * ar2
                da2 = ak0 * ar1 - ak1 * ar0
                v0 += da1 * hb2 - da2 * hb1
                v1 += da2 * hb0 - da0 * hb2
                v2 += da0 * hb1 - da1 * hb0
            dm[N_COORDS * k + 0, col] = v0
            dm[N_COORDS * k + 1, col] = v1
            dm[N_COORDS * k + 2, col] = v2
            dm[N_COORDS * k + col, 0] = v0
            dm[N_COORDS * k + col, 1] = v1
            dm[N_COORDS * k + col, 2] = v2
        for r in range(N_ROT):
            ar0, ar1, ar2 = axes[r, 0], axes[r, 1], axes[r, 2]
            # a_k x a_r, the derivative of a_r when k is upstream of r
            kr0 = ak1 * ar2 - ak2 * ar1
            kr1 = ak2 * ar0 - ak0 * ar2
            kr2 = ak0 * ar1 - ak1 * ar0
            k_up_r = _CHAIN_RANK[k] < _CHAIN_RANK[r]
            for s in range(r, N_ROT):
                as0, as1, as2 = axes[s, 0], axes[s, 1], axes[s, 2]
                ks0 = ak1 * as2 - ak2 * as1
                ks1 = ak2 * as0 - ak0 * as2
                ks2 = ak0 * as1 - ak1 * as0
                b = max(_FIRST_BODY[r], _FIRST_BODY[s])
                c = max(b, first_k)
                # a_r^T [S(a_k), Theta_c] a_s: the inertia of the bodies k moves turns with a_k
                # a_r . (a_k x w) = (a_r x a_k) . w = -(a_k x a_r) . w
                value = -_dot_row(kr0, kr1, kr2, theta_axes, N_ROT * c + s)
                value -= _dot_row(ks0, ks1, ks2, theta_axes, N_ROT * c + r)
                if k_up_r:
                    value += _dot_row(kr0, kr1, kr2, theta_axes, N_ROT * b + s)
                if _CHAIN_RANK[k] < _CHAIN_RANK[s]:
                    value += _dot_row(ks0, ks1, ks2, theta_axes, N_ROT * b + r)
                dm[N_COORDS * k + FIRST_ROT + r, FIRST_ROT + s] = value
                dm[N_COORDS * k + FIRST_ROT + s, FIRST_ROT + r] = value


@kernel
def _assemble_coriolis(qd, dm, dm_qd, out):
    """C = 1/2 (M_dot + A - A^T), A[:, j] = (dM/dq_j) qd, as in the reference."""
    for k in range(N_ROT):
        for i in range(N_COORDS):
            acc = 0.0
            for l in range(N_COORDS):
                acc += dm[N_COORDS * k + i, l] * qd[l]
            dm_qd[k, i] = acc
    for i in range(N_COORDS):
        for j in range(N_COORDS):
            acc = 0.0
            for k in range(N_ROT):
                acc += qd[FIRST_ROT + k] * dm[N_COORDS * k + i, j]
            if j >= FIRST_ROT:
                acc += dm_qd[j - FIRST_ROT, i]
            if i >= FIRST_ROT:
                acc -= dm_qd[i - FIRST_ROT, j]
            out[i, j] = 0.5 * acc


# -------------------------------------------------------------- public kernels
@kernel
def mass_matrix_into(q, params, work, out):
    """M(q) into out (8, 8)."""
    rot, axes, h, theta, theta_axes, _, _, _ = _views(work)
    _kinematics(q, params, rot, axes, h, theta, theta_axes)
    _assemble_mass(params, axes, h, theta_axes, out)


@kernel
def mass_gravity_into(q, params, work, mass_out, gravity_out):
    """M(q) and g(q) over one pass of the kinematics (what the controller and observer need each step)."""
    mass_gravity_of(*q_rotations(q), params, work, mass_out, gravity_out)


@kernel
def mass_gravity_of(r0, pitch_axis, r1, r2, params, work, mass_out, gravity_out):
    """:func:`mass_gravity_into` from q's rotations, for a caller that has them already (the control step)."""
    rot, axes, h, theta, theta_axes, _, _, _ = _views(work)
    _kinematics_of(r0, pitch_axis, r1, r2, params, rot, axes, h, theta, theta_axes)
    _assemble_mass(params, axes, h, theta_axes, mass_out)
    _assemble_gravity(params, axes, h, gravity_out)


@kernel
def coriolis_matrix_into(q, qd, params, work, out):
    """Christoffel C(q, qd) into out (8, 8)."""
    rot, axes, h, theta, theta_axes, dm, dm_qd, _ = _views(work)
    _kinematics(q, params, rot, axes, h, theta, theta_axes)
    _mass_derivatives(axes, h, theta_axes, dm)
    _assemble_coriolis(qd, dm, dm_qd, out)


@kernel
def gravity_vector_into(q, params, work, out):
    """g(q) into out (8,)."""
    rot, axes, h, theta, theta_axes, _, _, _ = _views(work)
    _kinematics(q, params, rot, axes, h, theta, theta_axes)
    _assemble_gravity(params, axes, h, out)


@kernel
def bias_forces_into(q, qd, params, work, out):
    """C(q, qd) qd + g(q) into out (8,)."""
    rot, axes, h, theta, theta_axes, dm, dm_qd, coriolis = _views(work)
    _kinematics(q, params, rot, axes, h, theta, theta_axes)
    _mass_derivatives(axes, h, theta_axes, dm)
    _assemble_coriolis(qd, dm, dm_qd, coriolis)
    _assemble_gravity(params, axes, h, out)
    for i in range(N_COORDS):
        acc = 0.0
        for j in range(N_COORDS):
            acc += coriolis[i, j] * qd[j]
        out[i] += acc


@kernel
def dynamics_terms_into(q, qd, params, work, mass_out, coriolis_out, gravity_out):
    """M, C and g in one pass over the shared kinematics."""
    rot, axes, h, theta, theta_axes, dm, dm_qd, _ = _views(work)
    _kinematics(q, params, rot, axes, h, theta, theta_axes)
    _assemble_mass(params, axes, h, theta_axes, mass_out)
    _assemble_gravity(params, axes, h, gravity_out)
    _mass_derivatives(axes, h, theta_axes, dm)
    _assemble_coriolis(qd, dm, dm_qd, coriolis_out)


@kernel
def contact_jacobian_into(q, params, out):
    """J_C (6, 8) into out: [contact point velocity; platform angular velocity]."""
    r0, pitch_axis = platform_rotation(q)
    rc0, rc1, rc2 = params[P_CONTACT], params[P_CONTACT + 1], params[P_CONTACT + 2]
    p0 = r0[0] * rc0 + r0[1] * rc1 + r0[2] * rc2
    p1 = r0[3] * rc0 + r0[4] * rc1 + r0[5] * rc2
    p2 = r0[6] * rc0 + r0[7] * rc1 + r0[8] * rc2
    for i in range(CONTACT_ROWS):
        for j in range(N_COORDS):
            out[i, j] = 0.0
    for i in range(3):
        out[i, i] = 1.0
    # columns of T(phi0): x0, Rz(psi) e_y, e_z
    euler_axes = ((r0[0], r0[3], r0[6]), pitch_axis, (0.0, 0.0, 1.0))
    for j in range(3):
        t0, t1, t2 = euler_axes[j]
        col = FIRST_ROT + j
        # -S(p) t_j = t_j x p
        out[0, col] = t1 * p2 - t2 * p1
        out[1, col] = t2 * p0 - t0 * p2
        out[2, col] = t0 * p1 - t1 * p0
        out[3, col] = t0
        out[4, col] = t1
        out[5, col] = t2


@kernel
def rotations_into(q, out):
    """R0, R1, R2 into out (3, 3, 3)."""
    r0, _, r1, r2 = q_rotations(q)
    for i in range(3):
        for j in range(3):
            out[0, i, j] = r0[3 * i + j]
            out[1, i, j] = r1[3 * i + j]
            out[2, i, j] = r2[3 * i + j]


@kernel
def rotational_axes_into(q, out):
    """World axes a_k (8, 3) into out; rows 0-2 (positions) are zero, as in the reference."""
    r0, pitch_axis, r1, _ = q_rotations(q)
    for i in range(3):
        for j in range(3):
            out[i, j] = 0.0
        out[3, i] = r0[3 * i]
        out[4, i] = pitch_axis[i]
        out[5, i] = 0.0
        out[6, i] = r0[3 * i]
        out[7, i] = r1[3 * i + 1]
    out[5, 2] = 1.0


@kernel
def generalized_force_into(q, thrusts, joint_torques, params, out):
    """eta (8,) of rotor thrusts sigma (4,) and servo torques tau_c (2,) into out."""
    generalized_force_of(*q_rotations(q), thrusts, joint_torques, params, out)


@kernel
def generalized_force_of(r0, pitch_axis, r1, r2, thrusts, joint_torques, params, out):
    """:func:`generalized_force_into` from q's rotations."""
    arm, drag = params[P_ARM], params[P_DRAG]
    # [f_z; mu2] = N sigma with N of params.allocation_matrix, unrolled
    f_z = thrusts[0] + thrusts[1] + thrusts[2] + thrusts[3]
    m0 = arm * (thrusts[1] - thrusts[3])
    m1 = arm * (thrusts[2] - thrusts[0])
    m2 = drag * (thrusts[0] - thrusts[1] + thrusts[2] - thrusts[3])
    out[0] = r2[2] * f_z
    out[1] = r2[5] * f_z
    out[2] = r2[8] * f_z
    w0 = r2[0] * m0 + r2[1] * m1 + r2[2] * m2
    w1 = r2[3] * m0 + r2[4] * m1 + r2[5] * m2
    w2 = r2[6] * m0 + r2[7] * m1 + r2[8] * m2
    # generalized torque of coordinate j is a_j . mu_world
    x_axis = r0[0] * w0 + r0[3] * w1 + r0[6] * w2
    out[3] = x_axis
    out[4] = pitch_axis[0] * w0 + pitch_axis[1] * w1
    out[5] = w2
    out[6] = x_axis + joint_torques[0]
    out[7] = r1[1] * w0 + r1[4] * w1 + r1[7] * w2 + joint_torques[1]


PUBLIC_KERNELS = (
    mass_matrix_into,
    coriolis_matrix_into,
    gravity_vector_into,
    bias_forces_into,
    dynamics_terms_into,
    contact_jacobian_into,
    generalized_force_into,
    rotations_into,
    rotational_axes_into,
)


# ------------------------------------------------------------------- the class
def _vector(value: np.ndarray, size: int, name: str) -> np.ndarray:
    # one dtype and layout, so every call hits the one compiled specialization
    array = np.ascontiguousarray(value, dtype=np.float64)
    if array.shape != (size,):
        raise ValueError(f"{name}: expected shape ({size},), got {array.shape}")
    return array


class FastODQuadModel:
    """Compiled drop-in for the dynamics of :class:`odquad_gym.model.ODQuadModel`.

    Methods named like the reference's return fresh arrays of the same shapes.
    :meth:`dynamics_terms` instead returns views of buffers owned by the instance,
    overwritten by its next call. One instance shares one scratch array, so use one
    instance per thread.
    """

    def __init__(self, params: ODQuadParams | None = None) -> None:
        self.params = params if params is not None else ODQuadParams.default()
        self.packed_params = pack_params(self.params)
        self._work = make_work()
        self._mass = np.zeros((N_COORDS, N_COORDS))
        self._coriolis = np.zeros((N_COORDS, N_COORDS))
        self._gravity = np.zeros(N_COORDS)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        out = np.empty((N_COORDS, N_COORDS))
        mass_matrix_into(_vector(q, N_COORDS, "q"), self.packed_params, self._work, out)
        return out

    def coriolis_matrix(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        out = np.empty((N_COORDS, N_COORDS))
        coriolis_matrix_into(
            _vector(q, N_COORDS, "q"), _vector(qd, N_COORDS, "qd"), self.packed_params, self._work, out
        )
        return out

    def gravity_vector(self, q: np.ndarray) -> np.ndarray:
        out = np.empty(N_COORDS)
        gravity_vector_into(_vector(q, N_COORDS, "q"), self.packed_params, self._work, out)
        return out

    def bias_forces(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        out = np.empty(N_COORDS)
        bias_forces_into(_vector(q, N_COORDS, "q"), _vector(qd, N_COORDS, "qd"), self.packed_params, self._work, out)
        return out

    def dynamics_terms(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(M, C, g) as views of internal buffers, overwritten by the next call; copy to keep."""
        dynamics_terms_into(
            _vector(q, N_COORDS, "q"),
            _vector(qd, N_COORDS, "qd"),
            self.packed_params,
            self._work,
            self._mass,
            self._coriolis,
            self._gravity,
        )
        return self._mass, self._coriolis, self._gravity

    def contact_jacobian(self, q: np.ndarray) -> np.ndarray:
        out = np.empty((CONTACT_ROWS, N_COORDS))
        contact_jacobian_into(_vector(q, N_COORDS, "q"), self.packed_params, out)
        return out

    def rotations(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """R0, R1, R2: world orientation of platform, mobile frame, rotor frame."""
        out = np.empty((N_BODIES, 3, 3))
        rotations_into(_vector(q, N_COORDS, "q"), out)
        return out[0], out[1], out[2]

    def rotational_axes(self, q: np.ndarray) -> np.ndarray:
        """World axes a_k of the rotational coordinates, shape (8, 3); rows 0-2 are zero."""
        out = np.empty((N_COORDS, 3))
        rotational_axes_into(_vector(q, N_COORDS, "q"), out)
        return out

    def forward_dynamics(self, q: np.ndarray, qd: np.ndarray, generalized_force: np.ndarray) -> np.ndarray:
        """qdd from M qdd + C qd + g = generalized_force."""
        qd = _vector(qd, N_COORDS, "qd")
        mass, coriolis, gravity = self.dynamics_terms(q, qd)
        return np.linalg.solve(
            mass, _vector(generalized_force, N_COORDS, "generalized_force") - coriolis @ qd - gravity
        )

    def allocation_matrix(self) -> np.ndarray:
        return self.params.allocation_matrix

    def generalized_force(self, q: np.ndarray, thrusts: np.ndarray, joint_torques: np.ndarray) -> np.ndarray:
        out = np.empty(N_COORDS)
        generalized_force_into(
            _vector(q, N_COORDS, "q"),
            _vector(thrusts, N_ROTORS, "thrusts"),
            _vector(joint_torques, N_JOINTS, "joint_torques"),
            self.packed_params,
            out,
        )
        return out


def warm_up() -> float:
    """Compile (or load from Numba's cache) every kernel once; returns the seconds taken."""
    start = time.perf_counter()
    model = FastODQuadModel(ODQuadParams.default())
    q = np.zeros(N_COORDS)
    qd = np.zeros(N_COORDS)
    model.mass_matrix(q)
    model.coriolis_matrix(q, qd)
    model.gravity_vector(q)
    model.bias_forces(q, qd)
    model.dynamics_terms(q, qd)
    model.contact_jacobian(q)
    model.generalized_force(q, np.zeros(N_ROTORS), np.zeros(N_JOINTS))
    model.rotations(q)
    model.rotational_axes(q)
    return time.perf_counter() - start
