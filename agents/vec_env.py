"""SB3's ``VecEnv`` over the batched ODQuad vector env (config ``vec_env: batched``).

:class:`BatchedVecEnv` adapts :class:`odquad_gym.vector.ODQuadVectorEnv` (Gymnasium 1.x,
``SAME_STEP`` autoreset) to Stable-Baselines3's conventions, as ``DummyVecEnv`` does for
a list of envs:

* ``step_wait`` returns ``(obs, rewards, dones, infos)``, ``dones = terminated | truncated``,
  and a finished env is already reset: its last observation is ``infos[e]["terminal_observation"]``
  and ``infos[e]["TimeLimit.truncated"]`` is ``truncated and not terminated``;
* ``infos`` is a list of the single env's info dicts (every key), the last step's of a
  finished episode;
* ``seed(s)`` makes env e's next reset use ``s + e``; ``reset_infos`` holds the reset infos.

Episode statistics for SB3's logger come from ``VecMonitor`` around it (``agents.ppo``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn


class BatchedVecEnv(VecEnv):
    """``n_envs`` envs of ``env_id`` stepped by one compiled call (``odquad_gym.vector``)."""

    def __init__(
        self,
        env_id: str,
        n_envs: int,
        action_mode: str,
        overrides: Mapping[str, Any] | None = None,
        max_episode_steps: int | None = None,
    ) -> None:
        import odquad_gym  # registers the ids

        kwargs: dict[str, Any] = {"action_mode": action_mode, **dict(overrides or {})}
        if max_episode_steps is not None:
            kwargs["max_episode_steps"] = int(max_episode_steps)
        self.vector_env = gym.make_vec(
            odquad_gym.env_id_for_mode(env_id, action_mode), num_envs=n_envs, vectorization_mode="vector_entry_point", autoreset_mode=AutoresetMode.SAME_STEP,
            **kwargs,
        )  # fmt: skip
        super().__init__(n_envs, self.vector_env.single_observation_space, self.vector_env.single_action_space)
        self.metadata = self.vector_env.metadata
        self._actions = np.zeros((n_envs, 6), dtype=np.float32)

    def reset(self):
        seeds = [None if seed is None else int(seed) for seed in self._seeds]
        observations, infos = self.vector_env.reset(seed=seeds)
        self.reset_infos = [self.vector_env.env_info(infos, e) for e in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return observations

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        observations, rewards, terminated, truncated, infos = self.vector_env.step(self._actions)
        dones = terminated | truncated
        env_infos = []
        final = infos.get("final_info")
        for e in range(self.num_envs):
            if dones[e]:
                info = self.vector_env.env_info(final, e)
                info["terminal_observation"] = infos["final_obs"][e]
                self.reset_infos[e] = self.vector_env.env_info(infos, e)
            else:
                info = self.vector_env.env_info(infos, e)
            info["TimeLimit.truncated"] = bool(truncated[e] and not terminated[e])
            env_infos.append(info)
        return observations, rewards.astype(np.float32), dones, env_infos

    def close(self) -> None:
        self.vector_env.close()

    # ------------------------------------------------------- SB3's VecEnv methods on the sub-envs
    def _targets(self, indices: VecEnvIndices) -> list:
        return [self.vector_env.envs[i] for i in self._get_indices(indices)]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(env, attr_name) for env in self._targets(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        for env in self._targets(indices):
            setattr(env, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        return [getattr(env, method_name)(*method_args, **method_kwargs) for env in self._targets(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._targets(indices)]  # the sub-envs are bare ODQuadEnv

    def get_images(self):
        return [None for _ in range(self.num_envs)]
