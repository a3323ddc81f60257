"""Physical parameters of the ODQuad as data (docs/model.md; the values in configs/vehicle/odquad.yaml).

``ODQuadParams.default()`` reads ``configs/vehicle/odquad.yaml``; ``from_yaml`` reads
any file of the same schema. Derived quantities (allocation matrix, its inverse, total
mass, hover thrust) are computed once here and nowhere else.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from odquad_gym.config import CONFIG_DIR, as_array, as_float, check_keys, load_yaml

DEFAULT_VEHICLE_FILE = CONFIG_DIR / "vehicle" / "odquad.yaml"

# YAML key -> dataclass field. Joint limit is written in degrees in the file for
# readability and kept in radians in the dataclass, as everywhere in the code.
_YAML_KEYS = (
    "mass",
    "com",
    "inertia",
    "arm_length",
    "drag_ratio",
    "max_thrust",
    "max_joint_torque",
    "joint_limit_deg",
    "gravity",
    "contact_offset",
    "motor_time_constant",
    "joint_friction",
)


def _frozen(array: np.ndarray) -> np.ndarray:
    array = np.array(array, dtype=float)
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class ODQuadParams:
    """Mass, geometry and actuator limits of the three-body ODQuad (SI units).

    Body index 0 = platform, 1 = mobile frame (between the joints), 2 = rotor frame.
    ``com[i]`` is the CoM offset r_i from the common origin O in body i's own frame;
    ``inertia[i]`` is the inertia about that CoM in body i's frame.
    """

    mass: np.ndarray  # (3,) kg
    com: np.ndarray  # (3, 3) m
    inertia: np.ndarray  # (3, 3, 3) kg m^2
    arm_length: float  # m, rotor distance from O2
    drag_ratio: float  # m, c = gamma_d / gamma_t
    max_thrust: float  # N per rotor
    max_joint_torque: float  # N m per servo
    joint_limit: float  # rad, symmetric gimbal limit
    gravity: float = 9.81  # m/s^2
    contact_offset: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, -0.15]))  # m, in platform frame
    motor_time_constant: float = 0.02  # s, first-order rotor thrust lag
    joint_friction: float = 0.02  # N m s / rad, viscous, plant only

    def __post_init__(self) -> None:
        mass = as_array("mass", self.mass, (3,))
        if np.any(mass <= 0):
            raise ValueError(f"mass: every body mass must be positive, got {mass.tolist()}")
        com = as_array("com", self.com, (3, 3))
        inertia = np.asarray(self.inertia, dtype=float)
        if inertia.shape == (3, 3):  # diagonal inertias, one row per body
            inertia = np.stack([np.diag(row) for row in inertia])
        inertia = as_array("inertia", inertia, (3, 3, 3))
        for body, tensor in enumerate(inertia):
            if not np.allclose(tensor, tensor.T, atol=1e-12):
                raise ValueError(f"inertia[{body}]: must be symmetric, got {tensor.tolist()}")
            eigenvalues = np.linalg.eigvalsh(tensor)
            if eigenvalues.min() <= 0:
                raise ValueError(
                    f"inertia[{body}]: must be positive definite, got eigenvalues {eigenvalues.tolist()}"
                )
            a, b, c = np.sort(eigenvalues)
            if a + b < c * (1 - 1e-9):
                raise ValueError(f"inertia[{body}]: violates the triangle inequality, eigenvalues {eigenvalues.tolist()}")
        object.__setattr__(self, "mass", _frozen(mass))
        object.__setattr__(self, "com", _frozen(com))
        object.__setattr__(self, "inertia", _frozen(inertia))
        object.__setattr__(self, "contact_offset", _frozen(as_array("contact_offset", self.contact_offset, (3,))))
        for name, low_open in (
            ("arm_length", True),
            ("drag_ratio", True),
            ("max_thrust", True),
            ("max_joint_torque", True),
            ("gravity", False),
            ("motor_time_constant", False),
            ("joint_friction", False),
        ):
            object.__setattr__(self, name, as_float(name, getattr(self, name), low=0.0, low_open=low_open))
        limit = as_float("joint_limit", self.joint_limit)
        if not 0.0 < limit < np.pi / 2:
            raise ValueError(
                f"joint_limit: {limit!r} rad ({np.degrees(limit):.3f} deg) is outside the allowed range (0, 90) deg"
            )
        object.__setattr__(self, "joint_limit", limit)
        if self.max_thrust * 4 <= self.total_mass * self.gravity:
            raise ValueError(
                f"max_thrust: {self.max_thrust} N per rotor cannot lift {self.total_mass:.3f} kg"
            )

    # ----------------------------------------------------------------- derived
    @property
    def total_mass(self) -> float:
        return float(self.mass.sum())

    @property
    def hover_thrust(self) -> float:
        """Per-rotor thrust (N) that holds the vehicle still with level joints."""
        return self.total_mass * self.gravity / 4.0

    @property
    def actuator_lower(self) -> np.ndarray:
        """Lower bounds of the actuator command [sigma_1..4 (N), tau_alpha, tau_beta (N m)]: rotors only push."""
        return _read_only(np.concatenate([np.zeros(4), np.full(2, -self.max_joint_torque)]))

    @property
    def actuator_upper(self) -> np.ndarray:
        """Upper bounds of the actuator command, same order as :attr:`actuator_lower`."""
        return _read_only(np.concatenate([np.full(4, self.max_thrust), np.full(2, self.max_joint_torque)]))

    @property
    def hover_command(self) -> np.ndarray:
        """The actuator command that holds the vehicle still with level joints: hover thrust x 4, no servo torque."""
        return _read_only(np.concatenate([np.full(4, self.hover_thrust), np.zeros(2)]))

    @property
    def allocation_matrix(self) -> np.ndarray:
        """N of the paper's eq. (12): [f_z; mu2] = N sigma."""
        return _allocation(self.arm_length, self.drag_ratio)

    @property
    def allocation_inverse(self) -> np.ndarray:
        return _allocation_inverse(self.arm_length, self.drag_ratio)

    # ------------------------------------------------------------ construction
    @classmethod
    def default(cls) -> ODQuadParams:
        return cls.from_yaml(DEFAULT_VEHICLE_FILE)

    @classmethod
    def from_yaml(cls, path: str | Path) -> ODQuadParams:
        return cls.from_dict(load_yaml(path), where=str(path))

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = "vehicle parameters") -> ODQuadParams:
        check_keys(data, _YAML_KEYS, where, required=_YAML_KEYS)
        values = dict(data)
        values["joint_limit"] = np.radians(as_float("joint_limit_deg", values.pop("joint_limit_deg")))
        return cls(**values)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for item in fields(self):
            value = getattr(self, item.name)
            out[item.name] = value.tolist() if isinstance(value, np.ndarray) else value
        out["joint_limit_deg"] = float(np.degrees(out.pop("joint_limit")))
        return out

    def replace(self, **changes: Any) -> ODQuadParams:
        values = {item.name: getattr(self, item.name) for item in fields(self)}
        unknown = sorted(set(changes) - set(values))
        if unknown:
            raise ValueError(f"unknown vehicle parameter {unknown[0]!r}; allowed: {sorted(values)}")
        values.update(changes)
        return ODQuadParams(**values)


def _read_only(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array


def _allocation(arm: float, drag: float) -> np.ndarray:
    matrix = np.array(
        [
            [1.0, 1.0, 1.0, 1.0],
            [0.0, arm, 0.0, -arm],
            [-arm, 0.0, arm, 0.0],
            [drag, -drag, drag, -drag],
        ]
    )
    matrix.setflags(write=False)
    return matrix


def _allocation_inverse(arm: float, drag: float) -> np.ndarray:
    inverse = np.linalg.inv(_allocation(arm, drag))
    inverse.setflags(write=False)
    return inverse
