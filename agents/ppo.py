"""PPO from a validated training config (:mod:`agents.config`): envs, normalization, model.

* :class:`EnvFactory` makes one monitored ODQuad env (picklable, for ``SubprocVecEnv``;
  in a worker process it ignores SIGINT/SIGTERM so that Ctrl-C in a terminal, which
  signals the whole process group, reaches only the trainer, which then saves and
  closes the workers itself).
* :func:`make_training_env` / :func:`make_eval_env`: the vectorized envs wrapped in
  ``VecNormalize`` as the config's ``normalize`` section says (the eval env never
  updates the statistics and never normalizes rewards; ``EvalCallback`` copies the
  training statistics into it before each evaluation).
* :func:`build_ppo` / :func:`restore_ppo`: the model, with the config's schedules,
  ``policy_kwargs`` (activation by name) and ``policy_init`` (final action layer), new or
  with a saved state (weights, optimizer, counters) of :mod:`agents.run_folder`;
  :func:`build_policy`: the same policy network alone, for evaluation; :func:`load_ppo`:
  SB3's pickled ``model.zip`` (``--trust-pickle`` only).
"""

from __future__ import annotations

import multiprocessing
import signal
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np

from .errors import IncompatibleRunError

ACTIVATION_NAMES = {
    "tanh": "Tanh",
    "relu": "ReLU",
    "elu": "ELU",
    "leaky_relu": "LeakyReLU",
    "gelu": "GELU",
    "silu": "SiLU",
}


# ------------------------------------------------------------------ schedules
def make_schedule(spec: float | Mapping[str, Any] | None):
    """A validated schedule spec -> float (constant) or SB3's ``LinearSchedule`` from ``initial`` at step 0
    (progress_remaining 1) to ``final`` at ``total_timesteps`` (``end_fraction=1``); None stays None."""
    if spec is None or isinstance(spec, (int, float)):
        return None if spec is None else float(spec)
    if spec["type"] == "constant":
        return float(spec["value"])
    if spec["type"] == "linear":
        from stable_baselines3.common.utils import LinearSchedule

        return LinearSchedule(float(spec["initial"]), float(spec["final"]), end_fraction=1.0)
    raise ValueError(f"schedule type {spec['type']!r} is not one of ['constant', 'linear']")


# ------------------------------------------------------------------ envs
def make_env(
    env_id: str, action_mode: str, overrides: Mapping[str, Any] | None = None, max_episode_steps: int | None = None
) -> gym.Env:
    """``gym.make`` with the run's settings (``env_id``'s id for ``action_mode``:
    ``odquad_gym.env_id_for_mode``); a bad override is a ValueError naming ``env_overrides``."""
    import odquad_gym  # registers the ids

    from .config import env_overrides

    # run.json's overrides, a CLI's --override: never the task or the mode (env_id and action_mode say them)
    kwargs: dict[str, Any] = {"action_mode": action_mode, **env_overrides("env_overrides", overrides)}
    if max_episode_steps is not None:
        kwargs["max_episode_steps"] = int(max_episode_steps)
    from odquad_gym.envs.odquad_env import short_time_limit

    try:
        env = gym.make(odquad_gym.env_id_for_mode(env_id, action_mode), **kwargs)
    except ValueError as error:
        raise ValueError(f"env_overrides: {error}") from None
    if short := short_time_limit(getattr(env, "_max_episode_steps", None), env.unwrapped.max_episode_steps):
        env.close()
        raise ValueError(f"max_episode_steps: {short}")
    return env


class EnvFactory:
    """Picklable ``() -> Monitor(gym.make(...))`` for vectorized envs."""

    def __init__(
        self, env_id: str, action_mode: str, overrides: Mapping[str, Any] | None, max_episode_steps: int | None
    ) -> None:
        self.env_id = env_id
        self.action_mode = action_mode
        self.overrides = dict(overrides or {})
        self.max_episode_steps = max_episode_steps

    def __call__(self) -> gym.Env:
        from stable_baselines3.common.monitor import Monitor

        if multiprocessing.parent_process() is not None:
            # a SubprocVecEnv worker: the trainer handles the signals and closes us
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            signal.signal(signal.SIGTERM, signal.SIG_IGN)
            try:
                import torch

                torch.set_num_threads(1)
            except ImportError:  # pragma: no cover
                pass
        return Monitor(make_env(self.env_id, self.action_mode, self.overrides, self.max_episode_steps))


def env_factory(config: Mapping[str, Any]) -> EnvFactory:
    return EnvFactory(config["env_id"], config["action_mode"], config["env_overrides"], config["max_episode_steps"])


def make_vec_env(config: Mapping[str, Any], n_envs: int, vec_env: str, seed: int):
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    if vec_env == "batched":
        from stable_baselines3.common.vec_env import VecMonitor

        from .vec_env import BatchedVecEnv

        try:
            batched = BatchedVecEnv(
                config["env_id"], n_envs, config["action_mode"], config["env_overrides"], config["max_episode_steps"]
            )
        except ValueError as error:
            raise ValueError(f"env_overrides: {error}") from None
        venv = VecMonitor(batched)
        venv.seed(seed)  # env i's first reset uses seed + i
        venv.action_space.seed(seed)
        return venv
    factory = env_factory(config)
    if vec_env == "subproc" and n_envs > 1:
        venv = SubprocVecEnv([factory] * n_envs)
    else:
        venv = DummyVecEnv([factory] * n_envs)
    venv.seed(seed)  # env i's first reset uses seed + i
    venv.action_space.seed(seed)
    return venv


def make_training_env(config: Mapping[str, Any], seed: int, stats=None, stats_path=None):
    """Training VecEnv (config ``n_envs``/``vec_env``) in VecNormalize.

    ``stats`` (arrays of :func:`agents.run_folder.read_stats`, applied by :func:`apply_stats`) resumes saved statistics;
    ``stats_path`` resumes them from SB3's pickle (``--trust-pickle`` only: it runs code).
    """
    from stable_baselines3.common.vec_env import VecNormalize

    venv = make_vec_env(config, config["n_envs"], config["vec_env"], seed)
    norm = config["normalize"]
    if not (norm["obs"] or norm["reward"]):
        return venv
    if stats_path is not None:
        venv = VecNormalize.load(str(stats_path), venv)
        venv.training = True
        venv.norm_obs, venv.norm_reward = norm["obs"], norm["reward"]
        return venv
    venv = VecNormalize(
        venv,
        training=True,
        norm_obs=norm["obs"],
        norm_reward=norm["reward"],
        clip_obs=norm["clip_obs"],
        clip_reward=norm["clip_reward"],
        gamma=config["gamma"],
    )
    if stats is not None:
        try:
            apply_stats(venv, stats, "vecnormalize statistics")
        except ValueError:
            venv.close()
            raise
    return venv


def make_eval_env(config: Mapping[str, Any]):
    """One in-process env for periodic evaluation; statistics frozen (synced from training), raw rewards."""
    from stable_baselines3.common.vec_env import VecNormalize

    # the training env's kind, so that SB3 finds the same wrappers when it copies the statistics
    venv = make_vec_env(config, 1, "batched" if config["vec_env"] == "batched" else "dummy", config["eval"]["seed"])
    norm = config["normalize"]
    if not (norm["obs"] or norm["reward"]):
        return venv
    return VecNormalize(
        venv,
        training=False,
        norm_obs=norm["obs"],
        norm_reward=False,
        clip_obs=norm["clip_obs"],
        clip_reward=norm["clip_reward"],
        gamma=config["gamma"],
    )


def hover_action(env) -> np.ndarray:
    """Full-mode action of the hover command (4 x hover thrust, zero servo torque), in [-1, 1]."""
    base = env.unwrapped
    params = base.params
    lower, upper = params.actuator_lower, params.actuator_upper
    return 2.0 * (params.hover_command - lower) / (upper - lower) - 1.0


# ------------------------------------------------------------------ VecNormalize statistics
def stats_arrays(vec_normalize, num_timesteps: int) -> dict[str, np.ndarray]:
    """The running statistics of a VecNormalize as plain arrays (what :func:`apply_stats` restores)."""
    return {
        "obs_mean": np.asarray(vec_normalize.obs_rms.mean, dtype=np.float64),
        "obs_var": np.asarray(vec_normalize.obs_rms.var, dtype=np.float64),
        "obs_count": np.asarray(vec_normalize.obs_rms.count, dtype=np.float64),
        "ret_mean": np.asarray(vec_normalize.ret_rms.mean, dtype=np.float64),
        "ret_var": np.asarray(vec_normalize.ret_rms.var, dtype=np.float64),
        "ret_count": np.asarray(vec_normalize.ret_rms.count, dtype=np.float64),
        "num_timesteps": np.asarray(num_timesteps, dtype=np.int64),
    }


def apply_stats(vec_normalize, stats: Mapping[str, np.ndarray], where: str) -> None:
    """Fill a freshly built VecNormalize's running statistics from :func:`read_stats`' arrays."""
    for name in ("obs", "ret"):
        rms = getattr(vec_normalize, f"{name}_rms")
        mean, var = stats[f"{name}_mean"], stats[f"{name}_var"]
        if mean.shape != np.shape(rms.mean) or var.shape != np.shape(rms.var):
            raise IncompatibleRunError(
                f"{where}: saved {name} statistics of shape {mean.shape} do not fit the env's {np.shape(rms.mean)}"
            )
        rms.mean, rms.var, rms.count = mean.copy(), var.copy(), float(stats[f"{name}_count"])


# ------------------------------------------------------------------ model
def policy_kwargs(config: Mapping[str, Any]) -> dict[str, Any]:
    from torch import nn

    spec = config["policy_kwargs"]
    arch = spec["net_arch"]
    return {
        "net_arch": dict(arch) if isinstance(arch, Mapping) else list(arch),
        "activation_fn": getattr(nn, ACTIVATION_NAMES[spec["activation_fn"]]),
        "log_std_init": float(spec["log_std_init"]),
        "ortho_init": bool(spec["ortho_init"]),
    }


def ppo_kwargs(config: Mapping[str, Any]) -> dict[str, Any]:
    """Keyword arguments of ``stable_baselines3.PPO`` from the config (policy and env excluded)."""
    return {
        "learning_rate": make_schedule(config["learning_rate"]),
        "n_steps": config["n_steps"],
        "batch_size": config["batch_size"],
        "n_epochs": config["n_epochs"],
        "gamma": config["gamma"],
        "gae_lambda": config["gae_lambda"],
        "clip_range": make_schedule(config["clip_range"]),
        "clip_range_vf": make_schedule(config["clip_range_vf"]),
        "normalize_advantage": config["normalize_advantage"],
        "ent_coef": config["ent_coef"],
        "vf_coef": config["vf_coef"],
        "max_grad_norm": config["max_grad_norm"],
        "use_sde": config["use_sde"],
        "sde_sample_freq": config["sde_sample_freq"],
        "target_kl": config["target_kl"],
        "policy_kwargs": policy_kwargs(config),
        "verbose": config["verbose"],
        "device": config["device"],
    }


def action_net_bias(config: Mapping[str, Any], hover: np.ndarray | None) -> np.ndarray:
    spec = config["policy_init"]["action_net_bias"]
    if spec == "zero":
        return np.zeros(6)
    if spec == "hover":
        if hover is None:
            raise ValueError("policy_init.action_net_bias: 'hover' needs the env's hover command")
        return np.asarray(hover, dtype=float)
    return np.asarray(spec, dtype=float)


def init_action_net(model, gain: float | None, bias: np.ndarray) -> None:
    """Re-initialize the policy's final action layer: orthogonal weights x ``gain`` (None: keep), bias."""
    import torch
    from torch import nn

    layer = model.policy.action_net
    with torch.no_grad():
        if gain is not None:
            if gain == 0.0:
                layer.weight.zero_()
            else:
                nn.init.orthogonal_(layer.weight, gain=gain)
        layer.bias.copy_(torch.as_tensor(bias, dtype=layer.bias.dtype))


def build_ppo(
    config: Mapping[str, Any], env, seed: int, tensorboard_log: str | None = None, hover: np.ndarray | None = None
):
    """A fresh PPO model on ``env`` with the config's hyperparameters and action-layer init."""
    from stable_baselines3 import PPO

    model = PPO(config["policy"], env, seed=seed, tensorboard_log=tensorboard_log, **ppo_kwargs(config))
    init_action_net(model, config["policy_init"]["action_net_gain"], action_net_bias(config, hover))
    return model


def build_policy(config: Mapping[str, Any], observation_space, action_space):
    """The policy network ``PPO(config)`` builds for these spaces (same class and kwargs), on the CPU."""
    from stable_baselines3 import PPO

    policy_class = PPO.policy_aliases[config["policy"]]
    return policy_class(
        observation_space, action_space, lambda _: 0.0, use_sde=config["use_sde"], **policy_kwargs(config)
    )


def restore_ppo(config: Mapping[str, Any], env, state, seed: int, tensorboard_log: str | None = None):
    """A PPO model built from ``config`` on ``env`` with a saved state (:class:`agents.run_folder.SavedState`).

    Restores the policy and optimizer (Adam moments, step) and the step and update counters:
    the run continues where the save left it.
    """
    from stable_baselines3 import PPO

    model = PPO(config["policy"], env, seed=seed, tensorboard_log=tensorboard_log, **ppo_kwargs(config))
    try:
        model.policy.load_state_dict(state.policy)
        model.policy.optimizer.load_state_dict(state.optimizer)
    except (RuntimeError, KeyError, TypeError, ValueError) as error:  # missing keys, shapes, param groups
        raise IncompatibleRunError(
            f"{state.where}: the saved weights do not fit the config's policy ({' '.join(str(error).split())[:200]})"
        ) from None
    model.num_timesteps = state.num_timesteps
    model._n_updates = state.n_updates
    return model


def load_ppo(path, config: Mapping[str, Any], env, tensorboard_log: str | None = None):
    """Load SB3's ``model.zip`` (a pickle: ``--trust-pickle`` only) to continue training on ``env``.

    Schedules are rebuilt from ``config``.
    """
    from stable_baselines3 import PPO

    kwargs = ppo_kwargs(config)
    learning_rate, clip_range = kwargs["learning_rate"], kwargs["clip_range"]
    custom = {
        "learning_rate": learning_rate,
        "clip_range": clip_range,
        "clip_range_vf": kwargs["clip_range_vf"],
        "lr_schedule": learning_rate if callable(learning_rate) else (lambda _: learning_rate),
    }
    model = PPO.load(path, env=env, device=config["device"], custom_objects=custom, tensorboard_log=tensorboard_log)
    # Settings that may change between sessions without changing the policy's shape:
    for key in (
        "n_epochs",
        "batch_size",
        "gamma",
        "gae_lambda",
        "ent_coef",
        "vf_coef",
        "max_grad_norm",
        "target_kl",
        "normalize_advantage",
        "verbose",
    ):
        setattr(model, key, kwargs[key])
    return model
