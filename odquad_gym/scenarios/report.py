"""The case studies' table (README, docs/fidelity.md) from their metrics.json files.

    python -m odquad_gym.scenarios.report [--free docs/free_motion] [--grasp docs/grasp_transport]
        [--grasp-off docs/grasp_transport_no_compensation]

Prints a Markdown table: per metric, the paper's reported magnitude and, per run, the
median over its noise seeds with the max in brackets.
"""

from __future__ import annotations

import sys
from pathlib import Path

from odquad_gym import cli
from odquad_gym.config import read_json
from odquad_gym.scenarios.grasp_transport import Z_RECOVERY_WINDOW

# (label, metrics key, format, the paper's reported magnitude)
ROWS = (
    ("max position error x, y, z (mm)", "max_pos_err_mm", "{:.1f}", "≈ 5, 5, 15"),
    ("RMS position error x, y, z (mm)", "rms_pos_err_mm", "{:.1f}", "–"),
    ("max orientation error (deg)", "max_att_err_deg", "{:.2f}", "< 5"),
    ("max joint error (deg)", "max_joint_err_deg", "{:.2f}", "< 5"),
    ("estimated z force vs the 0.5 kg load's weight, error (%)", "est_force_z_err_pct_of_weight", "{:.2f}", "– (not given)"),
    ("z error back in the noise band after the lift (s)", "z_err_recovery_s", "{:.2f}", "≈ 3"),
    ("max orientation error in transport (deg)", "max_att_err_deg_transport", "{:.2f}", "≈ 6"),
)


def cell(metrics: dict | None, key: str, form: str) -> str:
    if metrics is None or (key not in metrics["median"] and key not in metrics["undefined_on_seeds"]):
        return "–"
    seeds = len(metrics["seeds"])
    undefined = metrics["undefined_on_seeds"].get(key, 0)
    never = f"not within {Z_RECOVERY_WINDOW:g} s on {undefined} of {seeds} seeds"
    if undefined == seeds:
        return never

    def text(value) -> str:
        return ", ".join(form.format(v) for v in value) if isinstance(value, list) else form.format(value)

    out = f"{text(metrics['median'][key])} ({text(metrics['max'][key])})"
    return out + (f"; {never}" if undefined else "")


def table(runs: dict[str, dict | None]) -> str:
    names = list(runs)
    lines = ["| metric | paper | " + " | ".join(names) + " |", "|---" * (len(names) + 2) + "|"]
    for label, key, form, paper in ROWS:
        lines.append(f"| {label} | {paper} | " + " | ".join(cell(runs[n], key, form) for n in names) + " |")
    seeds = {len(m["seeds"]) for m in runs.values() if m is not None}
    lines.append("")
    lines.append(f"Median (max) over {', '.join(map(str, sorted(seeds)))} noise seeds; metrics after the first 3 s.")
    return "\n".join(lines)


def load(path: Path) -> dict | None:
    """A case study's ``metrics.json`` (bounded read), None if the folder has none; ValueError if it is not one."""
    file = path / "metrics.json"
    if not file.is_file():
        return None
    data = read_json(file, "metrics file")
    if not isinstance(data, dict) or not isinstance(data.get("median"), dict):
        raise ValueError(f"{str(file)[:80]!r} has no per-seed summary; rerun the case study")
    return data


def main(argv: list[str] | None = None) -> str:
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--free", type=Path, default=Path("docs/free_motion"))
    parser.add_argument("--grasp", type=Path, default=Path("docs/grasp_transport"))
    parser.add_argument("--grasp-off", type=Path, default=Path("docs/grasp_transport_no_compensation"))
    args = parser.parse_args(argv)
    try:
        runs = {
            "free motion": load(args.free),
            "grasp + transport": load(args.grasp),
            "grasp, no compensation": load(args.grasp_off),
        }
    except ValueError as error:  # an unreadable metrics.json
        parser.exit(cli.EXIT_USAGE, f"report: error: {error}\n")
    if all(metrics is None for metrics in runs.values()):  # a table of dashes only
        folders = ", ".join(repr(str(path)[:100]) for path in (args.free, args.grasp, args.grasp_off))
        parser.exit(cli.EXIT_USAGE, f"report: error: no metrics.json in {folders}; run the case studies first\n")
    text = table(runs)
    print(text)
    return text


if __name__ == "__main__":
    main(sys.argv[1:])
