"""SB3's ``VecEnv`` over the batched ODQuad vector env (config ``vec_env: batched``); SB3 has no
adapter for ``gymnasium.vector`` envs.

As ``DummyVecEnv`` does: ``dones = terminated | truncated``, a finished env is already reset (its
last observation in ``infos[e]["terminal_observation"]``, ``infos[e]["TimeLimit.truncated"]``),
``infos`` is a list of the single env's info dicts, ``seed(s)`` makes env e's next reset use
``s + e``. Episode statistics come from ``VecMonitor`` around it (``agents.ppo``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

from .config import env_kwargs


def make_vector(env_id: str, action_mode: str, overrides: Mapping[str, Any] | None, max_episode_steps: int | None,
                num_envs: int, autoreset_mode: AutoresetMode = AutoresetMode.SAME_STEP):
    """``gym.make_vec`` of ``env_id``'s id for ``action_mode`` on the compiled vector env."""
    import odquad_gym

    return gym.make_vec(odquad_gym.env_id_for_mode(env_id, action_mode), num_envs=num_envs,
                        vectorization_mode="vector_entry_point", autoreset_mode=autoreset_mode,
                        **env_kwargs(action_mode, overrides, max_episode_steps))


class BatchedVecEnv(VecEnv):
    """``n_envs`` envs of ``env_id`` stepped by one compiled call (``odquad_gym.vector``)."""

    def __init__(self, env_id: str, n_envs: int, action_mode: str, overrides: Mapping[str, Any] | None = None,
                 max_episode_steps: int | None = None) -> None:
        self.vector_env = make_vector(env_id, action_mode, overrides, max_episode_steps, n_envs)
        super().__init__(n_envs, self.vector_env.single_observation_space, self.vector_env.single_action_space)
        self.metadata = self.vector_env.metadata
        self.actions = np.zeros((n_envs, 6), dtype=np.float32)

    def reset(self):
        observations, infos = self.vector_env.reset(seed=[None if s is None else int(s) for s in self._seeds])
        self.reset_infos = [self.vector_env.env_info(infos, e) for e in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return observations

    def step_async(self, actions: np.ndarray) -> None:
        self.actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        observations, rewards, terminated, truncated, infos = self.vector_env.step(self.actions)
        dones = terminated | truncated
        env_infos = []
        for e in range(self.num_envs):
            if dones[e]:
                info = self.vector_env.env_info(infos["final_info"], e)
                info["terminal_observation"] = infos["final_obs"][e]
                self.reset_infos[e] = self.vector_env.env_info(infos, e)
            else:
                info = self.vector_env.env_info(infos, e)
            info["TimeLimit.truncated"] = bool(truncated[e] and not terminated[e])
            env_infos.append(info)
        return observations, rewards.astype(np.float32), dones, env_infos

    def close(self) -> None:
        self.vector_env.close()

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
        return [False for _ in self._targets(indices)]  # the sub-envs are the vector env's worlds: no gym wrapper

    def get_images(self):
        return [None for _ in range(self.num_envs)]
