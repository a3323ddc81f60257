"""The closed loop's 1 kHz map linearized about trim points: spectral radius and dominant modes.

    python -m odquad_gym.analysis.linearize [--out docs/analysis] [--settle 4]

The map is one control period of the compiled loop (``FastClosedLoop``, tested equal to
the reference ``ClosedLoop``): MuJoCo plant with rotor lag -> sensor model without noise
(its joint-rate filter kept) -> momentum observer -> two-loop controller -> allocation
-> saturation. Its state x is the plant's (qpos in the tangent space, qvel, rotor lag
``act``) and every dynamic register of the loop (last measurement, PID integrals,
joint-reference filter, rotor-lag estimate, observer residual, momentum and model rate,
encoder filter). A trim point is a constant set-point ``Hover(p, (roll, pitch, yaw))``;
the loop is flown to it without noise, and A = dF/dx is taken there by central
differences. The loop is locally stable when the spectral radius rho(A) < 1; each
eigenvalue z maps to s = ln(z) / dt, a frequency |Im s| / 2 pi and a damping ratio
-Re s / |s|. Each mode is named by the state groups that carry most of its eigenvector.

A linearization holds while no actuator saturates; where the trim itself saturates an
actuator, ``saturated`` lists it (the map is then only piecewise smooth there).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, replace
from pathlib import Path

import mujoco
import numpy as np

from odquad_gym import cli
from odquad_gym.fast import loop_kernels as kernels
from odquad_gym.fast.closed_loop import build_loop
from odquad_gym.outputs import write_json
from odquad_gym.params import ODQuadParams
from odquad_gym.plant import SceneGeometry
from odquad_gym.sensors import SensorNoise
from odquad_gym.tasks.base import equilibrium_joints
from odquad_gym.trajectories import Hover

HOVER_POSITION = (0.0, 0.0, 1.2)  # m, clear of the ground
COORDINATES = ("x", "y", "z", "roll", "pitch", "yaw", "alpha", "beta")
# the loop's dynamic registers: (name, offset, size); the rest of its state vector is
# output (diagnostics, sums) or constant over a period
LOOP_REGISTERS = (
    ("measured q", kernels.S.Q, 8),
    ("measured qd", kernels.S.QD, 8),
    ("PID integral", kernels.S.INTEGRAL, 8),
    ("joint-reference filter", kernels.S.FILTER, 6),
    ("rotor-lag estimate", kernels.S.ROTOR, 4),
    ("lead's rotor-lag model", kernels.S.LEAD_ROTOR, 4),
    ("observer residual", kernels.S.RESIDUAL, 8),
    ("compensation J_C^T h_C", kernels.S.GENERALIZED, 8),
    ("observer momentum", kernels.S.MOMENTUM, 8),
    ("observer model rate", kernels.S.MODEL_RATE, 8),
    ("encoder last sample", kernels.S.PREVIOUS_JOINTS, 2),
    ("encoder rate filter", kernels.S.JOINT_RATE, 2),
)
MOCAP_VELOCITY_REGISTERS = (
    ("mocap velocity: last position", kernels.S.PREVIOUS_POSITION, 3),
    ("mocap velocity filter", kernels.S.MOCAP_VELOCITY, 3),
)
RELATIVE_STEP = 1e-6  # central-difference step per unit of the state's scale
SETTLE_TOLERANCE = 1e-7  # largest state change over the last settling step that counts as trim
TOP_MODES = 6
OSCILLATION_HZ = 0.1  # modes below this are drifts (integrators), not oscillations


@dataclass(frozen=True)
class PlantChange:
    """How the linearized plant differs from the vehicle the controller knows (all uniform):
    every rotor's lag (s; None: the nominal one), every body's mass x ``mass_scale``, every
    rotor's thrust x ``thrust_gain``, and the motion capture ``latency`` s late."""

    rotor_time_constant: float | None = None
    mass_scale: float = 1.0
    thrust_gain: float = 1.0
    latency: float = 0.0


@dataclass(frozen=True)
class TrimPoint:
    name: str
    roll_deg: float = 0.0
    pitch_deg: float = 0.0
    yaw_deg: float = 0.0
    compensation: bool = True
    motor_lag: bool = True
    allocation_priority: bool = True


def default_trims() -> list[TrimPoint]:
    """Hover at several yaw angles, constant roll/pitch set-points, each with and without
    compensation and rotor lag."""
    poses = [(f"hover yaw {y:g}", 0, 0, y) for y in (0.0, 45.0, 90.0)] + [
        ("roll 10", 10, 0, 0), ("pitch 10", 0, 10, 0), ("roll/pitch 15", 15, 15, 0),
        ("roll/pitch 20", 20, 20, 45), ("roll -20 pitch 20", -20, 20, 0),
    ]
    trims = []
    for name, roll, pitch, yaw in poses:
        for compensation in (True, False):
            for lag in (True, False):
                trims.append(TrimPoint(name, roll, pitch, yaw, compensation, lag))
    return trims


class LinearizedLoop:
    """One trim point's loop, its state vector and the one-period map F(x)."""

    def __init__(
        self, trim: TrimPoint, params: ODQuadParams | None = None, controller_config=None,
        plant_change: PlantChange | None = None,
    ) -> None:
        params = params if params is not None else ODQuadParams.default()
        change = plant_change if plant_change is not None else PlantChange()
        attitude = np.radians([trim.roll_deg, trim.pitch_deg, trim.yaw_deg])
        config = controller_config if controller_config is not None else _controller(trim)
        self.loop = build_loop(
            Hover(HOVER_POSITION, attitude),
            compensation=trim.compensation,
            scene=SceneGeometry(with_object=False),
            # no noise, the default encoder filter
            noise=replace(SensorNoise().scaled(0.0), pose_latency=change.latency),
            controller_config=config,
            fast=True,
            params=params,
            motor_lag=trim.motor_lag,
        )
        plant = self.loop.plant
        if change.rotor_time_constant is not None:
            plant.set_rotor_time_constants(np.full(4, change.rotor_time_constant))
        plant.set_vehicle_inertials(np.full(3, change.mass_scale), np.ones((3, 3)), np.zeros(3))
        plant.set_actuator_gains(np.full(4, change.thrust_gain), np.ones(4), np.ones(2))
        # the delay lines (motion capture, the observer's eta): their newest samples are state
        # too, in ring-relative order
        self.latency_samples = self.loop.sensor.latency_samples
        self.observer_delay_samples = int(self.loop.constants[kernels.K.OBSERVER_DELAY])
        q0 = np.concatenate([HOVER_POSITION, attitude, equilibrium_joints(attitude, params.joint_limit)])
        self.loop.reset(q0)
        model = self.loop.plant.model
        self.nv, self.na = model.nv, model.na
        self._qpos0 = model.qpos0.copy()
        self._full = mujoco.mjtState.mjSTATE_INTEGRATION
        self.size = len(self.get())

    # the state: [dqpos (nv, tangent at qpos0), qvel, act, loop registers]
    def get(self) -> np.ndarray:
        data = self.loop.plant.data
        model = self.loop.plant.model
        dq = np.zeros(self.nv)
        mujoco.mj_differentiatePos(model, dq, 1.0, self._qpos0, data.qpos)
        registers = [self.loop.state[offset : offset + size] for _, offset, size in self._registers()]
        return np.concatenate([dq, data.qvel, data.act, *registers, *[self.loop.state[i] for i in self._ring()]])

    def _registers(self) -> tuple:
        """LOOP_REGISTERS, and the motion-capture velocity filter where the sensor model uses it
        (unused, its constant registers would add eigenvalues of exactly 1)."""
        if self.loop.constants[kernels.K.VELOCITY_BLEND] == 0.0:
            return LOOP_REGISTERS
        return LOOP_REGISTERS + MOCAP_VELOCITY_REGISTERS

    def _ring(self) -> list[np.ndarray]:
        """State indices of the delay lines' newest samples, newest first (a ring's slots
        move each step; their order relative to the newest does not)."""
        lines = ((kernels.S.POSE_HISTORY, kernels.S.HISTORY_COUNT, 9, self.latency_samples),
                 (kernels.S.ETA_HISTORY, kernels.S.ETA_COUNT, 3, self.observer_delay_samples))
        indices = []
        for start, counter, width, samples in lines:
            count = int(self.loop.state[counter])
            indices += [start + width * ((count - 1 - j) % kernels.HISTORY_SAMPLES) + np.arange(width)
                        for j in range(samples)]
        return indices

    def set(self, x: np.ndarray) -> None:
        data = self.loop.plant.data
        model = self.loop.plant.model
        qpos = self._qpos0.copy()
        mujoco.mj_integratePos(model, qpos, x[: self.nv], 1.0)
        data.qpos[:] = qpos
        data.qvel[:] = x[self.nv : 2 * self.nv]
        data.act[:] = x[2 * self.nv : 2 * self.nv + self.na]
        cursor = 2 * self.nv + self.na
        for _, offset, size in self._registers():
            self.loop.state[offset : offset + size] = x[cursor : cursor + size]
            cursor += size
        for indices in self._ring():
            self.loop.state[indices] = x[cursor : cursor + len(indices)]
            cursor += len(indices)
        mujoco.mj_forward(model, data)

    def labels(self) -> list[str]:
        plant = [f"plant {kind} {c}" for kind in ("position", "velocity") for c in COORDINATES]
        plant += [f"plant rotor lag {i + 1}" for i in range(self.na)]
        loop = []
        for name, _, size in self._registers():
            parts = COORDINATES if size == 8 else [str(i) for i in range(size)]
            loop += [f"{name} {part}" for part in parts]
        ring = [f"pose delay line {j} {i}" for j in range(self.latency_samples) for i in range(9)]
        ring += [f"observer eta delay line {j} {c}" for j in range(self.observer_delay_samples) for c in COORDINATES[:3]]
        return plant + loop + ring

    def settle(self, seconds: float) -> float:
        """Fly to the trim; returns max |F(x) - x| there (0 at an exact fixed point)."""
        self.loop.run(max(round(seconds / self.loop.control_period), 1))
        self._qpos0[:] = self.loop.plant.data.qpos
        x = self.get()
        return float(np.abs(self.step(x) - x).max())

    def step(self, x: np.ndarray) -> np.ndarray:
        snapshot = np.empty(mujoco.mj_stateSize(self.loop.plant.model, self._full))
        mujoco.mj_getState(self.loop.plant.model, self.loop.plant.data, snapshot, self._full)
        registers = self.loop.state.copy()
        self.set(x)
        self.loop.run(1)
        out = self.get()
        mujoco.mj_setState(self.loop.plant.model, self.loop.plant.data, snapshot, self._full)
        self.loop.state[:] = registers
        return out

    def jacobian(self) -> tuple[np.ndarray, np.ndarray]:
        x0 = self.get()
        scale = np.maximum(np.abs(x0), 1.0)
        jac = np.empty((self.size, self.size))
        for i in range(self.size):
            h = RELATIVE_STEP * scale[i]
            plus, minus = x0.copy(), x0.copy()
            plus[i] += h
            minus[i] -= h
            jac[:, i] = (self.step(plus) - self.step(minus)) / (2.0 * h)
        saturation = self.loop.state[kernels.S.SATURATION_SUM : kernels.S.SATURATION_SUM + 6].copy()
        return jac, saturation


def _controller(trim: TrimPoint):
    from odquad_gym.control import ControllerConfig

    return ControllerConfig.default_with({"allocation": {"priority": trim.allocation_priority}})


def modes(jac: np.ndarray, dt: float, labels: list[str], nv: int) -> list[dict]:
    """Every eigenvalue (one of each conjugate pair) as a mode, largest modulus first."""
    values, vectors = np.linalg.eig(jac)
    out = []
    for index in np.argsort(-np.abs(values)):
        z = values[index]
        if z.imag < 0.0:  # its conjugate is listed
            continue
        s = np.log(z) / dt if z != 0 else complex(-np.inf, 0.0)
        weights = np.abs(vectors[:, index])
        # the vehicle's motion in the mode: its largest plant-velocity components
        motion = weights[nv : 2 * nv]
        out.append({
            "modulus": float(abs(z)),
            "frequency_hz": float(abs(s.imag) / (2 * np.pi)) if np.isfinite(s.real) else 0.0,
            "damping": float(-s.real / abs(s)) if np.isfinite(s.real) and abs(s) > 0 else 1.0,
            "carried_by": [labels[i] for i in np.argsort(-weights)[:4]],
            "motion": [COORDINATES[i] for i in np.argsort(-motion)[:2] if i < len(COORDINATES)],
        })
    return out


def least_damped(found: list[dict], count: int = TOP_MODES) -> list[dict]:
    """The oscillatory modes (above OSCILLATION_HZ) with the smallest damping ratios."""
    oscillatory = [m for m in found if m["frequency_hz"] > OSCILLATION_HZ]
    return sorted(oscillatory, key=lambda m: m["damping"])[:count]


def analyse(trim: TrimPoint, settle_s: float, controller_config=None) -> dict:
    system = LinearizedLoop(trim, controller_config=controller_config)
    drift = system.settle(settle_s)
    jac, saturation = system.jacobian()
    found = modes(jac, system.loop.control_period, system.labels(), system.nv)
    saturated = [name for name, hit in zip(("rotor 1", "rotor 2", "rotor 3", "rotor 4", "servo alpha", "servo beta"),
                                           saturation) if hit]
    return {
        **trim.__dict__,
        "trim_drift": drift,
        "at_trim": drift < SETTLE_TOLERANCE,
        "spectral_radius": found[0]["modulus"],
        "stable": found[0]["modulus"] < 1.0,
        "saturated": saturated,
        "thrusts_at_trim_N": system.loop.state[kernels.S.BASELINE : kernels.S.BASELINE + 4].tolist(),
        "slowest_modes": found[:3],
        "least_damped_modes": least_damped(found),
    }


def main(argv: list[str] | None = None) -> list[dict]:
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None, help="folder for linearization.json (optional)")
    parser.add_argument("--settle", type=float, default=4.0, help="s flown to the trim before linearizing")
    args = parser.parse_args(argv)
    if not 0.1 <= args.settle <= 60.0:
        parser.error(f"--settle: {args.settle} s is outside [0.1, 60]")
    results = [analyse(trim, args.settle) for trim in default_trims()]
    print(f"{'trim':<20} {'comp':<5} {'lag':<5} {'rho':>9}  least-damped oscillatory modes: Hz, damping ratio, carried by")
    for r in results:
        modes_text = "; ".join(
            f"{m['frequency_hz']:.2f} Hz z={m['damping']:.3f} ({'/'.join(m['motion'])}: {', '.join(m['carried_by'][:2])})"
            for m in r["least_damped_modes"][:2]
        )
        print(f"{r['name']:<20} {r['compensation']!s:<5} {r['motor_lag']!s:<5} {r['spectral_radius']:9.6f}  "
              + modes_text + ("" if r["at_trim"] else f"  [not at trim: drift {r['trim_drift']:.1e}]"))
    if args.out is not None:
        print(f"wrote {write_json(args.out / 'linearization.json', results, indent=1)}")
    return results


if __name__ == "__main__":
    main(sys.argv[1:])
