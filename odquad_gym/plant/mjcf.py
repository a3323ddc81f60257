"""MJCF generated from :class:`ODQuadParams` and :class:`SceneConfig`: one source of truth.

Following MuJoCo Menagerie, the robot file describes only the vehicle and the scene
file includes it and adds the world (ground, table, object, the grasp weld).

Kinematic tree (docs/model.md §1–§2): the platform has a free joint at O; the mobile frame
hangs on hinge ``alpha`` about x0; the rotor frame on hinge ``beta`` about y1. All
three body frames share the origin O. Mass properties come from the parameters through
``<inertial>`` only: geoms are visual/collision shapes with no mass.

Collision bits: 1 = static world, 2 = vehicle, 4 = object. The vehicle does not
collide with itself or with the object (the grasp is the weld, so the true contact
wrench is the weld force alone).

Run-time edits (``ODQuadPlant``: object mass, faults) are prepared here:

* the object has an explicit ``<inertial>`` and ``simple="false"``: MuJoCo compiles a
  free leaf body whose inertial frame is its body frame as a *simple* body (diagonal
  mass-matrix block) and then refuses, in ``mj_setConst``, a CoM offset set at run time
  ("compiled as simple but sameframe no longer holds"); ``simple="false"`` (MuJoCo >=
  3.11) keeps the general code path, so body_mass / body_ipos / body_inertia may change
  between episodes, followed by ``mj_setConst``;
* the grasp weld has an explicit ``relpose``: without one, MuJoCo >= 3.17 marks the weld
  (``eq_data[11]``) and ``mj_setConst`` overwrites its relative pose with the ``qpos0``
  one; the plant sets the pose itself at the grasp;
* each gimbal joint has an inactive joint equality (``alpha_lock``, ``beta_lock``), the
  stuck-servo fault: activated with ``eq_data[0]`` = the angle to hold (solref 5 ms: it
  gives 0.06 deg under the full 7 N m servo torque). Inactive
  equalities add no constraint rows: the nominal dynamics are unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from odquad_gym.params import ODQuadParams

ROBOT_FILE = "odquad.xml"

# Visual sizes only (m); they carry no mass and do not enter the dynamics.
_PLATFORM_HALF_SIZE = (0.09, 0.09, 0.03)
_RING_RADIUS = 0.012
_ARM_RADIUS = 0.012
_ROTOR_DISC_RADIUS = 0.11
_ROTOR_DISC_HALF_HEIGHT = 0.004
# Half-size of the directional light's shadow box, in units of the model extent (MuJoCo's default 1 = +-4 m here).
# With the default, the shadow map's depth and texel resolution are too coarse for the floor, which then shadows
# itself in black speckles (shadow acne) all over the rendered images; +-2 m covers the vehicle's workspace and
# renders the floor clean (a larger shadow map at the default box still speckles).
SHADOW_CLIP = 0.5
_ROTOR_HEIGHT = 0.04  # rotor plane above O2 along z2; does not enter the moments (docs/model.md §4)

ROTOR_NAMES = ("rotor1", "rotor2", "rotor3", "rotor4")
SERVO_NAMES = ("servo_alpha", "servo_beta")
JOINT_NAMES = ("alpha", "beta")
JOINT_LOCK_NAMES = ("alpha_lock", "beta_lock")


def _vec(values) -> str:
    return " ".join(f"{float(v):.17g}" for v in np.ravel(values))


def _inertial(mass: float, com: np.ndarray, inertia: np.ndarray) -> str:
    full = f"{inertia[0, 0]:.17g} {inertia[1, 1]:.17g} {inertia[2, 2]:.17g} " \
           f"{inertia[0, 1]:.17g} {inertia[0, 2]:.17g} {inertia[1, 2]:.17g}"
    return f'<inertial pos="{_vec(com)}" mass="{mass:.17g}" fullinertia="{full}"/>'


def robot_mjcf(params: ODQuadParams, motor_lag: bool = True) -> str:
    """The vehicle alone: bodies, joints, rotor sites, actuators."""
    p = params
    arm = p.arm_length
    lim = p.joint_limit
    rotor_xy = ((arm, 0.0), (0.0, arm), (-arm, 0.0), (0.0, -arm))
    # Spin directions alternate: drag torque +c, -c, +c, -c about z2 (row 4 of N, paper eq. 12).
    drag_signs = (1.0, -1.0, 1.0, -1.0)
    rotor_sites = "\n".join(
        f'          <site name="{name}" pos="{x:.17g} {y:.17g} {_ROTOR_HEIGHT}" size="0.01"/>\n'
        f'          <geom class="visual" type="cylinder" pos="{x:.17g} {y:.17g} {_ROTOR_HEIGHT}" '
        f'size="{_ROTOR_DISC_RADIUS} {_ROTOR_DISC_HALF_HEIGHT}" rgba="0.3 0.3 0.3 0.35"/>'
        for name, (x, y) in zip(ROTOR_NAMES, rotor_xy)
    )
    if motor_lag and p.motor_time_constant > 0:
        dynamics = f'dyntype="filterexact" dynprm="{p.motor_time_constant:.17g}"'
    else:
        dynamics = 'dyntype="none"'
    rotor_actuators = "\n".join(
        f'    <general name="{name}_thrust" site="{name}" {dynamics} gaintype="fixed" gainprm="1" '
        f'biastype="none" ctrllimited="true" ctrlrange="0 {p.max_thrust:.17g}" '
        f'gear="0 0 1 0 0 {sign * p.drag_ratio:.17g}"/>'
        for name, sign in zip(ROTOR_NAMES, drag_signs)
    )
    torque = p.max_joint_torque
    return f"""<mujoco model="odquad">
  <compiler angle="radian"/>
  <default>
    <default class="visual">
      <geom contype="0" conaffinity="0" group="1" mass="0" density="0"/>
    </default>
    <default class="vehicle_collision">
      <geom contype="2" conaffinity="1" group="3" mass="0" density="0"/>
    </default>
  </default>
  <worldbody>
    <body name="platform" pos="0 0 1">
      <freejoint name="root"/>
      {_inertial(p.mass[0], p.com[0], p.inertia[0])}
      <geom class="visual" type="box" pos="0 0 -0.04" size="{_vec(_PLATFORM_HALF_SIZE)}" rgba="0.15 0.35 0.75 1"/>
      <geom class="vehicle_collision" type="box" pos="0 0 -0.04" size="{_vec(_PLATFORM_HALF_SIZE)}"/>
      <geom class="visual" type="capsule" fromto="0 0 -0.07 0 0 {p.contact_offset[2]:.17g}" size="0.008" rgba="0.8 0.8 0.8 1"/>
      <site name="gripper" pos="{_vec(p.contact_offset)}" size="0.012" rgba="1 0.5 0 1"/>
      <site name="imu" pos="0 0 0" size="0.01"/>
      <camera name="tracking" mode="trackcom" pos="1.6 -1.6 0.9" xyaxes="0.707 0.707 0 -0.3 0.3 0.9"/>
      <body name="mobile_frame" pos="0 0 0">
        <joint name="alpha" type="hinge" axis="1 0 0" limited="true" range="{-lim:.17g} {lim:.17g}" damping="{p.joint_friction:.17g}"/>
        {_inertial(p.mass[1], p.com[1], p.inertia[1])}
        <geom class="visual" type="capsule" fromto="-0.13 0 0 0.13 0 0" size="{_RING_RADIUS}" rgba="0.7 0.7 0.7 1"/>
        <body name="rotor_frame" pos="0 0 0">
          <joint name="beta" type="hinge" axis="0 1 0" limited="true" range="{-lim:.17g} {lim:.17g}" damping="{p.joint_friction:.17g}"/>
          {_inertial(p.mass[2], p.com[2], p.inertia[2])}
          <geom class="visual" type="capsule" fromto="{-arm:.17g} 0 {_ROTOR_HEIGHT} {arm:.17g} 0 {_ROTOR_HEIGHT}" size="{_ARM_RADIUS}" rgba="0.2 0.2 0.2 1"/>
          <geom class="visual" type="capsule" fromto="0 {-arm:.17g} {_ROTOR_HEIGHT} 0 {arm:.17g} {_ROTOR_HEIGHT}" size="{_ARM_RADIUS}" rgba="0.2 0.2 0.2 1"/>
          <geom class="vehicle_collision" type="box" pos="0 0 {_ROTOR_HEIGHT}" size="{arm:.17g} {arm:.17g} 0.01"/>
{rotor_sites}
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
{rotor_actuators}
    <motor name="{SERVO_NAMES[0]}" joint="alpha" ctrllimited="true" ctrlrange="{-torque:.17g} {torque:.17g}"/>
    <motor name="{SERVO_NAMES[1]}" joint="beta" ctrllimited="true" ctrlrange="{-torque:.17g} {torque:.17g}"/>
  </actuator>
  <equality>
    <!-- stuck-servo faults: inactive; the plant sets polycoef[0] (eq_data[0]) to the held angle -->
    <joint name="{JOINT_LOCK_NAMES[0]}" joint1="{JOINT_NAMES[0]}" polycoef="0 0 0 0 0" solref="0.005 1" active="false"/>
    <joint name="{JOINT_LOCK_NAMES[1]}" joint1="{JOINT_NAMES[1]}" polycoef="0 0 0 0 0" solref="0.005 1" active="false"/>
  </equality>
</mujoco>
"""


@dataclass(frozen=True)
class SceneGeometry:
    """Where the table and the object stand, and what the object is (SI units)."""

    timestep: float = 0.001  # s
    integrator: str = "implicitfast"
    gravity: float = 9.81  # m/s^2
    table_position: tuple[float, float, float] = (0.0, 0.0, 0.35)  # m, centre of the top surface
    table_half_size: tuple[float, float, float] = (0.3, 0.3, 0.35)  # m
    object_mass: float = 0.5  # kg
    object_half_size: tuple[float, float, float] = (0.05, 0.05, 0.05)  # m
    object_com_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m, from the box centre
    object_xy: tuple[float, float] = (0.0, 0.0)  # m, object centre on the table
    vehicle_start: tuple[float, float, float] = (0.0, 0.0, 1.0)  # m
    with_object: bool = True


def object_inertia(mass: float, half_size: tuple[float, float, float]) -> np.ndarray:
    """Diagonal inertia of a solid box about its centre."""
    a, b, c = (2.0 * h for h in half_size)
    return mass / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])


def scene_mjcf(params: ODQuadParams, scene: SceneGeometry, motor_lag: bool = True) -> tuple[str, dict[str, bytes]]:
    """Scene XML and its asset dictionary (the robot file, included by name)."""
    table_top = scene.table_position[2]
    table_centre = (scene.table_position[0], scene.table_position[1], table_top - scene.table_half_size[2])
    obj = ""
    weld = ""
    if scene.with_object:
        centre = (scene.object_xy[0], scene.object_xy[1], table_top + scene.object_half_size[2])
        obj = f"""
    <body name="object" pos="{_vec(centre)}" simple="false">
      <freejoint name="object_root"/>
      <inertial pos="{_vec(scene.object_com_offset)}" mass="{scene.object_mass:.17g}" diaginertia="{_vec(object_inertia(scene.object_mass, scene.object_half_size))}"/>
      <geom name="object_box" type="box" size="{_vec(scene.object_half_size)}" contype="4" conaffinity="1" mass="0" density="0" rgba="0.85 0.6 0.1 1" friction="1 0.005 0.0001"/>
      <site name="grasp_point" pos="0 0 {scene.object_half_size[2]:.17g}" size="0.01"/>
    </body>"""
        # Inactive until the grasp; its relative pose is set to the current one then
        # (the explicit relpose only keeps mj_setConst from recomputing it, see above).
        weld = """
  <equality>
    <weld name="grasp" body1="platform" body2="object" relpose="0 0 0 1 0 0 0" active="false" solref="0.004 1"/>
  </equality>"""
    xml = f"""<mujoco model="odquad_scene">
  <include file="{ROBOT_FILE}"/>
  <option timestep="{scene.timestep:.17g}" integrator="{scene.integrator}" gravity="0 0 {-scene.gravity:.17g}" jacobian="dense"/>
  <visual>
    <global offwidth="1280" offheight="960"/>
    <headlight ambient="0.4 0.4 0.4" diffuse="0.6 0.6 0.6"/>
    <map shadowclip="{SHADOW_CLIP:g}"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.25 0.3 0.35" rgb2="0.3 0.35 0.4" width="256" height="256"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0.1"/>
  </asset>
  <worldbody>
    <light pos="0 0 5" dir="0 0 -1" directional="true"/>
    <geom name="ground" type="plane" size="20 20 0.1" material="grid" contype="1" conaffinity="6"/>
    <geom name="table" type="box" pos="{_vec(table_centre)}" size="{_vec(scene.table_half_size)}" contype="1" conaffinity="6" rgba="0.45 0.3 0.2 1"/>
    <camera name="fixed" pos="3.5 -3.5 2.5" xyaxes="0.707 0.707 0 -0.35 0.35 0.87"/>{obj}
  </worldbody>{weld}
</mujoco>
"""
    # The robot's own start height is overwritten by the plant's reset.
    return xml, {ROBOT_FILE: robot_mjcf(params, motor_lag=motor_lag).encode()}
