"""The compiled closed loop is the reference ClosedLoop: same measurements, commands and physics."""

import pickle
from dataclasses import replace

import numpy as np
import pytest

from odquad_gym.control import ControllerConfig
from odquad_gym.fast.closed_loop import FastClosedLoop, build_loop
from odquad_gym.params import ODQuadParams
from odquad_gym.plant import GraspRule, PlantInstabilityError, SceneGeometry, grasp_position
from odquad_gym.sensors import SensorNoise
from odquad_gym.trajectories import Hover, SumOfSines, grasp_transport_trajectory

TOLERANCE = 1e-12
SCENE = SceneGeometry()
GRASP_TRAJECTORY = grasp_transport_trajectory(grasp_position(SCENE, ODQuadParams.default()))
GRASP_START = GRASP_TRAJECTORY.grasp_time - 0.4  # s: descending onto the object


def approach(t: float):
    """The case study's grasp path from just before the grasp, as a plain callable."""
    return GRASP_TRAJECTORY(t + GRASP_START)


def pair(trajectory=approach, seed=7, controller_config=None, grasp=True, noise=None, plant_change=None, **build):
    """(reference, fast) loops built from the same parts and seed, both reset; ``plant_change(plant)``
    is applied to both plants after the reset (a fault)."""
    loops = [
        build_loop(
            trajectory, seed, scene=SCENE, fast=fast, controller_config=controller_config, noise=noise,
            grasp_rule=GraspRule(earliest=0.0) if grasp else None, **build,
        )
        for fast in (False, True)
    ]
    for loop in loops:
        loop.reset()
        if plant_change is not None:
            plant_change(loop.plant)
    return loops


def assert_same(reference, fast):
    assert fast.time == reference.time
    assert np.abs(fast.measurement.q - reference.measurement.q).max() <= TOLERANCE
    assert np.abs(fast.measurement.qd - reference.measurement.qd).max() <= TOLERANCE
    assert np.abs(fast.joint_reference - reference.joint_reference).max() <= TOLERANCE
    assert np.abs(fast.wrench_estimate - reference.wrench_estimate).max() <= 1e-9 * (1 + np.abs(reference.wrench_estimate).max())
    assert np.abs(fast.plant.data.qpos - reference.plant.data.qpos).max() <= TOLERANCE
    assert np.abs(fast.plant.data.qvel - reference.plant.data.qvel).max() <= 1e-10


def run_both(loops, periods, steps=20, **inputs):
    summaries = []
    for _ in range(periods):
        summaries.append([loop.run(steps, **inputs) for loop in loops])
    return summaries


def test_fast_loop_equals_the_reference_through_a_grasp():
    reference, fast = pair()
    for ref_period, fast_period in run_both([reference, fast], periods=40):
        assert np.abs(fast_period.baseline - ref_period.baseline).max() <= 1e-9
        assert np.abs(fast_period.applied_mean - ref_period.applied_mean).max() <= 1e-9
        assert np.abs(fast_period.wrench_mean - ref_period.wrench_mean).max() <= 1e-9
    assert reference.grasp_time is not None and fast.grasp_time == reference.grasp_time
    assert_same(reference, fast)


def test_fast_loop_equals_the_reference_with_a_correction():
    reference, fast = pair()
    correction = np.array([0.4, -0.3, 0.2, -0.1, 0.05, -0.05])
    run_both([reference, fast], periods=15, correction=correction)
    assert_same(reference, fast)


def test_fast_loop_equals_the_reference_with_a_full_command():
    reference, fast = pair(grasp=False)
    hover = ODQuadParams.default().hover_thrust
    command = np.array([hover + 0.3, hover - 0.2, hover + 0.1, hover, 0.02, -0.01])
    run_both([reference, fast], periods=10, command=command)
    assert_same(reference, fast)


def _coriolis_config():
    config = ControllerConfig.default()
    return config.replace(coriolis=True, observer=replace(config.observer, coriolis=True))


# one harmonic moving all six coordinates, so C(q, qd) qd and the integrals are not negligible
MOVING = SumOfSines((0.0, 0.0, 1.0), (0.0, 0.0, 0.0), [[0.2, 0.1, 0.05, 0.05, 0.05, 0.3]], [0.5])

# integral bounds the moving reference reaches within a second, so that the clip acts
TIGHT_INTEGRALS = ControllerConfig.default().replace(
    integral_limit_position=0.002, integral_limit_attitude=0.0005, integral_limit_joints=0.0005
)

# every switch of the loop and every fault, each against the reference through a grasp or a
# moving reference: name -> keyword arguments of pair()
SWITCHES = {
    "nominal": {},
    "compensation_off": {"compensation": False},
    "anti_windup_clipping": {"controller_config": TIGHT_INTEGRALS, "trajectory": MOVING, "grasp": False},
    "anti_windup_off": {"controller_config": TIGHT_INTEGRALS.replace(anti_windup=False), "trajectory": MOVING,
                        "grasp": False},
    "motor_lag_off": {"motor_lag": False},
    "coriolis_on": {"controller_config": _coriolis_config(), "trajectory": MOVING, "grasp": False},
    "rotor_fault": {"plant_change": lambda plant: plant.set_rotor_efficiency(2, 0.7)},
    "servo_stuck": {"plant_change": lambda plant: plant.lock_joint(1)},
    "servo_weak": {"plant_change": lambda plant: plant.set_servo_strength(0, 0.4)},
    "sensor_faults": {"noise": SensorNoise(dropout_probability=0.3, outlier_probability=0.05, outlier_magnitude=0.05),
                      "grasp": False},
    "pose_latency": {"noise": SensorNoise(pose_latency=0.013)},
    "mocap_velocity": {"noise": SensorNoise(mocap_velocity_cutoff_hz=5.0, pose_latency=0.005)},
    "lag_lead_and_observer_delay_off": {"controller_config": ControllerConfig.default_with(
        {"rotor_lag_compensation": {"enabled": False}, "observer": {"translational_delay": 0.0}})},
}


def test_the_anti_windup_cases_exercise_the_clip():
    """Under TIGHT_INTEGRALS the switch changes the flight, so both of its cases above test something."""
    flights = [pair(**SWITCHES[case])[1] for case in ("anti_windup_clipping", "anti_windup_off")]
    for loop in flights:
        loop.run(500)
    assert np.abs(flights[0].plant.data.qpos - flights[1].plant.data.qpos).max() > 1e-6


# a rotor at 70 % saturates the allocation for the whole flight; there rounding differences
# of 1e-16 grow about tenfold every 0.1 s (the priority branches and the rotor-lag lead), so
# that case is compared over 20 periods, the others over 25
PERIODS = {"rotor_fault": 20}


@pytest.mark.parametrize("switch", sorted(SWITCHES))
def test_fast_loop_equals_the_reference_for_every_switch(switch):
    reference, fast = pair(**SWITCHES[switch])
    for ref_period, fast_period in run_both([reference, fast], periods=PERIODS.get(switch, 25)):
        assert np.abs(fast_period.applied_mean - ref_period.applied_mean).max() <= 1e-9
        assert np.array_equal(fast_period.saturation, ref_period.saturation)
    assert fast.grasp_time == reference.grasp_time
    assert_same(reference, fast)


def test_fast_loop_raises_on_a_plant_instability():
    _, fast = pair(grasp=False)
    fast.plant.data.qvel[0] = np.nan
    with pytest.raises(PlantInstabilityError):
        fast.run(5)
    assert fast.last_period.steps == 0


def test_fast_loop_survives_pickling():
    _, fast = pair(grasp=False)
    fast.run(20)
    copy = pickle.loads(pickle.dumps(fast))
    for loop in (fast, copy):
        loop.run(40)
    assert isinstance(copy, FastClosedLoop)
    assert np.array_equal(copy.plant.data.qpos, fast.plant.data.qpos)
    assert np.array_equal(copy.measurement.q, fast.measurement.q)


def test_fast_loop_equals_the_reference_after_a_noise_change():
    reference, fast = pair(grasp=False)
    for loop in (reference, fast):
        loop.set_sensor_noise(SensorNoise().scaled(2.0))
        loop.seed_sensor(11)
        loop.reset()
    run_both([reference, fast], periods=5)
    assert_same(reference, fast)


def test_stepping_mujoco_from_compiled_code_changes_nothing():
    loops = [
        build_loop(approach, 7, scene=SCENE, fast=True, c_stepping=c, grasp_rule=GraspRule(earliest=0.0))
        for c in (True, False)
    ]
    assert loops[0].c_stepping and not loops[1].c_stepping
    for loop in loops:
        loop.reset()
        for _ in range(40):
            loop.run(20, correction=np.full(6, 0.01))
    assert loops[0].grasp_time is not None and loops[0].grasp_time == loops[1].grasp_time
    assert loops[0].plant.data.qpos.tobytes() == loops[1].plant.data.qpos.tobytes()
    assert loops[0].state.tobytes() == loops[1].state.tobytes()


@pytest.mark.parametrize("priority, achieved", [(True, True), (False, False), (True, False), (False, True)])
def test_fast_loop_equals_the_reference_while_the_allocation_saturates(priority, achieved):
    """Every allocation switch, from a start that saturates the rotors (a 30 deg yaw step
    asks for several times the drag channel's authority)."""
    config = ControllerConfig.default_with({"allocation": {"priority": priority, "servo_achieved_moment": achieved}})
    reference, fast = pair(Hover((0.0, 0.0, 1.0), (0.05, -0.05, 0.0)), controller_config=config, grasp=False)
    start = np.array([0.02, -0.02, 1.0, 0.0, 0.0, np.radians(30.0), 0.0, 0.0])
    for loop in (reference, fast):
        loop.reset(start)
    summaries = run_both([reference, fast], periods=10)
    assert max(ref.saturation[:4].max() for ref, _ in summaries) > 0.5  # the case exercises saturation
    for ref_period, fast_period in summaries:
        assert np.array_equal(fast_period.saturation, ref_period.saturation)
        assert np.abs(fast_period.applied_mean - ref_period.applied_mean).max() <= 1e-9
    assert_same(reference, fast)


def test_the_kernel_allocates_as_the_controller_s_prioritized_thrusts(params):
    """The compiled allocation near the limits gives the reference's thrusts, across
    thrust demands from nothing to beyond four rotors' maximum."""
    from odquad_gym.control import controller_kernel
    from odquad_gym.control.controller import prioritized_thrusts

    inverse, top = params.allocation_inverse, params.max_thrust
    rng = np.random.default_rng(11)
    thrusts, scratch = np.empty(4), np.empty((2, 4))
    for _ in range(3000):
        wrench = np.array([rng.uniform(0.0, 60.0), *rng.uniform(-4.0, 4.0, 2), rng.uniform(-1.5, 1.5)])
        controller_kernel.prioritized_thrusts_into(inverse.ravel(), wrench, top, thrusts, scratch)
        assert np.allclose(thrusts, prioritized_thrusts(inverse, wrench, top), rtol=0.0, atol=1e-12)


def test_compiled_wrap_is_the_one_wrap_angle():
    """loop_layout.wrap is the Numba twin of odquad_gym.rotations.wrap_angle: the same value, bit for bit."""
    from odquad_gym.control.loop_layout import wrap
    from odquad_gym.rotations import wrap_angle

    angles = np.concatenate([np.linspace(-20.0, 20.0, 4001), [-np.pi, np.pi, 3 * np.pi, -3 * np.pi, 0.0, 1e-17]])
    assert np.array_equal(np.array([wrap(a) for a in angles]), wrap_angle(angles))
    assert np.all((wrap_angle(angles) >= -np.pi) & (wrap_angle(angles) < np.pi))
