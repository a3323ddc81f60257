"""What the policy sees: named blocks of *measured* quantities, each divided by a scale.

Everything comes from ``loop.measurement`` (the sensor model's noisy q, qd), the
controller and the observer, never from ``plant.state()``: a policy trained here can
run on the vehicle's own estimates. Vectors that depend on the heading are expressed
in the platform frame with R0 of the *measured* attitude (``R0^T x``), so the blocks
do not change when the whole task is yawed.

The vector is float32, ``raw / scale`` block by block, then clipped to
``[-observation_clip, observation_clip]`` (default 10); non-finite values (only after
a numerical blow-up, which also ends the episode) are replaced by 0 / +-clip first.
``ObservationLayout.slices[name]`` gives each block's index range and
``ObservationLayout.split(obs)`` the blocks of a vector; :func:`default_layout` is the
layout of every ODQuad env (v0), tabulated in :class:`~odquad_gym.envs.odquad_env.ODQuadEnv`.
Each block's definition is its row of :data:`V0_BLOCKS`; the compiled step kernel
(:mod:`odquad_gym.envs.step_kernel`) computes them, the one definition of the observation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from odquad_gym.params import ODQuadParams


@dataclass(frozen=True)
class ObservationBlock:
    name: str
    size: int
    scale: float  # raw value = observation * scale (SI units of ``unit``)
    unit: str
    description: str


class ObservationLayout:
    """Blocks laid end to end; ``slices``, ``scales`` and a markdown ``table()``."""

    def __init__(self, blocks: list[ObservationBlock], clip: float = 10.0) -> None:
        self.blocks = tuple(blocks)
        self.clip = float(clip)
        self.slices: dict[str, slice] = {}
        start = 0
        for block in self.blocks:
            if block.name in self.slices:
                raise ValueError(f"observation block {block.name!r} appears twice")
            self.slices[block.name] = slice(start, start + block.size)
            start += block.size
        self.size = start
        self.scales = np.concatenate([np.full(b.size, b.scale, dtype=np.float64) for b in self.blocks])

    def pack(self, values: dict[str, np.ndarray]) -> np.ndarray:
        """Raw SI blocks -> normalized, clipped float32 vector; every block must be given."""
        missing = sorted(set(self.slices) - set(values))
        extra = sorted(set(values) - set(self.slices))
        if missing or extra:
            raise ValueError(f"observation blocks: missing {missing}, unknown {extra}")
        raw = np.empty(self.size)
        for name, window in self.slices.items():
            raw[window] = values[name]
        scaled = np.nan_to_num(raw / self.scales, nan=0.0, posinf=self.clip, neginf=-self.clip)
        return np.clip(scaled, -self.clip, self.clip).astype(np.float32)

    def split(self, observation: np.ndarray) -> dict[str, np.ndarray]:
        """The normalized blocks of ``observation`` by name (views)."""
        return {name: observation[window] for name, window in self.slices.items()}

    def table(self) -> str:
        rows = ["| index | name | size | scale | meaning |", "|---|---|---|---|---|"]
        for block in self.blocks:
            window = self.slices[block.name]
            rows.append(
                f"| {window.start}-{window.stop - 1} | {block.name} | {block.size} | "
                f"{block.scale:.4g} {block.unit}".rstrip() + f" | {block.description} |"
            )
        return "\n".join(rows)


# the v0 blocks in order: (name, size, scale, unit, meaning); JOINT_LIMIT stands for the
# vehicle's gimbal limit (the scale of the angle blocks), known once the parameters are
JOINT_LIMIT = "joint_limit"
V0_BLOCKS = (
    ("pos_error", 3, 0.2, "m", "R0^T (p_d - p): position error, platform frame"),
    ("vel_error", 3, 0.5, "m/s", "R0^T (v_d - v): velocity error, platform frame"),
    ("att_error", 3, 0.2, "rad", "wrap(phi_d - phi): roll/pitch/yaw error"),
    ("rate_error", 3, 1.0, "rad/s", "phid_d - phid: Euler-rate error"),
    ("roll_pitch", 2, 0.5, "rad", "measured roll, pitch (gravity direction)"),
    ("joint_angles", 2, JOINT_LIMIT, "rad", "measured gimbal angles alpha, beta"),
    ("joint_rates", 2, 2.0, "rad/s", "measured (filtered) gimbal rates"),
    ("joint_reference", 2, JOINT_LIMIT, "rad", "controller's filtered joint reference"),
    ("lookahead_pos", 3, 0.3, "m", "R0^T (p_d(t + lookahead) - p_d(t)), platform frame"),
    ("lookahead_att", 3, 0.2, "rad", "wrap(phi_d(t + lookahead) - phi_d(t))"),
    ("wrench_force", 3, 10.0, "N", "R0^T f_hat: observer's contact force, platform frame"),
    ("wrench_moment", 3, 1.0, "N m", "R0^T mu_hat: observer's contact moment, platform frame"),
    ("baseline_command", 6, 1.0, "", "baseline command mapped to [-1, 1] over the actuator range"),
    ("previous_action", 6, 1.0, "", "last (clipped) action, zeros after reset"),
)
V0_SIZE = sum(size for _, size, *_ in V0_BLOCKS)


def default_layout(params: ODQuadParams, clip: float = 10.0) -> ObservationLayout:
    """The v0 layout (44 values, :data:`V0_BLOCKS`)."""
    blocks = [ObservationBlock(name, size, params.joint_limit if scale == JOINT_LIMIT else scale, unit, meaning)
              for name, size, scale, unit, meaning in V0_BLOCKS]
    return ObservationLayout(blocks, clip)
