"""The speed benchmark with the agents layer's row: ``python -m agents.bench [--json FILE] [--quick] [--skip ...]``.

Every row of :mod:`odquad_gym.bench` (the simulator stack), ``ppo_steps_per_s``: SB3 PPO training on
the default config, split into rollout collection and gradient updates, and the share of its wall time
inside ``env.step``, and ``ppo_full_steps_per_s``: the same for the full-mode config. Nothing here is a
test: the machines are shared, so read the medians and the ratios.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

from odquad_gym import bench
from odquad_gym.cli import input_file

from .config import DEFAULT_CONFIG, load_config

PPO_ROWS = (
    ("ppo_steps_per_s", "SB3 PPO learn, default config"),
    ("ppo_collect_steps_per_s", "  of which: rollout collection rate"),
    ("ppo_rollout_fraction", "  share of PPO wall time collecting rollouts (env + policy forward)"),
    ("ppo_env_fraction", "  share of PPO wall time inside env.step (ppo / env steps per s)"),
    ("ppo_full_steps_per_s", "SB3 PPO learn, the full-mode config (--ppo-full-config)"),
    ("ppo_full_collect_steps_per_s", "  of which: rollout collection rate"),
    ("ppo_full_rollout_fraction", "  share of its wall time collecting rollouts"),
)
FULL_CONFIG = DEFAULT_CONFIG.parent / "ppo_full_hover.yaml"


def ppo_steps_per_s(config_path: Path, rollouts: int, config: dict[str, Any] | None = None) -> dict[str, Any]:
    """PPO.learn for ``rollouts`` rollouts of the default config; time split by a callback."""
    from stable_baselines3.common.callbacks import BaseCallback

    class RolloutTimer(BaseCallback):
        rollout_s = started = 0.0

        def _on_rollout_start(self) -> None:
            self.started = time.perf_counter()

        def _on_rollout_end(self) -> None:
            self.rollout_s += time.perf_counter() - self.started

        def _on_step(self) -> bool:
            return True

    from .ppo import build_model, hover_action, make_env, make_training_env

    config = config if config is not None else load_config(config_path)
    with make_env(config["env_id"], config["action_mode"], config["env_overrides"], config["max_episode_steps"]) as probe:
        hover = hover_action(probe)  # a full-mode config's action_net_bias "hover"
    venv = make_training_env(config, seed=0)
    model = build_model(config, venv, seed=0, hover=hover)
    timer = RolloutTimer()
    steps = rollouts * config["n_steps"] * config["n_envs"]
    start = time.perf_counter()
    model.learn(total_timesteps=steps, callback=timer, progress_bar=False)
    wall = time.perf_counter() - start
    venv.close()
    return {"ppo_steps_per_s": steps / wall, "ppo_config": config_path.name,
            "ppo_rollout_fraction": timer.rollout_s / wall, "ppo_collect_steps_per_s": steps / timer.rollout_s,
            "ppo_update_s_per_rollout": (wall - timer.rollout_s) / rollouts}


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = bench.build_parser((*bench.SKIPPABLE, "ppo"))
    parser.prog = "python -m agents.bench"
    parser.add_argument("--ppo-config", type=input_file, default=DEFAULT_CONFIG)
    parser.add_argument("--ppo-full-config", type=input_file, default=FULL_CONFIG)
    args = parser.parse_args(argv)
    configs = {}
    if "ppo" not in args.skip:
        for flag, path in (("--ppo-config", args.ppo_config), ("--ppo-full-config", args.ppo_full_config)):
            try:  # before the benchmark runs: a bad config is one line, not a traceback minutes later
                configs[flag] = load_config(path)
            except ValueError as error:
                parser.error(f"{flag}: {error}")
    results = bench.measure(args)
    if configs:
        results.update(ppo_steps_per_s(args.ppo_config, 1 if args.quick else 3, configs["--ppo-config"]))
        # time inside env.step per PPO step is 1 / env_steps_per_s: its share of the PPO wall time
        results["ppo_env_fraction"] = results["ppo_steps_per_s"] / results["env_steps_per_s"]
        full = ppo_steps_per_s(args.ppo_full_config, 1 if args.quick else 2, configs["--ppo-full-config"])
        results.update({key.replace("ppo_", "ppo_full_", 1): value for key, value in full.items()})
    bench.report(results, args.json, PPO_ROWS)
    return results


if __name__ == "__main__":
    main(sys.argv[1:])
