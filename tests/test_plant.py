"""The MuJoCo plant: physics sanity, actuation map, grasp weld and sensors."""

import mujoco
import numpy as np
import pytest

from odquad_gym.plant import ODQuadPlant, SceneGeometry
from odquad_gym.sensors import SensorModel, SensorNoise
from tests.conftest import random_state


def test_actuator_forces_equal_analytic_eta(model, params):
    plant = ODQuadPlant(params, SceneGeometry(with_object=False), motor_lag=False)
    rng = np.random.default_rng(10)
    for _ in range(50):
        q, qd = random_state(rng)
        thrusts = rng.uniform(0, params.max_thrust, 4)
        torques = rng.uniform(-params.max_joint_torque, params.max_joint_torque, 2)
        plant.set_state(q, qd)
        plant.set_command(thrusts, torques)
        mujoco.mj_forward(plant.model, plant.data)
        eta_mujoco = plant.velocity_map(q).T @ plant.data.qfrc_actuator[:8]
        assert np.abs(eta_mujoco - model.generalized_force(q, thrusts, torques)).max() < 1e-9


def test_free_flight_conserves_energy_and_momentum(params):
    """No gravity, friction or input: kinetic energy and linear momentum stay put over 5 s."""
    # stops moved out of the way (they dissipate): this checks the multibody dynamics alone
    frictionless = params.replace(joint_friction=0.0, joint_limit=np.radians(89.0))
    plant = ODQuadPlant(frictionless, SceneGeometry(with_object=False, gravity=0.0), motor_lag=False)
    q = np.array([0, 0, 1, 0.2, -0.1, 0.3, 0.0, 0.0])
    qd = np.array([0.3, -0.2, 0.1, 0.3, -0.2, 0.5, 0.02, -0.02])  # joints stay inside their stops
    plant.set_state(q, qd)
    plant.set_command(np.zeros(4), np.zeros(2))

    def energy_and_momentum():
        return _kinetic(plant), _linear_momentum(plant)

    energy0, momentum0 = energy_and_momentum()
    worst_joint = 0.0
    for _ in range(5000):
        plant.step()
        worst_joint = max(worst_joint, np.abs(plant.state()[0][6:8]).max())
    energy1, momentum1 = energy_and_momentum()
    assert worst_joint < frictionless.joint_limit  # the hard stops never engaged
    assert abs(energy1 - energy0) / energy0 < 1e-5  # implicitfast at 1 kHz: measured 5.8e-6
    assert np.abs(momentum1 - momentum0).max() < 1e-4 * np.linalg.norm(momentum0)  # measured 1e-5 relative


def _kinetic(plant):
    mass = plant.mujoco_mass_matrix()[:8, :8]
    qvel = plant.data.qvel[:8]
    return 0.5 * qvel @ mass @ qvel


def _linear_momentum(plant):
    bodies = [plant.model.body(n).id for n in ("platform", "mobile_frame", "rotor_frame")]
    momentum = np.zeros(3)
    velocity = np.zeros(6)
    for body in bodies:
        mujoco.mj_objectVelocity(plant.model, plant.data, mujoco.mjtObj.mjOBJ_XBODY, body, velocity, 0)
        # velocity at the body frame origin; move to the CoM
        omega, v_origin = velocity[0:3], velocity[3:6]
        v_com = v_origin + np.cross(omega, plant.data.xipos[body] - plant.data.xpos[body])
        momentum += plant.model.body_mass[body] * v_com
    return momentum


def test_hover_thrust_holds_the_vehicle_still(params):
    plant = ODQuadPlant(params, SceneGeometry(with_object=False))
    start = plant.state()[0].copy()
    # level joints and CoMs on the z axis: the allocation of [m g, 0, 0, 0] is the hover point
    thrusts = params.allocation_inverse @ np.array([params.total_mass * params.gravity, 0, 0, 0])
    for _ in range(2000):
        plant.set_command(thrusts, np.zeros(2))
        plant.step()
    drift = np.linalg.norm(plant.state()[0][0:3] - start[0:3])
    assert drift < 1e-3


def test_random_inputs_step_one_second_without_warnings(params):
    plant = ODQuadPlant(params, SceneGeometry())
    rng = np.random.default_rng(11)
    for _ in range(1000):
        plant.set_command(rng.uniform(0, params.max_thrust, 4), rng.uniform(-7, 7, 2))
        plant.step()
    assert all(w.number == 0 for w in plant.data.warning)
    assert np.all(np.isfinite(plant.data.qpos))


def test_joint_stops_hold_at_the_limit(params):
    plant = ODQuadPlant(params, SceneGeometry(with_object=False, gravity=0.0))
    for _ in range(1000):
        plant.set_command(np.zeros(4), np.array([params.max_joint_torque, -params.max_joint_torque]))
        plant.step()
    joints = plant.state()[0][6:8]
    assert np.all(np.abs(joints) < params.joint_limit + np.radians(1.0))
    assert np.all(np.abs(joints) > params.joint_limit - np.radians(1.0))


def test_motor_lag_is_first_order(params):
    plant = ODQuadPlant(params, SceneGeometry(with_object=False))
    plant.reset(thrusts=np.zeros(4))
    plant.set_command(np.full(4, 10.0), np.zeros(2))
    plant.step(round(params.motor_time_constant / plant.timestep))
    assert plant.applied_thrusts() == pytest.approx(np.full(4, 10.0 * (1 - np.exp(-1))), rel=1e-3)


def test_thrust_and_torque_commands_saturate(params):
    plant = ODQuadPlant(params, SceneGeometry(with_object=False), motor_lag=False)
    plant.set_command(np.array([50.0, -5.0, 6.0, 6.0]), np.array([30.0, -30.0]))
    mujoco.mj_forward(plant.model, plant.data)
    assert plant.data.actuator_force[:4].tolist() == [params.max_thrust, 0.0, 6.0, 6.0]
    assert plant.data.actuator_force[4:].tolist() == [params.max_joint_torque, -params.max_joint_torque]


def _hold_object_plant(params):
    """Vehicle parked with its gripper on the object's grasp point, then welded and lifted off the table."""
    scene = SceneGeometry()
    plant = ODQuadPlant(params, scene)
    top = scene.table_position[2] + 2 * scene.object_half_size[2]
    q = np.zeros(8)
    q[2] = top - params.contact_offset[2]
    plant.set_state(q, np.zeros(8))
    return plant, q


def test_grasp_weld_has_no_jump(params):
    plant, _ = _hold_object_plant(params)
    assert plant.gripper_to_object_distance() < 1e-9
    position_before = plant.object_pose()[0]
    plant.grasp()
    nefc = plant.data.nefc
    weld_rows = plant.data.efc_type[:nefc] == mujoco.mjtConstraint.mjCNSTR_EQUALITY
    assert np.abs(plant.data.efc_pos[:nefc][weld_rows]).max() < 1e-12
    plant.step()
    assert np.linalg.norm(plant.object_pose()[0] - position_before) < 1e-4


def _held_still(plant, q, params, steps=500):
    """Lift the welded pair 0.3 m and hold it in the air with a support wrench at the platform CoM."""
    lift = np.array([0, 0, 0.3])
    plant.set_state(q + np.concatenate([lift, np.zeros(5)]), np.zeros(8))
    plant.set_object_pose(plant.object_pose()[0] + lift)
    plant.grasp()
    data, model = plant.data, plant.model
    mujoco.mj_forward(model, data)
    obj = model.body("object").id
    object_mass = model.body_mass[obj]
    # force and torque about the platform's CoM that balance the weights of vehicle and object
    weight = np.array([0, 0, (params.total_mass + object_mass) * params.gravity])
    lever = data.xipos[obj] - data.xipos[model.body("platform").id]
    torque = np.cross(lever, np.array([0, 0, object_mass * params.gravity]))
    plant.set_platform_disturbance(weight, torque)
    plant.set_command(np.zeros(4), np.zeros(2))
    plant.reset_actuators(np.zeros(4))
    plant.lock_joint(0)  # a rigid vehicle: no gimbal pendulum drifting away from the balance
    plant.lock_joint(1)
    plant.step(steps)
    return object_mass


@pytest.mark.parametrize("mass, com", [(0.35, (0.0, 0.0, 0.0)), (0.9, (0.03, -0.02, 0.015))])
def test_weld_wrench_of_a_held_object_is_its_weight_and_com_moment(params, mass, com):
    """After set_object_mass at run time: force m g down, moment (c - p_grip) x F about the gripper."""
    plant, q = _hold_object_plant(params)
    plant.set_object_mass(mass, com)
    assert _held_still(plant, q, params) == mass
    wrench = plant.contact_wrench()
    force = np.array([0.0, 0.0, -mass * params.gravity])
    com_world = plant.data.xipos[plant.model.body("object").id]
    moment = np.cross(com_world - plant.gripper_position(), force)
    # the soft weld's small sag leaves ~1e-5 of imbalance (measured 1.3e-4 N of 8.8 N and 1e-5 N m)
    assert np.abs(plant.state()[1]).max() < 2e-3  # nearly still: no inertial force in the weld
    assert wrench[0:3] == pytest.approx(force, abs=1e-4 * mass * params.gravity)
    assert wrench[3:6] == pytest.approx(moment, abs=1e-4)


def test_object_mass_set_at_run_time_equals_compiling_it(params):
    """mass, CoM and inertia changed on the compiled model (then mj_setConst) give the same mjModel."""
    mass, com = 0.8, (0.02, -0.01, 0.015)
    compiled = ODQuadPlant(params, SceneGeometry(object_mass=mass, object_com_offset=com))
    edited = ODQuadPlant(params, SceneGeometry())
    edited.set_object_mass(0.3, (0.0, 0.01, 0.0))
    edited.set_object_mass(mass, com)  # a second edit: no drift from the first
    for name in dir(compiled.model):
        value = getattr(compiled.model, name)
        if isinstance(value, np.ndarray) and value.dtype.kind in "fiub":
            assert np.array_equal(value, getattr(edited.model, name)), name


def test_set_object_mass_leaves_the_simulation_state_alone(params):
    plant, _ = _hold_object_plant(params)
    plant.grasp()
    plant.step(50)
    qpos, eq_data = plant.data.qpos.copy(), plant.model.eq_data.copy()
    plant.set_object_mass(0.7, (0.01, 0.0, 0.0))
    assert np.array_equal(plant.data.qpos, qpos)
    assert np.array_equal(plant.model.eq_data, eq_data)  # the weld's relative pose survives mj_setConst
    assert plant.grasped


def test_locked_joint_holds_against_full_servo_torque(params):
    plant = ODQuadPlant(params, SceneGeometry(with_object=False, gravity=0.0))
    q = np.array([0, 0, 1, 0, 0, 0, 0.1, -0.2])
    plant.set_state(q, np.zeros(8))
    held = [plant.lock_joint(0), plant.lock_joint(1)]
    plant.set_command(np.zeros(4), np.full(2, params.max_joint_torque))
    plant.step(1000)
    assert plant.state()[0][6:8] == pytest.approx(held, abs=np.radians(0.1))
    plant.reset()
    assert not plant.joint_locked().any()


def test_fault_gains_scale_the_actuators_and_restore_nominal_undoes_them(params):
    plant = ODQuadPlant(params, SceneGeometry(with_object=False), motor_lag=False)
    command = (np.full(4, 6.0), np.full(2, 2.0))
    plant.set_command(*command)
    mujoco.mj_forward(plant.model, plant.data)
    nominal = plant.data.actuator_force.copy()
    plant.set_rotor_efficiency(2, 0.6)
    plant.set_servo_strength(1, 0.25)
    mujoco.mj_forward(plant.model, plant.data)
    assert plant.data.actuator_force.tolist() == pytest.approx((nominal * [1, 1, 0.6, 1, 1, 0.25]).tolist())
    plant.restore_nominal()
    mujoco.mj_forward(plant.model, plant.data)
    assert np.array_equal(plant.data.actuator_force, nominal)


def test_contact_wrench_maps_through_the_contact_jacobian(params, model):
    """J_C^T h_C equals the weld's generalized force on the vehicle in the model's coordinates q (docs/model.md)."""
    plant, _ = _hold_object_plant(params)
    plant.grasp()
    rng = np.random.default_rng(12)
    for _ in range(200):
        plant.set_command(rng.uniform(4, 8, 4), rng.uniform(-1, 1, 2))
        plant.step()
    q_now, _ = plant.state()
    wrench = plant.contact_wrench()
    nefc, nv = plant.data.nefc, plant.model.nv
    rows = plant.data.efc_type[:nefc] == mujoco.mjtConstraint.mjCNSTR_EQUALITY
    jac = plant.data.efc_J[: nefc * nv].reshape(nefc, nv)[rows]
    generalized = plant.velocity_map(q_now).T @ (jac.T @ plant.data.efc_force[:nefc][rows])[:8]
    assert np.allclose(model.contact_jacobian(q_now).T @ wrench, generalized, atol=1e-9)


def test_sensor_noise_has_the_configured_spread(params):
    noise = SensorNoise()
    sensor = SensorModel(noise, 1e-3, np.random.default_rng(0))
    q, qd = np.zeros(8), np.zeros(8)
    samples = np.array([sensor.measure(q, qd).q for _ in range(4000)])
    assert samples[:, 0:3].std(axis=0) == pytest.approx(np.full(3, noise.position_std), rel=0.06)
    assert samples[:, 3:6].std(axis=0) == pytest.approx(np.full(3, noise.attitude_std), rel=0.06)


def test_sensor_is_reproducible_for_a_seed():
    q, qd = np.zeros(8), np.zeros(8)
    first = SensorModel(SensorNoise(), 1e-3, np.random.default_rng(5)).measure(q, qd)
    second = SensorModel(SensorNoise(), 1e-3, np.random.default_rng(5)).measure(q, qd)
    assert np.array_equal(first.q, second.q) and np.array_equal(first.qd, second.qd)
