"""odquad-gym beside three peer drone simulators, measured in interleaved rounds on one machine.

    python benchmarks/peers.py --rotorpy VENV/bin/python --crazyflow VENV/bin/python --gpd VENV/bin/python \
        [--rounds 3] [--json docs/results/peers.json]

Each peer runs in its own virtual environment (its pinned dependencies clash with ours),
through its script in ``benchmarks/peers/`` (one JSON line per measurement):

* RotorPy 3.0.0 (``pip install "rotorpy[batched]==3.0.0"``; plain ``rotorpy`` lacks torchdiffeq):
  ``rtf`` (Multirotor + SE3Control at 1 kHz, ``simulate()``), ``env --n N`` (its ``QuadrotorEnv``,
  100 Hz rigid body), ``ppo`` (SB3 PPO defaults, 1 env);
* Crazyflow 0.4.0 (JAX, CPU): worlds stepped one call per step and 1 s fused in one call, at 1 kHz;
* gym-pybullet-drones 2.1.0 (a local install of the repository, commit 90b178a): ``rtf``
  (CtrlAviary + DSLPIDControl, 1 kHz), ``env`` (HoverAviary).

The machines are shared and noisy, so every round runs odquad-gym's rows and then every
peer's, and the table gives each figure's median over rounds and its ratio to odquad-gym's
figure of the same kind taken in the same rounds. A peer whose interpreter is not given is
left out. Nothing here is a test.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path
from statistics import median
from typing import Any

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))  # the checkout's odquad_gym and agents, when run as a script

from odquad_gym import bench
from odquad_gym.cli import ArgumentParser, int_in, output_file

PEER_SCRIPTS = {"rotorpy": "rotorpy_bench.py", "crazyflow": "crazyflow_bench.py", "gpd": "gpd_bench.py"}
# (peer, key, arguments, the JSON fields to keep)
PEER_RUNS = (
    ("rotorpy", "rotorpy_rtf", ["rtf", "--seconds", "3"], ("rtf",)),
    ("rotorpy", "rotorpy_env_1", ["env", "--n", "1", "--steps", "500"], ("steps_per_s",)),
    ("rotorpy", "rotorpy_env_16", ["env", "--n", "16", "--steps", "300"], ("steps_per_s",)),
    ("rotorpy", "rotorpy_env_256", ["env", "--n", "256", "--steps", "100"], ("steps_per_s",)),
    ("rotorpy", "rotorpy_ppo", ["ppo", "--steps", "4096"], ("ppo_steps_per_s",)),
    ("crazyflow", "crazyflow", ["--n", "1", "64", "1024", "--freq", "1000", "--budget", "2.0"],
     ("step1_rtf_per_world", "stepK_rtf_per_world", "stepK_world_steps_per_s")),
    ("gpd", "gpd_rtf", ["rtf", "--seconds", "3"], ("rtf",)),
    ("gpd", "gpd_env", ["env", "--steps", "1500"], ("steps_per_s", "steps_per_s_excl_reset")),
)
OURS_VECTOR = ((bench.VECTOR_TASKS[0], 16), (bench.VECTOR_TASKS[0], 64), (bench.VECTOR_TASKS[0], 256),
               (bench.VECTOR_TASKS[2], 16), (bench.VECTOR_TASKS[2], 64), (bench.VECTOR_TASKS[2], 256))


def ppo_defaults_steps_per_s(env_id: str, vec_env: str, n_envs: int, steps: int) -> float:
    """SB3 PPO with its own defaults (MlpPolicy, n_steps 2048 per env, CPU, torch threads 1) on
    ``n_envs`` residual envs, the setting of the peers' PPO figures; steps/s of ``learn``."""
    import torch
    from stable_baselines3 import PPO

    from agents.ppo import make_vec_env

    torch.set_num_threads(1)
    config = {"env_id": env_id, "action_mode": "residual", "env_overrides": {}, "max_episode_steps": None}
    venv = make_vec_env(config, n_envs, vec_env, seed=0)
    model = PPO("MlpPolicy", venv, seed=0, device="cpu", verbose=0, n_steps=max(2048 // n_envs, 64))
    start = time.perf_counter()
    model.learn(total_timesteps=steps, progress_bar=False)
    wall = time.perf_counter() - start
    venv.close()
    return model.num_timesteps / wall


def run_peer(python: str, script: str, arguments: list[str]) -> list[dict[str, Any]]:
    """The JSON lines a peer script printed (gym-pybullet-drones prints other lines on stdout too)."""
    result = subprocess.run([python, str(HERE / "peers" / script), *arguments], capture_output=True, text=True,
                            check=False, timeout=900)
    if result.returncode != 0:
        raise RuntimeError(f"{script} {' '.join(arguments)} failed: {result.stderr.strip().splitlines()[-1:]}")
    return [json.loads(line) for line in result.stdout.splitlines() if line.startswith("{")]


def ours() -> dict[str, float]:
    """odquad-gym's rows of one round."""
    rows: dict[str, float] = {}
    rows["odquad_rtf"] = bench.closed_loop(1, 20.0)["closed_loop_rtf"]
    rows["odquad_env_hover"] = bench.env_steps_per_s(1, 1000, env_id=bench.VECTOR_TASKS[0])
    rows["odquad_env_grasp"] = bench.env_steps_per_s(1, 1000, env_id=bench.VECTOR_TASKS[2])
    for env_id, n in OURS_VECTOR:
        rows[f"odquad_vector_{env_id.split('-')[1].lower()}_{n}"] = bench.vector_env_rates(
            env_id, n, max(3200 // n, 12), 1)["steps_per_s"]
    rows["odquad_ppo_hover_1env"] = ppo_defaults_steps_per_s("ODQuad-Hover-v0", "dummy", 1, 4096)
    rows["odquad_ppo_hover_batched16"] = ppo_defaults_steps_per_s("ODQuad-Hover-v0", "batched", 16, 4096)
    return rows


def peers(interpreters: dict[str, str]) -> dict[str, float]:
    rows: dict[str, float] = {}
    for peer, key, arguments, fields in PEER_RUNS:
        if peer not in interpreters:
            continue
        for line in run_peer(interpreters[peer], PEER_SCRIPTS[peer], arguments):
            suffix = f"_{line['n_worlds']}" if "n_worlds" in line else ""
            for field in fields:
                rows[f"{key}{suffix}_{field}"] = float(line[field])
    return rows


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = ArgumentParser(prog="python benchmarks/peers.py", description=__doc__.splitlines()[0])
    for peer in PEER_SCRIPTS:
        parser.add_argument(f"--{peer}", metavar="PYTHON", help=f"the interpreter of {peer}'s virtual environment")
    parser.add_argument("--rounds", type=int_in(1, 20), default=3)
    parser.add_argument("--json", type=output_file, default=None)
    args = parser.parse_args(argv)
    interpreters = {peer: getattr(args, peer) for peer in PEER_SCRIPTS if getattr(args, peer)}
    from odquad_gym.fast.closed_loop import warm_up

    warm_up()
    rounds = []
    for index in range(args.rounds):
        row = ours()
        row.update(peers(interpreters))
        rounds.append(row)
        print(f"round {index + 1}: " + json.dumps({k: round(v, 2) for k, v in row.items()}), flush=True)
    keys = sorted({key for row in rounds for key in row})
    medians = {key: median(row[key] for row in rounds if key in row) for key in keys}
    # ratios within each round, then their median: odquad-gym's figure over the peer's of the same kind
    pairs = {
        "rtf_vs_rotorpy": ("odquad_rtf", "rotorpy_rtf_rtf"),
        "rtf_vs_gpd": ("odquad_rtf", "gpd_rtf_rtf"),
        "rtf_vs_crazyflow_per_call": ("odquad_rtf", "crazyflow_1_step1_rtf_per_world"),
        "rtf_vs_crazyflow_fused": ("odquad_rtf", "crazyflow_1_stepK_rtf_per_world"),
        "env_hover_vs_rotorpy_1": ("odquad_env_hover", "rotorpy_env_1_steps_per_s"),
        "env_hover_vs_gpd": ("odquad_env_hover", "gpd_env_steps_per_s"),
        "vector_grasp_16_vs_rotorpy_16": ("odquad_vector_grasptransport_16", "rotorpy_env_16_steps_per_s"),
        "vector_hover_16_vs_rotorpy_16": ("odquad_vector_hover_16", "rotorpy_env_16_steps_per_s"),
        "vector_hover_256_vs_rotorpy_256": ("odquad_vector_hover_256", "rotorpy_env_256_steps_per_s"),
        "ppo_hover_1env_vs_rotorpy": ("odquad_ppo_hover_1env", "rotorpy_ppo_ppo_steps_per_s"),
    }
    ratios = {}
    for name, (a, b) in pairs.items():
        values = [row[a] / row[b] for row in rounds if a in row and b in row]
        if values:
            ratios[name] = median(values)
    result = {"rounds": rounds, "medians": medians, "ratios": ratios, "machine": bench.machine()}
    print(json.dumps({"medians": medians, "ratios": ratios}, indent=2))
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2))
        print(f"wrote {args.json}")
    return result


if __name__ == "__main__":
    main()
