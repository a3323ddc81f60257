"""The compiled fast path against the NumPy reference model, method by method."""

import numpy as np
import pytest

from odquad_gym.fast import FastODQuadModel, warm_up
from odquad_gym.model import ODQuadModel
from odquad_gym.rotations import rpy_to_matrix
from tests.conftest import random_state

# random states per comparison: each call of the readable model is Python (about 1 ms for the Coriolis
# matrix), so 48 states x 2 vehicles keep the edit loop short while covering the joint and attitude ranges
N_STATES = 48
TOLERANCE = 1e-12
FORWARD_DYNAMICS_TOLERANCE = 1e-9


def _generic_params(params):
    """Off-axis CoMs, full (non-diagonal) inertias and an off-axis gripper.

    The default airframe has every CoM on the z axis and diagonal inertias, which
    would hide a transposed rotation or a dropped cross term.
    """
    principal = np.array([[0.012, 0.015, 0.020], [0.004, 0.003, 0.006], [0.018, 0.020, 0.034]])
    frames = [rpy_to_matrix(np.array(angles)) for angles in ((0.3, -0.2, 0.5), (-0.4, 0.1, 0.9), (0.2, 0.6, -0.3))]
    inertia = np.stack([frame @ np.diag(values) @ frame.T for frame, values in zip(frames, principal)])
    inertia = 0.5 * (inertia + inertia.transpose(0, 2, 1))  # exact symmetry for the validator
    com = np.array([[0.010, -0.020, -0.060], [0.005, 0.000, 0.010], [-0.010, 0.020, 0.030]])
    return params.replace(com=com, inertia=inertia, contact_offset=np.array([0.02, -0.01, -0.15]))


@pytest.fixture(scope="module", params=["default", "generic"])
def models(request, params):
    vehicle = params if request.param == "default" else _generic_params(params)
    return ODQuadModel(vehicle), FastODQuadModel(vehicle)


@pytest.fixture(scope="module")
def states():
    rng = np.random.default_rng(11)
    return [random_state(rng) for _ in range(N_STATES)]


def _worst_error(reference_values, fast_values) -> float:
    worst = 0.0
    for expected, actual in zip(reference_values, fast_values, strict=True):
        assert actual.shape == expected.shape
        worst = max(worst, float(np.abs(actual - expected).max()))
    return worst


# Each method of the fast model equals the reference method of the same name.
_STATE_METHODS = {
    "mass_matrix": lambda model, q, qd: model.mass_matrix(q),
    "coriolis_matrix": lambda model, q, qd: model.coriolis_matrix(q, qd),
    "gravity_vector": lambda model, q, qd: model.gravity_vector(q),
    "bias_forces": lambda model, q, qd: model.bias_forces(q, qd),
    "contact_jacobian": lambda model, q, qd: model.contact_jacobian(q),
}


@pytest.mark.parametrize("method", sorted(_STATE_METHODS))
def test_method_matches_reference(models, states, method):
    reference, fast = models
    call = _STATE_METHODS[method]
    expected = [call(reference, q, qd) for q, qd in states]
    assert _worst_error(expected, [call(fast, q, qd) for q, qd in states]) <= TOLERANCE


def test_generalized_force_matches_reference(models, states):
    reference, fast = models
    vehicle = reference.params
    rng = np.random.default_rng(12)
    inputs = [
        (q, rng.uniform(0.0, vehicle.max_thrust, 4), rng.uniform(-1, 1, 2) * vehicle.max_joint_torque)
        for q, _ in states
    ]
    expected = [reference.generalized_force(*args) for args in inputs]
    assert _worst_error(expected, [fast.generalized_force(*args) for args in inputs]) <= TOLERANCE


def test_rotations_match_reference(models, states):
    reference, fast = models
    expected = [np.stack(reference.rotations(q)) for q, _ in states]
    assert _worst_error(expected, [np.stack(fast.rotations(q)) for q, _ in states]) <= TOLERANCE


def test_rotational_axes_match_reference(models, states):
    reference, fast = models
    expected = [reference.rotational_axes(q) for q, _ in states]
    assert _worst_error(expected, [fast.rotational_axes(q) for q, _ in states]) <= TOLERANCE


def test_forward_dynamics_matches_reference(models, states):
    reference, fast = models
    rng = np.random.default_rng(13)
    inputs = [(q, qd, rng.normal(size=8)) for q, qd in states]
    expected = [reference.forward_dynamics(*args) for args in inputs]
    # solve() amplifies the 1e-16 differences in M by its condition number
    assert _worst_error(expected, [fast.forward_dynamics(*args) for args in inputs]) <= FORWARD_DYNAMICS_TOLERANCE


def test_allocation_matrix_matches_reference(models):
    reference, fast = models
    assert np.array_equal(fast.allocation_matrix(), reference.allocation_matrix())


def test_dynamics_terms_match_separate_references(models, states):
    reference, fast = models
    worst = 0.0
    for q, qd in states:
        mass, coriolis, gravity = fast.dynamics_terms(q, qd)
        expected = (reference.mass_matrix(q), reference.coriolis_matrix(q, qd), reference.gravity_vector(q))
        worst = max(worst, _worst_error(expected, (mass, coriolis, gravity)))
    assert worst <= TOLERANCE


def test_dynamics_terms_returns_the_same_buffers_every_call(models, states):
    """Documented contract: views of internal buffers, overwritten by the next call."""
    _, fast = models
    (q0, qd0), (q1, qd1) = states[:2]
    first = fast.dynamics_terms(q0, qd0)
    mass_before = first[0].copy()
    second = fast.dynamics_terms(q1, qd1)
    assert all(a is b for a, b in zip(first, second, strict=True))
    assert not np.array_equal(first[0], mass_before)


def test_reference_named_methods_return_independent_arrays(models, states):
    _, fast = models
    (q0, _), (q1, _) = states[:2]
    mass = fast.mass_matrix(q0)
    kept = mass.copy()
    fast.mass_matrix(q1)
    assert np.array_equal(mass, kept)


def test_wrong_input_shape_is_rejected(models):
    """The kernels do not bounds-check, so the wrapper must refuse short vectors."""
    _, fast = models
    with pytest.raises(ValueError, match="q: expected shape"):
        fast.mass_matrix(np.zeros(7))


def test_warm_up_returns_seconds():
    seconds = warm_up()
    assert isinstance(seconds, float) and seconds >= 0.0
