"""Shared machinery of the paper's case studies (§7): build, run, log, measure, plot."""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from odquad_gym import cli
from odquad_gym.closed_loop import ClosedLoop
from odquad_gym.control import ControllerConfig
from odquad_gym.control.config import merge_settings
from odquad_gym.outputs import save_figure, write_json
from odquad_gym.rotations import wrap_angle
from odquad_gym.sensors import SensorNoise

SETTLE_TIME = 3.0  # s: metrics ignore the first seconds, the initial transient
MAX_OVERRIDE_LENGTH = 200  # characters of one --controller KEY=VALUE
MAX_DURATION_S = 3600.0  # s, longest case-study run


@dataclass
class RunLog:
    """Per-control-step arrays of one run (SI units, true values unless named *_meas)."""

    time: list = field(default_factory=list)
    q: list = field(default_factory=list)
    q_ref: list = field(default_factory=list)  # [p_d, phi_d, delta_d(filtered)]
    joint_ref_raw: list = field(default_factory=list)
    thrusts: list = field(default_factory=list)
    joint_torques: list = field(default_factory=list)
    wrench_true: list = field(default_factory=list)
    wrench_est: list = field(default_factory=list)

    def arrays(self) -> dict[str, np.ndarray]:
        return {name: np.asarray(value) for name, value in self.__dict__.items()}


def run(loop: ClosedLoop, duration: float) -> tuple[RunLog, float]:
    """Run the closed loop for ``duration`` s; returns the log and the wall time (s)."""
    loop.reset()
    log = RunLog()
    steps = round(duration / loop.control_period)
    start = time.perf_counter()
    for _ in range(steps):
        record = loop.step()
        q, _ = loop.plant.state()
        ref = record.reference
        log.time.append(loop.time)
        log.q.append(q)
        log.q_ref.append(np.concatenate([ref.position, ref.attitude, loop.joint_reference]))
        log.joint_ref_raw.append(loop.joint_reference_raw.copy())
        log.thrusts.append(record.applied[0:4])
        log.joint_torques.append(record.applied[4:6])
        log.wrench_true.append(loop.plant.contact_wrench())
        log.wrench_est.append(loop.wrench_estimate.copy())
    return log, time.perf_counter() - start


def tracking_metrics(log: RunLog, settle: float = SETTLE_TIME) -> dict[str, list[float]]:
    data = log.arrays()
    keep = data["time"] >= settle
    error = data["q_ref"][keep] - data["q"][keep]
    error[:, 3:6] = wrap_angle(error[:, 3:6])
    return {
        "max_pos_err_mm": (1e3 * np.abs(error[:, 0:3]).max(axis=0)).tolist(),
        "rms_pos_err_mm": (1e3 * np.sqrt((error[:, 0:3] ** 2).mean(axis=0))).tolist(),
        "max_att_err_deg": np.degrees(np.abs(error[:, 3:6]).max(axis=0)).tolist(),
        "max_joint_err_deg": np.degrees(np.abs(error[:, 6:8]).max(axis=0)).tolist(),
    }


def aggregate(per_seed: list[dict]) -> dict:
    """Median and max over seeds of every numeric metric (per axis for lists); a metric
    that is None on some seed (e.g. never settled) counts those seeds instead."""
    summary: dict = {"median": {}, "max": {}, "undefined_on_seeds": {}}
    for key in per_seed[0]:
        values = [run[key] for run in per_seed]
        if any(value is None for value in values):
            summary["undefined_on_seeds"][key] = sum(value is None for value in values)
            values = [value for value in values if value is not None]
        if not values or isinstance(values[0], (bool, str)) or not isinstance(values[0], (int, float, list)):
            continue
        array = np.asarray(values, dtype=float)
        summary["median"][key] = np.median(array, axis=0).tolist()
        summary["max"][key] = np.max(array, axis=0).tolist()
    return summary


def seed_list(first: int, count: int) -> list[int]:
    return list(range(first, first + count))


def print_summary(metrics: dict) -> None:
    """Median and max over the seeds, one metric a line."""
    print(f"{metrics['scenario']}: {len(metrics['seeds'])} seeds, median / max per axis")
    for key, median in metrics["median"].items():
        peak = metrics["max"][key]
        as_text = (lambda v: ", ".join(f"{x:7.3f}" for x in v)) if isinstance(median, list) else (lambda v: f"{v:7.3f}")
        print(f"{key:>32}: {as_text(median)}  /  {as_text(peak)}")
    for key, count in metrics["undefined_on_seeds"].items():
        print(f"{key:>32}: None on {count} seed(s) (not reached, or never settled)")


def zero_residual_infos(env, seed: int):
    """Each step's ``info`` of one episode of the analytic controller (zero residual), reset
    with ``seed``. The last info's ``termination_reason`` is "" when the episode ran to its end."""
    zero = np.zeros(env.action_space.shape, dtype=env.action_space.dtype)
    env.reset(seed=seed)
    while True:
        _, _, terminated, truncated, info = env.step(zero)
        yield info
        if terminated or truncated:
            return


def error_sizes(info: dict) -> tuple[float, float, float]:
    """A step's true errors: |p_d - p| (m), the largest attitude error (deg), the largest joint error (deg)."""
    return (
        float(np.linalg.norm(info["pos_error"])),
        float(np.degrees(np.abs(info["att_error"]).max())),
        float(np.degrees(np.abs(info["joint_error"]).max())),
    )


def write_metrics(out: Path, metrics: dict) -> Path:
    return write_json(out / "metrics.json", metrics)


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text[:40]!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


parse_controller_override = cli.key_value("--controller", MAX_OVERRIDE_LENGTH)


def controller_override(text: str) -> dict:
    """``a.b=value`` -> {"a": {"b": value}}, the value read as a YAML scalar."""
    key, value = parse_controller_override(text)
    for part in reversed(key.split(".")):
        value = {part: value}
    return value


def add_controller_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--controller", type=controller_override, action="append", default=[], metavar="KEY=VALUE",
        help="override a key of configs/controller/paper.yaml, dotted for nested keys, e.g. "
             "observer.gain_scale=1.0 or allocation.priority=false (repeatable)",
    )


def merged_overrides(overrides: list[dict]) -> dict:
    """The ``--controller`` overrides as one nested mapping (later ones win)."""
    merged: dict = {}
    for override in overrides:
        merged = merge_settings(merged, override)
    return merged


def controller_config(overrides: list[dict]) -> ControllerConfig:
    """The default controller with the ``--controller`` overrides, validated (ValueError)."""
    return ControllerConfig.default_with(merged_overrides(overrides), where="--controller")


def base_parser(description: str, default_duration: float) -> argparse.ArgumentParser:
    parser = cli.ArgumentParser(description=description)
    parser.add_argument("--out", type=cli.output_dir, required=True, help="folder for metrics.json and the figures")
    parser.add_argument("--duration", type=cli.float_in(0.0, MAX_DURATION_S, low_open=True), default=default_duration,
                        help="simulated seconds")
    parser.add_argument("--seed", type=cli.int_in(0), default=0, help="first sensor-noise seed (figures are of this one)")
    parser.add_argument("--seeds", type=positive_int, default=10, help="number of noise seeds, from --seed on")
    parser.add_argument("--no-compensation", action="store_true", help="ablation: no wrench compensation")
    parser.add_argument("--no-figures", action="store_true", help="write metrics.json only")
    parser.add_argument("--mocap-velocity", type=cli.float_in(0.0, 500.0), default=0.0, metavar="HZ",
                        help="linear velocity from filtered differences of the motion-capture positions with this "
                             "cut-off (sensor_noise.mocap_velocity_cutoff_hz); 0 (default): an estimator's output")
    add_controller_option(parser)
    parser.add_argument(
        "--reference-loop", action="store_true",
        help="run the readable Python ClosedLoop instead of the compiled one (same results, ~25x slower)",
    )
    return parser


def parse_case_study(parser: argparse.ArgumentParser, argv: list[str] | None):
    """(args, controller config) of a case-study command line; a bad override exits 2."""
    args = parser.parse_args(argv)
    try:
        return args, controller_config(args.controller)
    except ValueError as error:
        parser.error(str(error))


def sensor_noise(args) -> SensorNoise:
    """The case study's sensor model: the paper's noise, with the command line's velocity source."""
    return SensorNoise(mocap_velocity_cutoff_hz=args.mocap_velocity)


def fly_seeds(args, build, measure, plot_first) -> tuple[list[dict], float]:
    """One run per seed: ``build(seed)`` -> loop, ``measure(loop, log)`` -> metrics,
    ``plot_first(log, seed)`` for the first seed (unless --no-figures); (per seed, wall s)."""
    per_seed, wall_total = [], 0.0
    for index, seed in enumerate(seed_list(args.seed, args.seeds)):
        loop = build(seed)
        log, wall = run(loop, args.duration)
        wall_total += wall
        per_seed.append({"seed": seed, **measure(loop, log)})
        if index == 0 and not args.no_figures:
            args.out.mkdir(parents=True, exist_ok=True)
            plot_first(log, seed)
    return per_seed, wall_total


def case_study_metrics(scenario: str, args, per_seed: list[dict], wall_s: float, **extra) -> dict:
    """metrics.json of a case study: the settings, the median/max summary, every seed."""
    return {
        "scenario": scenario,
        "duration_s": args.duration,
        "seeds": [run["seed"] for run in per_seed],
        "wrench_compensation": not args.no_compensation,
        "controller_overrides": merged_overrides(args.controller),
        "mocap_velocity_cutoff_hz": args.mocap_velocity,
        "wall_time_s": wall_s,
        **extra,
        **aggregate([{k: v for k, v in run.items() if k != "seed"} for run in per_seed]),
        "per_seed": per_seed,
    }


# ------------------------------------------------------------------ figures
def _axes_grid(rows: int, title: str):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(rows, 1, figsize=(8, 2.4 * rows), sharex=True, squeeze=False)
    figure.suptitle(title)
    return figure, axes[:, 0]


def _save(figure, path: Path) -> None:
    figure.tight_layout()
    save_figure(figure, path)


def _plot_pose(log: RunLog, values: np.ndarray, path: Path, title: str, quantity: str, prefix: str,
               position_unit: tuple[str, float]) -> None:
    """Two panels, positions (x, y, z) over orientations (roll, pitch, yaw), of (n, >=6) ``values``."""
    data = log.arrays()
    unit, scale = position_unit
    figure, axes = _axes_grid(2, title)
    for k, name in enumerate("xyz"):
        axes[0].plot(data["time"], scale * values[:, k], label=f"{prefix}{name}")
    axes[0].set_ylabel(f"{quantity} position [{unit}]")
    for k, name in enumerate(("roll", "pitch", "yaw")):
        axes[1].plot(data["time"], np.degrees(values[:, 3 + k]), label=f"{prefix}{name}")
    axes[1].set_ylabel(f"{quantity} orientation [deg]")
    axes[1].set_xlabel("time [s]")
    for ax in axes:
        ax.legend(loc="upper right")
        ax.grid(alpha=0.3)
    _save(figure, path)


def plot_reference(log: RunLog, path: Path, title: str) -> None:
    _plot_pose(log, log.arrays()["q_ref"], path, title, "desired", "", ("m", 1.0))


def plot_tracking_errors(log: RunLog, path: Path, title: str) -> None:
    data = log.arrays()
    _plot_pose(log, data["q_ref"] - data["q"], path, title, "error in", "e_", ("mm", 1e3))


def plot_joints(log: RunLog, path: Path, title: str) -> None:
    data = log.arrays()
    error = data["q_ref"][:, 6:8] - data["q"][:, 6:8]
    figure, axes = _axes_grid(2, title)
    for k, name in enumerate(("alpha", "beta")):
        axes[0].plot(data["time"], np.degrees(error[:, k]), label=f"{name}_des - {name}")
        axes[1].plot(data["time"], data["joint_torques"][:, k], label=f"tau_{name}")
    axes[0].set_ylabel("joint error [deg]")
    axes[1].set_ylabel("servo torque [N m]")
    axes[1].set_xlabel("time [s]")
    for ax in axes:
        ax.legend(loc="upper right")
        ax.grid(alpha=0.3)
    _save(figure, path)


def _moving_average(signal: np.ndarray, width: int) -> np.ndarray:
    """Trailing mean over ``width`` samples (shorter at the start), no edge artefacts."""
    total = np.cumsum(np.vstack([np.zeros((1, signal.shape[1])), signal]), axis=0)
    index = np.arange(1, signal.shape[0] + 1)
    start = np.maximum(index - width, 0)
    return (total[index] - total[start]) / (index - start)[:, None]


def plot_wrench(log: RunLog, path: Path, title: str, smoothing_s: float = 0.1) -> None:
    """Estimate raw (faint), its moving average over ``smoothing_s`` (solid), the weld's true wrench (dashed)."""
    data = log.arrays()
    width = max(1, round(smoothing_s / (data["time"][1] - data["time"][0])))
    smooth = _moving_average(data["wrench_est"], width)
    figure, axes = _axes_grid(2, title)
    for row, (offset, symbol) in enumerate(((0, "f"), (3, "mu"))):
        for k, name in enumerate("xyz"):
            column = offset + k
            line = axes[row].plot(data["time"], smooth[:, column], label=f"estimated {symbol}_{name} ({smoothing_s:g} s mean)")[0]
            axes[row].plot(data["time"], data["wrench_est"][:, column], color=line.get_color(), alpha=0.12, linewidth=0.5)
            axes[row].plot(data["time"], data["wrench_true"][:, column], "--", color="k" if k == 2 else line.get_color(),
                           linewidth=1.0, label=f"true {symbol}_{name}")
    axes[0].set_ylabel("contact force [N]")
    axes[1].set_ylabel("contact moment [N m]")
    axes[1].set_xlabel("time [s]")
    for ax in axes:
        ax.legend(loc="lower left", ncol=3, fontsize=7)
        ax.grid(alpha=0.3)
    _save(figure, path)
