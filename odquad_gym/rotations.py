"""Rotation conventions (docs/model.md §2), in one place.

R0 = Rz(psi) Ry(theta) Rx(phi) (roll-pitch-yaw), R1 = R0 Rx(alpha), R2 = R1 Ry(beta).
omega0 = T(phi0) phid0 with T's columns the world axes of the three Euler rotations.
"""

from __future__ import annotations

import numpy as np


def rot_x(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rpy_to_matrix(rpy: np.ndarray) -> np.ndarray:
    """R0 = Rz(psi) Ry(theta) Rx(phi) for rpy = (phi, theta, psi)."""
    phi, theta, psi = rpy
    return rot_z(psi) @ rot_y(theta) @ rot_x(phi)


def matrix_to_rpy(rotation: np.ndarray) -> np.ndarray:
    """Inverse of :func:`rpy_to_matrix` on theta in (-pi/2, pi/2)."""
    theta = -np.arcsin(np.clip(rotation[2, 0], -1.0, 1.0))
    phi = np.arctan2(rotation[2, 1], rotation[2, 2])
    psi = np.arctan2(rotation[1, 0], rotation[0, 0])
    return np.array([phi, theta, psi])


def euler_rate_matrix(rpy: np.ndarray) -> np.ndarray:
    """T(phi0): world angular velocity omega0 = T @ (phid, thetad, psid)."""
    _, theta, psi = rpy
    ct, st = np.cos(theta), np.sin(theta)
    cp, sp = np.cos(psi), np.sin(psi)
    return np.array([[cp * ct, -sp, 0.0], [sp * ct, cp, 0.0], [-st, 0.0, 1.0]])


def body_rate_matrix(rpy: np.ndarray) -> np.ndarray:
    """E(phi0) = R0^T T(phi0): platform-frame angular velocity = E @ rpy_rate."""
    phi, theta, _ = rpy
    cf, sf = np.cos(phi), np.sin(phi)
    ct, st = np.cos(theta), np.sin(theta)
    return np.array([[1.0, 0.0, -st], [0.0, cf, ct * sf], [0.0, -sf, ct * cf]])


def body_rate_matrix_dot(rpy: np.ndarray, rpy_rate: np.ndarray) -> np.ndarray:
    """Time derivative of :func:`body_rate_matrix` along rpy_rate."""
    phi, theta, _ = rpy
    phid, thetad, _ = rpy_rate
    cf, sf = np.cos(phi), np.sin(phi)
    ct, st = np.cos(theta), np.sin(theta)
    return np.array(
        [
            [0.0, 0.0, -ct * thetad],
            [0.0, -sf * phid, -st * sf * thetad + ct * cf * phid],
            [0.0, -cf * phid, -st * cf * thetad - ct * sf * phid],
        ]
    )


def skew(v: np.ndarray) -> np.ndarray:
    """S(v) with S(v) @ w = v x w."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def quat_to_matrix(quat: np.ndarray) -> np.ndarray:
    """Rotation matrix of a unit quaternion (w, x, y, z), MuJoCo's order."""
    w, x, y, z = quat / np.linalg.norm(quat)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def rpy_to_quat(rpy: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of Rz(psi) Ry(theta) Rx(phi)."""
    phi, theta, psi = 0.5 * np.asarray(rpy, dtype=float)
    cf, sf = np.cos(phi), np.sin(phi)
    ct, st = np.cos(theta), np.sin(theta)
    cp, sp = np.cos(psi), np.sin(psi)
    return np.array(
        [
            cp * ct * cf + sp * st * sf,
            cp * ct * sf - sp * st * cf,
            cp * st * cf + sp * ct * sf,
            sp * ct * cf - cp * st * sf,
        ]
    )


def quat_to_rpy(quat: np.ndarray) -> np.ndarray:
    return matrix_to_rpy(quat_to_matrix(quat))


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Wrap to [-pi, pi): yaw errors across the +-pi seam stay small. The one definition (the compiled loop has a
    Numba twin, :func:`odquad_gym.control.loop_layout.wrap`, tested equal)."""
    return (angle + np.pi) % (2.0 * np.pi) - np.pi
