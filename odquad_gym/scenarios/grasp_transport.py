"""Case study 2 of the paper (§7): grasp an unknown object and carry it.

    python -m odquad_gym.scenarios.grasp_transport --out DIR [--seeds 10] [--seed 0] [--duration S] [--no-compensation]

The vehicle hovers, descends until its gripper touches the object on the table, welds
it (the grasp), lifts it clear, hovers still with it, carries it along a position and
orientation path and brings it back, once per noise seed. Writes DIR/metrics.json (per
seed, and the median and max over seeds per axis) and, for the first seed, figures laid
out like the paper's Figures 7-9.

Timing note: in the paper the load acts from the grasp on. Here the object rests on
the table until the vehicle lifts it, so the weight is taken at the start of the lift;
``z_err_recovery_s`` is counted from then (the settle time into a band of 3 x the RMS z
error of the free hover before the descent, None if it never settles), and ``est_force_z_N`` / ``true_force_z_N``
are means over the 2 s that end the still, loaded hover before the transport.
"""

from __future__ import annotations

import sys

import numpy as np

from odquad_gym.control import ControllerConfig
from odquad_gym.fast.closed_loop import build_loop
from odquad_gym.params import ODQuadParams
from odquad_gym.plant import GraspRule, SceneGeometry, grasp_position
from odquad_gym.scenarios.common import (
    SETTLE_TIME,
    base_parser,
    case_study_metrics,
    fly_seeds,
    parse_case_study,
    plot_joints,
    plot_reference,
    plot_tracking_errors,
    plot_wrench,
    print_summary,
    sensor_noise,
    tracking_metrics,
    write_metrics,
)
from odquad_gym.sensors import SensorNoise
from odquad_gym.trajectories import grasp_transport_trajectory

# magnitudes the paper reports for its own vehicle and path (not targets for this one)
PAPER = {
    "max_pos_err_mm": [5.0, 5.0, 15.0],
    "est_force_z_within_pct_of_weight": 5.0,
    "z_err_recovery_s": 3.0,
    "max_att_err_deg_transport": 6.0,
}
ESTIMATE_WINDOW = 2.0  # s
NOISE_WINDOW = (1.0, 3.0)  # s: the free, level hover before the descent sets the noise level
Z_RECOVERY_SIGMAS = 3.0  # band of the z recovery, in RMS z errors of that hover
Z_RECOVERY_WINDOW = 8.0  # s after the lift in which the z error must come back


def build_case_study_loop(seed: int, compensation: bool = True, fast: bool = True, scene: SceneGeometry | None = None,
                          controller: ControllerConfig | None = None, noise: SensorNoise | None = None):
    """The case study's loop: default scene, its grasp path, the weld allowed from 0.5 s
    before the planned grasp; ``loop.trajectory`` is the path."""
    scene = scene if scene is not None else SceneGeometry()
    trajectory = grasp_transport_trajectory(grasp_position(scene, ODQuadParams.default()))
    return build_loop(
        trajectory, seed, compensation=compensation, scene=scene,
        grasp_rule=GraspRule(earliest=trajectory.grasp_time - 0.5), fast=fast, controller_config=controller,
        noise=noise,
    )


def case_metrics(loop, log, params: ODQuadParams, scene: SceneGeometry) -> dict:
    """One run's metrics (see the module docstring)."""
    trajectory = loop.trajectory
    data = log.arrays()
    t = data["time"]
    error = data["q_ref"] - data["q"]
    metrics = tracking_metrics(log, SETTLE_TIME)
    metrics["grasp_time_s"] = loop.grasp_time
    hover_end = trajectory.loaded_hover_window[1]
    window = (t >= hover_end - ESTIMATE_WINDOW) & (t < hover_end)
    if loop.grasp_time is not None and window.any():
        metrics["est_force_z_N"] = float(data["wrench_est"][window, 2].mean())
        metrics["true_force_z_N"] = float(data["wrench_true"][window, 2].mean())
        weight = scene.object_mass * params.gravity
        metrics["est_force_z_err_pct_of_weight"] = 100 * abs(abs(metrics["est_force_z_N"]) - weight) / weight
        metrics["steady_z_err_mm_loaded_hover"] = float(1e3 * error[window, 2].mean())
        metrics.update(z_recovery(t, error[:, 2], trajectory.lift_time))
    transport = (t >= trajectory.transport_window[0]) & (t <= trajectory.transport_window[1])
    if transport.any():
        metrics["max_att_err_deg_transport"] = np.degrees(np.abs(error[transport, 3:6]).max(axis=0)).tolist()
    return metrics


def z_recovery(t: np.ndarray, z_error: np.ndarray, lift_time: float) -> dict:
    """Settle time of the z error after the lift into a band of Z_RECOVERY_SIGMAS times the
    RMS z error of the free hover before the descent (the noise level of this run).

    ``z_err_recovery_s`` is the last time within Z_RECOVERY_WINDOW after the lift that
    |e_z| was outside the band, counted from the lift; None when it is still outside at
    the window's end (not recovered), which fails the paper's 3 s."""
    hover = (t >= NOISE_WINDOW[0]) & (t < NOISE_WINDOW[1])
    band = Z_RECOVERY_SIGMAS * float(np.sqrt(np.mean(z_error[hover] ** 2)))
    after = (t >= lift_time) & (t <= lift_time + Z_RECOVERY_WINDOW)
    outside = np.flatnonzero(np.abs(z_error[after]) > band)
    recovered = not outside.size or outside[-1] < after.sum() - 1
    settle = float(t[after][outside[-1]] - lift_time) if outside.size else 0.0
    return {
        "z_recovery_band_mm": 1e3 * band,
        "z_err_recovery_s": settle if recovered else None,
        "max_z_err_mm_after_lift": float(1e3 * np.abs(z_error[after]).max()),
    }


def main(argv: list[str] | None = None) -> dict:
    scene = SceneGeometry()
    params = ODQuadParams.default()
    trajectory = grasp_transport_trajectory(grasp_position(scene, params))
    args, controller = parse_case_study(base_parser(__doc__.splitlines()[0], trajectory.duration), argv)

    def build(seed: int):
        return build_case_study_loop(seed, not args.no_compensation, not args.reference_loop, scene, controller,
                                     sensor_noise(args))

    def plot_first(log, seed: int) -> None:
        plot_reference(log, args.out / "grasp_desired_trajectory.png", "Grasp and transport: desired trajectory")
        plot_tracking_errors(log, args.out / "fig7_tracking_errors.png", f"Grasp and transport: position and orientation errors, seed {seed} (Fig. 7)")
        plot_joints(log, args.out / "fig8_joint_errors_torques.png", f"Grasp and transport: joint errors and torques, seed {seed} (Fig. 8)")
        plot_wrench(log, args.out / "fig9_wrench.png", f"Grasp and transport: estimated vs true contact wrench, seed {seed} (Fig. 9)")

    per_seed, wall = fly_seeds(args, build, lambda loop, log: case_metrics(loop, log, params, scene), plot_first)
    metrics = case_study_metrics(
        "grasp_transport", args, per_seed, wall,
        load_mass_kg=scene.object_mass,
        lift_time_s=trajectory.lift_time,
        z_recovery_rule=f"|e_z| within {Z_RECOVERY_SIGMAS:g} x the RMS z error of the free hover "
                        f"{NOISE_WINDOW[0]:g}-{NOISE_WINDOW[1]:g} s, from the lift on",
        paper_reported=PAPER,
    )
    write_metrics(args.out, metrics)
    print_summary(metrics)
    return metrics


if __name__ == "__main__":
    main(sys.argv[1:])
