"""The paper's baseline on the MuJoCo plant: controller, observer, allocation, filters."""

import json

import numpy as np
import pytest
import yaml

from odquad_gym.control import ControllerConfig, TwoLoopController
from odquad_gym.control.config import DEFAULT_CONTROLLER_FILE
from odquad_gym.control.filters import StateVariableDifferentiator
from odquad_gym.fast.closed_loop import build_loop
from odquad_gym.plant import SceneGeometry
from odquad_gym.scenarios import free_motion, grasp_transport
from odquad_gym.scenarios.common import run, tracking_metrics
from odquad_gym.trajectories import Hover
from tests.conftest import random_state


def test_paper_gains_are_the_default():
    config = ControllerConfig.default()
    assert config.position.kp.tolist() == [25, 25, 25] and config.position.ki.tolist() == [0.025] * 3
    assert config.attitude.kd.tolist() == [25.5, 25.5, 8.5]
    assert config.joints.ki.tolist() == [150, 150]
    assert config.observer.gains.tolist() == [1000, 1000, 1000, 400, 400, 35, 200, 200]
    assert config.coriolis is False and config.wrench_compensation is True


def test_allocation_reproduces_the_commanded_generalized_force(model, params):
    """allocate() inverts the actuator map: from eta of feasible thrusts/torques, the same thrusts/torques."""
    controller = TwoLoopController(model, ControllerConfig.default())
    rng = np.random.default_rng(20)
    for _ in range(100):
        q, _ = random_state(rng)
        thrusts = rng.uniform(1.0, params.max_thrust - 1.0, 4)
        torques = rng.uniform(-0.8, 0.8, 2) * params.max_joint_torque
        eta = model.generalized_force(q, thrusts, torques)
        command = controller.allocate(q, float(np.linalg.norm(eta[0:3])), eta[3:6], eta[6:8])
        assert np.allclose(command.thrusts, thrusts, atol=1e-10)
        assert np.allclose(command.joint_torques, torques, atol=1e-10)


def test_state_variable_filter_tracks_a_ramp_and_its_derivatives():
    dt = 1e-3
    filt = StateVariableDifferentiator(1, 40.0, 0.8, dt)
    filt.reset(np.zeros(1))
    slope = 0.3
    for k in range(3000):
        _, rate, acceleration = filt.update(np.array([slope * k * dt]))
    assert rate[0] == pytest.approx(slope, rel=1e-6)
    # the zero-order hold of a ramp leaves a small sampled bias (-0.0053 * slope per s here)
    assert acceleration[0] == pytest.approx(0.0, abs=0.01 * slope)


def test_closed_loop_holds_hover_under_noise():
    loop = build_loop(Hover(np.array([0.3, -0.2, 1.5])), seed=3, scene=SceneGeometry(with_object=False))
    log, _ = run(loop, 3.0)
    metrics = tracking_metrics(log, settle=1.0)
    assert max(metrics["max_pos_err_mm"]) < 10.0
    assert max(metrics["max_att_err_deg"]) < 2.0


def test_observer_estimates_a_constant_external_force_within_2_percent():
    force = np.array([1.5, -1.0, -4.0])  # N, at the platform CoM
    loop = build_loop(Hover(np.array([0.0, 0.0, 1.5])), seed=4, scene=SceneGeometry(with_object=False))
    loop.reset()
    loop.plant.set_platform_disturbance(force)
    estimates = []
    for k in range(3000):
        loop.step()
        if k >= 2000:
            estimates.append(loop.observer.wrench[0:3].copy())
    estimate = np.mean(estimates, axis=0)
    assert np.linalg.norm(estimate - force) <= 0.02 * np.linalg.norm(force)


def test_bad_controller_file_names_the_key(tmp_path):
    data = yaml.safe_load(DEFAULT_CONTROLLER_FILE.read_text())
    data["gains"]["position"]["kp"] = [25, 25]
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ValueError, match="gains.position.kp"):
        ControllerConfig.from_yaml(path)
    data = yaml.safe_load(DEFAULT_CONTROLLER_FILE.read_text())
    data["observer"]["gainz"] = 3
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ValueError, match="gainz"):
        ControllerConfig.from_yaml(path)


@pytest.mark.integration  # a scenario run end to end (odquad_gym.scenarios)
def test_free_motion_scenario_runs_short(tmp_path):
    free_motion.main(["--out", str(tmp_path), "--duration", "4", "--seeds", "2"])
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["seeds"] == [0, 1] and len(metrics["per_seed"]) == 2
    peaks = np.array([run["max_pos_err_mm"] for run in metrics["per_seed"]])
    assert np.allclose(metrics["max"]["max_pos_err_mm"], peaks.max(axis=0))
    assert np.allclose(metrics["median"]["max_pos_err_mm"], np.median(peaks, axis=0))
    assert max(metrics["max"]["max_pos_err_mm"]) < 10.0
    assert (tmp_path / "fig4_tracking_errors.png").stat().st_size > 10_000


def test_grasp_transport_scenario_runs_short(tmp_path):
    grasp_transport.main(["--out", str(tmp_path), "--duration", "4", "--no-figures", "--seeds", "1"])
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["load_mass_kg"] == 0.5 and metrics["per_seed"][0]["grasp_time_s"] is None  # 4 s is before the grasp
    assert len(metrics["median"]["max_att_err_deg"]) == 3


def test_z_recovery_settles_into_the_noise_band_or_fails():
    t = np.arange(0.0, 25.0, 1e-3)
    noise = 0.3e-3 * np.sqrt(2.0) * np.sin(2 * np.pi * 1.3 * t)  # a 0.3 mm RMS hover, peaks inside 3 RMS
    lift = 12.0
    settling = noise + np.where(t >= lift, 0.02 * np.exp(-(t - lift) / 0.3), 0.0)  # 20 mm, 0.3 s decay
    result = grasp_transport.z_recovery(t, settling, lift)
    assert 0.5 < result["z_err_recovery_s"] < 3.0 and 0.5 < result["z_recovery_band_mm"] < 1.5
    offset = noise + np.where(t >= lift, 0.01, 0.0)  # a 10 mm sag that never recovers
    assert grasp_transport.z_recovery(t, offset, lift)["z_err_recovery_s"] is None


@pytest.mark.integration  # a scenario run end to end (odquad_gym.scenarios)
@pytest.mark.parametrize("compensation", [True, False])
def test_case_study_z_recovery_passes_with_compensation_and_fails_without(compensation):
    loop = grasp_transport.build_case_study_loop(0, compensation=compensation)
    lift = loop.trajectory.lift_time
    log, _ = run(loop, lift + grasp_transport.Z_RECOVERY_WINDOW + 0.5)
    data = log.arrays()
    result = grasp_transport.z_recovery(data["time"], data["q_ref"][:, 2] - data["q"][:, 2], lift)
    if compensation:
        assert result["z_err_recovery_s"] is not None and result["z_err_recovery_s"] < 3.0
    else:
        assert result["z_err_recovery_s"] is None


def test_prioritized_allocation_keeps_roll_pitch_lowers_thrust_and_gives_yaw_what_is_left(params):
    """Beyond the rotor limits, PX4's order: the rotor-frame roll/pitch moments are kept
    whenever some collective no larger than the demand can carry them; the collective is
    only ever lowered, and as little as the limits demand; the drag moment keeps its sign
    and is only cut; every thrust stays in [0, max]."""
    from odquad_gym.control.controller import prioritized_thrusts

    inverse, allocation, top = params.allocation_inverse, params.allocation_matrix, params.max_thrust
    rng = np.random.default_rng(3)
    kept_roll_pitch = lowered_thrust = cut_yaw = 0
    for _ in range(3000):
        wrench = np.array([rng.uniform(0.0, 60.0), *rng.uniform(-4.0, 4.0, 2), rng.uniform(-1.5, 1.5)])
        thrusts = prioritized_thrusts(inverse, wrench, top)
        made = allocation @ thrusts
        assert np.all(thrusts >= -1e-12) and np.all(thrusts <= top + 1e-12)
        assert made[0] <= wrench[0] + 1e-9
        assert made[3] * wrench[3] >= -1e-12 and abs(made[3]) <= abs(wrench[3]) + 1e-12
        tilt = inverse @ np.array([0.0, *wrench[1:3], 0.0])  # roll/pitch alone, about a zero collective
        per_newton = inverse[:, 0]
        # some collective c <= f_z carries the tilt: -min(tilt / p) <= c <= min((top - tilt) / p)
        low, high = np.max(-tilt / per_newton), min(wrench[0], np.min((top - tilt) / per_newton))
        if low <= high:
            kept_roll_pitch += 1
            assert np.allclose(made[1:3], wrench[1:3], atol=1e-9)
            assert np.isclose(made[0], high, atol=1e-9)  # the largest collective that fits
            lowered_thrust += made[0] < wrench[0] - 1e-6
            cut_yaw += abs(made[3]) < abs(wrench[3]) - 1e-9
        else:
            assert np.linalg.norm(made[1:3]) < np.linalg.norm(wrench[1:3])
    assert kept_roll_pitch > 100 and lowered_thrust > 100 and cut_yaw > 100  # every case was exercised


def test_clip_allocation_is_the_per_rotor_clip(model, params):
    """With allocation.priority off each rotor's demand is clipped on its own, as before."""
    config = ControllerConfig.default_with({"allocation": {"priority": False, "servo_achieved_moment": False}})
    controller = TwoLoopController(model, config)
    q = np.array([0.0, 0.0, 1.0, 0.1, -0.05, 0.3, 0.05, 0.02])
    command = controller.allocate(q, 4 * params.hover_thrust, np.array([0.1, -0.2, 2.0]), np.zeros(2))
    assert np.array_equal(command.thrusts, np.clip(controller.allocation_demand, 0.0, params.max_thrust))
    assert controller.saturated[:4].any()


@pytest.mark.integration  # a scenario run end to end (odquad_gym.scenarios)
def test_case_study_report_reads_the_metrics_it_tabulates(tmp_path):
    from odquad_gym.scenarios import report

    free_motion.main(["--out", str(tmp_path / "free"), "--duration", "4", "--seeds", "2", "--no-figures"])
    text = report.main(["--free", str(tmp_path / "free"), "--grasp", str(tmp_path / "none"),
                        "--grasp-off", str(tmp_path / "none")])
    metrics = json.loads((tmp_path / "free" / "metrics.json").read_text())
    row = next(line for line in text.splitlines() if line.startswith("| max position error"))
    assert f"{metrics['median']['max_pos_err_mm'][0]:.1f}" in row and row.count("–") >= 2


@pytest.mark.parametrize("argv", [
    ["--controller", "observer.gainz=1"], ["--controller", "allocation.priority=maybe"], ["--controller", "novalue"],
    ["--seeds", "0"], ["--duration", "-1"],
])
def test_case_study_clis_refuse_bad_arguments_in_one_line(argv, tmp_path, capsys):
    with pytest.raises(SystemExit) as stop:
        grasp_transport.main(["--out", str(tmp_path), "--no-figures", *argv])
    assert stop.value.code == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1 and "error" in error


def test_controller_files_have_one_definition_of_each_value(tmp_path):
    """A partial file keeps the default file's values (no second default in the code); the
    rotor-lag lead follows from the controller's lag model and its target."""
    path = tmp_path / "partial.yaml"
    path.write_text("joint_reference_filter: {natural_frequency: 25.0}\n")
    partial, default = ControllerConfig.from_yaml(path), ControllerConfig.default()
    assert partial.filter_natural_frequency == 25.0 and partial.filter_damping == default.filter_damping
    with pytest.raises(ValueError, match="missing key 'rotor_lag_compensation'"):
        ControllerConfig.from_dict({k: v for k, v in yaml.safe_load(DEFAULT_CONTROLLER_FILE.read_text()).items()
                                    if k != "rotor_lag_compensation"})
    from odquad_gym.fast import FastODQuadModel
    from odquad_gym.params import ODQuadParams

    params = ODQuadParams.default()
    model = FastODQuadModel(params)
    lead = TwoLoopController(model, default).lag_lead_gain
    assert lead == pytest.approx(params.motor_time_constant / default.rotor_lag_target - 1.0)
    assert TwoLoopController(model, default, rotor_time_constant=0.0).lag_lead_gain == 0.0
