"""Which actuator saturates, how often, and how the episodes end: zero-residual episodes per allocation.

    python -m odquad_gym.analysis.saturation --env ODQuad-Hover-v0 --seeds 0:100 [--out DIR]

For each allocation (``clip``: the paper's, every rotor clipped on its own, the servos
reacting the commanded moment; ``priority``: the default, see
``TwoLoopController.allocate``) it flies the analytic controller on the given episode
seeds and reads ``info["baseline_saturation"]``: per policy period, the share of the
1 kHz control steps in which the controller's demand for each rotor / servo was beyond
its limit. It reports the success rate, the failing seeds with their reason and time,
each actuator's saturated share over all episodes and over the last ``--window`` s of
each failing one, and the actuator that saturated first in the failing episodes.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from odquad_gym import cli
from odquad_gym.scenarios.common import zero_residual_infos

ACTUATORS = ("rotor 1", "rotor 2", "rotor 3", "rotor 4", "servo alpha", "servo beta")
ALLOCATIONS = {
    "clip": {"allocation": {"priority": False, "servo_achieved_moment": False}},
    "priority": {"allocation": {"priority": True, "servo_achieved_moment": True}},
}


def fly(env_id: str, seeds: list[int], controller: dict, window_s: float, overrides: dict | None = None) -> dict:
    import gymnasium as gym

    import odquad_gym  # noqa: F401 - registers the ids

    env = gym.make(env_id, controller=controller, **(overrides or {}))
    period = env.unwrapped.dt
    episodes = []
    for seed in seeds:
        shares = []
        for info in zero_residual_infos(env, seed):
            shares.append(info["baseline_saturation"])
        shares = np.array(shares)
        first = np.argwhere(shares > 0.0)
        window = shares[-max(round(window_s / period), 1):]
        episodes.append({
            "seed": seed,
            "termination_reason": info["termination_reason"],
            "time_s": float(info["time"]),
            "saturated_share": shares.mean(axis=0).tolist(),
            "saturated_share_last_window": window.mean(axis=0).tolist(),
            "first_saturated": ACTUATORS[int(first[0, 1])] if len(first) else "",
            "first_saturation_time_s": float((first[0, 0] + 1) * period) if len(first) else None,
        })
    env.close()
    return summarize(episodes)


def summarize(episodes: list[dict]) -> dict:
    failed = [e for e in episodes if e["termination_reason"]]
    share = np.mean([e["saturated_share"] for e in episodes], axis=0)
    out = {
        "episodes": len(episodes),
        "successes": len(episodes) - len(failed),
        "failures": [{k: e[k] for k in ("seed", "termination_reason", "time_s", "first_saturated",
                                          "first_saturation_time_s")} for e in failed],
        "saturated_share_all": dict(zip(ACTUATORS, share.tolist())),
        "episodes_detail": episodes,
    }
    if failed:
        window = np.mean([e["saturated_share_last_window"] for e in failed], axis=0)
        out["saturated_share_failing_last_window"] = dict(zip(ACTUATORS, window.tolist()))
        firsts = [e["first_saturated"] for e in failed]
        out["first_saturated_in_failing"] = {name: firsts.count(name) for name in ACTUATORS if name in firsts}
    return out


def main(argv: list[str] | None = None) -> dict:
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="ODQuad-Hover-v0", help="environment id")
    parser.add_argument("--seeds", type=cli.seed_range, default=cli.seed_range("0:100"), help="A:B or a list")
    parser.add_argument("--allocations", default="clip,priority", help=f"comma-separated, of {sorted(ALLOCATIONS)}")
    parser.add_argument("--window", type=float, default=1.0, help="s before a failure that the window share covers")
    parser.add_argument("--out", type=Path, default=None, help="folder for saturation.json (optional)")
    args = parser.parse_args(argv)
    names = [name.strip() for name in args.allocations.split(",") if name.strip()]
    unknown = [name for name in names if name not in ALLOCATIONS]
    if unknown or not names:
        parser.error(f"--allocations: {unknown[0][:40] if unknown else ''!r} is not one of {sorted(ALLOCATIONS)}")
    if not 0.0 < args.window <= 60.0:
        parser.error(f"--window: {args.window} s is outside (0, 60]")
    import gymnasium as gym

    import odquad_gym  # noqa: F401

    if args.env not in gym.registry or not args.env.startswith("ODQuad-"):
        parser.error(f"--env: {args.env[:40]!r} is not an ODQuad id")
    results = {name: fly(args.env, args.seeds, ALLOCATIONS[name], args.window) for name in names}
    for name, r in results.items():
        print(f"{name:>9}: {r['successes']}/{r['episodes']} episodes succeed")
        print("           saturated share, all episodes: "
              + ", ".join(f"{k} {v:.3f}" for k, v in r["saturated_share_all"].items()))
        if r["failures"]:
            print(f"           last {args.window:g} s of failing ones: "
                  + ", ".join(f"{k} {v:.3f}" for k, v in r["saturated_share_failing_last_window"].items()))
            print(f"           first to saturate: {r['first_saturated_in_failing']}")
            print("           failures: " + "; ".join(
                f"seed {f['seed']} {f['termination_reason']} at {f['time_s']:.2f} s" for f in r["failures"]))
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        path = args.out / f"saturation_{args.env}.json"
        path.write_text(json.dumps({"env_id": args.env, "seeds": args.seeds, "allocations": results}, indent=1))
        print(f"wrote {path.resolve()}")
    return results


if __name__ == "__main__":
    main(sys.argv[1:])
