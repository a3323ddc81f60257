"""Compiled (Numba) fast path of the Euler–Lagrange model; :mod:`odquad_gym.model` is the definition."""

from odquad_gym.model_kernel import (
    N_PARAMS,
    WORK_ROWS,
    WORK_WIDTH,
    FastODQuadModel,
    bias_forces_into,
    contact_jacobian_into,
    coriolis_matrix_into,
    dynamics_terms_into,
    generalized_force_into,
    gravity_vector_into,
    make_work,
    mass_matrix_into,
    pack_params,
    rotational_axes_into,
    rotations_into,
    warm_up,
)

__all__ = [
    "N_PARAMS",
    "WORK_ROWS",
    "WORK_WIDTH",
    "FastODQuadModel",
    "bias_forces_into",
    "contact_jacobian_into",
    "coriolis_matrix_into",
    "dynamics_terms_into",
    "generalized_force_into",
    "gravity_vector_into",
    "make_work",
    "mass_matrix_into",
    "pack_params",
    "rotational_axes_into",
    "rotations_into",
    "warm_up",
]
