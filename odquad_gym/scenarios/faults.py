"""The analytic controller under each fault the envs can inject: survived or not, and how far off.

    python -m odquad_gym.scenarios.faults --out docs/faults [--seeds 2] [--controller KEY=VALUE]

Each case is an env id with fault overrides (probability 1, fixed parameters; a rotor or
servo fault starts at ``ONSET_S``, while carrying at ``CARRY_ONSET_S``; sensor faults,
noise and gusts act from the start, a gust at a random time), flown with the zero
residual on ``--seeds`` episode seeds. An episode survives when it is not terminated.
The worst position and attitude errors are taken from the onset on (from ``ONSET_S``,
after the initial transient, for what acts from the start). Writes ``faults.json`` and
``faults.md`` (the table of docs/robustness.md).
"""

from __future__ import annotations

import json
import sys

import numpy as np

from odquad_gym import cli
from odquad_gym.scenarios.common import (
    add_controller_option,
    error_sizes,
    merged_overrides,
    positive_int,
    zero_residual_infos,
)

ONSET_S = 2.0  # s: hover and track faults start once the initial transient is over
CARRY_ONSET_S = 18.0  # s: grasp-transport faults start in the loaded hover, after the lift
HOVER_TRACK = ("ODQuad-Hover-v0", "ODQuad-Track-v0")
GRASP = ("ODQuad-GraspTransport-v0",)


def _rotor(loss: float, start: float = ONSET_S) -> dict:
    return {"fault_rotor_probability": 1.0, "fault_rotor_loss_range": [loss, loss], "fault_rotor_start_range": [start, start]}


def _servo(stuck: bool, strength: float = 0.5, start: float = ONSET_S) -> dict:
    return {
        "fault_servo_probability": 1.0, "fault_servo_stuck_probability": 1.0 if stuck else 0.0,
        "fault_servo_strength_range": [strength, strength], "fault_servo_start_range": [start, start],
    }


FROM_START = None  # the case's condition acts from t = 0 (sensor faults, noise, gusts, a heavy object)
# (label, env ids, overrides, onset s or FROM_START)
CASES = (
    ("one rotor -20 % thrust", HOVER_TRACK, _rotor(0.2), ONSET_S),
    ("one rotor -50 % thrust", HOVER_TRACK, _rotor(0.5), ONSET_S),
    ("one rotor dead", HOVER_TRACK, _rotor(1.0), ONSET_S),
    ("gimbal servo stuck", HOVER_TRACK, _servo(stuck=True), ONSET_S),
    ("gimbal servo at 30 % strength", HOVER_TRACK, _servo(stuck=False, strength=0.3), ONSET_S),
    ("gimbal servo at 5 % strength", HOVER_TRACK, _servo(stuck=False, strength=0.05), ONSET_S),
    ("gust up to 5 N", HOVER_TRACK, {"gust_force_max": 5.0, "gust_probability": 1.0}, FROM_START),
    ("gust up to 20 N (the maximum)", HOVER_TRACK, {"gust_force_max": 20.0, "gust_probability": 1.0}, FROM_START),
    ("pose dropout 50 % of samples", HOVER_TRACK, {"sensor_noise": {"dropout_probability": 0.5}}, FROM_START),
    ("pose dropout 90 % of samples", HOVER_TRACK, {"sensor_noise": {"dropout_probability": 0.9}}, FROM_START),
    ("position outliers 1 % x 0.1 m", HOVER_TRACK, {"sensor_noise": {"outlier_probability": 0.01, "outlier_magnitude": 0.1}}, FROM_START),
    ("position outliers 5 % x 0.2 m", HOVER_TRACK, {"sensor_noise": {"outlier_probability": 0.05, "outlier_magnitude": 0.2}}, FROM_START),
    ("sensor noise x 3", HOVER_TRACK, {"sensor_noise_scale_range": [3.0, 3.0]}, FROM_START),
    ("object 1.25 kg (the carried limit)", GRASP,
     {"fault_object_probability": 1.0, "fault_object_mass_range": [1.25, 1.25]}, FROM_START),
    ("rotor -30 % while carrying", GRASP, _rotor(0.3, CARRY_ONSET_S), CARRY_ONSET_S),
    ("servo stuck while carrying", GRASP, _servo(stuck=True, start=CARRY_ONSET_S), CARRY_ONSET_S),
)


def fly_case(env_id: str, overrides: dict, seeds: list[int], onset_s: float) -> list[dict]:
    import gymnasium as gym

    import odquad_gym  # noqa: F401 - registers the ids

    env = gym.make(env_id, **overrides)
    out = []
    for seed in seeds:
        worst = np.zeros(3)  # position (m), attitude, joint (deg)
        for info in zero_residual_infos(env, seed):
            if info["time"] >= onset_s:
                worst = np.maximum(worst, error_sizes(info))
        worst_pos, worst_att = worst[0], worst[1]
        out.append({
            "seed": seed, "survived": not info["termination_reason"],
            "termination_reason": info["termination_reason"],
            "end_s": float(info["time"]),
            "worst_pos_error_mm": float(1e3 * worst_pos), "worst_att_error_deg": float(worst_att),
        })
    env.close()
    return out


def describe(episodes: list[dict]) -> str:
    """One table cell: survived with error ranges, or the reasons and the times of the end."""
    lost = [e for e in episodes if not e["survived"]]
    if not lost:
        pos = [e["worst_pos_error_mm"] for e in episodes]
        att = [e["worst_att_error_deg"] for e in episodes]
        return f"survived: {min(pos):.0f}-{max(pos):.0f} mm, {min(att):.1f}-{max(att):.1f} deg"
    reasons = ", ".join(sorted({e["termination_reason"] for e in lost}))
    ends = ", ".join(f"{e['end_s']:.1f}" for e in lost)
    return f"{len(lost)}/{len(episodes)} terminated ({reasons}; at {ends} s)"


def main(argv: list[str] | None = None) -> dict:
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=cli.output_dir, required=True, help="folder for faults.json and faults.md")
    parser.add_argument("--seeds", type=positive_int, default=2, help="episode seeds per case (0 .. N-1)")
    add_controller_option(parser)
    args = parser.parse_args(argv)
    controller = merged_overrides(args.controller)
    seeds = list(range(args.seeds))
    results = []
    try:
        for label, env_ids, overrides, onset in CASES:
            row = {"case": label, "overrides": overrides, "onset_s": onset, "envs": {}}
            for env_id in env_ids:
                episodes = fly_case(env_id, {**overrides, "controller": controller}, seeds,
                                    ONSET_S if onset is FROM_START else onset)
                row["envs"][env_id] = {"episodes": episodes, "summary": describe(episodes)}
            results.append(row)
            print(f"{label}: " + "; ".join(f"{k.split('-')[1]} {v['summary']}" for k, v in row["envs"].items()))
    except ValueError as error:
        parser.exit(2, f"faults: {error}\n")
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "faults.json").write_text(json.dumps({"seeds": seeds, "controller_overrides": controller,
                                                      "cases": results}, indent=1))
    lines = ["| fault | env | from | outcome (zero residual, seeds " + ", ".join(map(str, seeds)) + ") |",
             "|---|---|---|---|"]
    for row in results:
        start = "the start" if row["onset_s"] is FROM_START else f"{row['onset_s']:g} s"
        for env_id, result in row["envs"].items():
            lines.append(f"| {row['case']} | {env_id.split('-')[1]} | {start} | {result['summary']} |")
    (args.out / "faults.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {(args.out / 'faults.md').resolve()}")
    return {"cases": results}


if __name__ == "__main__":
    main(sys.argv[1:])
