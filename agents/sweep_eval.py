"""Evaluation of a sweep (``python -m agents.evaluate --sweep DIR``): every trial on the same held-out
episodes, aggregated per config over its training seeds.

For each config, :func:`agents.comparison.compare` runs the analytic controller and every finished
trial on episodes ``reset(seed=SEED + i)`` in the config's own scenario (its ``env_overrides``, as
train.py's final comparison, plus ``--override`` or a protocol condition): each policy episode has its
controller twin. Each config's row is the test protocol's (:func:`agents.protocol.aggregate`: success,
regressions against the controller, IQMs and worst deciles of the paired per-episode changes, P(better),
each with its two-level bootstrap interval over training seeds and episodes). Unfinished trials are left
out and listed. Writes ``sweep_evaluation.json`` and each config's ``comparison.json`` under ``<out>/<config>/``.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping, Sequence
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from odquad_gym.cli import ArgumentParser, fail
from odquad_gym.config import is_number, markdown_cell, printable, quote, read_json
from odquad_gym.outputs import save_figure, write_json

from . import protocol
from . import statistics as st
from .sweep import CONFIGS_DIR, FINISHED, read_index

OUTPUT_FILE, PLOT_FILE = "sweep_evaluation.json", "sweep_evaluation.png"
MAX_EVALUATION_BYTES = 64 << 20  # a few numbers per config, seed and episode: ~10 KB for the studies


def format_sweep_table(result: Mapping[str, Any]) -> str:
    rows = [["config", "seeds", "episodes", "pos RMS mm (IQM)", "att RMS deg (IQM)", *protocol.PROTOCOL_COLUMNS]]
    rows += [[printable(name), str(row["seeds"]), str(row["episodes"]), protocol.cell(row["pos_rms_mm"], 2),
              protocol.cell(row["att_rms_deg"], 3), *protocol.protocol_cells(row)]
             for name, row in result["configs"].items()]
    split = f", the {result['split']} range" if result.get("split") in protocol.SPLITS else ""
    title = (f"sweep {printable(result['sweep'])}: {result['episodes']} held-out episodes per seed (seeds "
             f"{result['seed']}..{result['seed'] + result['episodes'] - 1}{split}); value [95 % two-level bootstrap "
             "CI over training seeds and episodes]")
    return "\n".join([title, *protocol.align(rows, 1)])


MARKDOWN_HEADER = (
    "| sweep / config | seeds × episodes | success %, policy (controller) | regressions "
    "| pos RMS mm, policy (controller) | att RMS deg, policy (controller) | paired pos change | pos, worst decile "
    "| paired att change | P(pos better) |\n|---|---|---|---|---|---|---|---|---|---|"
)


def markdown_rows(label: str, result: Mapping[str, Any]) -> list[str]:
    """One table row per config of one ``sweep_evaluation.json`` content (or per condition of an
    ``agents.evaluate --condition`` ``protocol.json``), every number from it."""
    cell = partial(protocol.cell, markdown=True)

    def plain(value: float | None, decimals: int) -> str:
        return f"{value:.{decimals}f}" if is_number(value) else "–"

    return [f"| {markdown_cell(label)} / {markdown_cell(name)} | {markdown_cell(row['seeds'])} × "
            f"{markdown_cell(row['episodes'])} | {cell(row['success'], 0)} ({plain(row.get('analytic_success'), 0)}) "
            f"| {markdown_cell(protocol.regressions_cell(row, markdown=True))} "
            f"| {cell(row['pos_rms_mm'], 2)} ({plain(row['analytic_pos_rms_mm'], 2)}) "
            f"| {cell(row['att_rms_deg'], 3)} ({plain(row['analytic_att_rms_deg'], 3)}) "
            f"| {cell(row['d_pos_rms_pct'], 1, '%')} | {cell(row.get('worst_decile_pos_pct'), 1, '%')} "
            f"| {cell(row['d_att_rms_pct'], 1, '%')} | {cell(row['p_improve_pos'], 2)} |"
            for name, row in (result["configs"] if "configs" in result else result["rows"]).items()]


def markdown_table(results: Mapping[str, Mapping[str, Any]]) -> str:
    """The results table of docs/results.md: each ``sweep_evaluation.json`` content (label -> content), one header."""
    return "\n".join([MARKDOWN_HEADER, *(line for label, result in results.items() for line in markdown_rows(label, result))])


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m agents.sweep_eval FILE [FILE ...]``: the markdown table of sweep evaluations and protocol files."""
    parser = ArgumentParser(prog="python -m agents.sweep_eval", description=main.__doc__)
    parser.add_argument("files", nargs="+", metavar="FILE", help="sweep_evaluation.json (agents.evaluate --sweep) or protocol.json (agents.evaluate --condition) files")
    args = parser.parse_args(argv)
    rows = []
    for name in args.files:  # each file read and formatted once; a bad one is named
        try:
            content = read_json(Path(name), OUTPUT_FILE, MAX_EVALUATION_BYTES)
        except ValueError as error:  # missing, not a file, too large, not JSON (the message names the file)
            return fail(parser.prog, str(error))
        try:
            rows += markdown_rows(Path(name).parent.name, content)
        except (ValueError, KeyError, TypeError) as error:
            return fail(parser.prog, f"{name}: not a readable sweep evaluation ({type(error).__name__}: {quote(str(error))})")
    print("\n".join([MARKDOWN_HEADER, *rows]))
    return 0


def evaluate_sweep(folder: str | Path, episodes: int = 20, seed: int = 1000, overrides: Mapping[str, Any] | None = None,
                   out: str | Path | None = None, env_id: str | None = None, max_episode_steps: int | None = None,
                   skip_seconds: float = 0.0, best: bool = False, plots: bool = True, reps: int = st.BOOTSTRAP_REPS,
                   trust_pickle: bool = False, reward: str = "run", stream=None, vec_env: str = "batched",
                   num_envs: int = 16, condition: str | None = None,
                   conditions_file: str | Path = protocol.CONDITIONS_FILE) -> dict[str, Any]:
    """Evaluate every finished trial of the sweep in ``folder``; returns ``sweep_evaluation.json``'s content."""
    from .comparison import compare
    from .config import load_config

    stream = sys.stdout if stream is None else stream  # resolved per call: sys.stdout may be replaced
    folder = Path(folder)
    index = read_index(folder)  # it checked every config name and run_dir
    out = Path(out) if out is not None else folder / "evaluation"
    groups: dict[str, list[Path]] = {}
    left_out: dict[str, str] = {}
    for name, entry in index["trials"].items():
        if entry.get("status") == FINISHED:
            groups.setdefault(entry["config"], []).append(folder / entry["run_dir"])
        else:
            left_out[name] = str(entry.get("status"))
    if not groups:
        raise ValueError(f"sweep folder {str(folder)!r} has no finished trial to evaluate (statuses: {left_out})")
    result: dict[str, Any] = {"sweep": str(folder), "episodes": episodes, "seed": seed,
                              "scenario_overrides": dict(overrides or {}), "skip_seconds": skip_seconds,
                              "bootstrap_reps": reps, "split": protocol.split_of(seed, episodes), "condition": condition,
                              "left_out": left_out, "definitions": __doc__, "configs": {}}
    for config_name, runs in groups.items():
        config = load_config(folder / CONFIGS_DIR / f"{config_name}.yaml")
        print(f"[evaluate] {config_name}: {len(runs)} seeds x {episodes} episodes", file=stream, flush=True)
        comparison = compare(runs, env_id=env_id or config["env_id"], episodes=episodes, seed=seed,
                             overrides=overrides,  # the runs' own plant and task: compare's default
                             max_episode_steps=config["max_episode_steps"] if max_episode_steps is None else max_episode_steps,
                             out=out / config_name, best=best, skip_seconds=skip_seconds, plots=plots, stream=stream,
                             trust_pickle=trust_pickle, reward=reward, vec_env=vec_env, num_envs=num_envs,
                             condition=condition, reps=reps, conditions_file=conditions_file)
        result["configs"][config_name] = {**comparison["protocol"],
                                          "runs": [str(run.relative_to(folder)) for run in runs]}
    result["table"] = format_sweep_table(result)
    print(result["table"], file=stream, flush=True)
    if left_out:
        print(f"left out (not finished): {left_out}", file=stream)
    write_json(out / OUTPUT_FILE, result)
    print(f"wrote {(out / OUTPUT_FILE).resolve()}", file=stream)
    if plots:
        write_sweep_plots(result, out)
        print(f"wrote {(out / PLOT_FILE).resolve()}", file=stream)
    return result


def write_sweep_plots(result: Mapping[str, Any], out: Path) -> None:
    """``sweep_evaluation.png``: per config the IQMs of the errors and of the paired changes and the success mean,
    with their 95 % intervals (bars), and the distributions of the per-episode paired changes (box plots)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    configs = list(result["configs"])
    rows = [result["configs"][name] for name in configs]
    panels = (("success", "success (%), mean"), ("pos_rms_mm", "position RMS (mm), IQM"),
              ("att_rms_deg", "attitude RMS (deg), IQM"), ("d_pos_rms_pct", "position vs controller (%), IQM"),
              ("d_att_rms_pct", "attitude vs controller (%), IQM"))
    figure, axes = plt.subplots(2, 3, figsize=(14, 8))
    for axis, (key, title) in zip(axes.flat, panels):
        values = np.array([row[key]["value"] if row.get(key) else np.nan for row in rows], dtype=float)
        low = [row[key]["value"] - row[key]["ci_low"] if row.get(key) else 0.0 for row in rows]
        high = np.array([row[key]["ci_high"] - row[key]["value"] if row.get(key) else 0.0 for row in rows])
        axis.bar(range(len(configs)), values, yerr=[low, high], capsize=4, color="tab:blue")
        if key.startswith("d_"):
            axis.axhline(0.0, color="black", lw=0.8)
        elif key != "success":
            reference = np.array([row.get(f"analytic_{key}") or np.nan for row in rows], dtype=float)
            axis.scatter(range(len(configs)), reference, color="tab:red", marker="_", s=400, label="controller", zorder=3)
            top = np.nanmax([*(values + high), *reference])
            axis.set_ylim(0.0, 1.25 * top if np.isfinite(top) and top > 0 else None)
            axis.legend(fontsize=8, loc="upper left")
        axis.set_xticks(range(len(configs)), configs, rotation=20, ha="right", fontsize=8)
        axis.set_title(title, fontsize=10)
        axis.grid(axis="y", alpha=0.3)
    paired = (np.asarray(row["paired_pct"][key], dtype=float).ravel() for row in rows for key in protocol.ERROR_METRICS)
    data = [values[np.isfinite(values)] for values in paired]
    labels = [f"{name}\n{key.split('_')[0]}" for name in configs for key in protocol.ERROR_METRICS]
    axis = axes.flat[5]
    axis.boxplot(data, tick_labels=labels, showfliers=False)  # whiskers 1.5 IQR; the outliers are in the JSON
    axis.axhline(0.0, color="black", lw=0.8)
    axis.tick_params(axis="x", labelsize=7)
    axis.set_title("per-episode change vs controller (%), all seeds (no outliers)", fontsize=10)
    axis.grid(axis="y", alpha=0.3)
    figure.suptitle(f"{result['sweep']}: {rows[0]['seeds'] if rows else 0} seeds x {result['episodes']} episodes, "
                    "95 % stratified-bootstrap intervals")
    figure.tight_layout()
    save_figure(figure, out / PLOT_FILE)


__all__ = ["evaluate_sweep", "format_sweep_table", "markdown_rows", "markdown_table", "write_sweep_plots"]


if __name__ == "__main__":
    raise SystemExit(main())
