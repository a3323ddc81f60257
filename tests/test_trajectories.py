import numpy as np
import pytest

from odquad_gym.trajectories import (
    MAX_ACCELERATION,
    MAX_ATTITUDE_ACCELERATION,
    MAX_ATTITUDE_RATE,
    MAX_SPEED,
    GraspTransportTrajectory,
    Hover,
    MinimumJerkWaypoints,
    Reference,
    Sum,
    SumOfSines,
    Trajectory,
    evaluate,
    free_motion_trajectory,
    grasp_transport_trajectory,
    sample,
    validate_trajectory,
)

GRASP_POSITION = (0.5, -0.2, 0.35)


def _random_waypoints(seed: int = 0, n: int = 5) -> MinimumJerkWaypoints:
    rng = np.random.default_rng(seed)
    times = np.cumsum(rng.uniform(0.5, 3.0, n)) - 1.0
    return MinimumJerkWaypoints(times, rng.uniform(-1, 1, (n, 3)), rng.uniform(-0.5, 0.5, (n, 3)))


def _sines() -> SumOfSines:
    rng = np.random.default_rng(1)
    return SumOfSines(
        (0.1, -0.2, 1.0), (0.0, 0.05, 0.3), rng.uniform(-0.3, 0.3, (3, 6)), [0.1, 0.35, 0.8], rng.uniform(0, 6, (3, 6))
    )


def _trajectories() -> dict[str, Trajectory]:
    return {
        "hover": Hover((0.3, -0.1, 1.2), (0.1, -0.05, 0.4)),
        "waypoints": _random_waypoints(),
        "sines": _sines(),
        "sum": Sum(_random_waypoints(2), _sines()),
        "free_motion": free_motion_trajectory(),
        "grasp_transport": grasp_transport_trajectory(GRASP_POSITION),
    }


TRAJECTORIES = _trajectories()


def _dense(trajectory, step: float = 0.005):
    times = np.arange(0.0, trajectory.duration + step, step)
    return times, sample(trajectory, times)


# ------------------------------------------------------------ analytic derivatives
@pytest.mark.parametrize("name", sorted(TRAJECTORIES))
def test_velocity_and_acceleration_match_finite_differences(name):
    trajectory = TRAJECTORIES[name]
    h = 1e-5
    times = np.random.default_rng(3).uniform(-2.0, 45.0, 200)  # includes holds before and after
    now, ahead, behind = sample(trajectory, times), sample(trajectory, times + h), sample(trajectory, times - h)
    for value, rate in ((0, 1), (1, 2), (3, 4), (4, 5)):  # p->v, v->a, phi->phid, phid->phidd
        numeric = (ahead[value] - behind[value]) / (2 * h)
        assert np.allclose(now[rate], numeric, atol=1e-6), (name, value)


@pytest.mark.parametrize("name", sorted(TRAJECTORIES))
def test_call_matches_vectorised_sample(name):
    trajectory = TRAJECTORIES[name]
    times = np.array([-1.0, 0.0, 0.7, 3.3, 12.0, 39.9])
    stacked = sample(trajectory, times)
    for k, t in enumerate(times):
        single = evaluate(trajectory, t)
        for i in range(6):
            assert np.array_equal(single.as_tuple()[i], stacked[i][k])


# ------------------------------------------------------------ minimum-jerk waypoints
def test_waypoints_are_continuous_across_boundaries():
    trajectory = _random_waypoints(4, n=7)
    eps = 1e-9
    for t in trajectory.times:
        before, after = sample(trajectory, [t - eps]), sample(trajectory, [t + eps])
        for i in range(6):
            assert np.allclose(before[i], after[i], atol=1e-6)


def test_waypoints_are_reached_at_rest():
    trajectory = _random_waypoints(5, n=6)
    p, v, a, phi, phid, phidd = sample(trajectory, trajectory.times)
    assert np.allclose(p, trajectory.positions, atol=1e-12)
    assert np.allclose(phi, trajectory.attitudes, atol=1e-12)
    for derivative in (v, a, phid, phidd):
        assert np.allclose(derivative, 0.0, atol=1e-12)


def test_waypoints_hold_first_and_last_pose_outside_their_span():
    trajectory = _random_waypoints(6)
    early = evaluate(trajectory, trajectory.times[0] - 5.0)
    late = evaluate(trajectory, trajectory.times[-1] + 5.0)
    assert np.array_equal(early.position, trajectory.positions[0])
    assert np.array_equal(late.attitude, trajectory.attitudes[-1])
    for ref in (early, late):
        assert not np.any(ref.velocity) and not np.any(ref.acceleration) and not np.any(ref.attitude_rate)


def test_waypoint_peaks_match_dense_sampling():
    trajectory = _random_waypoints(7)
    times = np.linspace(trajectory.times[0], trajectory.times[-1], 20001)
    _p, v, a, _phi, phid, phidd = sample(trajectory, times)
    assert np.linalg.norm(v, axis=1).max() == pytest.approx(trajectory.peak_speed, rel=1e-3)
    assert np.linalg.norm(a, axis=1).max() == pytest.approx(trajectory.peak_acceleration, rel=1e-3)
    assert np.linalg.norm(phid, axis=1).max() == pytest.approx(trajectory.peak_attitude_rate, rel=1e-3)
    assert np.linalg.norm(phidd, axis=1).max() == pytest.approx(trajectory.peak_attitude_acceleration, rel=1e-3)


@pytest.mark.parametrize(
    "times, positions, attitudes, match",
    [
        ([0.0], [[0, 0, 0]], [[0, 0, 0]], "times"),
        ([0.0, 1.0, 1.0], np.zeros((3, 3)), np.zeros((3, 3)), "strictly increasing"),
        ([0.0, 2.0, 1.0], np.zeros((3, 3)), np.zeros((3, 3)), "strictly increasing"),
        ([0.0, np.nan], np.zeros((2, 3)), np.zeros((2, 3)), "times"),
        ([[0.0, 1.0]], np.zeros((2, 3)), np.zeros((2, 3)), "times"),
        ([0.0, 1.0], np.zeros((3, 3)), np.zeros((2, 3)), "positions"),
        ([0.0, 1.0], np.zeros((2, 2)), np.zeros((2, 3)), "positions"),
        ([0.0, 1.0], np.zeros((2, 3)), np.zeros((2, 4)), "attitudes"),
        ([0.0, 1.0], [[0, 0, 0], [0, np.inf, 0]], np.zeros((2, 3)), "positions"),
        ([0.0, 1.0], "ab", np.zeros((2, 3)), "positions"),
    ],
)
def test_bad_waypoint_inputs_raise(times, positions, attitudes, match):
    with pytest.raises(ValueError, match=match):
        MinimumJerkWaypoints(times, positions, attitudes)


def test_bad_sum_of_sines_inputs_raise():
    with pytest.raises(ValueError, match="frequencies_hz"):
        SumOfSines(np.zeros(3), np.zeros(3), np.zeros((2, 6)), [0.1])
    with pytest.raises(ValueError, match="frequencies_hz"):
        SumOfSines(np.zeros(3), np.zeros(3), np.zeros((1, 6)), [-0.1])
    with pytest.raises(ValueError, match="phases"):
        SumOfSines(np.zeros(3), np.zeros(3), np.zeros((1, 6)), [0.1], np.zeros((1, 5)))
    with pytest.raises(ValueError, match="offset_position"):
        SumOfSines(np.zeros(2), np.zeros(3), np.zeros((1, 6)), [0.1])


# ------------------------------------------------------------ evaluate / validate
def _faulty(output):
    return lambda t: output


GOOD = [np.zeros(3)] * 6


@pytest.mark.parametrize(
    "output, match",
    [
        (GOOD[:2] + [np.zeros(2)] + GOOD[3:], r"trajectory output 'a_d' at t=1\.5: expected shape \(3,\), got \(2,\)"),
        (GOOD[:5], "got 5 elements"),
        (GOOD + [np.zeros(3)], "got 7 elements"),
        (GOOD[:3] + [np.array([0.0, np.nan, 0.0])] + GOOD[4:], r"'phi_d' at t=1\.5: non-finite values"),
        (GOOD[:5] + [np.array([np.inf, 0.0, 0.0])], "'phidd_d'.*non-finite"),
        (GOOD[:1] + [np.zeros((3, 1))] + GOOD[2:], "'v_d'.*expected shape"),
        (GOOD[:1] + ["abc"] + GOOD[2:], "'v_d'"),
        (3.0, "expected a sequence of 6 arrays"),
        ({"p_d": np.zeros(3)}, "expected a sequence of 6 arrays"),
    ],
)
def test_evaluate_rejects_bad_outputs(output, match):
    with pytest.raises(ValueError, match=match):
        evaluate(_faulty(output), 1.5)


def test_evaluate_accepts_any_callable_and_copies_into_read_only_reference():
    def user(t):
        return ([0.0, 0.0, t], [0.0, 0.0, 1.0], (0, 0, 0), np.zeros(3), np.zeros(3), np.zeros(3))

    ref = evaluate(user, 2.0)
    assert isinstance(ref, Reference)
    assert ref.position.tolist() == [0.0, 0.0, 2.0]
    with pytest.raises(ValueError):
        ref.velocity[0] = 1.0
    p, *_ = ref
    assert p is ref.position
    assert isinstance(user, Trajectory)


def test_evaluate_rejects_non_finite_time():
    with pytest.raises(ValueError, match="t:"):
        evaluate(Hover(np.zeros(3)), float("nan"))


def test_reference_from_tuple_validates():
    ref = Reference.from_tuple([np.ones(3)] * 6)
    assert ref.attitude_acceleration.tolist() == [1.0, 1.0, 1.0]
    with pytest.raises(ValueError, match="'p_d'"):
        Reference.from_tuple([np.ones(4)] + [np.ones(3)] * 5)
    with pytest.raises(ValueError, match="6 arrays"):
        Reference.from_tuple([np.ones(3)] * 4)


def test_validate_trajectory_catches_a_late_fault_early():
    def late_nan(t):
        p = np.array([0.0, 0.0, 1.0]) if t < 7.0 else np.full(3, np.nan)
        return (p, *GOOD[1:])

    with pytest.raises(ValueError, match="'p_d'.*non-finite"):
        validate_trajectory(late_nan, 10.0)
    validate_trajectory(late_nan, 5.0)  # the fault lies outside the episode
    for trajectory in TRAJECTORIES.values():
        validate_trajectory(trajectory, 40.0)


def test_validate_trajectory_rejects_non_callable_and_bad_duration():
    with pytest.raises(ValueError, match="trajectory"):
        validate_trajectory(np.zeros(3), 1.0)
    with pytest.raises(ValueError, match="duration"):
        validate_trajectory(Hover(np.zeros(3)), -1.0)


# ------------------------------------------------------------ case study 1: free motion
def test_free_motion_starts_and_ends_at_rest_level():
    trajectory = free_motion_trajectory(start=(0.2, 0.1, 1.5))
    assert trajectory.duration == pytest.approx(40.0)
    for t in np.linspace(0.0, 2.0, 9).tolist() + [trajectory.duration]:
        ref = evaluate(trajectory, t)
        assert np.allclose(ref.position, [0.2, 0.1, 1.5]) and not np.any(ref.attitude)
        assert not np.any(ref.velocity) and not np.any(ref.attitude_rate)


def test_free_motion_amplitudes():
    _, (p, _v, _a, phi, _phid, _phidd) = _dense(TRAJECTORIES["free_motion"])
    assert np.allclose(np.ptp(p, axis=0), 1.0, atol=0.1)
    peaks = np.degrees(np.abs(phi).max(axis=0))
    assert 5.0 <= peaks[0] <= 10.0 + 1e-9 and 5.0 <= peaks[1] <= 10.0 + 1e-9
    assert 20.0 <= peaks[2] <= 30.0 + 1e-9
    assert np.degrees(phi.min(axis=0)).tolist()[:2] == pytest.approx([-10.0, -10.0])  # both signs used


def test_free_motion_commands_position_and_attitude_independently():
    _, (_p, v, _a, phi, phid, _phidd) = _dense(TRAJECTORIES["free_motion"])
    moving = np.linalg.norm(v, axis=1) > 1e-3
    turning = np.linalg.norm(phid, axis=1) > 1e-3
    tilted = np.abs(phi[:, :2]).max(axis=1) > np.radians(3.0)
    assert np.any(moving & ~turning & ~tilted)  # translation at level attitude
    assert np.any(turning & ~moving)  # rotation in place
    assert np.any(moving & ~turning & tilted)  # translation at a fixed tilted attitude


@pytest.mark.parametrize("name", ["free_motion", "grasp_transport"])
def test_case_study_speed_and_acceleration_bounds(name):
    trajectory = TRAJECTORIES[name]
    _, (_p, v, a, _phi, phid, phidd) = _dense(trajectory)
    assert np.linalg.norm(v, axis=1).max() <= MAX_SPEED
    assert np.linalg.norm(a, axis=1).max() <= MAX_ACCELERATION
    assert np.linalg.norm(phid, axis=1).max() <= MAX_ATTITUDE_RATE
    assert np.linalg.norm(phidd, axis=1).max() <= MAX_ATTITUDE_ACCELERATION
    assert trajectory.peak_speed <= MAX_SPEED and trajectory.peak_attitude_rate <= MAX_ATTITUDE_RATE


# ------------------------------------------------------------ case study 2: grasp and transport
def test_grasp_timeline_attributes():
    trajectory = TRAJECTORIES["grasp_transport"]
    assert isinstance(trajectory, GraspTransportTrajectory)
    assert trajectory.grasp_time == 10.0 and trajectory.lift_time == 12.0
    t0, t1 = trajectory.transport_window
    assert trajectory.lift_time < t0 < t1 < trajectory.duration
    assert 35.0 <= trajectory.duration <= 45.0


def test_grasp_hovers_at_start_first():
    trajectory = grasp_transport_trajectory(GRASP_POSITION, start=(0.1, 0.0, 1.2))
    p, v, *_ = sample(trajectory, np.linspace(0.0, 3.0, 31))
    assert np.allclose(p, [0.1, 0.0, 1.2]) and not np.any(v)


def test_grasp_is_still_at_grasp_position_through_the_grasp():
    trajectory = TRAJECTORIES["grasp_transport"]
    times = np.linspace(trajectory.grasp_time - 1.0, trajectory.lift_time, 301)
    p, v, a, _phi, phid, phidd = sample(trajectory, times)
    assert np.allclose(p, GRASP_POSITION, atol=1e-12)
    for derivative in (v, a, phid, phidd):
        assert np.allclose(derivative, 0.0, atol=1e-12)
    assert not np.allclose(evaluate(trajectory, trajectory.lift_time + 1.0).position, GRASP_POSITION)


def test_grasp_lifts_then_transports_with_stated_amplitudes():
    trajectory = TRAJECTORIES["grasp_transport"]
    t0, t1 = trajectory.transport_window
    assert evaluate(trajectory, t0).position == pytest.approx(np.add(GRASP_POSITION, [0.0, 0.0, 0.6]))
    p, _v, _a, phi, _phid, _phidd = sample(trajectory, np.linspace(t0, t1, 5001))
    assert 0.8 <= np.ptp(p[:, :2], axis=0).max() <= 1.2
    assert np.ptp(p[:, 2]) < 1e-9  # transport at the lifted height
    peaks = np.degrees(np.abs(phi).max(axis=0))
    assert 5.0 <= peaks[0] <= 10.0 and 5.0 <= peaks[1] <= 10.0
    assert 20.0 <= peaks[2] <= 30.0 + 1e-9


def test_grasp_returns_above_start_and_holds_level():
    trajectory = grasp_transport_trajectory(GRASP_POSITION, start=(0.0, 0.0, 1.0))
    lifted_z = GRASP_POSITION[2] + 0.6
    p, v, _a, phi, _phid, _phidd = sample(
        trajectory, np.linspace(trajectory.duration - 4.0, trajectory.duration + 5, 50)
    )
    assert np.allclose(p, [0.0, 0.0, max(1.0, lifted_z)])
    assert not np.any(phi) and not np.any(v)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"grasp_position": (0.0, 0.0)}, "grasp_position"),
        ({"grasp_position": (5.0, 0.0, 0.3)}, "grasp_position.*descent"),
        ({"grasp_position": (0.5, 0.0, 0.3), "grasp_time": 4.0}, "grasp_time"),
        ({"grasp_position": (0.5, 0.0, 0.3), "hold": -1.0}, "hold"),
        ({"grasp_position": (0.5, 0.0, 0.3), "start": (np.nan, 0.0, 1.0)}, "start"),
    ],
)
def test_grasp_bad_inputs_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        grasp_transport_trajectory(**kwargs)


def test_sample_and_sum_accept_plain_callables():
    def ramp(t):
        return (np.array([t, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]), *GOOD[2:])

    total = Sum(ramp, Hover((0.0, 0.0, 1.0), (0.0, 0.0, 0.2)))
    p, v, _a, phi, _phid, _phidd = sample(total, [0.0, 2.0])
    assert p.tolist() == [[0.0, 0.0, 1.0], [2.0, 0.0, 1.0]]
    assert v[:, 0].tolist() == [1.0, 1.0] and phi[:, 2].tolist() == [0.2, 0.2]
    with pytest.raises(ValueError, match="'p_d'"):
        sample(lambda t: (np.zeros(2), *GOOD[1:]), [0.0])
