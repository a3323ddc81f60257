"""``python -m agents.evaluate`` (``odquad-evaluate``): trained runs against the analytic controller.

::

    python -m agents.evaluate --runs runs/ppo_residual_grasp-20250101-120000 [DIR ...] \\
        --env ODQuad-GraspTransport-v0 --episodes 20 --seed 1000 [--out DIR]
    python -m agents.evaluate --sweep SWEEP_DIR [--episodes N ...]
    python -m agents.evaluate --runs DIR [DIR ...] --split test --episodes 100 --skip 3 --condition all

The command line of :mod:`agents.comparison` and of :mod:`agents.sweep_eval` (``--sweep``). ``--split``
places the episodes in the validation or the test range of the test protocol (:mod:`agents.protocol`);
each ``--condition`` flies every row on one plant of ``configs/conditions.yaml`` into ``OUT/<condition>/``,
and the protocol's rows of all of them end the output (``OUT/protocol.json``). A missing, corrupt or
incompatible run folder is refused with one line (exit status 2).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from odquad_gym.cli import ArgumentParser, fail, float_in, int_in, key_value, output_dir
from odquad_gym.outputs import check_writable, timestamped, write_json

from . import protocol
from .comparison import DEFAULT_EVAL_ENVS, EVAL_VEC_ENVS, REWARD_SOURCES, compare
from .config import MAX_EPISODE_STEPS, MAX_SEED
from .sweep_eval import evaluate_sweep

MAX_EPISODES = 10**6  # keeps seed + episode within the seeds gymnasium accepts


def build_parser() -> argparse.ArgumentParser:
    parser = ArgumentParser(prog="python -m agents.evaluate",
                            description="Compare trained runs with the analytic controller on the same seeds.")
    add = parser.add_argument
    add("--runs", nargs="*", default=[], metavar="DIR", help="train.py run folders")
    add("--sweep", type=Path, default=None, metavar="DIR",
        help="an agents.sweep folder: every finished trial, aggregated per config (IQM, CIs; agents.sweep_eval)")
    add("--env", default=None, help="env id (default: the runs' env, else ODQuad-GraspTransport-v0)")
    add("--episodes", type=int_in(1, MAX_EPISODES), default=20)
    add("--seed", type=int_in(0, MAX_SEED), default=None,
        help="episode i uses reset(seed=SEED + i) (default: the start of --split's range, else 1000)")
    add("--split", choices=sorted(protocol.SPLITS), default=None,
        help=f"the test protocol's range: validation {protocol.VALIDATION.start}..{protocol.VALIDATION.stop - 1} "
             f"(every choice), test {protocol.TEST.start}..{protocol.TEST.stop - 1} (reported rows only)")
    add("--condition", action="append", default=[], metavar="NAME",
        help="fly every row on this plant of --conditions-file (repeat it; 'all': every one)")
    add("--conditions-file", type=Path, default=protocol.CONDITIONS_FILE, metavar="FILE",
        help="the named plants (default: the shipped configs/conditions.yaml; its format: a neutral block, conditions)")
    add("--out", type=output_dir, default=None, help="output folder (default runs/comparison-<timestamp>, output root)")
    add("--reward", choices=REWARD_SOURCES, default="run",
        help="one reward for every row: the first run's training-config reward (default) or the env's default")
    add("--override", type=key_value("--override"), action="append", default=[], metavar="KEY=VALUE",
        help="env config override for every agent (YAML value), e.g. episode_duration=5.0")
    add("--max-episode-steps", type=int_in(1, MAX_EPISODE_STEPS), default=None)
    add("--full-baseline", action="store_true", default=None,
        help="also run the controller through the full-action interface (BaselineAgent, full mode)")
    add("--best", action="store_true", help="use each run's best_policy.pt instead of policy.pt")
    add("--skip", type=float_in(0.0, float("inf")), default=0.0, metavar="SECONDS",
        help="ignore the first SECONDS of each episode (less than the episode length)")
    add("--trust-pickle", action="store_true", help="allow run folders without policy.pt: load their model.zip / "
        "vecnormalize.pkl, pickles that run code (only for folders you trust)")
    add("--vec-env", choices=EVAL_VEC_ENVS, default="batched",
        help="batched: NUM_ENVS episodes at a time on the vector env (default); dummy: one episode at a time")
    add("--num-envs", type=int_in(1, 256), default=DEFAULT_EVAL_ENVS,
        help=f"episodes run at once with --vec-env batched (default {DEFAULT_EVAL_ENVS})")
    add("--no-plots", action="store_true")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        seed = protocol.check_split(args.split, args.seed, args.episodes)
        conditions = protocol.condition_names(args.condition, args.conditions_file) if args.condition else [None]
    except ValueError as error:
        return fail(parser.prog, str(error))
    options = {"env_id": args.env, "episodes": args.episodes, "seed": seed, "overrides": dict(args.override),
               "max_episode_steps": args.max_episode_steps, "skip_seconds": args.skip, "best": args.best,
               "plots": not args.no_plots, "trust_pickle": args.trust_pickle, "reward": args.reward,
               "vec_env": args.vec_env, "num_envs": args.num_envs, "conditions_file": args.conditions_file}
    if args.sweep is not None and (args.runs or args.full_baseline):
        return fail(parser.prog, "--sweep DIR evaluates the sweep's trials; do not pass --runs or --full-baseline")
    out = args.out if args.sweep is not None else (args.out or timestamped("comparison")).resolve()
    if out is None and conditions != [None]:
        out = Path(args.sweep) / "evaluation"
    rows: dict[str, dict] = {}
    try:
        if out is not None:
            check_writable(out)  # before any episode
        for condition in conditions:
            where = out if condition is None else out / condition
            try:
                if args.sweep is not None:
                    result = evaluate_sweep(args.sweep, out=where, condition=condition, **options)
                    rows.update({f"{condition} / {name}" if condition else name: row
                                 for name, row in result["configs"].items()})
                else:
                    result = compare(args.runs, out=where, full_baseline=args.full_baseline, condition=condition,
                                     **options)
                    if "protocol" in result:
                        rows[condition or "as trained"] = result["protocol"]
            except protocol.NotApplicable as error:
                print(f"skipped: {error}", file=sys.stderr)
        if len(conditions) > 1 and rows:
            print(f"\nthe test protocol over the conditions ({args.episodes} episodes per seed from {seed}, the "
                  f"{protocol.split_of(seed, args.episodes)} range; 95 % two-level bootstrap intervals):")
            print(protocol.format_rows(rows, "condition / config" if args.sweep is not None else "condition"))
        if out is not None and rows and conditions != [None]:
            write_json(out / protocol.PROTOCOL_FILE, {"seed": seed, "episodes": args.episodes, "skip_seconds": args.skip,
                                                      "split": protocol.split_of(seed, args.episodes), "rows": rows})
            print(f"wrote {(out / protocol.PROTOCOL_FILE).resolve()}")
    except ValueError as error:  # run folders, sweep.json, overrides, conditions: a message, no traceback
        return fail(parser.prog, str(error))
    except OSError as error:  # the output folder cannot be written
        return fail(parser.prog, f"{error.filename or out or args.sweep}: {error.strerror or error}")
    return 0


if __name__ == "__main__":
    sys.exit(main())


__all__ = ["build_parser", "main"]
