"""The MuJoCo plant: the "real" vehicle that the controller never sees directly.

It plays the role of the paper's SimMechanics model (§7): an independent multibody
engine with joint friction, hard joint stops, rotor lag, thrust and torque saturation,
ground, table and a graspable object. State is exchanged in the model's coordinates (docs/model.md §2):
q = [p0, (phi, theta, psi), (alpha, beta)], qd its time derivative.

MuJoCo's free joint uses a different velocity: [v (world), omega (platform frame)].
With E(phi0) = R0^T T(phi0) the map is qvel = A qd, A = blkdiag(I3, E, I2), and
generalized forces map back as Q_spec = A^T Q_mujoco.
"""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np

from odquad_gym.jit import kernel
from odquad_gym.params import ODQuadParams
from odquad_gym.plant.mjcf import (
    JOINT_LOCK_NAMES,
    JOINT_NAMES,
    ROTOR_NAMES,
    SERVO_NAMES,
    SceneGeometry,
    object_inertia,
    scene_mjcf,
)
from odquad_gym.rotations import body_rate_matrix, quat_to_rpy, rpy_to_quat

# qpos / qvel layout of the vehicle inside the MuJoCo model
_QPOS_POS = slice(0, 3)
_QPOS_QUAT = slice(3, 7)
_QPOS_JOINTS = slice(7, 9)
_QVEL_LIN = slice(0, 3)
_QVEL_ANG = slice(3, 6)
_QVEL_JOINTS = slice(6, 8)
VEHICLE_DOFS = 8
VEHICLE_BODIES = ("platform", "mobile_frame", "rotor_frame")


@kernel
def _weld_wrench(efc_type, efc_id, efc_j, efc_force, nefc, nv, weld_id, equality, xmat, contact_offset, wrench):
    """ODQuadPlant.contact_wrench from the constraint rows of the weld: the generalized force
    J^T f on the platform's free joint, its moment moved from the origin to the gripper point
    (world frame); leaves ``wrench`` zero when the weld has no rows."""
    generalized = np.zeros(6)
    for row in range(nefc):
        if efc_type[row] != equality or efc_id[row] != weld_id:
            continue
        for j in range(6):
            generalized[j] += efc_j[row * nv + j] * efc_force[row]
    rotation = xmat.reshape(3, 3)
    force = generalized[0:3]
    moment = rotation @ generalized[3:6]
    lever = rotation @ contact_offset
    wrench[0:3] = force
    wrench[3] = moment[0] - (lever[1] * force[2] - lever[2] * force[1])
    wrench[4] = moment[1] - (lever[2] * force[0] - lever[0] * force[2])
    wrench[5] = moment[2] - (lever[0] * force[1] - lever[1] * force[0])


def _finite(key: str, value, shape: tuple[int, ...]) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.shape != shape or not np.all(np.isfinite(array)):
        raise ValueError(f"{key}: expected {shape} finite numbers, got shape {array.shape}")
    return array


def _positive(key: str, value, shape: tuple[int, ...]) -> np.ndarray:
    array = _finite(key, value, shape)
    if np.any(array <= 0.0):
        raise ValueError(f"{key}: expected positive values, got {array.tolist()}")
    return array


class PlantInstabilityError(RuntimeError):
    """MuJoCo reported a warning (instability, bad state) during a step."""


class ODQuadPlant:
    """MuJoCo multibody model of the ODQuad with a graspable object.

    Args:
        params: vehicle parameters (default: ``ODQuadParams.default()``).
        scene: table, object and integrator settings.
        motor_lag: model the rotor thrust first-order lag of ``params.motor_time_constant``.
    """

    def __init__(
        self,
        params: ODQuadParams | None = None,
        scene: SceneGeometry | None = None,
        motor_lag: bool = True,
    ) -> None:
        self.params = params if params is not None else ODQuadParams.default()
        self.scene = scene if scene is not None else SceneGeometry()
        self.motor_lag = motor_lag
        xml, assets = scene_mjcf(self.params, self.scene, motor_lag=motor_lag)
        self.xml = xml
        self.model = mujoco.MjModel.from_xml_string(xml, assets)
        self.data = mujoco.MjData(self.model)
        self._platform_id = self.model.body("platform").id
        self._rotor_actuators = np.array([self.model.actuator(f"{n}_thrust").id for n in ROTOR_NAMES])
        self._servo_actuators = np.array([self.model.actuator(n).id for n in SERVO_NAMES])
        self._has_object = self.scene.with_object
        if self._has_object:
            self._object_id = self.model.body("object").id
            self._weld_id = self.model.equality("grasp").id
            self._grasp_site = self.model.site("grasp_point").id
            joint = self.model.joint("object_root")
            self._object_qpos = slice(joint.qposadr[0], joint.qposadr[0] + 7)
            self._object_qvel = slice(joint.dofadr[0], joint.dofadr[0] + 6)
        self._gripper_site = self.model.site("gripper").id
        self._joint_qpos = np.array([self.model.joint(n).qposadr[0] for n in JOINT_NAMES])
        self._joint_dofs = np.array([self.model.joint(n).dofadr[0] for n in JOINT_NAMES])
        self._joint_locks = np.array([self.model.equality(n).id for n in JOINT_LOCK_NAMES])
        self._mass_buffer = np.zeros((self.model.nv, self.model.nv))
        # what run-time edits (faults, object) change, as compiled: restore_nominal() puts it back
        self._nominal = {
            name: getattr(self.model, name).copy()
            for name in ("actuator_gainprm", "actuator_gear", "actuator_dynprm", "dof_damping", "eq_data", "body_mass",
                         "body_ipos", "body_inertia")
        }
        self._vehicle_bodies = np.array([self.model.body(name).id for name in VEHICLE_BODIES])
        # the actuator gains of the episode before faults: nominal, or the model mismatch's (faults scale these)
        self._episode_gains = self._nominal["actuator_gainprm"][:, 0].copy()
        # mj_setConst works on an MjData at qpos0; a scratch one keeps the simulation's data untouched
        self._scratch = mujoco.MjData(self.model)
        self.reset()

    # ----------------------------------------------------------------- state
    @property
    def time(self) -> float:
        return float(self.data.time)

    @property
    def timestep(self) -> float:
        return float(self.model.opt.timestep)

    def reset(
        self,
        q: np.ndarray | None = None,
        qd: np.ndarray | None = None,
        thrusts: np.ndarray | None = None,
    ) -> None:
        """Put the vehicle at (q, qd) with rotor thrusts already at ``thrusts``.

        Defaults: hovering at the scene's start position, level, at rest, each rotor
        at the hover thrust. The object goes back onto the table, released.
        """
        mujoco.mj_resetData(self.model, self.data)
        if q is None:
            q = np.zeros(8)
            q[0:3] = self.scene.vehicle_start
        self.set_state(q, np.zeros(8) if qd is None else qd)
        self.reset_actuators(self.params.hover_command[0:4] if thrusts is None else thrusts)
        # mj_resetData restores eq_active0 (weld and joint locks inactive); made explicit here
        self.data.eq_active[:] = self.model.eq_active0
        self.data.ctrl[:] = 0.0
        mujoco.mj_forward(self.model, self.data)

    def reset_actuators(self, thrusts: np.ndarray) -> None:
        """Set the rotors' lagged thrust state (N) directly."""
        if self.model.na:
            self.data.act[:] = np.clip(np.asarray(thrusts, dtype=float), 0.0, self.params.max_thrust)

    def set_state(self, q: np.ndarray, qd: np.ndarray) -> None:
        q = np.asarray(q, dtype=float)
        qd = np.asarray(qd, dtype=float)
        self.data.qpos[_QPOS_POS] = q[0:3]
        self.data.qpos[_QPOS_QUAT] = rpy_to_quat(q[3:6])
        self.data.qpos[_QPOS_JOINTS] = q[6:8]
        self.data.qvel[_QVEL_LIN] = qd[0:3]
        self.data.qvel[_QVEL_ANG] = body_rate_matrix(q[3:6]) @ qd[3:6]
        self.data.qvel[_QVEL_JOINTS] = qd[6:8]
        mujoco.mj_forward(self.model, self.data)

    def positions(self) -> np.ndarray:
        """True q (8,) in the order of q: the first half of :meth:`state`, without the rate solve."""
        q = np.empty(8)
        q[0:3] = self.data.qpos[_QPOS_POS]
        q[3:6] = quat_to_rpy(self.data.qpos[_QPOS_QUAT])
        q[6:8] = self.data.qpos[_QPOS_JOINTS]
        return q

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """True (q, qd) in the order of q."""
        q = np.empty(8)
        q[0:3] = self.data.qpos[_QPOS_POS]
        q[3:6] = quat_to_rpy(self.data.qpos[_QPOS_QUAT])
        q[6:8] = self.data.qpos[_QPOS_JOINTS]
        qd = np.empty(8)
        qd[0:3] = self.data.qvel[_QVEL_LIN]
        qd[3:6] = np.linalg.solve(body_rate_matrix(q[3:6]), self.data.qvel[_QVEL_ANG])
        qd[6:8] = self.data.qvel[_QVEL_JOINTS]
        return q, qd

    def velocity_map(self, q: np.ndarray) -> np.ndarray:
        """A (8, 8) with MuJoCo's vehicle qvel = A qd."""
        a = np.eye(VEHICLE_DOFS)
        a[3:6, 3:6] = body_rate_matrix(q[3:6])
        return a

    def platform_rotation(self) -> np.ndarray:
        return self.data.xmat[self._platform_id].reshape(3, 3).copy()

    # ------------------------------------------------------------ actuation
    def set_command(self, thrusts: np.ndarray, joint_torques: np.ndarray) -> None:
        """Rotor thrust (N, 4) and servo torque (N m, 2) commands; MuJoCo saturates them."""
        self.data.ctrl[self._rotor_actuators] = thrusts
        self.data.ctrl[self._servo_actuators] = joint_torques

    def applied_thrusts(self) -> np.ndarray:
        """Rotor thrusts acting now (after lag and saturation), N."""
        if self.model.na:
            return self.data.act[self._rotor_actuators - self._rotor_actuators.min()].copy()
        return np.clip(self.data.ctrl[self._rotor_actuators], 0.0, self.params.max_thrust)

    def applied_joint_torques(self) -> np.ndarray:
        limit = self.params.max_joint_torque
        return np.clip(self.data.ctrl[self._servo_actuators], -limit, limit)

    def set_platform_disturbance(self, force: np.ndarray, torque: np.ndarray | None = None) -> None:
        """External world-frame force (N) and torque (N m) at the platform's CoM (wind, tests)."""
        self.data.xfrc_applied[self._platform_id, 0:3] = force
        self.data.xfrc_applied[self._platform_id, 3:6] = 0.0 if torque is None else torque

    def step(self, n_steps: int = 1) -> None:
        """Advance the physics by n_steps timesteps; raises on a MuJoCo warning."""
        before = self._warning_count()
        mujoco.mj_step(self.model, self.data, nstep=n_steps)
        if self._warning_count() != before:
            raise PlantInstabilityError(self.warning_summary())

    def _warning_count(self) -> int:
        # the vectorised view: iterating the warning structs costs ~250 us per step
        return int(self.data.warning.number.sum())

    def warning_summary(self) -> str:
        names = list(mujoco.mjtWarning.__members__)  # the enum class is not iterable in MuJoCo 4
        hits = [f"{names[i]} x{w.number}" for i, w in enumerate(self.data.warning) if w.number]
        return "MuJoCo warnings: " + (", ".join(hits) if hits else "none")

    # ------------------------------------------------- ids the compiled loop reads
    @property
    def actuator_ids(self) -> np.ndarray:
        """(6,) MuJoCo actuator ids in the command's order: rotors 1-4 (thrust), then servos a, b."""
        return np.concatenate([self._rotor_actuators, self._servo_actuators])

    @property
    def rotor_actuator_ids(self) -> np.ndarray:
        """(4,) MuJoCo actuator ids of the rotors' thrust, rotor 1 first."""
        return self._rotor_actuators.copy()

    @property
    def gripper_site_id(self) -> int:
        """MuJoCo site id of the gripper point (where the contact wrench's moment is taken)."""
        return int(self._gripper_site)

    @property
    def grasp_site_id(self) -> int:
        """MuJoCo site id of the object's grasp point; the gripper's in a scene without an object."""
        return int(self._grasp_site) if self._has_object else int(self._gripper_site)

    # --------------------------------------------------------- grasp, object
    def gripper_position(self) -> np.ndarray:
        return self.data.site_xpos[self._gripper_site].copy()

    def grasp_point_position(self) -> np.ndarray:
        self._require_object()
        return self.data.site_xpos[self._grasp_site].copy()

    def gripper_to_object_distance(self) -> float:
        return float(np.linalg.norm(self.gripper_position() - self.grasp_point_position()))

    @property
    def grasped(self) -> bool:
        return bool(self._has_object and self.data.eq_active[self._weld_id])

    def grasp(self) -> None:
        """Weld the object to the platform at their current relative pose (no jump)."""
        self._require_object()
        platform_pos = self.data.xpos[self._platform_id]
        platform_rot = self.data.xmat[self._platform_id].reshape(3, 3)
        object_pos = self.data.xpos[self._object_id]
        object_rot = self.data.xmat[self._object_id].reshape(3, 3)
        relative_quat = np.empty(4)
        mujoco.mju_mat2Quat(relative_quat, (platform_rot.T @ object_rot).ravel())
        weld = self.model.eq_data[self._weld_id]
        weld[0:3] = 0.0  # anchor at the object's origin
        weld[3:6] = platform_rot.T @ (object_pos - platform_pos)
        weld[6:10] = relative_quat
        self.data.eq_active[self._weld_id] = 1
        mujoco.mj_forward(self.model, self.data)

    def release(self) -> None:
        self._require_object()
        self.data.eq_active[self._weld_id] = 0

    def set_object_mass(self, mass: float, com_offset: np.ndarray | None = None) -> None:
        """Give the object ``mass`` (kg) and its CoM ``com_offset`` (m, object frame; None: keep).

        The inertia about the CoM is the solid box's of that mass (``object_inertia``),
        computed afresh (not scaled from the previous value, so that a sequence of
        episodes cannot drift). The derived constants (subtree masses, inverse weights
        that scale the weld's and contacts' regularization) follow from ``mj_setConst``,
        run on a scratch MjData: the simulation state is not touched, so this may be
        called at reset or mid-episode (a mass change of a held object is a step in the
        load). Valid because the object is compiled with ``simple="false"`` (mjcf.py).
        """
        self._require_object()
        mass = float(mass)
        if not (np.isfinite(mass) and mass > 0.0):
            raise ValueError(f"object mass: expected a positive number of kg, got {mass!r}")
        body = self._object_id
        self.model.body_mass[body] = mass
        self.model.body_inertia[body] = object_inertia(mass, self.scene.object_half_size)
        if com_offset is not None:
            offset = np.asarray(com_offset, dtype=float)
            if offset.shape != (3,) or not np.all(np.isfinite(offset)):
                raise ValueError(f"object CoM offset: expected 3 finite numbers (m), got {com_offset!r}")
            self.model.body_ipos[body] = offset
        mujoco.mj_setConst(self.model, self._scratch)

    # ---------------------------------------------------------------- faults
    # Every fault lives in the MuJoCo model or data (no Python in the 1 kHz step), so a
    # loop that calls mj_step directly sees it. restore_nominal() undoes the model part;
    # mj_resetData (reset()) the data part (the joint locks).
    def restore_nominal(self) -> None:
        """Actuator gains, joint damping, equality data and object inertials as compiled."""
        changed_inertial = False
        self._episode_gains = self._nominal["actuator_gainprm"][:, 0].copy()
        for name, value in self._nominal.items():
            field = getattr(self.model, name)
            if name.startswith("body_") and not np.array_equal(field, value):
                changed_inertial = True
            field[...] = value
        if changed_inertial:
            mujoco.mj_setConst(self.model, self._scratch)

    def set_joint_friction(self, damping: float) -> None:
        """Viscous friction of both gimbal joints, N m s / rad (plant only)."""
        if not (np.isfinite(damping) and damping >= 0.0):
            raise ValueError(f"joint friction: expected a number >= 0 (N m s/rad), got {damping!r}")
        self.model.dof_damping[self._joint_dofs] = damping

    def set_rotor_efficiency(self, rotor: int, fraction: float) -> None:
        """Rotor ``rotor`` (0-3) produces ``fraction`` of the commanded thrust (and drag torque)."""
        self._check_fraction("rotor efficiency", fraction)
        actuator = self._rotor_actuators[rotor]
        self.model.actuator_gainprm[actuator, 0] = self._episode_gains[actuator] * fraction

    def set_servo_strength(self, joint: int, fraction: float) -> None:
        """Gimbal servo ``joint`` (0 = alpha, 1 = beta) delivers ``fraction`` of the commanded torque."""
        self._check_fraction("servo strength", fraction)
        actuator = self._servo_actuators[joint]
        self.model.actuator_gainprm[actuator, 0] = self._episode_gains[actuator] * fraction

    # ------------------------------------------------------- model mismatch (odquad_gym.mismatch)
    # Changes of the vehicle the controller does not know, from the nominal model; restore_nominal() undoes them.
    def set_vehicle_inertials(self, mass_scale: np.ndarray, inertia_scale: np.ndarray, com_offset: np.ndarray) -> None:
        """Vehicle body masses (platform, mobile frame, rotor frame) and principal inertias times the
        factors ((3,), (3, 3)); the platform's CoM moved by ``com_offset`` (m, its frame)."""
        mass_scale, inertia_scale = _positive("mass_scale", mass_scale, (3,)), _positive("inertia_scale", inertia_scale, (3, 3))
        offset = _finite("com_offset", com_offset, (3,))
        bodies = self._vehicle_bodies
        self.model.body_mass[bodies] = self._nominal["body_mass"][bodies] * mass_scale
        self.model.body_inertia[bodies] = self._nominal["body_inertia"][bodies] * inertia_scale
        self.model.body_ipos[self._platform_id] = self._nominal["body_ipos"][self._platform_id] + offset
        mujoco.mj_setConst(self.model, self._scratch)

    def set_actuator_gains(self, thrust_gain: np.ndarray, drag_ratio_scale: np.ndarray, servo_gain: np.ndarray) -> None:
        """Each rotor's thrust (and drag torque) times ``thrust_gain`` (4,), its drag-to-thrust ratio times
        ``drag_ratio_scale`` (4,); each servo's torque times ``servo_gain`` (2,). Faults act on top."""
        thrust_gain = _positive("thrust_gain", thrust_gain, (4,))
        drag = _positive("drag_ratio_scale", drag_ratio_scale, (4,))
        servo_gain = _positive("servo_gain", servo_gain, (2,))
        nominal = self._nominal["actuator_gainprm"][:, 0]
        self._episode_gains[self._rotor_actuators] = nominal[self._rotor_actuators] * thrust_gain
        self._episode_gains[self._servo_actuators] = nominal[self._servo_actuators] * servo_gain
        self.model.actuator_gainprm[:, 0] = self._episode_gains
        gear = self._nominal["actuator_gear"]
        self.model.actuator_gear[self._rotor_actuators, 5] = gear[self._rotor_actuators, 5] * drag

    def set_rotor_time_constants(self, time_constants: np.ndarray) -> None:
        """Each rotor's first-order thrust lag, s (4,); the plant must model the lag (``motor_lag``)."""
        if not self.motor_lag:
            raise ValueError("rotor time constants: this plant was built with motor_lag=False")
        tau = _positive("rotor_time_constant", time_constants, (4,))
        self.model.actuator_dynprm[self._rotor_actuators, 0] = tau

    def set_linear_drag(self, coefficient: float) -> None:
        """Linear aerodynamic drag on the platform's translation, -c v (N s/m, world frame)."""
        if not (np.isfinite(coefficient) and coefficient >= 0.0):
            raise ValueError(f"linear drag: expected a number >= 0 (N s/m), got {coefficient!r}")
        self.model.dof_damping[_QVEL_LIN] = coefficient

    def lock_joint(self, joint: int, angle: float | None = None) -> float:
        """Stuck servo: hold gimbal joint ``joint`` at ``angle`` (rad; None: where it is now).

        A joint equality constraint (soft, MuJoCo's default solref) that the servo's
        torque cannot move; released by ``unlock_joints`` or ``reset``. Returns the angle.
        """
        held = float(self.data.qpos[self._joint_qpos[joint]]) if angle is None else float(angle)
        lock = self._joint_locks[joint]
        # joint equality with joint1 alone: qpos - qpos0 = polycoef[0]; qpos0 of the hinges is 0
        self.model.eq_data[lock, 0] = held - float(self.model.qpos0[self._joint_qpos[joint]])
        self.data.eq_active[lock] = 1
        return held

    def unlock_joints(self) -> None:
        self.data.eq_active[self._joint_locks] = 0

    def joint_locked(self) -> np.ndarray:
        """(2,) bool: which gimbal joints a stuck-servo lock holds."""
        return self.data.eq_active[self._joint_locks].astype(bool)

    @staticmethod
    def _check_fraction(what: str, fraction: float) -> None:
        if not (np.isfinite(fraction) and 0.0 <= fraction <= 1.0):
            raise ValueError(f"{what}: expected a fraction in [0, 1], got {fraction!r}")

    def set_object_pose(self, position: np.ndarray, quat: np.ndarray | None = None) -> None:
        """Place the object (centre position, world quaternion w-x-y-z) at rest."""
        self._require_object()
        self.data.qpos[self._object_qpos.start + 3 : self._object_qpos.stop] = (
            np.array([1.0, 0.0, 0.0, 0.0]) if quat is None else quat
        )
        self.data.qpos[self._object_qpos.start : self._object_qpos.start + 3] = position
        self.data.qvel[self._object_qvel] = 0.0
        mujoco.mj_forward(self.model, self.data)

    def object_pose(self) -> tuple[np.ndarray, np.ndarray]:
        self._require_object()
        return self.data.xpos[self._object_id].copy(), self.data.xmat[self._object_id].reshape(3, 3).copy()

    def contact_wrench(self) -> np.ndarray:
        """True h_C (6,): weld force on the platform and its moment about the gripper point, world frame.

        Zero when nothing is grasped. Computed from the weld's constraint forces at the
        current state (one ``mj_forward``, so call it at the same points in runs that
        must match bit for bit), mapped to generalized forces on the platform's free joint.
        """
        wrench = np.zeros(6)
        if not self.grasped:
            return wrench
        mujoco.mj_forward(self.model, self.data)
        data = self.data
        # jacobian="dense" in the scene: efc_J is a flat nefc x nv array
        _weld_wrench(
            data.efc_type, data.efc_id, data.efc_J, data.efc_force, data.nefc, self.model.nv, self._weld_id,
            int(mujoco.mjtConstraint.mjCNSTR_EQUALITY), data.xmat[self._platform_id], self.params.contact_offset,
            wrench,
        )  # fmt: skip
        return wrench

    def _require_object(self) -> None:
        if not self._has_object:
            raise ValueError("this plant was built with scene.with_object=False: there is no object")

    # ------------------------------------------------------- model access
    def mujoco_mass_matrix(self) -> np.ndarray:
        """MuJoCo's dense joint-space inertia (nv, nv) at the current state."""
        mujoco.mj_fullM(self.model, self.data, self._mass_buffer)
        return self._mass_buffer.copy()

    def with_scene(self, **changes) -> ODQuadPlant:
        return ODQuadPlant(self.params, replace(self.scene, **changes), self.motor_lag)
