"""The analytic controller as an agent with an SB3-style ``predict`` (docs/baseline.md).

* Residual mode: the env's two-loop controller flies the vehicle and the action is zeros, so the env
  applies the controller's command bit for bit; with / without wrench compensation is the env's
  ``wrench_compensation``.
* Full mode: the action is the observation's ``baseline_command`` (the controller's command mapped
  affinely to [-1, 1], thrust a = 2 u / 12 - 1, torque a = u / 7), that of the last control step of
  the previous policy period: the controller as a zero-order hold at the policy rate with one
  period of delay, the reference for the full-action interface (``agents.evaluate --full-baseline``).

The observation must be the env's own, not a VecNormalize'd one.
"""

from __future__ import annotations

import numpy as np

ACTION_SIZE = 6
# index range of ``baseline_command`` in the v0 layout; BaselineAgent.from_env reads the env's own
DEFAULT_BASELINE_SLICE = slice(32, 38)


class BaselineAgent:
    """SB3-style ``predict(obs, state=None, episode_start=None, deterministic=True) -> (actions, None)``."""

    def __init__(self, action_mode: str = "residual", baseline_slice: slice = DEFAULT_BASELINE_SLICE) -> None:
        if action_mode not in ("residual", "full"):
            raise ValueError(f"action_mode: {action_mode!r} is not one of ['full', 'residual']")
        if baseline_slice.stop - baseline_slice.start != ACTION_SIZE:
            raise ValueError(f"baseline_slice: {baseline_slice} must span {ACTION_SIZE} values")
        self.action_mode = action_mode
        self.baseline_slice = baseline_slice

    @classmethod
    def from_env(cls, env) -> BaselineAgent:
        """The agent for ``env``'s action mode and observation layout."""
        base = env.unwrapped
        return cls(base.action_mode.name, base.layout.slices["baseline_command"])

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        observation = np.asarray(observation, dtype=np.float32)
        if observation.ndim not in (1, 2):
            raise ValueError(f"observation: expected shape (n,) or (batch, n), got {observation.shape}")
        if self.action_mode == "residual":
            return np.zeros((*observation.shape[:-1], ACTION_SIZE), dtype=np.float32), None
        return np.clip(observation[..., self.baseline_slice], -1.0, 1.0).astype(np.float32), None

    def __repr__(self) -> str:
        return f"BaselineAgent(action_mode={self.action_mode!r})"
