"""Physics faults of the ODQuad envs: config-selectable, off by default, drawn per episode.

Every fault is a change of the MuJoCo model or data, made by the env at reset or at the
start of a policy step (never inside the 1 kHz step), through :class:`ODQuadPlant`
methods, so any loop that calls ``mj_step`` sees it:

===============  =========================================  ====================================
fault            what changes                               config keys (``configs/env/*.yaml``)
===============  =========================================  ====================================
rotor            one rotor (uniform of 4) keeps ``1 - loss``  ``fault_rotor_probability``,
                 of its thrust and drag torque from the      ``fault_rotor_loss_range`` (in [0, 1]),
                 onset on (``actuator_gainprm``)             ``fault_rotor_start_range`` (s)
servo            one gimbal servo (alpha or beta) is either  ``fault_servo_probability``,
                 *stuck* (its joint locked at the angle of   ``fault_servo_stuck_probability``,
                 the onset by a joint equality) or *weak*    ``fault_servo_strength_range``,
                 (keeps a fraction of its torque)            ``fault_servo_start_range`` (s)
heavy_object     the object's mass is drawn from             ``fault_object_probability``,
                 ``fault_object_mass_range`` instead of      ``fault_object_mass_range`` (kg, up to
                 ``object_mass_range`` (grasp task only)     the carried limit, 1.25 kg)
gust             (already part of the wind model,            ``gust_probability``,
                 ``odquad_gym.tasks.base.WindProfile``)      ``gust_force_max`` (<= 20 N),
                                                             ``gust_duration`` (s)
===============  =========================================  ====================================

Sensor dropout and outliers belong to the sensor model (``odquad_gym.sensors``), not here.

Each fault is drawn at reset from a generator seeded by one draw of ``env.np_random``
(always exactly one, whatever the settings, so turning a fault on does not change the
rest of the episode): with its probability it happens, and then its parameters are
uniform in their ranges. A fault starts at the first policy step at or after its onset
time (at reset when the onset is 0). ``info["faults"]`` lists the active ones.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

SERVO_JOINTS = ("alpha", "beta")


@dataclass(frozen=True)
class RotorFault:
    rotor: int  # 0-3
    loss: float  # fraction of thrust lost, [0, 1]
    start: float  # s


@dataclass(frozen=True)
class ServoFault:
    joint: int  # 0 = alpha, 1 = beta
    stuck: bool  # True: locked at its angle; False: weak
    strength: float  # fraction of torque kept (weak servo only)
    start: float  # s


@dataclass(frozen=True)
class FaultPlan:
    """The faults of one episode (None: that fault does not happen)."""

    rotor: RotorFault | None = None
    servo: ServoFault | None = None
    object_mass: float | None = None  # kg, the heavy object's mass


def sample_faults(rng: np.random.Generator, config: dict[str, Any]) -> FaultPlan:
    """Draw a :class:`FaultPlan`; the number and order of draws never depend on the settings."""
    draws = rng.random(9)  # rotor: happens, which, loss, start; servo: happens, which, kind, strength, start
    rotor = servo = None
    if draws[0] < config["fault_rotor_probability"]:
        rotor = RotorFault(
            rotor=int(4 * draws[1]) % 4,
            loss=_scale(draws[2], config["fault_rotor_loss_range"]),
            start=_scale(draws[3], config["fault_rotor_start_range"]),
        )
    if draws[4] < config["fault_servo_probability"]:
        servo = ServoFault(
            joint=int(2 * draws[5]) % 2,
            stuck=bool(draws[6] < config["fault_servo_stuck_probability"]),
            strength=_scale(draws[7], config["fault_servo_strength_range"]),
            start=_scale(draws[8], config["fault_servo_start_range"]),
        )
    object_draws = rng.random(2)
    object_mass = None
    if "fault_object_probability" in config and object_draws[0] < config["fault_object_probability"]:
        object_mass = _scale(object_draws[1], config["fault_object_mass_range"])
    return FaultPlan(rotor, servo, object_mass)


def _scale(u: float, interval: np.ndarray) -> float:
    low, high = interval
    return float(low + (high - low) * u)


class FaultInjector:
    """Applies one episode's :class:`FaultPlan` to a plant; ``update(t)`` at every policy step.

    ``plant.restore_nominal()`` (the env's reset) must have run before: the injector only
    changes what its faults need, once, at their onset.
    """

    def __init__(self, plant, plan: FaultPlan) -> None:
        self.plant = plant
        self.plan = plan
        self.active: dict[str, dict[str, Any]] = {}
        if plan.object_mass is not None:
            self.active["heavy_object"] = {"mass": plan.object_mass}

    @property
    def pending(self) -> bool:
        """True while a planned rotor or servo fault has not started yet."""
        plan = self.plan
        return (plan.rotor is not None and "rotor" not in self.active) or (
            plan.servo is not None and "servo" not in self.active
        )

    @property
    def next_onset(self) -> float:
        """The earliest onset (s) of a planned rotor or servo fault not started yet; inf if none."""
        plan = self.plan
        onsets = [fault.start for name, fault in (("rotor", plan.rotor), ("servo", plan.servo))
                  if fault is not None and name not in self.active]
        return min(onsets, default=np.inf)

    def update(self, time: float) -> None:
        """Start every fault whose onset is at or before ``time`` (s)."""
        plan = self.plan
        if plan.rotor is not None and "rotor" not in self.active and time >= plan.rotor.start:
            self.plant.set_rotor_efficiency(plan.rotor.rotor, 1.0 - plan.rotor.loss)
            self.active["rotor"] = {"rotor": plan.rotor.rotor, "loss": plan.rotor.loss, "start": float(time)}
        if plan.servo is not None and "servo" not in self.active and time >= plan.servo.start:
            servo = plan.servo
            entry: dict[str, Any] = {"joint": SERVO_JOINTS[servo.joint], "stuck": servo.stuck, "start": float(time)}
            if servo.stuck:
                entry["angle"] = self.plant.lock_joint(servo.joint)
            else:
                self.plant.set_servo_strength(servo.joint, servo.strength)
                entry["strength"] = servo.strength
            self.active["servo"] = entry

    def info(self) -> dict[str, dict[str, Any]]:
        """The active faults (a copy): name -> their parameters, SI units."""
        return {name: dict(values) for name, values in self.active.items()}
