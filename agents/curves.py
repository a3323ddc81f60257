"""Training curves of run folders: mean episode return against env steps and wall-clock time.

    python -m agents.curves --runs runs/A [runs/B ...]            # writes runs/A/curves.png (+ curves.json)
    python -m agents.curves --runs runs/A [runs/B ...] --out docs/results/training_curves.png

Reads each run's TensorBoard events (``tb/``): ``rollout/ep_rew_mean`` (training episodes) and
``eval/mean_reward`` (the periodic evaluation); wall-clock time from the run's first event.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from odquad_gym.cli import ArgumentParser, fail, output_file
from odquad_gym.outputs import save_figure, write_json

from .run_folder import RunFolderError

TAGS = {"train": "rollout/ep_rew_mean", "eval": "eval/mean_reward"}
DEFAULT_FILE = "curves.png"  # in the first run folder, with the run's other outputs


def read_curves(run_dir: Path) -> dict[str, dict[str, list[float]]]:
    """{"train"|"eval": {"steps": [...], "wall_s": [...], "value": [...]}} of one run."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    files = sorted((run_dir / "tb").glob("**/events.out.tfevents.*"))
    if not files:
        raise RunFolderError(f"{run_dir}: no TensorBoard events under tb/ (not a training run folder?)")
    curves: dict[str, dict[str, list[float]]] = {name: {"steps": [], "wall_s": [], "value": []} for name in TAGS}
    for path in files:  # one file per session (a resumed run has several)
        try:
            events = EventAccumulator(str(path), size_guidance={"scalars": 0})
            events.Reload()
            for name, tag in TAGS.items():
                for event in events.Scalars(tag) if tag in events.Tags()["scalars"] else ():
                    curves[name]["steps"].append(event.step)
                    curves[name]["wall_s"].append(event.wall_time)
                    curves[name]["value"].append(event.value)
        except Exception as error:  # noqa: BLE001 - TensorBoard's reader: any failure is an unreadable file
            raise RunFolderError(f"{run_dir}: the TensorBoard events under tb/ are unreadable "
                                 f"({type(error).__name__}: {error})") from None
    start = min((t for curve in curves.values() for t in curve["wall_s"]), default=0.0)
    for curve in curves.values():
        curve["wall_s"] = [t - start for t in curve["wall_s"]]
    return curves


def draw(curves: dict[str, dict]):
    """The matplotlib figure: return against env steps (left) and wall-clock minutes (right)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import EngFormatter

    figure, axes = plt.subplots(1, 2, figsize=(11, 3.8))
    for label, run in curves.items():
        for name, style in (("train", "-"), ("eval", "o--")):
            if (curve := run[name])["steps"]:
                for axis, x in zip(axes, (curve["steps"], [t / 60 for t in curve["wall_s"]])):
                    axis.plot(x, curve["value"], style, label=f"{label} ({name})", markersize=3)
    # 200k, 1M instead of matplotlib's default "1e6" offset text, which sits on top of the axis label
    axes[0].xaxis.set_major_formatter(EngFormatter(sep=""))
    axes[0].set_xlabel("env steps")
    axes[1].set_xlabel("wall-clock (min)")
    for ax in axes:
        ax.set_ylabel("mean episode return")
        ax.grid(alpha=0.3)
    axes[1].legend(fontsize=7)
    figure.tight_layout()
    return figure


def main(argv: Sequence[str] | None = None) -> int:
    parser = ArgumentParser(prog="python -m agents.curves", description=__doc__.splitlines()[0])
    parser.add_argument("--runs", nargs="+", type=Path, required=True)
    parser.add_argument("--out", type=output_file, default=None,
                        help="PNG file, a .json with the data goes next to it (default: RUN/curves.png of the first run)")
    args = parser.parse_args(argv)
    out = (args.out or args.runs[0] / DEFAULT_FILE).resolve()
    try:
        curves = {}
        for run in args.runs:
            if not run.is_dir():
                raise RunFolderError(f"run folder {str(run)!r} {'is not a folder' if run.exists() else 'does not exist'}")
            # a sweep's trials are all seed_<s>: then the label is config/seed_<s>
            label = run.name if sum(r.name == run.name for r in args.runs) == 1 else f"{run.parent.name}/{run.name}"
            curves[label] = read_curves(run)
        save_figure(draw(curves), out)
        write_json(out.with_suffix(".json"), curves)
    except ValueError as error:
        return fail(parser.prog, str(error))
    except OSError as error:
        return fail(parser.prog, f"{error.filename or out}: {error.strerror or error}")
    print(f"wrote {out} and {out.with_suffix('.json')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
