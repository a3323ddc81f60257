"""The analytic baseline keeps the vehicle: short versions of the envelope, the seed sweeps
and the analysis tools that found the cause (the rotor limits, clipped one by one)."""

import json

import gymnasium as gym
import numpy as np
import pytest

import odquad_gym
from odquad_gym.analysis import linearize, margins, saturation
from odquad_gym.scenarios import envelope
from odquad_gym.scenarios.common import zero_residual_infos

# ODQuad-Hover-v0 seeds that the paper's per-rotor clip lost (attitude_error / collision
# within 1.5 s of a hover) before the prioritized allocation
LOST_HOVER_SEEDS = [5, 13, 25, 59, 60, 92]
# the paper's per-rotor clip on the controller as it was then (before the rotor-lag margins:
# Table 1 joint gains, no lead), which these seeds were found with
CLIP = {**saturation.ALLOCATIONS["clip"], **margins.FORMER_DEFAULT}
VEHICLE_MODES_HZ = 50.0  # the airframe's modes lie far below; the observer's eta delay line rings near 500 Hz


def zero_residual_outcomes(env_id: str, seeds: list[int], **overrides) -> list[str]:
    env = gym.make(env_id, **overrides)
    reasons = [list(zero_residual_infos(env, seed))[-1]["termination_reason"] for seed in seeds]
    env.close()
    return reasons


def test_the_default_baseline_holds_the_hovers_the_per_rotor_clip_lost():
    assert zero_residual_outcomes("ODQuad-Hover-v0", LOST_HOVER_SEEDS) == [""] * len(LOST_HOVER_SEEDS)
    clipped = zero_residual_outcomes("ODQuad-Hover-v0", LOST_HOVER_SEEDS, controller=CLIP)
    assert sum(bool(reason) for reason in clipped) >= 4  # the switch brings the paper's behaviour back


def test_the_default_baseline_tracks_and_transports_on_fresh_seeds():
    assert zero_residual_outcomes("ODQuad-Track-v0", [201, 202]) == ["", ""]
    assert zero_residual_outcomes("ODQuad-GraspTransport-v0", [201]) == [""]


def test_tilted_hovers_at_the_worst_initial_offsets_hold():
    cells = envelope.fly_envelope([-15.0, 15.0], [45.0], [0, 1], workers=1)
    assert all(cell["successes"] == cell["episodes"] == 2 for cell in cells), cells
    assert all(cell["worst_att_error_deg"] < 10.0 for cell in cells)
    clipped = envelope.fly_envelope([-15.0, 15.0], [45.0], [0, 1], workers=1, overrides={"controller": CLIP})
    assert sum(cell["successes"] for cell in clipped) < sum(cell["episodes"] for cell in clipped)


@pytest.mark.integration  # a command line end to end
def test_envelope_cli_writes_the_heat_map_and_metrics(tmp_path):
    envelope.main(["--out", str(tmp_path), "--seeds", "1", "--tilts", "0,20", "--yaws", "90", "--workers", "1"])
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert len(metrics["cells"]) == 4 and metrics["initial_offset_sampling"] == "extreme"
    assert metrics["summary"]["within_15_deg"]["cells"] == 1
    assert {"worst_pos_error_mm", "worst_att_error_deg", "worst_joint_error_deg"} <= set(metrics["cells"][0])
    assert (tmp_path / "success.png").stat().st_size > 10_000


@pytest.mark.parametrize("argv", [["--seeds", "0"], ["--tilts", "x"], ["--yaws", "1e9"]])
def test_envelope_cli_refuses_bad_arguments_with_exit_2(argv, tmp_path, capsys):
    with pytest.raises(SystemExit) as stop:
        envelope.main(["--out", str(tmp_path), *argv])
    assert stop.value.code == 2
    assert "error" in capsys.readouterr().err


def test_extreme_offsets_keep_the_random_stream_and_sit_at_the_maximum():
    uniform = gym.make("ODQuad-Hover-v0")
    extreme = gym.make("ODQuad-Hover-v0", initial_offset_sampling="extreme")
    uniform.reset(seed=3)
    extreme.reset(seed=3)
    a, b = uniform.unwrapped.episode, extreme.unwrapped.episode
    reference = b.trajectory(0.0)
    offset = b.initial_q[0:3] - reference[0]
    assert np.allclose(np.abs(offset), 0.05)
    assert np.allclose(np.sign(offset), np.sign(a.initial_q[0:3] - reference[0]))
    assert a.sensor_seed == b.sensor_seed and np.array_equal(a.wind.mean, b.wind.mean)


def test_saturation_analysis_names_the_rotors_in_the_lost_episode():
    clip = saturation.fly("ODQuad-Hover-v0", [5], CLIP, window_s=1.0)
    assert clip["successes"] == 0 and clip["failures"][0]["first_saturated"].startswith("rotor")
    window = clip["saturated_share_failing_last_window"]
    assert min(window[f"rotor {i}"] for i in range(1, 5)) > 0.2 and window["servo alpha"] == 0.0
    priority = saturation.fly("ODQuad-Hover-v0", [5], saturation.ALLOCATIONS["priority"], window_s=1.0)
    assert priority["successes"] == 1


def test_linearization_is_stable_and_the_lead_gives_back_the_damping_the_rotor_lag_took():
    """The former default's least-damped mode had 0.21 with the 20 ms lag and 0.37 without;
    the lead and the joint gains keep about 0.35 with the lag."""
    with_lag = linearize.analyse(linearize.TrimPoint("hover"), settle_s=4.0)
    without_lag = linearize.analyse(linearize.TrimPoint("hover", motor_lag=False), settle_s=4.0)
    former = linearize.analyse(linearize.TrimPoint("hover"), 4.0, margins.controllers()["former default"])
    for result in (with_lag, without_lag, former):
        assert result["at_trim"] and result["stable"] and not result["saturated"]
        assert np.allclose(result["thrusts_at_trim_N"], odquad_gym.params.ODQuadParams.default().hover_thrust)
    def vehicle_damping(result) -> float:  # modes the vehicle can show (not the delay line's near 500 Hz)
        return min(m["damping"] for m in result["least_damped_modes"] if m["frequency_hz"] < VEHICLE_MODES_HZ)

    damping = {name: vehicle_damping(r) for name, r in (("with", with_lag), ("without", without_lag), ("former", former))}
    assert damping["former"] < 0.25 and damping["with"] > 0.3 and damping["without"] > 0.3, damping


def test_a_smooth_pitched_user_reference_holds_where_the_clip_lost_it():
    """A user trajectory= holding the platform near 8 deg pitch: seeds 7 and 15 were lost
    (attitude_error / position_error within 1.2 s) with the per-rotor clip."""
    from odquad_gym.trajectories import SumOfSines

    pitched = SumOfSines(
        (0.0, 0.0, 1.2), (0.0, np.radians(8.0), 0.0),
        [[0.05, 0.05, 0.02, np.radians(1.0), np.radians(1.0), np.radians(5.0)]], [0.2],
    )
    assert zero_residual_outcomes("ODQuad-Hover-v0", [7, 15], trajectory=pitched) == ["", ""]
    assert all(zero_residual_outcomes("ODQuad-Hover-v0", [7, 15], trajectory=pitched, controller=CLIP))


def test_fault_table_cases_end_as_reported():
    from odquad_gym.scenarios import faults

    survived = faults.fly_case("ODQuad-Hover-v0", faults._rotor(0.2), [0], faults.ONSET_S)
    assert survived[0]["survived"] and 5.0 < survived[0]["worst_pos_error_mm"] < 100.0
    lost = faults.fly_case("ODQuad-Hover-v0", faults._rotor(1.0), [0], faults.ONSET_S)
    assert not lost[0]["survived"] and lost[0]["end_s"] > faults.ONSET_S
    assert faults.describe(lost).startswith("1/1 terminated (attitude_error; at 2.")
    assert faults.describe(survived).startswith("survived: ")


def _uniform_plant(**values) -> dict:
    """A model_mismatch block that changes only the named effects (every other one nominal)."""
    from odquad_gym.scenarios.mismatch import NEUTRAL

    block = {"enabled": True, **NEUTRAL, "rotor_time_constant": [0.02, 0.02]}
    block.update({key: [value, value] for key, value in values.items()})
    return block


def test_the_baseline_holds_slow_rotors_and_a_light_vehicle():
    """The cliff was 33 ms of rotor lag (every hover lost at 33-40 ms, and at 30 ms with
    masses x 0.9) and 30 ms of motion-capture latency; the lead, the joint gains and the
    observer's delayed eta move them beyond 45 ms and 30 ms."""
    slow = _uniform_plant(rotor_time_constant=0.045)
    assert zero_residual_outcomes("ODQuad-Hover-v0", [7001, 7002], model_mismatch=slow) == ["", ""]
    light = _uniform_plant(rotor_time_constant=0.04, mass_scale=0.85)
    assert zero_residual_outcomes("ODQuad-Hover-v0", [7003], model_mismatch=light) == [""]
    assert all(zero_residual_outcomes("ODQuad-Hover-v0", [7001], model_mismatch=slow, controller=margins.FORMER_DEFAULT))
    late = _uniform_plant(mocap_latency=0.03)
    assert zero_residual_outcomes("ODQuad-Hover-v0", [7004, 7005], model_mismatch=late) == ["", ""]
    assert all(zero_residual_outcomes("ODQuad-Hover-v0", [7004, 7005], model_mismatch=late,
                                      controller=margins.FORMER_DEFAULT))


def test_margins_place_the_default_inside_and_the_former_default_outside():
    from odquad_gym.analysis import margins
    from odquad_gym.analysis.linearize import PlantChange, TrimPoint

    trim, configs = TrimPoint("hover yaw 0"), margins.controllers()
    slow = PlantChange(rotor_time_constant=0.04)
    assert margins.spectral_radius(trim, configs["default"], slow, 4.0) < 1.0
    assert margins.spectral_radius(trim, configs["former default"], slow, 4.0) > 1.0
    light = PlantChange(rotor_time_constant=0.04, mass_scale=0.85)
    assert margins.spectral_radius(trim, configs["default"], light, 4.0) < 1.0


def test_margin_bisection_finds_a_hand_checked_boundary():
    from odquad_gym.analysis.margins import BISECTIONS, boundary

    step = 2.0 ** -BISECTIONS
    assert 0.3 - step <= boundary(lambda x: x < 0.3, 0.0, 1.0) < 0.3
    assert 0.7 < boundary(lambda x: x > 0.7, 1.0, 0.0) <= 0.7 + step
    assert boundary(lambda x: True, 0.0, 1.0) == 1.0
