"""Agents for the ODQuad envs: the analytic controller as an agent, PPO training and the comparison.

* :class:`agents.baseline.BaselineAgent`: the two-loop controller with an SB3-style
  ``predict(obs, state=None, episode_start=None, deterministic=True) -> (actions, None)``;
* :mod:`agents.config`: training configs (``configs/ppo_*.yaml``), validated;
* :mod:`agents.ppo`: envs, VecNormalize and the PPO model from a config;
* :mod:`agents.training`: the training run behind ``train.py`` (run folder, checkpoints,
  signals, resume);
* :mod:`agents.comparison`: policies vs the analytic controller on the same episodes; its command line
  is :mod:`agents.evaluate` (``python -m agents.evaluate``);
* :mod:`agents.run_folder`: atomic writes, ``run.json``, loading a run
  (its errors, :class:`RunFolderError`, :class:`IncompatibleRunError`, both ``ValueError``, in
  :mod:`agents.errors`).

Imports point down: config, errors < vec_env < ppo < run_folder < comparison < training < sweep
< sweep_eval < evaluate (tests/test_layers.py fails on any import cycle).

Importing ``agents`` imports neither torch nor Stable-Baselines3 (the submodules that
need them import them when called).
"""

from __future__ import annotations

from .baseline import BaselineAgent
from .errors import IncompatibleRunError, RunFolderError

__all__ = ["BaselineAgent", "IncompatibleRunError", "RunFolderError"]
