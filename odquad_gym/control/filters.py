"""Discrete filters used by the controller: all exact (zero-order-hold) discretizations."""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm


class StateVariableDifferentiator:
    """Third-order state-variable filter giving a reference and two smooth derivatives.

    The jerk of the filtered signal is a0 (x - x_f) - a1 x_f' - a2 x_f'', with unit DC
    gain and poles (s + w)(s^2 + 2 zeta w s + w^2). In a second-order
    filter x_f'' = w^2 (x - x_f) - 2 zeta w x_f' the raw input reaches x_f'' directly, and with the paper's
    noise (1e-2 m, 1e-2 rad) the joint-reference noise (~0.03 rad) becomes ~100 rad/s^2
    of feedforward acceleration, which M_phi_delta couples into the rotor moments
    (several N of thrust noise). One more state keeps x_f'' a state, so noise enters only
    at the jerk level. Discretized exactly (zero-order hold).
    """

    def __init__(self, size: int, natural_frequency: float, damping: float, dt: float) -> None:
        self.size = size
        w = natural_frequency
        a0 = w * w * w
        a1 = w * w + 2.0 * damping * w * w
        a2 = w + 2.0 * damping * w
        continuous = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-a0, -a1, -a2]])
        augmented = np.zeros((4, 4))
        augmented[:3, :3] = continuous
        augmented[2, 3] = a0
        discrete = expm(augmented * dt)
        self.transition = discrete[:3, :3].copy()
        self.input_gain = discrete[:3, 3].copy()
        self.state = np.zeros((3, size))  # rows: value, rate, acceleration

    def reset(self, value: np.ndarray) -> None:
        self.state[:] = 0.0
        self.state[0] = value

    def update(self, signal: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Feed one sample; returns (value, rate, acceleration) at this sample, then advances."""
        value, rate, acceleration = self.state.copy()
        self.state = self.transition @ self.state + np.outer(self.input_gain, signal)
        return value, rate, acceleration


class FirstOrderLag:
    """y' = (u - y) / tau, exact for a held input; tau = 0 passes the input through."""

    def __init__(self, size: int, time_constant: float, dt: float) -> None:
        self.blend = 1.0 if time_constant <= 0 else 1.0 - np.exp(-dt / time_constant)
        self.value = np.zeros(size)

    def reset(self, value: np.ndarray) -> None:
        self.value = np.array(value, dtype=float)

    def update(self, command: np.ndarray) -> np.ndarray:
        self.value = self.value + self.blend * (command - self.value)
        return self.value
