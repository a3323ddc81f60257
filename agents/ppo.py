"""PPO (or SAC) from a validated training config (:mod:`agents.config`): envs, VecNormalize, the model.

The eval env never updates the statistics and never normalizes rewards (``EvalCallback``
copies the training statistics into it before each evaluation).
"""

from __future__ import annotations

import functools
import multiprocessing
import signal
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np

from .config import env_kwargs
from .errors import IncompatibleRunError

ACTIVATION_NAMES = {"tanh": "Tanh", "relu": "ReLU", "elu": "ELU", "leaky_relu": "LeakyReLU", "gelu": "GELU",
                    "silu": "SiLU"}
PPO_KEYS = ("n_steps", "batch_size", "n_epochs", "gamma", "gae_lambda", "normalize_advantage", "ent_coef", "vf_coef",
            "max_grad_norm", "use_sde", "sde_sample_freq", "target_kl", "verbose", "device")
STATS_KEYS = ("obs_mean", "obs_var", "obs_count", "ret_mean", "ret_var", "ret_count", "num_timesteps")


def make_schedule(spec: float | Mapping[str, Any] | None):
    """A validated schedule -> float, or SB3's ``LinearSchedule`` from ``initial`` at step 0 to ``final`` at the end."""
    if spec is None or isinstance(spec, (int, float)):
        return None if spec is None else float(spec)
    if spec["type"] == "constant":
        return float(spec["value"])
    from stable_baselines3.common.utils import LinearSchedule

    return LinearSchedule(float(spec["initial"]), float(spec["final"]), end_fraction=1.0)


def make_env(env_id: str, action_mode: str, overrides: Mapping[str, Any] | None = None,
             max_episode_steps: int | None = None) -> gym.Env:
    """``gym.make`` of ``env_id``'s id for ``action_mode``; a bad override is a ValueError naming ``env_overrides``."""
    import odquad_gym
    from odquad_gym.envs.odquad_env import short_time_limit

    kwargs = env_kwargs(action_mode, overrides, max_episode_steps)
    try:
        env = gym.make(odquad_gym.env_id_for_mode(env_id, action_mode), **kwargs)
    except ValueError as error:
        raise ValueError(f"env_overrides: {error}") from None
    # gym.make records the TimeLimit it wraps in the spec
    if short := short_time_limit(env.spec.max_episode_steps, env.unwrapped.max_episode_steps):
        env.close()
        raise ValueError(f"max_episode_steps: {short}")
    return env


class EnvFactory:
    """Picklable ``() -> Monitor(make_env(...))``. In a ``SubprocVecEnv`` worker it ignores SIGINT/SIGTERM:
    Ctrl-C signals the whole process group, and the trainer saves and closes the workers itself."""

    def __init__(self, config: Mapping[str, Any]) -> None:
        self.args = (config["env_id"], config["action_mode"], dict(config["env_overrides"]), config["max_episode_steps"])

    def __call__(self) -> gym.Env:
        from stable_baselines3.common.monitor import Monitor

        if multiprocessing.parent_process() is not None:
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            signal.signal(signal.SIGTERM, signal.SIG_IGN)
            import torch

            torch.set_num_threads(1)
        return Monitor(make_env(*self.args))


def make_vec_env(config: Mapping[str, Any], n_envs: int, vec_env: str, seed: int):
    """``n_envs`` envs of the config as SB3's ``VecEnv`` of kind ``vec_env``; env i's first reset uses ``seed + i``."""
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor

    if vec_env == "batched":
        from .vec_env import BatchedVecEnv

        try:
            venv = VecMonitor(BatchedVecEnv(config["env_id"], n_envs, config["action_mode"], config["env_overrides"],
                                            config["max_episode_steps"]))
        except ValueError as error:
            raise ValueError(f"env_overrides: {error}") from None
    else:
        kind = SubprocVecEnv if vec_env == "subproc" and n_envs > 1 else DummyVecEnv
        venv = kind([EnvFactory(config)] * n_envs)
    venv.seed(seed)
    venv.action_space.seed(seed)
    return venv


def normalized(config: Mapping[str, Any], venv, training: bool):
    """``venv`` in the config's VecNormalize (frozen and with raw rewards unless ``training``), or as it is."""
    from stable_baselines3.common.vec_env import VecNormalize

    norm = config["normalize"]
    if not (norm["obs"] or norm["reward"]):
        return venv
    return VecNormalize(venv, training=training, norm_obs=norm["obs"], norm_reward=norm["reward"] and training,
                        clip_obs=norm["clip_obs"], clip_reward=norm["clip_reward"], gamma=config["gamma"])


def make_training_env(config: Mapping[str, Any], seed: int, stats: Mapping[str, np.ndarray] | None = None):
    """The training VecEnv (``n_envs`` x ``vec_env``) in VecNormalize; ``stats`` (saved arrays) resumes its statistics."""
    venv = normalized(config, make_vec_env(config, config["n_envs"], config["vec_env"], seed), training=True)
    if stats is not None and (config["normalize"]["obs"] or config["normalize"]["reward"]):
        try:
            apply_stats(venv, stats, "vecnormalize statistics")
        except ValueError:
            venv.close()
            raise
    return venv


def make_eval_env(config: Mapping[str, Any]):
    """One in-process env for the periodic evaluation, of the training env's kind (SB3 copies the statistics)."""
    kind = "batched" if config["vec_env"] == "batched" else "dummy"
    return normalized(config, make_vec_env(config, 1, kind, config["eval"]["seed"]), training=False)


def hover_action(env) -> np.ndarray:
    """Full-mode action of the hover command (4 x hover thrust, zero servo torque), in [-1, 1]."""
    params = env.unwrapped.params
    return 2.0 * (params.hover_command - params.actuator_lower) / (params.actuator_upper - params.actuator_lower) - 1.0


def stats_arrays(vec_normalize, num_timesteps: int) -> dict[str, np.ndarray]:
    """A VecNormalize's running statistics as plain arrays (what :func:`apply_stats` restores)."""
    obs, ret = vec_normalize.obs_rms, vec_normalize.ret_rms
    values = (obs.mean, obs.var, obs.count, ret.mean, ret.var, ret.count)
    arrays = {key: np.asarray(value, dtype=np.float64) for key, value in zip(STATS_KEYS, values)}
    return {**arrays, "num_timesteps": np.asarray(num_timesteps, dtype=np.int64)}


def apply_stats(vec_normalize, stats: Mapping[str, np.ndarray], where: str) -> None:
    for name in ("obs", "ret"):
        rms = getattr(vec_normalize, f"{name}_rms")
        mean, var = stats[f"{name}_mean"], stats[f"{name}_var"]
        if mean.shape != np.shape(rms.mean) or var.shape != np.shape(rms.var):
            raise IncompatibleRunError(
                f"{where}: saved {name} statistics of shape {mean.shape} do not fit the env's {np.shape(rms.mean)}")
        rms.mean, rms.var, rms.count = mean.copy(), var.copy(), float(stats[f"{name}_count"])


def policy_kwargs(config: Mapping[str, Any]) -> dict[str, Any]:
    from torch import nn

    spec = config["policy_kwargs"]
    arch = spec["net_arch"]
    if isinstance(arch, Mapping):  # SAC names its critics' layers qf
        arch = {"pi": arch["pi"], "qf": arch["vf"]} if config["algorithm"] == "sac" else dict(arch)
    kwargs = {"net_arch": arch if isinstance(arch, Mapping) else list(arch),
              "activation_fn": getattr(nn, ACTIVATION_NAMES[spec["activation_fn"]]),
              "log_std_init": float(spec["log_std_init"])}
    return kwargs if config["algorithm"] == "sac" else {**kwargs, "ortho_init": bool(spec["ortho_init"])}


@functools.cache
def algorithm_class(name: str = "ppo"):
    """SB3's PPO or SAC with its update counter public: ``n_updates`` (TensorBoard's ``train/n_updates``), which
    a save records and a resume restores. SB3 keeps the counter private, with no getter or setter."""
    from stable_baselines3 import PPO, SAC

    class Counted:
        @property
        def n_updates(self) -> int:
            """Gradient updates so far."""
            return int(self._n_updates)

        @n_updates.setter
        def n_updates(self, value: int) -> None:
            self._n_updates = int(value)

    return type(f"Run{name.upper()}", (Counted, {"ppo": PPO, "sac": SAC}[name]), {})


def new_model(config: Mapping[str, Any], env, seed: int, tensorboard_log: str | None = None):
    learner = algorithm_class(config["algorithm"])
    common = {"seed": seed, "tensorboard_log": tensorboard_log, "policy_kwargs": policy_kwargs(config),
              "learning_rate": make_schedule(config["learning_rate"]), "verbose": config["verbose"],
              "device": config["device"]}
    if config["algorithm"] == "sac":
        return learner(config["policy"], env, batch_size=config["batch_size"], gamma=config["gamma"], **common,
                       **config["sac"])
    schedules = {key: make_schedule(config[key]) for key in ("clip_range", "clip_range_vf")}
    return learner(config["policy"], env, **common, **schedules,
                   **{key: config[key] for key in PPO_KEYS if key not in common})


def action_layers(policy) -> tuple[Any, Any | None]:
    """The final layer of the policy's mean action, and SAC's state-dependent log-std layer (None for PPO)."""
    actor = getattr(policy, "actor", None)
    return (actor.mu, actor.log_std) if actor is not None else (policy.action_net, None)


def build_model(config: Mapping[str, Any], env, seed: int, tensorboard_log: str | None = None,
                hover: np.ndarray | None = None):
    """A fresh model; its final action layer re-initialized as ``policy_init`` says (SAC's log-std layer to
    ``log_std_init`` everywhere, PPO's own starting std, which SB3 leaves to gSDE alone)."""
    import torch
    from torch import nn

    model = new_model(config, env, seed, tensorboard_log)
    gain, bias = config["policy_init"]["action_net_gain"], config["policy_init"]["action_net_bias"]
    if bias == "hover" and hover is None:
        raise ValueError("policy_init.action_net_bias: 'hover' needs the env's hover command")
    bias = np.zeros(6) if bias == "zero" else hover if bias == "hover" else bias
    layer, log_std = action_layers(model.policy)
    with torch.no_grad():
        if gain == 0.0:
            layer.weight.zero_()
        elif gain is not None:
            nn.init.orthogonal_(layer.weight, gain=gain)
        layer.bias.copy_(torch.as_tensor(np.asarray(bias, dtype=float), dtype=layer.bias.dtype))
        if log_std is not None:
            log_std.weight.zero_()
            log_std.bias.fill_(float(config["policy_kwargs"]["log_std_init"]))
    return model


def build_policy(config: Mapping[str, Any], observation_space, action_space):
    """The policy network the config's model builds for these spaces, on the CPU, for evaluation."""
    learner = algorithm_class(config["algorithm"])
    extra = {} if config["algorithm"] == "sac" else {"use_sde": config["use_sde"]}
    return learner.policy_aliases[config["policy"]](observation_space, action_space, lambda _: 0.0,
                                                    **extra, **policy_kwargs(config))


def optimizers(model) -> dict[str, Any]:
    """The model's torch optimizers by name: ``policy`` (PPO's, SAC's actor's), SAC's ``critic`` and, with a
    learned entropy coefficient, ``ent_coef``."""
    if not hasattr(model, "critic"):
        return {"policy": model.policy.optimizer}
    found = {"policy": model.actor.optimizer, "critic": model.critic.optimizer}
    return found if model.ent_coef_optimizer is None else {**found, "ent_coef": model.ent_coef_optimizer}


def restore_model(config: Mapping[str, Any], env, state, seed: int, tensorboard_log: str | None = None):
    """A model with a saved state (:class:`agents.run_folder.SavedState`): weights, Adam's moments, counters
    (SAC: its entropy coefficient too; the replay buffer is not saved, so it starts empty)."""
    import torch

    model = new_model(config, env, seed, tensorboard_log)
    try:
        model.policy.load_state_dict(state.policy)
        saved = {"policy": state.optimizer, **state.optimizers}
        for name, optimizer in optimizers(model).items():
            optimizer.load_state_dict(saved[name])
        if state.log_ent_coef is not None and getattr(model, "log_ent_coef", None) is not None:
            with torch.no_grad():
                model.log_ent_coef.copy_(state.log_ent_coef)
    except (RuntimeError, KeyError, TypeError, ValueError) as error:  # missing keys, shapes, param groups
        raise IncompatibleRunError(f"{state.where}: the saved weights do not fit the config's policy "
                                   f"({' '.join(str(error).split())[:200]})") from None
    model.num_timesteps = state.num_timesteps
    model.n_updates = state.n_updates
    return model
