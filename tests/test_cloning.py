"""Behaviour cloning before PPO (config ``behaviour_cloning``, agents/cloning.py): the config's rules, the DAgger
rounds, the run folder they leave, and a resume that continues the cloned policy instead of cloning again."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
import yaml

from agents import load_policy
from agents import run_folder as rf
from agents.baseline import BaselineAgent
from agents.config import CONFIG_DIR, load_config, validate_config
from agents.ppo import hover_action
from agents.training import train
from tests.conftest import write_training_config

pytestmark = pytest.mark.integration
torch.set_num_threads(1)

CLONING = {"rounds": 2, "steps_per_round": 2000, "epochs": 5, "batch_size": 256, "learning_rate": 1.0e-3}
SMALL_FULL = {
    "env_id": "ODQuad-Hover-v0", "action_mode": "full", "env_overrides": {"episode_duration": 1.0},
    "max_episode_steps": None, "total_timesteps": 0, "n_envs": 4, "vec_env": "batched", "n_steps": 64,
    "batch_size": 64, "n_epochs": 1, "checkpoint_freq": 0, "checkpoint_minutes": 0.0,
    "eval": {"freq": 0, "episodes": 1, "deterministic": True, "seed": 10000},
    "comparison": {"episodes": 0, "seed": 1000}, "behaviour_cloning": CLONING,
    "policy_init": {"action_net_gain": 0.01, "action_net_bias": "hover"},
}


def shipped(name: str) -> dict:
    return yaml.safe_load((CONFIG_DIR / name).read_text())


def test_the_cloning_configs_and_their_refusals():
    for name in ("ppo_full_grasp_bc.yaml", "ppo_full_hover_bc.yaml"):
        config = load_config(CONFIG_DIR / name)
        assert config["action_mode"] == "full" and config["total_timesteps"] == 0
        assert config["behaviour_cloning"]["rounds"] >= 2  # one round of the expert, then DAgger
    raw = shipped("ppo_residual_hover.yaml")
    with pytest.raises(ValueError, match="behaviour_cloning: the expert"):
        validate_config({**raw, "behaviour_cloning": CLONING})  # residual: the expert is zero
    with pytest.raises(ValueError, match="total_timesteps: 0 steps of PPO"):
        validate_config({**raw, "total_timesteps": 0})
    full = shipped("ppo_full_hover_bc.yaml")
    with pytest.raises(ValueError, match="behaviour_cloning.steps_per_round: rounds x steps_per_round"):
        validate_config({**full, "behaviour_cloning": {**CLONING, "rounds": 100, "steps_per_round": 10**7}})
    with pytest.raises(ValueError, match="behaviour_cloning.epochs"):
        validate_config({**full, "behaviour_cloning": {**CLONING, "epochs": 0}})
    # a run folder's config.yaml written before the key reads as no cloning
    old = {key: value for key, value in raw.items() if key != "behaviour_cloning"}
    assert validate_config(old)["behaviour_cloning"] is None


def test_cloning_fits_the_controller_and_a_resume_continues_it(tmp_path, capsys):
    config = write_training_config(tmp_path, "bc", SMALL_FULL)
    result = train(config, run_dir=tmp_path / "run", progress_bar=False, command="pytest", compare=False)
    assert result.status == "finished" and result.num_timesteps == 0
    manifest = json.loads((result.run_dir / rf.MANIFEST_FILE).read_text())
    cloning = manifest["behaviour_cloning"]
    assert [r["flown_by"] for r in cloning["rounds"]] == ["expert", "policy"]
    assert cloning["samples"] == 2 * 2000 and all(r["steps"] == 2000 for r in cloning["rounds"])
    assert cloning["rounds"][-1]["mse"] < 1e-2

    # the cloned policy flies close to the controller on episodes it was not trained on
    policy = load_policy(result.run_dir)
    env = policy.make_env()
    expert, hover = BaselineAgent.from_env(env), hover_action(env)
    gaps, hover_gaps = [], []  # the policy's and a policy that learnt nothing (the hover command) against the expert
    obs, _ = env.reset(seed=1000)
    for _ in range(200):
        label = expert.predict(obs)[0]
        action = policy(obs)
        gaps.append(np.abs(action - label).mean())
        hover_gaps.append(np.abs(hover - label).mean())
        obs, _, terminated, truncated, _ = env.step(action)
        assert not (terminated or truncated)
    env.close()
    assert np.mean(gaps) < 0.2 * np.mean(hover_gaps)

    # a resume with PPO steps continues the cloned weights; it does not clone again
    assert "behaviour cloning round" in capsys.readouterr().out  # the first session cloned
    resumed = train(None, resume=result.run_dir, overrides={"total_timesteps": 256}, progress_bar=False,
                    command="pytest", compare=False)
    assert resumed.status == "finished" and resumed.num_timesteps >= 256
    assert "behaviour cloning round" not in capsys.readouterr().out
    after = json.loads((result.run_dir / rf.MANIFEST_FILE).read_text())
    assert after["behaviour_cloning"] == cloning and len(after["sessions"]) == 2
    assert after["sessions"][1]["start_timesteps"] == 0


def test_cloning_without_normalization_reads_the_env_observations(tmp_path):
    """normalize.obs and .reward off: no VecNormalize, the rounds read the env's own observations."""
    unnormalized = {**SMALL_FULL, "normalize": {"obs": False, "reward": False, "clip_obs": 10.0, "clip_reward": 10.0},
                    "behaviour_cloning": {**CLONING, "rounds": 1, "steps_per_round": 400}}
    result = train(write_training_config(tmp_path, "bc_raw", unnormalized), run_dir=tmp_path / "run",
                   progress_bar=False, command="pytest", compare=False)
    cloning = json.loads((result.run_dir / rf.MANIFEST_FILE).read_text())["behaviour_cloning"]
    assert cloning["samples"] == 400 and np.isfinite(cloning["rounds"][0]["mse"])
