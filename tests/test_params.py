from pathlib import Path

import numpy as np
import pytest
import yaml

from odquad_gym.params import DEFAULT_VEHICLE_FILE, ODQuadParams


def _write(tmp_path: Path, changes: dict, drop: str | None = None) -> Path:
    data = yaml.safe_load(DEFAULT_VEHICLE_FILE.read_text())
    data.update(changes)
    if drop:
        data.pop(drop)
    path = tmp_path / "vehicle.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_default_matches_spec_table(params):
    assert params.mass.tolist() == [1.10, 0.25, 0.85]
    assert params.total_mass == pytest.approx(2.2)
    assert params.joint_limit == pytest.approx(np.radians(25.0))
    assert np.allclose(np.diagonal(params.inertia, axis1=1, axis2=2)[2], [0.018, 0.018, 0.034])
    assert params.contact_offset.tolist() == [0.0, 0.0, -0.15]


def test_allocation_round_trip(params):
    assert np.allclose(params.allocation_inverse @ params.allocation_matrix, np.eye(4), atol=1e-14)


def test_hover_thrust_balances_weight(params):
    assert 4 * params.hover_thrust == pytest.approx(params.total_mass * params.gravity)


def test_fields_are_read_only(params):
    with pytest.raises(ValueError):
        params.mass[0] = 3.0


@pytest.mark.parametrize(
    ("changes", "drop", "fragment"),
    [
        ({}, "arm_length", "missing key 'arm_length'"),
        ({"wingspan": 1.0}, None, "unknown key 'wingspan'"),
        ({"mass": [1.0, 0.2]}, None, "mass: expected shape (3,)"),
        ({"mass": [1.0, -0.2, 0.8]}, None, "mass: every body mass must be positive"),
        ({"inertia": [[0.01, 0.01, -0.01], [0.004, 0.003, 0.006], [0.018, 0.018, 0.034]]}, None, "inertia[0]"),
        ({"joint_limit_deg": 95.0}, None, "joint_limit"),
        ({"joint_limit_deg": 0.0}, None, "joint_limit"),
        ({"com": [[0, 0], [0, 0], [0, 0]]}, None, "com: expected shape (3, 3)"),
        ({"max_thrust": 2.0}, None, "max_thrust"),
        ({"arm_length": "long"}, None, "arm_length: expected a number"),
    ],
)
def test_bad_vehicle_file_names_the_key(tmp_path, changes, drop, fragment):
    with pytest.raises(ValueError) as error:
        ODQuadParams.from_yaml(_write(tmp_path, changes, drop))
    assert fragment in str(error.value)


def test_missing_file_is_a_value_error(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        ODQuadParams.from_yaml(tmp_path / "nope.yaml")


def test_actuator_bounds_and_hover_command_are_derived_once(params):
    lower, upper, hover = params.actuator_lower, params.actuator_upper, params.hover_command
    assert lower.tolist() == [0.0] * 4 + [-params.max_joint_torque] * 2
    assert upper.tolist() == [params.max_thrust] * 4 + [params.max_joint_torque] * 2
    assert hover[:4].sum() == pytest.approx(params.total_mass * params.gravity) and not hover[4:].any()
    assert np.all((lower <= hover) & (hover <= upper))
    for array in (lower, upper, hover):
        assert not array.flags.writeable  # shared by the loop, the reward and the action modes
    changed = params.replace(max_thrust=2 * params.max_thrust)
    assert changed.actuator_upper[0] == 2 * params.max_thrust  # follows the parameters, no stale copy
