"""Evaluation of a sweep (``python -m agents.evaluate --sweep DIR``): every trial on the same held-out
episodes, aggregated per config over its training seeds.

For each config, :func:`agents.comparison.compare` runs the analytic controller and every finished
trial on episodes ``reset(seed=SEED + i)`` in the config's own scenario (its ``env_overrides``, as
train.py's final comparison, plus ``--override``): each policy episode has its controller twin. The
scores of a config are a (seeds, episodes) matrix per metric; with :mod:`agents.statistics`:

* ``success``: mean over seeds and episodes with its 95 % stratified-bootstrap interval;
  ``success_iqm``: the IQM of the seeds' success rates; ``analytic_success``: the controller's rate;
* ``pos_rms_mm``, ``att_rms_deg``: IQM and interval, on the episodes that the controller and every seed
  flew past the skipped start (``*_episodes`` counts them; an episode lost earlier counts in success only);
* ``d_pos_rms_pct``, ``d_att_rms_pct``: IQM of the paired per-episode changes against the controller,
  ``100 (x - x_analytic) / x_analytic`` (negative: smaller error than the controller);
* ``p_improve_pos``, ``p_improve_att``: P(policy error < controller error) on an episode, with its interval.

The interval resamples the seeds independently in each episode (rliable's stratified bootstrap,
episodes as its tasks). Unfinished trials are left out and listed. Writes ``sweep_evaluation.json``
and each config's ``comparison.json`` under ``<out>/<config>/``.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping, Sequence
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from odquad_gym.cli import ArgumentParser, fail
from odquad_gym.config import markdown_cell, printable, quote, read_json
from odquad_gym.outputs import save_figure, write_json

from . import run_folder as rf
from . import statistics as st
from .sweep import CONFIGS_DIR, FINISHED, read_index

OUTPUT_FILE, PLOT_FILE = "sweep_evaluation.json", "sweep_evaluation.png"
MAX_EVALUATION_BYTES = 64 << 20  # a few numbers per config, seed and episode: ~10 KB for the studies
ERROR_METRICS = ("pos_rms_mm", "att_rms_deg")  # lower is better; paired against the controller
ANALYTIC_AGENT = "analytic"


def _scores(comparison: Mapping[str, Any], names: list[str], key: str) -> np.ndarray:
    """(runs, episodes) matrix of ``key`` from compare()'s per-episode records."""
    return np.array([[100.0 * float(e["success"]) if key == "success" else e[key]
                      for e in comparison["agents"][n]["episodes"]] for n in names], dtype=float)


def _flown_by_all(comparison: Mapping[str, Any], names: list[str], key: str) -> tuple[np.ndarray, np.ndarray]:
    """The (seeds, episodes) policy scores and the controller's (1, episodes) on the episodes every agent flew
    past the skipped start, so that the pairs stay pairs."""
    policy, reference = _scores(comparison, names, key), _scores(comparison, [ANALYTIC_AGENT], key)
    flown = np.all(np.isfinite(policy), axis=0) & np.all(np.isfinite(reference), axis=0)
    return policy[:, flown], reference[:, flown]


def aggregate_config(comparison: Mapping[str, Any], policy_names: list[str], reps: int = st.BOOTSTRAP_REPS,
                     seed: int = 0) -> dict[str, Any]:
    """The per-config estimates (module docstring) and paired per-episode changes from one compare() result."""
    def ci(scores: np.ndarray, aggregate: str) -> dict:
        return st.stratified_bootstrap_ci(scores, aggregate, reps, seed=seed).to_json()

    success = _scores(comparison, policy_names, "success")
    row: dict[str, Any] = {"seeds": len(policy_names), "episodes": comparison["episodes"], "success": ci(success, "mean"),
                           "per_seed": {"success": success.mean(axis=1).tolist()}, "paired_pct": {},
                           "success_iqm": ci(success.mean(axis=1, keepdims=True), "iqm"),
                           "analytic_success": float(_scores(comparison, [ANALYTIC_AGENT], "success").mean())}
    for key in ERROR_METRICS:
        short = key.split("_")[0]
        policy, reference = _flown_by_all(comparison, policy_names, key)
        row[f"{key}_episodes"] = policy.shape[1]
        # the paired per-episode changes against the controller, %; none where the controller's error is 0
        delta = st.paired_percent_difference(policy, reference[0]) if policy.size and np.all(reference != 0) else None
        row[f"d_{short}_rms_pct"] = None if delta is None else ci(delta, "iqm")
        row["paired_pct"][key] = (np.zeros((len(policy_names), 0)) if delta is None else delta).tolist()
        if policy.shape[1] == 0:
            row.update({key: None, f"analytic_{key}": None, f"p_improve_{short}": None})
            row["per_seed"][key] = []
            continue
        row[key], row[f"analytic_{key}"] = ci(policy, "iqm"), float(st.iqm(reference))
        row[f"p_improve_{short}"] = st.probability_of_improvement_ci(policy, reference, lower_is_better=True, reps=reps,
                                                                     seed=seed).to_json()
        row["per_seed"][key] = policy.mean(axis=1).tolist()
    return row


def _cell(estimate: Mapping[str, float] | None, decimals: int, unit: str = "", markdown: bool = False) -> str:
    """``value [low, high] unit``; a dash for none or NaN (a JSON file may hold NaN): never "nan" in a table."""
    if estimate is None or not all(rf.is_number(estimate[k]) for k in ("value", "ci_low", "ci_high")):
        return "–" if markdown else "-"
    sign = "+" if unit == "%" else ""
    value, low, high = (f"{estimate[k]:{sign}.{decimals}f}" for k in ("value", "ci_low", "ci_high"))
    text = f"{value} [{low}, {high}]{' ' + unit if unit else ''}"
    return text.replace("-", "−") if markdown else text


def format_sweep_table(result: Mapping[str, Any]) -> str:
    from .comparison import align

    rows = [["config", "seeds", "episodes", "success % (mean)", "pos RMS mm (IQM)", "att RMS deg (IQM)",
             "dpos vs analytic (IQM)", "datt vs analytic (IQM)", "P(pos better)", "P(att better)"]]
    rows += [[printable(name), str(row["seeds"]), str(row["episodes"]), _cell(row["success"], 0),
              _cell(row["pos_rms_mm"], 2), _cell(row["att_rms_deg"], 3), _cell(row["d_pos_rms_pct"], 1, "%"),
              _cell(row["d_att_rms_pct"], 1, "%"), _cell(row["p_improve_pos"], 2), _cell(row["p_improve_att"], 2)]
             for name, row in result["configs"].items()]
    title = (f"sweep {printable(result['sweep'])}: {result['episodes']} held-out episodes per seed (seeds "
             f"{result['seed']}..{result['seed'] + result['episodes'] - 1}); value [95 % stratified-bootstrap CI over "
             "training seeds]")
    return "\n".join([title, *align(rows, 1)])


MARKDOWN_HEADER = (
    "| sweep / config | seeds × episodes | success %, policy (controller) | success %, IQM of the seeds' rates "
    "| pos RMS mm, policy (controller) | att RMS deg, policy (controller) | paired pos change "
    "| paired att change | P(pos better) |\n|---|---|---|---|---|---|---|---|---|"
)


def markdown_rows(label: str, result: Mapping[str, Any]) -> list[str]:
    """One table row per config of one ``sweep_evaluation.json`` content, every number from it."""
    cell = partial(_cell, markdown=True)

    def plain(value: float | None, decimals: int) -> str:
        return f"{value:.{decimals}f}" if rf.is_number(value) else "–"

    return [f"| {markdown_cell(label)} / {markdown_cell(name)} | {markdown_cell(row['seeds'])} × "
            f"{markdown_cell(row['episodes'])} | {cell(row['success'], 0)} ({plain(row.get('analytic_success'), 0)}) "
            f"| {cell(row.get('success_iqm'), 0)} | {cell(row['pos_rms_mm'], 2)} ({plain(row['analytic_pos_rms_mm'], 2)}) "
            f"| {cell(row['att_rms_deg'], 3)} ({plain(row['analytic_att_rms_deg'], 3)}) "
            f"| {cell(row['d_pos_rms_pct'], 1, '%')} | {cell(row['d_att_rms_pct'], 1, '%')} "
            f"| {cell(row['p_improve_pos'], 2)} |" for name, row in result["configs"].items()]


def markdown_table(results: Mapping[str, Mapping[str, Any]]) -> str:
    """The results table of docs/results.md: each ``sweep_evaluation.json`` content (label -> content), one header."""
    return "\n".join([MARKDOWN_HEADER, *(line for label, result in results.items() for line in markdown_rows(label, result))])


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m agents.sweep_eval FILE [FILE ...]``: the markdown table of sweep evaluations."""
    parser = ArgumentParser(prog="python -m agents.sweep_eval", description=main.__doc__)
    parser.add_argument("files", nargs="+", metavar="FILE", help="sweep_evaluation.json files (agents.evaluate --sweep)")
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
                   num_envs: int = 16) -> dict[str, Any]:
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
                              "bootstrap_reps": reps, "left_out": left_out, "definitions": __doc__, "configs": {}}
    for config_name, runs in groups.items():
        config = load_config(folder / CONFIGS_DIR / f"{config_name}.yaml")
        print(f"[evaluate] {config_name}: {len(runs)} seeds x {episodes} episodes", file=stream, flush=True)
        comparison = compare(runs, env_id=env_id or config["env_id"], episodes=episodes, seed=seed,
                             overrides=overrides,  # the runs' own plant and task: compare's default
                             max_episode_steps=config["max_episode_steps"] if max_episode_steps is None else max_episode_steps,
                             out=out / config_name, best=best, skip_seconds=skip_seconds, plots=plots, stream=stream,
                             trust_pickle=trust_pickle, reward=reward, vec_env=vec_env, num_envs=num_envs)
        by_run = {str(entry.get("run")): name for name, entry in comparison["agents"].items() if entry.get("run")}
        names = [by_run[str(run)] for run in runs]
        result["configs"][config_name] = {**aggregate_config(comparison, names, reps=reps),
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
    paired = (np.asarray(row["paired_pct"][key], dtype=float).ravel() for row in rows for key in ERROR_METRICS)
    data = [values[np.isfinite(values)] for values in paired]
    labels = [f"{name}\n{key.split('_')[0]}" for name in configs for key in ERROR_METRICS]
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


__all__ = ["aggregate_config", "evaluate_sweep", "format_sweep_table", "markdown_rows", "markdown_table", "write_sweep_plots"]


if __name__ == "__main__":
    raise SystemExit(main())
