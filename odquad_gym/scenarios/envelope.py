"""The baseline's flight envelope: constant tilted hovers over a roll x pitch x yaw grid.

    python -m odquad_gym.scenarios.envelope --out docs/envelope [--seeds 10] [--workers 2]

Each cell is a constant set-point (roll, pitch, yaw) flown by the analytic controller
(zero residual) in ``ODQuad-Hover-v0`` with its default noise, wind, gusts, joint
friction and rotor lag, and the initial offsets at their configured maximum
(``initial_offset_sampling: extreme``: +-5 cm and +-3 deg per axis, random signs), for
``--seeds`` episode seeds. A cell succeeds on a seed when the episode is not terminated.
Writes ``metrics.json`` (per cell: successes, termination reasons, worst-case position,
attitude and joint errors) and ``success.png``, one heat map of the success rate per yaw.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import sys
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from odquad_gym import cli
from odquad_gym.scenarios.common import (
    add_controller_option,
    error_sizes,
    merged_overrides,
    positive_int,
    zero_residual_infos,
)

ENV_ID = "ODQuad-Hover-v0"
HOVER_POSITION = (0.0, 0.0, 1.2)  # m: mid-height of the hover task's box, far from the ground
DEFAULT_TILTS_DEG = tuple(range(-20, 21, 5))
DEFAULT_YAWS_DEG = (0.0, 45.0, 90.0, 135.0)  # the rotor layout repeats every 90 deg


def fly_cell(cell: tuple[float, float, float], seeds: list[int], overrides: dict) -> dict:
    """Zero-residual episodes of one set-point (degrees) on the given seeds."""
    import gymnasium as gym

    import odquad_gym  # noqa: F401 - registers the ids
    from odquad_gym.trajectories import Hover

    roll, pitch, yaw = cell
    trajectory = Hover(HOVER_POSITION, np.radians([roll, pitch, yaw]))
    env = gym.make(ENV_ID, trajectory=trajectory, initial_offset_sampling="extreme", **overrides)
    reasons, worst = [], np.zeros(3)  # position (m), attitude, joint (deg)
    for seed in seeds:
        for info in zero_residual_infos(env, seed):
            worst = np.maximum(worst, error_sizes(info))
        reasons.append(info["termination_reason"])
    env.close()
    worst_pos, worst_att, worst_joint = worst.tolist()
    return {
        "roll_deg": roll, "pitch_deg": pitch, "yaw_deg": yaw,
        "successes": reasons.count(""), "episodes": len(seeds),
        "failures": {reason: count for reason, count in Counter(reasons).items() if reason},
        "failed_seeds": [seed for seed, reason in zip(seeds, reasons) if reason],
        "worst_pos_error_mm": 1e3 * worst_pos,
        "worst_att_error_deg": worst_att,
        "worst_joint_error_deg": worst_joint,
    }


def fly_envelope(tilts_deg, yaws_deg, seeds: list[int], workers: int, overrides: dict | None = None) -> list[dict]:
    cells = [(float(r), float(p), float(y)) for y, r, p in itertools.product(yaws_deg, tilts_deg, tilts_deg)]
    overrides = overrides or {}
    workers = min(workers, os.cpu_count() or 1, len(cells))  # more processes than CPUs only compete
    if workers <= 1:
        return [fly_cell(cell, seeds, overrides) for cell in cells]
    with ProcessPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(fly_cell, cells, itertools.repeat(seeds), itertools.repeat(overrides)))


def summarize(cells: list[dict], inner_limit_deg: float) -> dict:
    inner = [c for c in cells if abs(c["roll_deg"]) <= inner_limit_deg and abs(c["pitch_deg"]) <= inner_limit_deg]
    outer = [c for c in cells if c not in inner]

    def share(group: list[dict]) -> dict:
        return {
            "cells": len(group),
            "cells_all_seeds_succeed": sum(c["successes"] == c["episodes"] for c in group),
            "episodes": sum(c["episodes"] for c in group),
            "successes": sum(c["successes"] for c in group),
        }

    return {f"within_{inner_limit_deg:g}_deg": share(inner), f"beyond_{inner_limit_deg:g}_deg": share(outer)}


def plot(cells: list[dict], tilts_deg, yaws_deg, path: Path) -> None:
    """Two rows of heat maps over roll x pitch, one column per yaw: the success rate and
    the worst attitude error over the cell's seeds."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tilts = [float(t) for t in tilts_deg]
    extent = (tilts[0] - 2.5, tilts[-1] + 2.5, tilts[0] - 2.5, tilts[-1] + 2.5)
    rows = (
        ("success rate", lambda c: c["successes"] / c["episodes"], {"vmin": 0.0, "vmax": 1.0, "cmap": "RdYlGn"}),
        ("worst attitude error (deg)", lambda c: c["worst_att_error_deg"], {"vmin": 0.0, "cmap": "viridis"}),
    )
    fig, axes = plt.subplots(len(rows), len(yaws_deg), figsize=(3.4 * len(yaws_deg) + 1.2, 6.6), squeeze=False)
    for row, (label, value_of, style) in enumerate(rows):
        grids = []
        for yaw in yaws_deg:
            grid = np.full((len(tilts), len(tilts)), np.nan)
            for c in cells:
                if c["yaw_deg"] == float(yaw):
                    grid[tilts.index(c["pitch_deg"]), tilts.index(c["roll_deg"])] = value_of(c)
            grids.append(grid)
        if "vmax" not in style:
            style = {**style, "vmax": float(np.nanmax(grids))}
        for ax, yaw, grid in zip(axes[row], yaws_deg, grids):
            image = ax.imshow(grid, origin="lower", extent=extent, **style)
            if row == 0:
                ax.set_title(f"yaw {yaw:g} deg")
                for (i, j), value in np.ndenumerate(grid):
                    if value < 1.0:
                        ax.text(tilts[j], tilts[i], f"{value:.1f}", ha="center", va="center", fontsize=7)
            ax.set_xlabel("roll set-point (deg)")
            ax.set_xticks(tilts[::2])
            ax.set_yticks(tilts[::2])
        axes[row][0].set_ylabel("pitch set-point (deg)")
        fig.colorbar(image, ax=axes[row].tolist(), label=label, shrink=0.85)
    fig.suptitle("Analytic controller: tilted-hover envelope (initial offsets at their maximum)")
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)


def degrees_list(text: str) -> list[float]:
    try:
        values = [float(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated degrees, got {text[:40]!r}") from None
    if not values or not all(np.isfinite(values)) or any(abs(v) > 180.0 for v in values):
        raise argparse.ArgumentTypeError(f"expected finite degrees within +-180, got {text[:40]!r}")
    return values


def main(argv: list[str] | None = None) -> dict:
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=cli.output_dir, required=True, help="folder for metrics.json and success.png")
    parser.add_argument("--seeds", type=positive_int, default=10, help="episode seeds per cell (0 .. N-1)")
    parser.add_argument("--first-seed", type=int, default=0, help="first episode seed")
    parser.add_argument("--tilts", type=degrees_list, default=list(DEFAULT_TILTS_DEG),
                        help="roll and pitch set-points, comma-separated degrees")
    parser.add_argument("--yaws", type=degrees_list, default=list(DEFAULT_YAWS_DEG),
                        help="yaw set-points, comma-separated degrees")
    parser.add_argument("--inner-limit", type=float, default=15.0,
                        help="deg: the summary's inner region |roll|, |pitch| <= this")
    parser.add_argument("--workers", type=positive_int, default=os.cpu_count() or 1, help="worker processes (at most the CPU count)")
    add_controller_option(parser)
    args = parser.parse_args(argv)
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    controller = merged_overrides(args.controller)
    try:
        cells = fly_envelope(args.tilts, args.yaws, seeds, args.workers, {"controller": controller})
    except ValueError as error:  # e.g. a set-point beyond the gimbal's reach
        parser.exit(2, f"envelope: {error}\n")
    metrics = {
        "env_id": ENV_ID,
        "hover_position_m": list(HOVER_POSITION),
        "initial_offset_sampling": "extreme",
        "controller_overrides": controller,
        "seeds": seeds,
        "tilts_deg": args.tilts,
        "yaws_deg": args.yaws,
        "summary": summarize(cells, args.inner_limit),
        "cells": cells,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "metrics.json"
    path.with_suffix(".json.tmp").write_text(json.dumps(metrics, indent=1))
    path.with_suffix(".json.tmp").replace(path)
    plot(cells, args.tilts, args.yaws, args.out / "success.png")
    for name, part in metrics["summary"].items():
        print(f"{name}: {part['cells_all_seeds_succeed']}/{part['cells']} cells succeed on every seed, "
              f"{part['successes']}/{part['episodes']} episodes")
    print(f"wrote {path.resolve()} and {(args.out / 'success.png').resolve()}")
    return metrics


if __name__ == "__main__":
    main(sys.argv[1:])
