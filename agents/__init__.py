"""Agents for the ODQuad envs: the analytic controller as an agent (:mod:`agents.baseline`), PPO training
(:mod:`agents.training`, behind train.py), trained policies in a line (:func:`agents.zoo.load_policy`), the comparison with the controller (:mod:`agents.comparison`,
``python -m agents.evaluate``) and sweeps on Ray (:mod:`agents.sweep`).

Imports point down: config, errors < vec_env < ppo < run_folder < zoo, comparison < training < sweep < sweep_eval
< evaluate (tests/test_layers.py fails on any import cycle). Importing ``agents`` imports neither torch nor SB3.
"""

from __future__ import annotations

from .baseline import BaselineAgent
from .errors import IncompatibleRunError, RunFolderError
from .zoo import load_policy

__all__ = ["BaselineAgent", "IncompatibleRunError", "RunFolderError", "load_policy"]
