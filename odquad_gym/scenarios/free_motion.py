"""Case study 1 of the paper (§7): free motion along a 6-DoF trajectory.

    python -m odquad_gym.scenarios.free_motion --out DIR [--seeds 10] [--seed 0] [--duration S]

Once per noise seed; writes DIR/metrics.json (per seed, and the median and max over
seeds per axis) and, for the first seed, figures laid out like the paper's Figures 3-5.
"""

from __future__ import annotations

import sys

from odquad_gym.fast.closed_loop import build_loop
from odquad_gym.plant import SceneGeometry
from odquad_gym.scenarios.common import (
    base_parser,
    case_study_metrics,
    fly_seeds,
    parse_case_study,
    plot_joints,
    plot_reference,
    plot_tracking_errors,
    print_summary,
    sensor_noise,
    tracking_metrics,
    write_metrics,
)
from odquad_gym.trajectories import free_motion_trajectory

# magnitudes the paper reports for its own vehicle and path (not targets for this one)
PAPER = {"max_pos_err_mm": [5.0, 5.0, 15.0], "max_att_err_deg": [5.0, 5.0, 5.0], "max_joint_err_deg": [5.0, 5.0]}


def main(argv: list[str] | None = None) -> dict:
    trajectory = free_motion_trajectory()
    args, controller = parse_case_study(base_parser(__doc__.splitlines()[0], trajectory.duration), argv)

    def build(seed: int):
        return build_loop(
            trajectory, seed, compensation=not args.no_compensation, scene=SceneGeometry(with_object=False),
            fast=not args.reference_loop, controller_config=controller, noise=sensor_noise(args),
        )

    def plot_first(log, seed: int) -> None:
        plot_reference(log, args.out / "fig3_desired_trajectory.png", "Free motion: desired platform trajectory (Fig. 3)")
        plot_tracking_errors(log, args.out / "fig4_tracking_errors.png", f"Free motion: position and orientation errors, seed {seed} (Fig. 4)")
        plot_joints(log, args.out / "fig5_joint_errors.png", f"Free motion: joint errors and servo torques, seed {seed} (Fig. 5)")

    per_seed, wall = fly_seeds(args, build, lambda loop, log: tracking_metrics(log), plot_first)
    metrics = case_study_metrics("free_motion", args, per_seed, wall, paper_reported=PAPER)
    write_metrics(args.out, metrics)
    print_summary(metrics)
    return metrics


if __name__ == "__main__":
    main(sys.argv[1:])
