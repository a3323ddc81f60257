"""Analytic model vs MuJoCo at random states: the numbers quoted in the docs.

    python -m odquad_gym.plant.compare [--states N] [--seed S]

Prints the max abs difference of M(q), C(q, qd) qd + g(q) and g(q) between
:class:`odquad_gym.model.ODQuadModel` and MuJoCo's ``mj_fullM`` / ``qfrc_bias``,
mapped to the model's coordinates q with qvel = A qd (see :mod:`odquad_gym.plant.plant`).
"""

from __future__ import annotations

import numpy as np

from odquad_gym import cli
from odquad_gym.model import ODQuadModel
from odquad_gym.params import ODQuadParams
from odquad_gym.plant.mjcf import SceneGeometry
from odquad_gym.plant.plant import ODQuadPlant
from odquad_gym.rotations import body_rate_matrix_dot


def mujoco_dynamics_terms(plant: ODQuadPlant, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo's M and C qd + g at (q, qd), mapped to the model's coordinates q (8, 8), (8,).

    With qvel = A qd: M_spec = A^T M A and bias_spec = A^T (qfrc_bias + M A_dot qd).
    """
    plant.set_state(q, qd)
    a = plant.velocity_map(q)
    mass = plant.mujoco_mass_matrix()[:8, :8]
    adot_qd = np.zeros(8)
    adot_qd[3:6] = body_rate_matrix_dot(q[3:6], qd[3:6]) @ qd[3:6]
    return a.T @ mass @ a, a.T @ (plant.data.qfrc_bias[:8] + mass @ adot_qd)


def compare(states: int = 200, seed: int = 0) -> dict[str, float]:
    params = ODQuadParams.default()
    plant = ODQuadPlant(params, SceneGeometry(with_object=False))
    model = ODQuadModel(params)
    rng = np.random.default_rng(seed)
    worst = {"mass_matrix": 0.0, "bias_forces": 0.0, "gravity_vector": 0.0}
    limit = params.joint_limit
    for _ in range(states):
        q = np.concatenate([rng.uniform(-2, 2, 3), rng.uniform(-1.2, 1.2, 3), rng.uniform(-limit, limit, 2)])
        qd = 2.0 * rng.normal(size=8)
        mass, bias = mujoco_dynamics_terms(plant, q, qd)
        worst["mass_matrix"] = max(worst["mass_matrix"], float(np.abs(mass - model.mass_matrix(q)).max()))
        worst["bias_forces"] = max(worst["bias_forces"], float(np.abs(bias - model.bias_forces(q, qd)).max()))
        _, gravity = mujoco_dynamics_terms(plant, q, np.zeros(8))
        worst["gravity_vector"] = max(worst["gravity_vector"], float(np.abs(gravity - model.gravity_vector(q)).max()))
    return worst


def main() -> None:
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    for name, value in compare(args.states, args.seed).items():
        print(f"max |analytic - MuJoCo| {name:>15}: {value:.3e}")


if __name__ == "__main__":
    main()
