"""How much each model-mismatch effect degrades the analytic controller, alone and all together.

    python -m odquad_gym.scenarios.mismatch [--env ODQuad-GraspTransport-v0] [--seeds 0:20] [--skip 3.0]
        [--out docs/mismatch]

The controller (zero residual) flies the same episodes (seeds) once on the nominal plant
and once per case: each effect of ``model_mismatch`` alone at its default range (every
other effect at its nominal value) and all of them together. The mismatch is drawn last
at reset from its own generator, so the task, object, wind and noise of an episode are
the same in every case and the per-episode differences are paired. Metrics per episode
after the first ``--skip`` s (the take-off transient): RMS of |p_d - p| (mm) and of the
attitude-error norm (deg); an episode that terminates counts as lost. The episodes run on
the vector env (one episode per env). Writes ``degradation.json`` and ``degradation.md``
to ``--out`` when given.
"""

from __future__ import annotations

import json
import sys
from typing import Any

import numpy as np

from odquad_gym import cli
from odquad_gym.mismatch import KEYS, RANGES, SWITCHES

# each effect's value that leaves the plant nominal (rotor_time_constant: the nominal lag, set per env)
NEUTRAL: dict[str, Any] = {
    "mass_scale": [1.0, 1.0], "inertia_scale": [1.0, 1.0], "com_offset_max": 0.0, "thrust_gain": [1.0, 1.0],
    "drag_ratio_scale": [1.0, 1.0], "servo_gain": [1.0, 1.0], "mocap_latency": [0.0, 0.0], "linear_drag": [0.0, 0.0],
}
EFFECTS = tuple(key for key in KEYS if key not in SWITCHES)
assert set(EFFECTS) == set(RANGES) | {"com_offset_max"}


def cases(default_block: dict[str, Any], nominal_lag: float) -> dict[str, dict[str, Any] | None]:
    """case name -> the ``model_mismatch`` override (None: mismatch off, the nominal plant)."""
    neutral = {**NEUTRAL, "rotor_time_constant": [nominal_lag, nominal_lag]}
    result: dict[str, dict[str, Any] | None] = {"nominal": None}
    for effect in EFFECTS:
        result[effect] = {"enabled": True, **neutral, effect: default_block[effect]}
    result["all"] = {**default_block, "enabled": True}
    return result


def fly(env_id: str, seeds: list[int], skip: float, mismatch: dict[str, Any] | None) -> list[dict[str, float]]:
    """One zero-residual episode per seed on the vector env; per-episode metrics."""
    import gymnasium as gym
    from gymnasium.vector import AutoresetMode

    import odquad_gym  # noqa: F401 - registers the ids

    overrides = {} if mismatch is None else {"model_mismatch": mismatch}
    vector = gym.make_vec(env_id, num_envs=len(seeds), vectorization_mode="vector_entry_point",
                          autoreset_mode=AutoresetMode.DISABLED, **overrides)
    vector.reset(seed=seeds)
    n = len(seeds)
    pos: list[list[float]] = [[] for _ in range(n)]
    att: list[list[float]] = [[] for _ in range(n)]
    done = np.zeros(n, dtype=bool)
    lost = np.zeros(n, dtype=bool)
    reasons = [""] * n
    while not done.all():
        _, _, terminated, truncated, infos = vector.step(np.zeros((n, 6)))
        for e in np.flatnonzero(infos["_time"] & ~done):
            if infos["time"][e] > skip + 1e-9:
                pos[e].append(float(np.linalg.norm(infos["pos_error"][e])))
                att[e].append(float(np.linalg.norm(infos["att_error"][e])))
            if terminated[e] or truncated[e]:
                done[e], lost[e] = True, bool(terminated[e])
                reasons[e] = str(infos["termination_reason"][e])
    vector.close()
    return [
        {"seed": seed, "lost": bool(lost[e]), "reason": reasons[e],
         "pos_rms_mm": 1e3 * float(np.sqrt(np.mean(np.square(pos[e])))) if pos[e] else float("nan"),
         "att_rms_deg": float(np.degrees(np.sqrt(np.mean(np.square(att[e]))))) if att[e] else float("nan")}
        for e, seed in enumerate(seeds)
    ]


def summarize(episodes: list[dict], reference: list[dict]) -> dict[str, Any]:
    """Means over the episodes and the paired change against the nominal plant's same episodes."""
    kept = [(e, r) for e, r in zip(episodes, reference) if not e["lost"] and not r["lost"]]
    row: dict[str, Any] = {"episodes": len(episodes), "lost": sum(e["lost"] for e in episodes)}
    for key in ("pos_rms_mm", "att_rms_deg"):
        values = np.array([e[key] for e, _ in kept])
        paired = np.array([100.0 * (e[key] - r[key]) / r[key] for e, r in kept])
        row[key] = float(values.mean()) if values.size else float("nan")
        row[f"{key}_change_pct"] = float(np.median(paired)) if paired.size else float("nan")
        row[f"{key}_change_pct_range"] = [float(paired.min()), float(paired.max())] if paired.size else []
    return row


def _change(name: str, row: dict[str, Any], key: str) -> str:
    if name == "nominal" or not row[f"{key}_change_pct_range"]:
        return "–"
    low, high = row[f"{key}_change_pct_range"]
    return f"{row[f'{key}_change_pct']:+.0f} % ({low:+.0f}..{high:+.0f})"


def format_table(rows: dict[str, dict[str, Any]], env_id: str, seeds: list[int], skip: float) -> str:
    lines = [
        (f"Analytic controller on {env_id}, {len(seeds)} episodes (seeds {seeds[0]}..{seeds[-1]}), after {skip:g} s;"
        " change: median over the paired episodes (min..max), against the nominal plant."),
        "",
        "| plant | lost | position RMS (mm) | change | attitude RMS (deg) | change |",
        "|---|---|---|---|---|---|",
    ]
    for name, row in rows.items():
        lines.append(f"| {name} | {row['lost']}/{row['episodes']} | {row['pos_rms_mm']:.2f} | "
                     f"{_change(name, row, 'pos_rms_mm')} | {row['att_rms_deg']:.3f} | {_change(name, row, 'att_rms_deg')} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = cli.ArgumentParser(prog="python -m odquad_gym.scenarios.mismatch", description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="ODQuad-GraspTransport-v0", help="environment id")
    parser.add_argument("--seeds", type=cli.seed_range, default=cli.seed_range("0:20"), help="A:B or a list")
    parser.add_argument("--skip", type=cli.float_in(0.0, 60.0), default=3.0, help="s left out at the start")
    parser.add_argument("--out", type=cli.output_dir, default=None, help="folder for degradation.json/.md")
    args = parser.parse_args(argv)
    import gymnasium as gym

    import odquad_gym  # noqa: F401

    if args.env not in gym.registry or not args.env.startswith("ODQuad-"):
        parser.error(f"--env: {args.env[:40]!r} is not an ODQuad id")
    probe = gym.make(args.env).unwrapped
    default_block = {key: (value.tolist() if isinstance(value, np.ndarray) else value)
                     for key, value in probe.config["model_mismatch"].ranges.items()}
    default_block["com_offset_max"] = probe.config["model_mismatch"].com_offset_max
    episodes = {name: fly(args.env, args.seeds, args.skip, block)
                for name, block in cases(default_block, probe.params.motor_time_constant).items()}
    rows = {name: summarize(result, episodes["nominal"]) for name, result in episodes.items()}
    table = format_table(rows, args.env, args.seeds, args.skip)
    print(table)
    result = {"env_id": args.env, "seeds": args.seeds, "skip_s": args.skip, "default_ranges": default_block,
              "rows": rows, "episodes": episodes}
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "degradation.json").write_text(json.dumps(result, indent=2))
        (args.out / "degradation.md").write_text(table + "\n")
        print(f"wrote {(args.out / 'degradation.json').resolve()} and degradation.md")
    return result


if __name__ == "__main__":
    sys.exit(0 if main() else 1)
