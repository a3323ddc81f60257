"""The MuJoCo plant: the "real" vehicle that the controller never sees directly.

It plays the role of the paper's SimMechanics model (§7): an independent multibody
engine with joint friction, hard joint stops, rotor lag, thrust and torque saturation,
ground, table and a graspable object. State is exchanged in SPEC §2 coordinates:
q = [p0, (phi, theta, psi), (alpha, beta)], qd its time derivative.

MuJoCo's free joint uses a different velocity: [v (world), omega (platform frame)].
With E(phi0) = R0^T T(phi0) the map is qvel = A qd, A = blkdiag(I3, E, I2), and
generalized forces map back as Q_spec = A^T Q_mujoco.
"""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np

from odquad_gym.params import ODQuadParams
from odquad_gym.plant.mjcf import ROTOR_NAMES, SERVO_NAMES, SceneGeometry, scene_mjcf
from odquad_gym.rotations import body_rate_matrix, quat_to_rpy, rpy_to_quat

# qpos / qvel layout of the vehicle inside the MuJoCo model
_QPOS_POS = slice(0, 3)
_QPOS_QUAT = slice(3, 7)
_QPOS_JOINTS = slice(7, 9)
_QVEL_LIN = slice(0, 3)
_QVEL_ANG = slice(3, 6)
_QVEL_JOINTS = slice(6, 8)
VEHICLE_DOFS = 8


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
        self._mass_buffer = np.zeros((self.model.nv, self.model.nv))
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
        self.reset_actuators(np.full(4, self.params.hover_thrust) if thrusts is None else thrusts)
        if self._has_object:
            self.data.eq_active[self._weld_id] = 0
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

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """True (q, qd) in SPEC order."""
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
        names = [w.name for w in mujoco.mjtWarning]
        hits = [f"{names[i]} x{w.number}" for i, w in enumerate(self.data.warning) if w.number]
        return "MuJoCo warnings: " + (", ".join(hits) if hits else "none")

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
        """Change the object's mass (inertia scaled with it) between episodes."""
        self._require_object()
        old = float(self.model.body_mass[self._object_id])
        self.model.body_mass[self._object_id] = mass
        self.model.body_inertia[self._object_id] *= mass / old
        if com_offset is not None:
            self.model.body_ipos[self._object_id] = com_offset
        mujoco.mj_setConst(self.model, self.data)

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
        rows = (self.data.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY) & (self.data.efc_id == self._weld_id)
        if not np.any(rows[: self.data.nefc]):
            return wrench
        nefc = self.data.nefc
        # jacobian="dense" in the scene: efc_J is a flat nefc x nv array
        jac = self.data.efc_J[: nefc * self.model.nv].reshape(nefc, self.model.nv)[rows[:nefc]]
        generalized = jac.T @ self.data.efc_force[:nefc][rows[:nefc]]
        rotation = self.data.xmat[self._platform_id].reshape(3, 3)
        force = generalized[_QVEL_LIN]
        moment_about_origin = rotation @ generalized[_QVEL_ANG]
        lever = rotation @ self.params.contact_offset
        wrench[0:3] = force
        wrench[3:6] = moment_about_origin - np.cross(lever, force)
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
