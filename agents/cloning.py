"""Behaviour cloning of the analytic controller into a full-mode policy, before PPO (config ``behaviour_cloning``).

The expert is :class:`agents.baseline.BaselineAgent`: in full mode the baseline still runs and the
observation carries its command (``baseline_command``), so the expert's label of any visited
observation is read off that observation. That makes DAgger (Ross, Gordon and Bagnell, AISTATS 2011)
free: round 0 flies the expert; every later round flies the policy being trained (its deterministic
action) and labels what it visits, so the policy also learns to recover from its own errors. After each
round the policy's mean action is fitted to all labels so far (mean squared error, Adam); the value
net and ``log_std`` are left as they are, so PPO afterwards explores with the config's
``log_std_init``. The observations go through the training env's VecNormalize, whose statistics the
rounds set before PPO starts.

The `imitation` library's BC is not used: its last release (1.0.1) pins ``gymnasium~=0.29`` and
``stable-baselines3~=2.2.1``, which this project's ``gymnasium>=1.0`` excludes.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from .baseline import BaselineAgent


def policy_mean_parameters(policy) -> list:
    """The weights of the policy's mean action (actor MLP and action layer): what cloning trains."""
    return [*policy.mlp_extractor.policy_net.parameters(), *policy.action_net.parameters()]


def fit_mean_action(policy, observations: np.ndarray, labels: np.ndarray, spec: Mapping[str, Any],
                    rng: np.random.Generator) -> float:
    """``spec["epochs"]`` passes of Adam over minibatches of (normalized observation, expert action); the last
    epoch's mean squared error."""
    import torch

    optimizer = torch.optim.Adam(policy_mean_parameters(policy), lr=spec["learning_rate"])
    inputs = torch.as_tensor(observations, dtype=torch.float32)
    targets = torch.as_tensor(labels, dtype=torch.float32)
    policy.set_training_mode(True)
    for _ in range(spec["epochs"]):  # at least one (the config's rule)
        loss_sum, batches = 0.0, 0
        for batch in np.array_split(rng.permutation(len(inputs)), max(len(inputs) // spec["batch_size"], 1)):
            mean = policy.get_distribution(inputs[batch]).distribution.mean
            loss = torch.nn.functional.mse_loss(mean, targets[batch])
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            loss_sum, batches = loss_sum + loss.item(), batches + 1
    policy.set_training_mode(False)
    return loss_sum / batches


def clone_expert(model, venv, spec: Mapping[str, Any], seed: int) -> dict[str, Any]:
    """DAgger rounds on ``venv`` (the training VecNormalize) into ``model.policy``; what happened, for run.json."""
    from stable_baselines3.common.vec_env import VecNormalize

    expert = BaselineAgent("full", venv.get_attr("layout", [0])[0].slices["baseline_command"])
    normalizing = isinstance(venv, VecNormalize)  # else (normalize.obs and .reward off) the env's own observations
    rng = np.random.default_rng(seed)
    steps = max(spec["steps_per_round"] // venv.num_envs, 1)
    observations, labels, rounds, start = [], [], [], time.monotonic()
    normalized = venv.reset()
    for round_index in range(spec["rounds"]):
        raw_observations, round_labels, ended = [], [], 0
        for _ in range(steps):
            raw = venv.get_original_obs() if normalizing else normalized
            label = expert.predict(raw)[0]
            action = label if round_index == 0 else model.policy.predict(normalized, deterministic=True)[0]
            raw_observations.append(raw)
            round_labels.append(label)
            normalized, _, dones, infos = venv.step(action)
            ended += sum(bool(info["termination_reason"]) for info, done in zip(infos, dones, strict=True) if done)
        observations.append(np.concatenate(raw_observations))
        labels.append(np.concatenate(round_labels))
        inputs = np.concatenate(observations)
        loss = fit_mean_action(model.policy, venv.normalize_obs(inputs) if normalizing else inputs,
                               np.concatenate(labels), spec, rng)
        rounds.append({"flown_by": "expert" if round_index == 0 else "policy", "steps": steps * venv.num_envs,
                       "terminated_episodes": ended, "mse": loss})
        print(f"[train] behaviour cloning round {round_index + 1}/{spec['rounds']} ({rounds[-1]['flown_by']}): "
              f"{steps * venv.num_envs} steps, {ended} episodes terminated, mse {loss:.2e}", flush=True)
    return {"rounds": rounds, "samples": int(sum(len(o) for o in observations)),
            "seconds": round(time.monotonic() - start, 1)}
