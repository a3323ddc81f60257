"""Trained policies in a line, as rl-zoo3's ``rl-trained-agents``: ``load_policy(folder)``.

A folder is a run folder in the safe formats (``policy.pt`` weights, ``vecnormalize.npz``,
``config.yaml``, ``run.json``), the ones the repo ships under ``zoo/`` (``zoo/README.md``:
what each was trained with, by which commit and command) or any ``runs/`` folder::

    policy = load_policy("zoo/ppo_residual_hover_mismatch/seed_0")
    env = policy.make_env()                       # the id, action mode and overrides it was trained on
    obs, info = env.reset(seed=1000)
    obs, reward, terminated, truncated, info = env.step(policy(obs))

It is also the loader that ``python -m odquad_gym.envs.record --policy FOLDER`` finds through the
``odquad_gym.policy_loaders`` entry point (pyproject.toml), since the env layer imports nothing from here.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from . import run_folder as rf
from .config import env_kwargs
from .ppo import make_env


class Policy:
    """A loaded policy: ``policy(obs) -> action`` (deterministic, on raw env observations)."""

    def __init__(self, folder: str | os.PathLike, best: bool = False) -> None:
        manifest = rf.read_manifest(folder)
        self.env_id, self.action_mode = manifest["env_id"], manifest["action_mode"]
        self.env_overrides, self.max_episode_steps = manifest["env_overrides"], manifest["max_episode_steps"]
        env = self.make_env()
        try:
            self.run, self.warnings = rf.load_run(folder, env, self.env_id, best=best)
        finally:
            env.close()

    @property
    def gym_id(self) -> str:
        """The registered id the policy flies (its task in its action mode)."""
        import odquad_gym

        return odquad_gym.env_id_for_mode(self.env_id, self.action_mode)

    @property
    def gym_kwargs(self) -> dict:
        """The ``gym.make`` keywords of its env: the action mode, the overrides and the time limit it was trained with."""
        return env_kwargs(self.action_mode, self.env_overrides, self.max_episode_steps)

    def make_env(self, **overrides):
        """``gym.make`` of the env the policy was trained on; ``overrides`` change its config keys."""
        return make_env(self.env_id, self.action_mode, {**self.env_overrides, **overrides}, self.max_episode_steps)

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        action, _ = self.run.predict(observation, deterministic=True)
        return action

    def __repr__(self) -> str:
        return f"Policy({str(self.run.path)!r}, {self.env_id}, {self.action_mode})"


def load_policy(folder: str | os.PathLike | Path, best: bool = False) -> Policy:
    """The policy of run folder ``folder`` (``best``: its best evaluation's save); a bad folder is a ValueError."""
    return Policy(folder, best)
