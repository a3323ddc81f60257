"""The heaviest object the analytic controller carries: GraspTransport at fixed object masses.

    python -m odquad_gym.scenarios.payload [--masses 1.0,1.5,2.0] [--seeds 0:10] [--out docs/payload]

The controller (zero residual, default configs) flies ``ODQuad-GraspTransport-v0`` with
the object's mass fixed at each value and its CoM offset drawn up to the largest the
config accepts (``object_com_offset_max`` at its bound, 5 cm per axis). An episode
that terminates is lost. The static thrust bound (4 sigma_max / g - vehicle mass,
2.69 kg) leaves no authority to move; the largest mass that every episode carries is
the measured limit, ``odquad_gym.tasks.grasp_transport.CARRIED_MASS_LIMIT``, above which
``object_mass_range`` and ``fault_object_mass_range`` are refused (so the command flies
masses up to it; it was run with the limit at the thrust bound to find it). Writes
``payload.json`` to ``--out`` when given.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from odquad_gym import cli
from odquad_gym.outputs import write_json
from odquad_gym.scenarios.common import zero_residual_infos

COM_OFFSET_BOUND = [0.05, 0.05, 0.05]  # m, the schema's bound of object_com_offset_max


def fly(mass: float, seeds: list[int]) -> dict:
    import gymnasium as gym

    import odquad_gym  # noqa: F401 - registers the ids

    env = gym.make("ODQuad-GraspTransport-v0", object_mass_range=[mass, mass], object_com_offset_max=COM_OFFSET_BOUND)
    episodes = []
    for seed in seeds:
        infos = list(zero_residual_infos(env, seed))
        last = infos[-1]
        saturated = np.mean([info["baseline_saturation"][:4].mean() for info in infos[-50:]])
        episodes.append({"seed": seed, "lost": bool(last["termination_reason"]), "reason": last["termination_reason"],
                         "end_s": float(last["time"]), "rotor_saturation_last_s": float(saturated)})
    env.close()
    carried = sum(not e["lost"] for e in episodes)
    return {"mass_kg": mass, "carried": carried, "episodes": len(episodes), "per_episode": episodes}


def main(argv: list[str] | None = None) -> list[dict]:
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--masses", default="1.0,1.25,1.5,1.75,2.0", help="comma-separated object masses, kg")
    parser.add_argument("--seeds", default="0:10", help="episode seeds, start:stop")
    parser.add_argument("--out", default=None, help="folder for payload.json (optional)")
    args = parser.parse_args(argv)
    try:
        masses = [float(m) for m in args.masses.split(",")]
        start, stop = (int(v) for v in args.seeds.split(":"))
    except ValueError:
        parser.error(f"--masses {args.masses!r} / --seeds {args.seeds!r}: expected numbers like 1.0,1.5 and 0:10")
    if len(masses) > 50 or not 0 <= start < stop <= start + 1000:
        parser.error("at most 50 --masses, and --seeds start:stop with 1 to 1000 seeds")
    results = []
    for mass in masses:
        try:
            row = fly(mass, list(range(start, stop)))
        except ValueError as error:  # a mass the config refuses
            parser.error(str(error))
        results.append(row)
        lost = ", ".join(f"{e['end_s']:.1f} s ({e['reason']})" for e in row["per_episode"] if e["lost"])
        print(f"object {mass:.2f} kg: carried {row['carried']}/{row['episodes']}" + (f"; lost at {lost}" if lost else ""),
              flush=True)
    if args.out is not None:
        print(f"wrote {write_json(Path(args.out) / 'payload.json', results, indent=1)}")
    return results


if __name__ == "__main__":
    main(sys.argv[1:])
