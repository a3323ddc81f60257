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

from . import run_folder as rf


def load_policy(folder: str | os.PathLike, best: bool = False) -> rf.LoadedRun:
    """The policy of run folder ``folder`` (``best``: its best evaluation's save); a bad folder is a ValueError."""
    manifest = rf.read_manifest(folder)
    with rf.make_env(manifest["env_id"], *rf.env_settings(manifest)) as env:
        return rf.load_run(folder, env, manifest["env_id"], best=best)[0]
