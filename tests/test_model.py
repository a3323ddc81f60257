"""The analytic Euler–Lagrange model against its own properties and against MuJoCo."""

import numpy as np
import pytest

from odquad_gym.plant import ODQuadPlant, SceneGeometry
from odquad_gym.plant.compare import mujoco_dynamics_terms
from tests.conftest import random_state

N_STATES = 120


@pytest.fixture(scope="module")
def bare_plant(params):
    return ODQuadPlant(params, SceneGeometry(with_object=False))


def test_state_round_trip_through_mujoco(bare_plant):
    rng = np.random.default_rng(3)
    for _ in range(20):
        q, qd = random_state(rng)
        bare_plant.set_state(q, qd)
        q_back, qd_back = bare_plant.state()
        assert np.allclose(q_back, q, atol=1e-12) and np.allclose(qd_back, qd, atol=1e-10)


def test_mass_matrix_equals_mujoco(model, bare_plant):
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(N_STATES):
        q, qd = random_state(rng)
        mass_mj, _ = mujoco_dynamics_terms(bare_plant, q, qd)
        worst = max(worst, np.abs(model.mass_matrix(q) - mass_mj).max())
    assert worst <= 1e-9


def test_bias_forces_equal_mujoco(model, bare_plant):
    rng = np.random.default_rng(1)
    worst = 0.0
    for _ in range(N_STATES):
        q, qd = random_state(rng)
        _, bias_mj = mujoco_dynamics_terms(bare_plant, q, qd)
        worst = max(worst, np.abs(model.coriolis_matrix(q, qd) @ qd + model.gravity_vector(q) - bias_mj).max())
    assert worst <= 1e-9


def test_gravity_vector_equals_mujoco_at_rest(model, bare_plant):
    rng = np.random.default_rng(2)
    for _ in range(N_STATES):
        q, _ = random_state(rng)
        _, bias_mj = mujoco_dynamics_terms(bare_plant, q, np.zeros(8))
        assert np.abs(model.gravity_vector(q) - bias_mj).max() <= 1e-9


def test_mass_matrix_symmetric_positive_definite(model):
    rng = np.random.default_rng(4)
    for _ in range(N_STATES):
        q, _ = random_state(rng)
        mass = model.mass_matrix(q)
        assert np.allclose(mass, mass.T, atol=1e-14)
        assert np.linalg.eigvalsh(mass).min() > 0


def test_mass_matrix_derivative_matches_finite_difference(model):
    rng = np.random.default_rng(5)
    q, _ = random_state(rng)
    derivatives = model.mass_matrix_derivatives(q)
    step = 1e-6
    for k in range(8):
        dq = np.zeros(8)
        dq[k] = step
        numeric = (model.mass_matrix(q + dq) - model.mass_matrix(q - dq)) / (2 * step)
        assert np.abs(numeric - derivatives[k]).max() < 1e-8


def test_mdot_minus_2c_is_skew_symmetric(model):
    rng = np.random.default_rng(6)
    step = 1e-6
    for _ in range(20):
        q, qd = random_state(rng)
        # finite-difference M_dot along the motion, independent of the analytic dM
        mass_dot = (model.mass_matrix(q + step * qd) - model.mass_matrix(q - step * qd)) / (2 * step)
        residual = mass_dot - 2 * model.coriolis_matrix(q, qd)
        assert np.abs(residual + residual.T).max() < 1e-7


def test_contact_jacobian_maps_platform_velocity(model):
    """J_C qd is the gripper point's velocity and the platform's angular velocity."""
    rng = np.random.default_rng(7)
    q, qd = random_state(rng)
    step = 1e-6
    numeric_velocity = (
        (q[0:3] + step * qd[0:3] + model.contact_point_offset(q + step * qd))
        - (q[0:3] - step * qd[0:3] + model.contact_point_offset(q - step * qd))
    ) / (2 * step)
    twist = model.contact_jacobian(q) @ qd
    assert np.allclose(twist[0:3], numeric_velocity, atol=1e-8)
    assert np.allclose(twist[3:6], model.angular_jacobians(q)[0] @ qd, atol=1e-12)
