"""Momentum-based observer of the contact wrench (paper §6, eqs. 49–53; docs/model.md §6).

nu = M(q) qd, nu_dot = C^T qd - g + eta + J_C^T h_C. The residual r follows
r_dot = K_o (J_C^T h_C - r). In discrete time at the control period Ts:

    y_k   = (nu_k+1 - nu_k) / Ts - (eta_k + C^T qd_k - g_k)     (one-step momentum residual)
    r_k+1 = r_k + lambda (y_k - r_k),   lambda = 1 - exp(-K_o Ts)

which is the integral form of the paper's (52), r_k+1 = K_o (nu_k+1 - nu_0 - I_k+1) with K_o Ts
replaced by its exact-discretization value lambda. For K_o Ts << 1 the two agree;
lambda stays in (0, 1) for any K_o, so the update is stable and does not ring even
where the paper's Table 2 gives K_o Ts = 1 at 1 kHz (x, y, z), at which the plain
Euler form would be a dead-beat, noise-through estimator at the edge of its range.

h_C is recovered with the pseudo-inverse of J_C^T (J_C has full row rank away from
the RPY singularity).

``translational_delay`` (a deviation; the paper's measurements are not late): the
translational momentum comes from the motion capture's linear velocity, which may be
late, while eta is the force applied now (the rotational and joint rates come from the
gyro and the encoders, on board). A commanded change of thrust then reaches the residual
as a spurious force until the late momentum shows it, and with the compensation fed back
this closes a loop whose delay margin is about 1 / K_o (20 ms at Table 2 x 0.05).
Delaying the translational rows of eta by ``translational_delay`` (whole control periods;
the first samples of an episode repeat its first eta) puts both on one clock.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from odquad_gym.control.config import ObserverConfig
from odquad_gym.sensors import Measurement


class MomentumObserver:
    def __init__(self, model, config: ObserverConfig | None = None, dt: float = 1e-3) -> None:
        self.model = model
        self.config = config if config is not None else ObserverConfig.default()
        self.dt = dt
        self.blend = 1.0 - np.exp(-self.config.effective_gains * dt)
        self.residual = np.zeros(8)  # r ~ J_C^T h_C, generalized
        self.wrench = np.zeros(6)  # h_C estimate, world frame, moment about the contact point
        self.generalized_estimate = np.zeros(8)  # J_C^T h_C-hat, what the controller compensates
        self.delay_samples = round(self.config.translational_delay / dt)
        self._momentum: np.ndarray | None = None
        self._model_rate: np.ndarray | None = None
        self._eta_history: deque[np.ndarray] = deque(maxlen=self.delay_samples + 1)

    def reset(self) -> None:
        self.residual[:] = 0.0
        self.wrench[:] = 0.0
        self.generalized_estimate[:] = 0.0
        self._momentum = None
        self._model_rate = None
        self._eta_history.clear()

    def update(self, measurement: Measurement, applied_generalized_force: np.ndarray) -> np.ndarray:
        """Feed the measurement at sample k and eta applied during [k, k+1); returns r."""
        q, qd = measurement.q, measurement.qd
        momentum = self.model.mass_matrix(q) @ qd
        if self._momentum is not None:
            innovation = (momentum - self._momentum) / self.dt - self._model_rate
            self.residual += self.blend * (innovation - self.residual)
            contact_jacobian = self.model.contact_jacobian(q)
            self.wrench = np.linalg.lstsq(contact_jacobian.T, self.residual, rcond=None)[0]
            # the projection drops what a platform-fixed contact cannot explain (joint friction)
            self.generalized_estimate = contact_jacobian.T @ self.wrench
        self._eta_history.append(np.array(applied_generalized_force[0:3], dtype=float))
        eta = np.array(applied_generalized_force, dtype=float)
        eta[0:3] = self._eta_history[0]
        model_rate = eta - self.model.gravity_vector(q)
        if self.config.coriolis:
            model_rate = model_rate + self.model.coriolis_matrix(q, qd).T @ qd
        self._momentum = momentum
        self._model_rate = model_rate
        return self.residual
