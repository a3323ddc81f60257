"""6-DoF platform references for the ODQuad: validation, building blocks and the paper's case studies.

A *trajectory* is any callable ``t -> (p_d, v_d, a_d, phi_d, phid_d, phidd_d)``:
desired position (m, world frame, z up), its first and second time derivatives, the
desired roll-pitch-yaw angles ``phi = (roll, pitch, yaw)`` (rad) and their first and
second time derivatives (Euler-angle rates, not body rates). Every element is a (3,)
array. ``evaluate`` turns the output of any such callable into a validated
``Reference``; ``validate_trajectory`` probes a callable once at env reset so that a
bad user trajectory fails there, not somewhere inside a rollout.

The building blocks (``Hover``, ``MinimumJerkWaypoints``, ``SumOfSines``, ``Sum``)
return analytic derivatives: the controllers feed forward ``a_d`` and ``phidd_d``, and
numerical differentiation would inject noise exactly there.

``free_motion_trajectory`` and ``grasp_transport_trajectory`` rebuild the two case
studies of Nigro, Pierri, Caccavale (2021), §7. Their speeds and accelerations are kept
moderate (see ``MAX_SPEED`` and friends) because the gimbal joints saturate at ±25 deg,
i.e. at roughly 2 m/s^2 of horizontal acceleration.
"""

from __future__ import annotations

from bisect import bisect_right
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any, Protocol, runtime_checkable

import numpy as np

from odquad_gym.config import as_array, as_float

# Names of the six outputs, in order; used in every error message so the user sees
# which element of *their* callable is wrong.
OUTPUT_NAMES = ("p_d", "v_d", "a_d", "phi_d", "phid_d", "phidd_d")

# Limits the case studies are designed to respect (norms of the 3-vectors).
MAX_SPEED = 0.6  # m/s
MAX_ACCELERATION = 1.0  # m/s^2
MAX_ATTITUDE_RATE = 0.5  # rad/s, norm of the Euler-angle rates
MAX_ATTITUDE_ACCELERATION = 1.0  # rad/s^2

# Peaks of the minimum-jerk profile s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 on [0, 1]:
# max s' = 15/8 (at tau = 1/2), max |s''| = 10 / sqrt(3) (at tau = 1/2 -+ sqrt(3)/6).
_PEAK_RATE = 15.0 / 8.0
_PEAK_ACCEL = 10.0 / np.sqrt(3.0)

ReferenceTuple = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


@runtime_checkable
class Trajectory(Protocol):
    """Any callable ``t -> (p_d, v_d, a_d, phi_d, phid_d, phidd_d)`` of (3,) arrays."""

    def __call__(self, t: float) -> Sequence[Any]: ...


def _time_text(t: float | None) -> str:
    return "" if t is None else f" at t={t:g}"


def _vector(label: str, value: Any) -> np.ndarray:
    """A read-only finite (3,) float copy of ``value``; ``label`` names it in errors."""
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{label}: expected 3 numbers, got {value!r}") from None
    if array.shape != (3,):
        raise ValueError(f"{label}: expected shape (3,), got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{label}: non-finite values {array.tolist()}")
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class Reference:
    """One validated sample of a 6-DoF reference; every field is a read-only (3,) array.

    Iterating yields the six arrays in the trajectory-output order, so
    ``p, v, a, phi, phid, phidd = evaluate(traj, t)`` works.
    """

    position: np.ndarray  # m, world frame
    velocity: np.ndarray  # m/s
    acceleration: np.ndarray  # m/s^2
    attitude: np.ndarray  # rad, (roll, pitch, yaw)
    attitude_rate: np.ndarray  # rad/s, Euler-angle rates
    attitude_acceleration: np.ndarray  # rad/s^2

    def __post_init__(self) -> None:
        for item in fields(self):
            object.__setattr__(self, item.name, _vector(f"Reference.{item.name}", getattr(self, item.name)))

    @classmethod
    def from_validated_rows(cls, rows: np.ndarray) -> Reference:
        """From a read-only (6, 3) array in the output order that the caller has already
        validated (finite, that shape): its rows become the fields without a copy."""
        reference = object.__new__(cls)
        for item, row in zip(fields(cls), rows):
            object.__setattr__(reference, item.name, row)
        return reference

    @classmethod
    def from_tuple(cls, tup: Sequence[Any]) -> Reference:
        """Build from a 6-sequence ``(p_d, v_d, a_d, phi_d, phid_d, phidd_d)``; ValueError names a bad element."""
        return _from_output(tup, None)

    def as_tuple(self) -> ReferenceTuple:
        return (
            self.position,
            self.velocity,
            self.acceleration,
            self.attitude,
            self.attitude_rate,
            self.attitude_acceleration,
        )

    def __iter__(self) -> Iterator[np.ndarray]:
        return iter(self.as_tuple())

    def __len__(self) -> int:
        return 6


def _from_output(output: Any, t: float | None) -> Reference:
    # the common case in one conversion and one finiteness check; anything else takes the
    # element-by-element path below, which names what is wrong
    if not isinstance(output, (str, bytes, Mapping)):
        try:
            stacked = np.array(output, dtype=float)
        except (TypeError, ValueError):
            stacked = None
        if stacked is not None and stacked.shape == (6, 3) and np.isfinite(stacked).all():
            stacked.setflags(write=False)
            return Reference.from_validated_rows(stacked)
    where = f"trajectory output{_time_text(t)}"
    # Strings and mappings have a length but are never a valid output; a dict would
    # otherwise be silently iterated over its keys.
    try:
        count = None if isinstance(output, (str, bytes, Mapping)) else len(output)
    except TypeError:  # no len(), or a 0-d array
        count = None
    if count is None:
        raise ValueError(f"{where}: expected a sequence of 6 arrays {OUTPUT_NAMES}, got {type(output).__name__}")
    if count != 6:
        raise ValueError(f"{where}: expected a sequence of 6 arrays {OUTPUT_NAMES}, got {count} elements")
    arrays = []
    for name, value in zip(OUTPUT_NAMES, output):
        arrays.append(_vector(f"trajectory output {name!r}{_time_text(t)}", value))
    return Reference(*arrays)


def evaluate(trajectory: Trajectory, t: float) -> Reference:
    """Call ``trajectory(t)`` and validate its output.

    Raises ValueError naming the offending element, e.g.
    ``trajectory output 'a_d' at t=1.5: expected shape (3,), got (2,)``.
    """
    t = as_float("t", t)
    return _from_output(trajectory(t), t)


def validate_trajectory(trajectory: Trajectory, duration: float, samples: int = 25) -> None:
    """Probe ``trajectory`` at ``samples`` times spread over [0, duration]; raise what ``evaluate`` would.

    Meant for env reset: a bad user callable fails before the first step. The probe
    times include both ends and irregularly spaced interior points so that a fault tied
    to a round time (e.g. a division by ``t - 5``) is still likely to be hit.
    """
    if not callable(trajectory):
        raise ValueError(f"trajectory: expected a callable t -> 6 arrays, got {trajectory!r}")
    duration = as_float("duration", duration, low=0.0)
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 2:
        raise ValueError(f"samples: expected an integer >= 2, got {samples!r}")
    uniform = np.linspace(0.0, duration, samples)
    # Golden-ratio offsets fill the gaps between the uniform points without repeating them.
    irregular = duration * ((np.arange(1, samples) * 0.6180339887498949) % 1.0)
    for t in np.concatenate([uniform, irregular]):
        evaluate(trajectory, float(t))


def sample(trajectory: Trajectory, times: Any) -> ReferenceTuple:
    """The six outputs at many times, each stacked to shape (len(times), 3).

    Uses the building block's vectorised ``sample`` method where there is one, else
    validates each call through ``evaluate``.
    """
    times = np.asarray(times, dtype=float).reshape(-1)
    method = getattr(trajectory, "sample", None)
    if callable(method):
        return method(times)
    stacked = np.array([evaluate(trajectory, float(t)).as_tuple() for t in times]).reshape(len(times), 6, 3)
    return tuple(stacked[:, i] for i in range(6))  # type: ignore[return-value]


def _single(samples: ReferenceTuple) -> ReferenceTuple:
    return tuple(array[0] for array in samples)  # type: ignore[return-value]


def _matrix(key: str, value: Any, columns: int, rows: int | None = None) -> np.ndarray:
    """A finite (rows, columns) float array; ``rows=None`` accepts any row count."""
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{key}: expected numbers of shape (n, {columns}), got {value!r}") from None
    expected = f"({'n' if rows is None else rows}, {columns})"
    if array.ndim != 2 or array.shape[1] != columns or (rows is not None and array.shape[0] != rows):
        raise ValueError(f"{key}: expected shape {expected}, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{key}: values must be finite, got {array.tolist()}")
    array.setflags(write=False)
    return array


# ----------------------------------------------------------------- building blocks
class Hover:
    """A constant pose: zero velocity, acceleration and attitude rates."""

    def __init__(self, position: Any, attitude: Any = (0.0, 0.0, 0.0)) -> None:
        self.position = _vector("position", position)
        self.attitude = _vector("attitude", attitude)

    def sample(self, times: Any) -> ReferenceTuple:
        n = np.asarray(times, dtype=float).reshape(-1).size
        zeros = np.zeros((n, 3))
        return (
            np.tile(self.position, (n, 1)),
            zeros.copy(),
            zeros.copy(),
            np.tile(self.attitude, (n, 1)),
            zeros.copy(),
            zeros.copy(),
        )

    def __call__(self, t: float) -> ReferenceTuple:
        return _single(self.sample([t]))

    def __repr__(self) -> str:
        return f"Hover(position={self.position.tolist()}, attitude={self.attitude.tolist()})"


def _minimum_jerk_profile(tau, step):
    """s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 and its first two time derivatives over a
    segment of ``step`` s; floats or arrays alike."""
    s = tau**3 * (10.0 + tau * (-15.0 + 6.0 * tau))
    ds = 30.0 * tau**2 * (1.0 - tau) ** 2 / step
    dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / step**2
    return s, ds, dds


class MinimumJerkWaypoints:
    """Piecewise quintic minimum-jerk motion through 6-DoF waypoints.

    Between waypoints i and i+1 every coordinate q (x, y, z, roll, pitch, yaw) follows
    ``q_i + (q_{i+1} - q_i) s(tau)``, ``s = 10 tau^3 - 15 tau^4 + 6 tau^5``,
    ``tau = (t - t_i) / (t_{i+1} - t_i)``: velocity and acceleration are zero at every
    waypoint, so the pieces join with continuous position, velocity and acceleration
    and each segment is a straight line in the 6-D pose space. Before ``times[0]`` the
    first waypoint is held, after ``times[-1]`` the last one. Two equal consecutive
    waypoints give a hold. Angles are interpolated as plain numbers (no yaw wrapping):
    a yaw from 170 to -170 deg turns through 340 deg, as written.
    """

    def __init__(self, times: Any, positions: Any, attitudes: Any = None) -> None:
        try:
            times_array = np.array(times, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"times: expected a sequence of numbers, got {times!r}") from None
        if times_array.ndim != 1 or times_array.size < 2:
            raise ValueError(f"times: expected at least 2 waypoint times of shape (n,), got shape {times_array.shape}")
        if not np.all(np.isfinite(times_array)):
            raise ValueError(f"times: values must be finite, got {times_array.tolist()}")
        steps = np.diff(times_array)
        if np.any(steps <= 0):
            i = int(np.argmax(steps <= 0))
            raise ValueError(
                f"times: must be strictly increasing, got times[{i}]={times_array[i]!r} "
                f"then times[{i + 1}]={times_array[i + 1]!r}"
            )
        n = times_array.size
        times_array.setflags(write=False)
        self.times = times_array
        self.positions = _matrix("positions", positions, 3, n)
        self.attitudes = (
            _matrix("attitudes", np.zeros((n, 3)), 3, n) if attitudes is None else _matrix("attitudes", attitudes, 3, n)
        )
        self._poses = np.hstack([self.positions, self.attitudes])  # (n, 6)
        self._deltas = np.diff(self._poses, axis=0)  # (n-1, 6)
        self._steps = steps
        self._time_list = times_array.tolist()
        self._step_list = steps.tolist()

    @property
    def duration(self) -> float:
        """Time (s, from t = 0) of the last waypoint; the reference is constant afterwards."""
        return float(self.times[-1])

    def segment(self, index: int) -> tuple[float, float]:
        """Segment ``index`` (from waypoint ``index`` to the next): its straight-line distance, m, and
        its duration, s (what its minimum-jerk peak speed and acceleration scale with)."""
        return float(np.linalg.norm(self._deltas[index, :3])), float(self._steps[index])

    def sample(self, times: Any) -> ReferenceTuple:
        t = np.asarray(times, dtype=float).reshape(-1)
        # side="right" puts a time equal to a waypoint in the segment that starts
        # there; both neighbours agree at the joint, so the choice only matters for speed.
        index = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, len(self.times) - 2)
        step = self._steps[index]
        tau = np.clip((t - self.times[index]) / step, 0.0, 1.0)  # clipping gives the holds at both ends
        s, ds, dds = _minimum_jerk_profile(tau, step)
        delta = self._deltas[index]
        q = self._poses[index] + s[:, None] * delta
        qd = ds[:, None] * delta
        qdd = dds[:, None] * delta
        return (q[:, :3], qd[:, :3], qdd[:, :3], q[:, 3:], qd[:, 3:], qdd[:, 3:])

    def __call__(self, t: float) -> ReferenceTuple:
        # sample() for one time, on Python floats: an env evaluates this several times a step
        t = float(t)
        index = min(max(bisect_right(self._time_list, t) - 1, 0), len(self._time_list) - 2)
        step = self._step_list[index]
        tau = min(max((t - self._time_list[index]) / step, 0.0), 1.0)
        s, ds, dds = _minimum_jerk_profile(tau, step)
        delta = self._deltas[index]
        q = self._poses[index] + s * delta
        qd = ds * delta
        qdd = dds * delta
        return (q[:3], qd[:3], qdd[:3], q[3:], qd[3:], qdd[3:])

    # Exact peaks, from the segment's straight-line shape: |v|max = 15/8 |dq| / T and
    # |a|max = 10/sqrt(3) |dq| / T^2. Used to check limits without sampling.
    @property
    def peak_speed(self) -> float:
        return float(np.max(_PEAK_RATE * np.linalg.norm(self._deltas[:, :3], axis=1) / self._steps))

    @property
    def peak_acceleration(self) -> float:
        return float(np.max(_PEAK_ACCEL * np.linalg.norm(self._deltas[:, :3], axis=1) / self._steps**2))

    @property
    def peak_attitude_rate(self) -> float:
        return float(np.max(_PEAK_RATE * np.linalg.norm(self._deltas[:, 3:], axis=1) / self._steps))

    @property
    def peak_attitude_acceleration(self) -> float:
        return float(np.max(_PEAK_ACCEL * np.linalg.norm(self._deltas[:, 3:], axis=1) / self._steps**2))

    def __repr__(self) -> str:
        return f"{type(self).__name__}(n={len(self.times)}, t=[{self.times[0]:g}, {self.times[-1]:g}])"


class SumOfSines:
    """Offsets plus k sinusoids on the 6 coordinates (x, y, z, roll, pitch, yaw).

    ``q(t) = offset + sum_j amplitudes[j] * sin(2 pi frequencies_hz[j] t + phases[j])``,
    with ``amplitudes`` and ``phases`` of shape (k, 6) (m for the first three columns,
    rad for the last three). Smooth everywhere; the velocity is not zero at t = 0
    unless the phases make it so.
    """

    def __init__(
        self,
        offset_position: Any,
        offset_attitude: Any,
        amplitudes: Any,
        frequencies_hz: Any,
        phases: Any = None,
    ) -> None:
        self.offset_position = _vector("offset_position", offset_position)
        self.offset_attitude = _vector("offset_attitude", offset_attitude)
        self.amplitudes = _matrix("amplitudes", amplitudes, 6)
        k = self.amplitudes.shape[0]
        if k == 0:
            raise ValueError("amplitudes: expected at least one row (use Hover for a constant reference)")
        try:
            freqs = np.array(frequencies_hz, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"frequencies_hz: expected {k} numbers, got {frequencies_hz!r}") from None
        if freqs.shape != (k,):
            raise ValueError(f"frequencies_hz: expected shape ({k},), got shape {freqs.shape}")
        if not np.all(np.isfinite(freqs)) or np.any(freqs < 0):
            raise ValueError(f"frequencies_hz: values must be finite and >= 0, got {freqs.tolist()}")
        freqs.setflags(write=False)
        self.frequencies_hz = freqs
        self.phases = _matrix("phases", np.zeros((k, 6)) if phases is None else phases, 6, k)
        self._omega = 2.0 * np.pi * freqs

    def sample(self, times: Any) -> ReferenceTuple:
        t = np.asarray(times, dtype=float).reshape(-1)
        angle = self._omega[None, :, None] * t[:, None, None] + self.phases[None]  # (m, k, 6)
        w = self._omega[None, :, None]
        offset = np.concatenate([self.offset_position, self.offset_attitude])
        q = offset + np.sum(self.amplitudes * np.sin(angle), axis=1)
        qd = np.sum(self.amplitudes * w * np.cos(angle), axis=1)
        qdd = -np.sum(self.amplitudes * w**2 * np.sin(angle), axis=1)
        return (q[:, :3], qd[:, :3], qdd[:, :3], q[:, 3:], qd[:, 3:], qdd[:, 3:])

    def __call__(self, t: float) -> ReferenceTuple:
        return _single(self.sample([t]))


class Sum:
    """Element-wise sum of trajectories, e.g. a waypoint path plus a small sinusoidal dither.

    Differentiation is linear, so the sum of analytic derivatives stays analytic.
    """

    def __init__(self, *trajectories: Trajectory) -> None:
        if not trajectories:
            raise ValueError("trajectories: expected at least one trajectory to sum")
        for i, trajectory in enumerate(trajectories):
            if not callable(trajectory):
                raise ValueError(f"trajectories[{i}]: expected a callable t -> 6 arrays, got {trajectory!r}")
        self.trajectories = tuple(trajectories)

    def sample(self, times: Any) -> ReferenceTuple:
        parts = [sample(trajectory, times) for trajectory in self.trajectories]
        return tuple(np.sum([part[i] for part in parts], axis=0) for i in range(6))  # type: ignore[return-value]

    def __call__(self, t: float) -> ReferenceTuple:
        return _single(self.sample([t]))


# ----------------------------------------------------------------- case studies
def free_motion_trajectory(start: Any = (0.0, 0.0, 1.0)) -> MinimumJerkWaypoints:
    """Case study 1 (paper §7): 40 s of free flight commanding position and orientation independently.

    Starting at rest and level at ``start`` for 2 s, the platform moves about 1 m along
    x, y and z (relative to ``start``: x and y in [0, 1] m, z in [0, 1] m above it) with
    roll and pitch up to ±10 deg and yaw up to ±30 deg. The segments are chosen to make
    the decoupling visible: a pure translation at level attitude, a pure rotation in
    place, combined moves, and a translation at a constant *tilted* attitude, which
    an underactuated quadrotor cannot fly. It ends at rest, level, back at ``start``.
    Peaks: |v| 0.42 m/s, |a| 0.26 m/s^2, |phid| 0.43 rad/s, |phidd| 0.27 rad/s^2.
    """
    start = as_array("start", start, (3,))
    deg = np.radians
    # (time s, position offset from start m, roll/pitch/yaw deg)
    table = [
        (0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
        (2.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),  # rest
        (7.0, (1.0, 0.0, 0.0), (0.0, 0.0, 0.0)),  # translate along x, level
        (11.0, (1.0, 0.0, 0.0), (10.0, -10.0, 30.0)),  # rotate in place
        (16.0, (1.0, 1.0, 0.0), (-10.0, 10.0, -30.0)),  # translate along y while rotating the other way
        (21.0, (1.0, 1.0, 1.0), (0.0, 0.0, 0.0)),  # climb 1 m, back to level
        (26.0, (0.0, 1.0, 0.5), (5.0, 8.0, 20.0)),  # x back and down, tilting
        (31.0, (0.0, 0.0, 0.5), (5.0, 8.0, 20.0)),  # translate along y at a constant tilted attitude
        (36.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),  # back to start, level
        (40.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),  # rest until the end
    ]
    times = [row[0] for row in table]
    positions = [start + np.asarray(row[1]) for row in table]
    attitudes = [deg(row[2]) for row in table]
    return MinimumJerkWaypoints(times, positions, attitudes)


class GraspTransportTrajectory(MinimumJerkWaypoints):
    """The grasp-and-transport waypoint path, with the timeline of its phases as attributes.

    ``grasp_time``: the gripper touches the object (platform at ``grasp_position``, still).
    ``lift_time``: the lift starts (``grasp_time + hold``).
    ``transport_window``: (t0, t1) of the transport phase, carrying the object.
    ``loaded_hover_window``: (t0, t1) of the still hover with the object lifted clear,
    before the transport (where the observer's steady estimate is measured).
    """

    def __init__(
        self,
        times: Any,
        positions: Any,
        attitudes: Any,
        grasp_position: np.ndarray,
        grasp_time: float,
        lift_time: float,
        transport_window: tuple[float, float],
        loaded_hover_window: tuple[float, float],
    ) -> None:
        super().__init__(times, positions, attitudes)
        self.loaded_hover_window = (float(loaded_hover_window[0]), float(loaded_hover_window[1]))
        self.grasp_position = _vector("grasp_position", grasp_position)
        self.grasp_time = float(grasp_time)
        self.lift_time = float(lift_time)
        self.transport_window = (float(transport_window[0]), float(transport_window[1]))


def grasp_transport_trajectory(
    grasp_position: Any,
    start: Any = (0.0, 0.0, 1.0),
    grasp_time: float = 10.0,
    hold: float = 2.0,
    loaded_hover: float = 3.0,
) -> GraspTransportTrajectory:
    """Case study 2 (paper §7): descend, grasp, lift 0.6 m, transport with attitude changes, return.

    ``grasp_position`` is where the platform origin O must be when the gripper touches
    the object (the caller accounts for the gripper offset). Timeline (defaults give 40 s):

    * 0-3 s: hover level at ``start``;
    * 3 s to ``grasp_time - 1``: descend to ``grasp_position``;
    * ``grasp_time - 1`` to ``lift_time = grasp_time + hold``: hold still there (the
      extra second before ``grasp_time`` lets the descent transient settle);
    * 3 s: lift 0.6 m straight up, level;
    * ``loaded_hover`` s: hover still with the object clear of the table
      (``loaded_hover_window``);
    * ``transport_window`` (14 s): about 1 m along x and 0.5 m along y at the lifted
      height, roll/pitch up to ±8 deg and yaw up to ±30 deg, ending level;
    * 7 s: return above the start point, to ``(start_x, start_y, max(start_z, lift height))``
      so that the payload is not pushed back down, and hold level for the last 4 s.

    Raises ValueError if the descent or the return would exceed ``MAX_SPEED`` or
    ``MAX_ACCELERATION`` (grasp_position too far from start for the time given).
    """
    start = as_array("start", start, (3,))
    grasp = as_array("grasp_position", grasp_position, (3,))
    # The descent runs from 3 s to grasp_time - 1, so it needs grasp_time > 4 s.
    grasp_time = as_float("grasp_time", grasp_time, low=4.0, low_open=True)
    hold = as_float("hold", hold, low=0.0)
    loaded_hover = as_float("loaded_hover", loaded_hover, low=0.0)
    deg = np.radians
    level = np.zeros(3)
    lift_time = grasp_time + hold
    lifted = grasp + np.array([0.0, 0.0, 0.6])
    lifted_time = lift_time + 3.0
    t0 = lifted_time + loaded_hover
    t1 = t0 + 14.0
    home = np.array([start[0], start[1], max(start[2], lifted[2])])
    table = [
        (0.0, start, level),
        (3.0, start, level),  # hover
        (grasp_time - 1.0, grasp, level),  # descend
        (lift_time, grasp, level),  # hold still through the grasp
        (lifted_time, lifted, level),  # lift
        (t0, lifted, level),  # hover with the object clear of the table
        (t0 + 5.0, lifted + [0.5, 0.5, 0.0], deg([8.0, -8.0, 30.0])),  # transport ...
        (t0 + 10.0, lifted + [1.0, 0.5, 0.0], deg([-8.0, 8.0, -30.0])),
        (t1, lifted + [1.0, 0.0, 0.0], level),  # ... ending level
        (t1 + 7.0, home, level),  # return above the start point
        (t1 + 11.0, home, level),  # hold until the end
    ]
    trajectory = GraspTransportTrajectory(
        [row[0] for row in table],
        [row[1] for row in table],
        [row[2] for row in table],
        grasp_position=grasp,
        grasp_time=grasp_time,
        lift_time=lift_time,
        transport_window=(t0, t1),
        loaded_hover_window=(lifted_time, t0),
    )
    # Only the descent and the return depend on the caller's points; the rest is fixed
    # and within limits by construction.
    for name, i in (("descent", 1), ("return", 8)):
        distance, step = trajectory.segment(i)
        speed, accel = _PEAK_RATE * distance / step, _PEAK_ACCEL * distance / step**2
        if speed > MAX_SPEED or accel > MAX_ACCELERATION:
            raise ValueError(
                f"grasp_position: {grasp.tolist()} is {distance:.3f} m from the {name}'s other end; "
                f"the {step:g} s {name} would peak at {speed:.3f} m/s, {accel:.3f} m/s^2 "
                f"(limits {MAX_SPEED} m/s, {MAX_ACCELERATION} m/s^2)"
            )
    return trajectory
