"""Euler–Lagrange model of the ODQuad (paper eqs. 3–13, docs/model.md §2–§4): the reference definition.

Pure NumPy, no simulator. Coordinates q = [p0 (3), phi0 = (phi, theta, psi) (3),
delta = (alpha, beta) (2)]. This module is written for clarity and is the definition
against which the compiled kernels in :mod:`odquad_gym.fast` are tested.

Derivatives of M use one identity: for a rotational coordinate k upstream of body i
in the chain psi -> theta -> phi -> alpha -> beta, dR_i/dq_k = S(a_k) R_i, where a_k
is the world axis of coordinate k (a column of the angular Jacobian). The same holds
for every axis and lever arm attached downstream of k.
"""

from __future__ import annotations

import numpy as np

from odquad_gym.params import ODQuadParams
from odquad_gym.rotations import euler_rate_matrix, rot_x, rot_y, rpy_to_matrix, skew

N_COORDS = 8
POSITION = slice(0, 3)
ATTITUDE = slice(3, 6)
JOINTS = slice(6, 8)

# Rotational coordinates (indices into q) in kinematic-chain order, outermost first.
_CHAIN = (5, 4, 3, 6, 7)
# Rotational coordinates that move body i (platform, mobile frame, rotor frame).
_BODY_COORDS = ((5, 4, 3), (5, 4, 3, 6), (5, 4, 3, 6, 7))


def _upstream(k: int, j: int) -> bool:
    """True when rotational coordinate k comes strictly before j in the chain."""
    return _CHAIN.index(k) < _CHAIN.index(j)


class ODQuadModel:
    """M(q), C(q, qd), g(q), Jacobians and the actuator map (paper eqs. 3–13)."""

    def __init__(self, params: ODQuadParams | None = None) -> None:
        self.params = params if params is not None else ODQuadParams.default()
        p = self.params
        self._gravity_force = np.array([0.0, 0.0, p.gravity])

    # ------------------------------------------------------------ kinematics
    def rotations(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """R0, R1, R2: world orientation of platform, mobile frame, rotor frame."""
        r0 = rpy_to_matrix(q[ATTITUDE])
        r1 = r0 @ rot_x(q[6])
        r2 = r1 @ rot_y(q[7])
        return r0, r1, r2

    def rotational_axes(self, q: np.ndarray) -> np.ndarray:
        """World axes a_k of the rotational coordinates, shape (8, 3); rows 0-2 are zero.

        Rows 3-5 are the columns of T(phi0); row 6 is x0, row 7 is y1.
        """
        r0, r1, _ = self.rotations(q)
        axes = np.zeros((N_COORDS, 3))
        axes[3:6] = euler_rate_matrix(q[ATTITUDE]).T
        axes[6] = r0[:, 0]
        axes[7] = r1[:, 1]
        return axes

    def angular_jacobians(self, q: np.ndarray) -> np.ndarray:
        """J_Oi (3, 3, 8): omega_i = J_Oi qd for bodies i = 0, 1, 2."""
        axes = self.rotational_axes(q)
        jacobians = np.zeros((3, 3, N_COORDS))
        for body, coords in enumerate(_BODY_COORDS):
            for k in coords:
                jacobians[body, :, k] = axes[k]
        return jacobians

    def com_offsets_world(self, q: np.ndarray) -> np.ndarray:
        """rho_i = R_i r_i (3, 3): CoM of body i relative to O, world frame."""
        return np.stack([rot @ r for rot, r in zip(self.rotations(q), self.params.com)])

    def position_jacobians(self, q: np.ndarray) -> np.ndarray:
        """J_Pi (3, 3, 8): CoM velocity of body i = J_Pi qd."""
        angular = self.angular_jacobians(q)
        offsets = self.com_offsets_world(q)
        jacobians = np.zeros((3, 3, N_COORDS))
        for body in range(3):
            jacobians[body, :, POSITION] = np.eye(3)
            jacobians[body, :, 3:] = -skew(offsets[body]) @ angular[body, :, 3:]
        return jacobians

    def world_inertias(self, q: np.ndarray) -> np.ndarray:
        """R_i I_i R_i^T (3, 3, 3)."""
        return np.stack([rot @ inertia @ rot.T for rot, inertia in zip(self.rotations(q), self.params.inertia)])

    # -------------------------------------------------------------- dynamics
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q) = sum_i m_i J_Pi^T J_Pi + J_Oi^T (R_i I_i R_i^T) J_Oi, (8, 8)."""
        jp = self.position_jacobians(q)
        jo = self.angular_jacobians(q)
        inertias = self.world_inertias(q)
        mass = np.zeros((N_COORDS, N_COORDS))
        for body in range(3):
            mass += self.params.mass[body] * jp[body].T @ jp[body]
            mass += jo[body].T @ inertias[body] @ jo[body]
        return mass

    def mass_matrix_derivatives(self, q: np.ndarray) -> np.ndarray:
        """dM[k] = dM/dq_k, shape (8, 8, 8); zero for the position coordinates."""
        axes = self.rotational_axes(q)
        jp = self.position_jacobians(q)
        jo = self.angular_jacobians(q)
        offsets = self.com_offsets_world(q)
        inertias = self.world_inertias(q)
        derivatives = np.zeros((N_COORDS, N_COORDS, N_COORDS))
        for k in _CHAIN:
            a_k = axes[k]
            s_k = skew(a_k)
            for body, coords in enumerate(_BODY_COORDS):
                if k not in coords:
                    continue
                d_jo = np.zeros((3, N_COORDS))
                for j in coords:
                    if _upstream(k, j):
                        d_jo[:, j] = np.cross(a_k, axes[j])
                d_offset = np.cross(a_k, offsets[body])
                # J_Pi[:, j] = a_j x rho_i for rotational j
                d_jp = np.zeros((3, N_COORDS))
                for j in coords:
                    d_jp[:, j] = np.cross(d_jo[:, j], offsets[body]) + np.cross(axes[j], d_offset)
                d_inertia = s_k @ inertias[body] - inertias[body] @ s_k
                m = self.params.mass[body]
                term = m * (d_jp.T @ jp[body] + jp[body].T @ d_jp)
                term += d_jo.T @ inertias[body] @ jo[body] + jo[body].T @ inertias[body] @ d_jo
                term += jo[body].T @ d_inertia @ jo[body]
                derivatives[k] += term
        return derivatives

    def coriolis_matrix(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """C(q, qd) from the Christoffel symbols (M_dot - 2C skew-symmetric).

        C = 1/2 (M_dot + A - A^T) with A[:, j] = (dM/dq_j) qd.
        """
        derivatives = self.mass_matrix_derivatives(q)
        mass_dot = np.tensordot(qd, derivatives, axes=(0, 0))
        columns = derivatives @ qd  # row j is (dM/dq_j) qd
        a = columns.T
        return 0.5 * (mass_dot + a - a.T)

    def gravity_vector(self, q: np.ndarray) -> np.ndarray:
        """g(q) = sum_i m_i J_Pi^T [0, 0, g0]."""
        jp = self.position_jacobians(q)
        return sum(self.params.mass[b] * jp[b].T @ self._gravity_force for b in range(3))

    def bias_forces(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """C(q, qd) qd + g(q)."""
        return self.coriolis_matrix(q, qd) @ qd + self.gravity_vector(q)

    def forward_dynamics(self, q: np.ndarray, qd: np.ndarray, generalized_force: np.ndarray) -> np.ndarray:
        """qdd from M qdd + C qd + g = generalized_force."""
        return np.linalg.solve(self.mass_matrix(q), generalized_force - self.bias_forces(q, qd))

    # ------------------------------------------------------ contact, actuation
    def contact_point_offset(self, q: np.ndarray) -> np.ndarray:
        """R0 r_c: gripper point relative to O, world frame."""
        return rpy_to_matrix(q[ATTITUDE]) @ self.params.contact_offset

    def contact_jacobian(self, q: np.ndarray) -> np.ndarray:
        """J_C (6, 8): [contact point velocity; platform angular velocity] = J_C qd."""
        t = euler_rate_matrix(q[ATTITUDE])
        jacobian = np.zeros((6, N_COORDS))
        jacobian[0:3, POSITION] = np.eye(3)
        jacobian[0:3, ATTITUDE] = -skew(self.contact_point_offset(q)) @ t
        jacobian[3:6, ATTITUDE] = t
        return jacobian

    def allocation_matrix(self) -> np.ndarray:
        """N (4, 4): [f_z; mu2] = N sigma in the rotor frame."""
        return self.params.allocation_matrix

    def generalized_force(self, q: np.ndarray, thrusts: np.ndarray, joint_torques: np.ndarray) -> np.ndarray:
        """eta (paper eqs. 9–13, docs/model.md §4) for rotor thrusts sigma (4,) and servo torques tau_c (2,)."""
        _, _, r2 = self.rotations(q)
        wrench_rotor = self.params.allocation_matrix @ thrusts  # [f_z, mu2]
        force = r2[:, 2] * wrench_rotor[0]
        moment = r2 @ wrench_rotor[1:]
        axes = self.rotational_axes(q)
        eta = np.empty(N_COORDS)
        eta[POSITION] = force
        eta[ATTITUDE] = axes[3:6] @ moment  # T^T mu_w
        eta[6] = axes[6] @ moment + joint_torques[0]
        eta[7] = axes[7] @ moment + joint_torques[1]
        return eta

    def kinetic_energy(self, q: np.ndarray, qd: np.ndarray) -> float:
        return 0.5 * float(qd @ self.mass_matrix(q) @ qd)

    def potential_energy(self, q: np.ndarray) -> float:
        offsets = self.com_offsets_world(q)
        heights = q[2] + offsets[:, 2]
        return float(self.params.gravity * self.params.mass @ heights)
