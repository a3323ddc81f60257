"""Training configs (``configs/ppo_*.yaml``): one flat YAML mapping, rl-baselines3-zoo style.

Every key is required, unknown keys are refused, every value is checked; errors are
``ValueError`` naming the key (``normalize.clip_obs: ...``). Nothing is ``eval``'ed: a
schedule is a number or ``{type: constant, value}`` / ``{type: linear, initial, final}``,
``activation_fn`` a name, ``net_arch`` a list of sizes or ``{pi, vf}``. ``policy_init`` sets
the final action layer (``action_net_gain``: orthogonal gain, null keeps SB3's;
``action_net_bias``: ``zero``, ``hover`` or 6 numbers). ``3e-4`` (no dot) is a string to
YAML 1.1 and is refused with a hint to write ``3.0e-4``. docs/training.md lists the keys.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from itertools import pairwise
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from odquad_gym.config import CONFIG_DIR, boolean, choice, did_you_mean, integer, load_yaml, number, optional, quote
from odquad_gym.envs.env_config import MAX_OBSERVATION_HISTORY

from .protocol import check_training_seeds

DEFAULT_CONFIG = CONFIG_DIR / "ppo_residual_hover_mismatch.yaml"
Validator = Callable[[str, Any], Any]

ACTIVATIONS = ("tanh", "relu", "elu", "leaky_relu", "gelu", "silu")
ALGORITHMS = ("ppo", "sac")
VEC_ENVS = ("batched", "dummy", "subproc")
MAX_SEED = 2**31 - 1
MAX_ENVS = 256
MAX_TIMESTEPS = 2**53  # SB3 and TensorBoard count steps in int64: sums of these stay far from overflow
MAX_EPISODE_STEPS = 2**31 - 1
# torch stores tensors uncompressed: the file size bounds what loading allocates (a config's policy is < 1 MB)
MAX_ARTIFACT_BYTES = 1 << 30
MAX_ROLLOUT_BYTES = 1 << 30  # SB3's rollout buffer: per step the observation, the action and 6 float32
POLICY_FILE_BYTES_PER_PARAMETER = 12  # policy.pt: each weight and Adam's two moments, float32
OBSERVATION_SIZE_BOUND = 128  # per policy step of observation_history (the envs' observations have 44 values)
ACTION_SIZE = 6
ENV_PREFIX = "ODQuad-"
CLI_OVERRIDES = ("total_timesteps", "seed", "n_envs", "vec_env")
# gym.make arguments that the run's own keys set (an override would switch task or mode under the id's limit)
RESERVED_OVERRIDES = {"task": "env_id", "env_id": "env_id", "action_mode": "action_mode",
                      "max_episode_steps": "max_episode_steps"}


def mapping(schema: Mapping[str, Validator]) -> Validator:
    def check(key: str, value: Any) -> dict:
        if not isinstance(value, Mapping):
            raise ValueError(f"{key}: expected a mapping with keys {sorted(schema)}, got {quote(value)}")
        return check_section(value, schema, key)

    return check


def schedule(low: float = 0.0, high: float = np.inf) -> Validator:
    """A number or {type: constant, value} / {type: linear, initial, final}."""
    positive = number(low, high, low_open=True)

    def check(key: str, value: Any) -> float | dict:
        if not isinstance(value, Mapping):
            return positive(key, value)
        kind = value.get("type")
        if kind == "constant":
            return check_section(value, {"type": choice("constant"), "value": positive}, key)
        if kind == "linear":
            return check_section(value, {"type": choice("linear"), "initial": positive, "final": number(0.0, high)}, key)
        raise ValueError(f"{key}.type: {quote(kind)} is not one of ['constant', 'linear']")

    return check


def layers(key: str, value: Any) -> list[int]:
    if not isinstance(value, list) or not value:
        raise ValueError(f"{key}: expected a non-empty list of layer sizes, got {quote(value)}")
    return [integer(1, 4096)(f"{key}[{i}]", size) for i, size in enumerate(value)]


def net_arch(key: str, value: Any) -> list[int] | dict[str, list[int]]:
    return check_section(value, {"pi": layers, "vf": layers}, key) if isinstance(value, Mapping) else layers(key, value)


def action_bias(key: str, value: Any) -> str | list[float]:
    if isinstance(value, str):
        return choice("zero", "hover")(key, value)
    if not isinstance(value, list) or len(value) != ACTION_SIZE:
        raise ValueError(f"{key}: expected 'zero', 'hover' or a list of 6 numbers in [-1, 1], got {quote(value)}")
    return [number(-1.0, 1.0)(f"{key}[{i}]", v) for i, v in enumerate(value)]


def auto_or(validate: Validator) -> Validator:
    """``"auto"`` (SB3's own choice) or what ``validate`` accepts."""

    def check(key: str, value: Any) -> Any:
        return value if value == "auto" else validate(key, value)

    return check


def entropy_coefficient(key: str, value: Any) -> str | float:
    """SAC's ``ent_coef``: a number, ``auto`` (learned from 1) or ``auto_<x>`` (learned from x > 0), as SB3 takes it."""
    if isinstance(value, str) and value.startswith("auto_"):
        try:
            initial = float(value[len("auto_"):])
        except ValueError:
            initial = -1.0
        if not 0.0 < initial <= 1e3:
            raise ValueError(f"{key}: {quote(value)} is not auto_<x> with 0 < x <= 1000, e.g. auto_0.1")
        return value
    return auto_or(number(0.0, 1e3))(key, value)


def env_id(key: str, value: Any) -> str:
    import gymnasium as gym

    import odquad_gym  # noqa: F401 - registers the ids

    known = sorted(k for k in gym.registry if k.startswith(ENV_PREFIX))
    if not isinstance(value, str) or value not in known:
        raise ValueError(f"{key}: {quote(value)} is not an ODQuad environment{did_you_mean(value, known)}; ids: {known}")
    return value


def env_overrides(key: str, value: Any) -> dict:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ValueError(f"{key}: expected a mapping of env config keys, got {quote(value)}")
    overrides = {str(k): v for k, v in value.items()}
    for name, owner in RESERVED_OVERRIDES.items():
        if name in overrides:
            raise ValueError(f"{key}.{name}: {quote(overrides[name])} is not an env config key; "
                             f"the run's {owner} sets it (one id per task and action mode)")
    return overrides


SCHEMA: dict[str, Validator] = {
    "env_id": env_id,
    "action_mode": choice("residual", "full"),
    "env_overrides": env_overrides,
    "max_episode_steps": optional(integer(1, MAX_EPISODE_STEPS)),
    "seed": integer(0, MAX_SEED),
    "total_timesteps": integer(0, MAX_TIMESTEPS),  # 0: behaviour cloning only
    "n_envs": integer(1, MAX_ENVS),
    "vec_env": choice(*VEC_ENVS),
    "torch_threads": optional(integer(1, 256)),
    "device": choice("cpu", "auto", "cuda"),  # cuda needs a GPU where it trains, not where it is read
    "verbose": integer(0, 2),
    "normalize": mapping({"obs": boolean(), "reward": boolean(), "clip_obs": number(0.0, low_open=True),
                          "clip_reward": number(0.0, low_open=True)}),
    # freq: total env steps between evaluations, 0 = off
    "eval": mapping({"freq": integer(0), "episodes": integer(1), "deterministic": boolean(),
                     "seed": integer(0, MAX_SEED)}),
    "checkpoint_freq": integer(0, MAX_TIMESTEPS),  # total env steps between checkpoints; 0 = off
    "checkpoint_minutes": number(0.0, 7 * 24 * 60.0),  # wall-clock minutes between checkpoints; 0 = off
    "comparison": mapping({"episodes": integer(0), "seed": integer(0, MAX_SEED)}),  # train.py's final table
    # stable_baselines3.PPO's keyword arguments
    "policy": choice("MlpPolicy"),
    "learning_rate": schedule(high=1.0),  # Adam's step size: PPO's are ~1e-4 (1e300 trained NaNs)
    "n_steps": integer(1),
    "batch_size": integer(1),
    "n_epochs": integer(1),
    "gamma": number(0.0, 1.0, low_open=True),
    "gae_lambda": number(0.0, 1.0),
    "clip_range": schedule(),
    "clip_range_vf": optional(schedule()),
    "normalize_advantage": boolean(),
    "ent_coef": number(0.0),
    "vf_coef": number(0.0),
    "max_grad_norm": number(0.0, low_open=True),
    "use_sde": boolean(),
    "sde_sample_freq": integer(-1),
    "target_kl": optional(number(0.0, low_open=True)),
    "policy_kwargs": mapping({"net_arch": net_arch, "activation_fn": choice(*ACTIVATIONS),
                              "log_std_init": number(-20.0, 5.0), "ortho_init": boolean()}),
    "policy_init": mapping({"action_net_gain": optional(number(0.0)), "action_net_bias": action_bias}),
    # the learner: PPO (the keys above) or SAC (its own keys in sac, and learning_rate, batch_size, gamma,
    # policy_kwargs, policy_init of the keys above), on the same envs; ent_coef and target_entropy: a number or
    # auto (SB3's: learned from 1 or, auto_<x>, from x; target -6)
    "algorithm": choice(*ALGORITHMS),
    "sac": optional(mapping({"buffer_size": integer(1, MAX_TIMESTEPS), "learning_starts": integer(0, MAX_TIMESTEPS),
                             "tau": number(0.0, 1.0, low_open=True), "train_freq": integer(1),
                             "gradient_steps": integer(1, 1000), "ent_coef": entropy_coefficient,
                             "target_entropy": auto_or(number(-1e3, 1e3))})),
    # before PPO, DAgger rounds of the analytic controller into the policy (agents.cloning); null = off
    "behaviour_cloning": optional(mapping({"rounds": integer(1, 100), "steps_per_round": integer(1, MAX_TIMESTEPS),
                                           "epochs": integer(1, 1000), "batch_size": integer(1),
                                           "learning_rate": number(0.0, 1.0, low_open=True)})),
}
# keys a config may leave out (run folders written before them stay readable), with the value they then take
OPTIONAL_KEYS: dict[str, Any] = {"behaviour_cloning": None, "algorithm": "ppo", "sac": None}


def check_section(data: Mapping[str, Any], schema: Mapping[str, Validator], where: str) -> dict[str, Any]:
    prefix = f"{where}." if where else ""
    unknown = sorted(set(map(str, data)) - set(schema))
    if unknown:
        raise ValueError(f"{prefix}{quote(unknown[0])[1:-1]}: unknown key{did_you_mean(unknown[0], schema)}; "
                         f"allowed keys{' in ' + where if where else ''}: {sorted(schema)}")
    missing = [key for key in schema if key not in data]
    if missing:
        raise ValueError(f"{prefix}{missing[0]}: missing key (every key is explicit in a training config)")
    return {key: schema[key](f"{prefix}{key}", data[key]) for key in schema}


def policy_parameters(net_arch: list[int] | Mapping[str, list[int]], observation_size: int, action_size: int,
                      algorithm: str = "ppo") -> int:
    """The parameters of SB3's MlpPolicy of ``net_arch``: PPO's actor, critic and log_std; SAC's actor (mean and
    log_std layers) and its two Q-nets of the observation and action, each with a target copy."""
    pi, vf = (net_arch["pi"], net_arch["vf"]) if isinstance(net_arch, Mapping) else (net_arch, net_arch)

    def chain(sizes: list[int], out: int, inputs: int = observation_size) -> int:
        return sum((a + 1) * b for a, b in pairwise([inputs, *sizes, out]))

    if algorithm == "sac":
        return chain(pi, 2 * action_size) + 4 * chain(vf, 1, observation_size + action_size)
    return chain(pi, action_size) + chain(vf, 1) + action_size


def validate_config(raw: Mapping[str, Any], where: str = "config") -> dict[str, Any]:
    """The checked config (plain YAML types); ValueError naming the first bad key."""
    if not isinstance(raw, Mapping):
        raise ValueError(f"{where}: expected a mapping, got {type(raw).__name__}")
    try:
        config = check_section({**OPTIONAL_KEYS, **raw}, SCHEMA, "")
    except ValueError as error:
        raise ValueError(f"{where}: {error}") from None
    try:
        check_training_seeds(config)  # the test range is for reported rows alone
    except ValueError as error:
        raise ValueError(f"{where}: {error}") from None
    cloning = config["behaviour_cloning"]
    history = config["env_overrides"].get("observation_history", 1)  # checked by the env; bounded here
    steps = history if isinstance(history, int) and 1 <= history <= MAX_OBSERVATION_HISTORY else MAX_OBSERVATION_HISTORY
    observation_bound = OBSERVATION_SIZE_BOUND * steps
    if config["total_timesteps"] == 0 and cloning is None:
        raise ValueError(f"{where}: total_timesteps: 0 steps of PPO is a run only with behaviour_cloning")
    if cloning is not None:
        if config["action_mode"] != "full":
            raise ValueError(f"{where}: behaviour_cloning: the expert is the controller's command that full actions "
                             "replace; a residual policy has nothing to clone (its expert is zero)")
        samples = cloning["rounds"] * cloning["steps_per_round"]
        if 4 * samples * (observation_bound + ACTION_SIZE) > MAX_ROLLOUT_BYTES:
            raise ValueError(f"{where}: behaviour_cloning.steps_per_round: rounds x steps_per_round = {samples} "
                             f"samples would take more than {MAX_ROLLOUT_BYTES / 2**30:g} GiB; lower either")
    if (config["algorithm"] == "sac") != (config["sac"] is not None):
        raise ValueError(f"{where}: sac: give the sac section exactly when algorithm is sac "
                         f"(algorithm {config['algorithm']!r}, sac {quote(config['sac'])})")
    if config["algorithm"] == "sac":
        if cloning is not None:
            raise ValueError(f"{where}: behaviour_cloning: fits PPO's mean action; with algorithm sac set it to null")
        replay_bytes = 4 * config["sac"]["buffer_size"] * (2 * observation_bound + ACTION_SIZE + 2)
        if replay_bytes > MAX_ROLLOUT_BYTES:
            raise ValueError(f"{where}: sac.buffer_size: a replay buffer of {config['sac']['buffer_size']} steps would "
                             f"take ~{replay_bytes / 2**30:.1f} GiB, more than {MAX_ROLLOUT_BYTES / 2**30:g} GiB")
    buffer = config["n_steps"] * config["n_envs"]
    if buffer < 2:
        raise ValueError(f"{where}: n_steps: n_steps x n_envs = {buffer} must be > 1")
    rollout_bytes = 4 * buffer * (observation_bound + ACTION_SIZE + 6)
    if rollout_bytes > MAX_ROLLOUT_BYTES:
        raise ValueError(f"{where}: n_steps: the rollout of n_steps x n_envs = {buffer} steps would take "
                         f"~{rollout_bytes / 2**30:.1f} GiB, more than {MAX_ROLLOUT_BYTES / 2**30:g} GiB; "
                         "lower n_steps or n_envs")
    # what --resume and evaluate read back is bounded: the policy must fit (the envs' observations taken as 128)
    arch = config["policy_kwargs"]["net_arch"]
    parameters = policy_parameters(arch, observation_bound, ACTION_SIZE, config["algorithm"])
    size = POLICY_FILE_BYTES_PER_PARAMETER * parameters
    if size > MAX_ARTIFACT_BYTES:
        raise ValueError(f"{where}: policy_kwargs.net_arch: {quote(arch)} has {parameters} parameters: its "
                         f"policy.pt would be ~{size / 2**30:.2f} GiB, more than the {MAX_ARTIFACT_BYTES / 2**30:g} "
                         "GiB that --resume and evaluate read; use fewer or narrower layers")
    if config["algorithm"] == "ppo" and config["batch_size"] > buffer:
        raise ValueError(f"{where}: batch_size: {config['batch_size']} is larger than the rollout "
                         f"(n_steps x n_envs = {buffer})")
    return config


def load_config(path: str | Path, overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Read, apply CLI ``overrides`` (``None`` values ignored) and validate a training config."""
    path = Path(path)
    if not path.exists():
        available = sorted(p.name for p in CONFIG_DIR.glob("ppo_*.yaml"))
        raise ValueError(f"config file {str(path)!r} does not exist (looked at {str(path.absolute())!r}); "
                         f"the configs in {str(CONFIG_DIR)!r}: {available}")
    raw = dict(load_yaml(path))
    for key, value in (overrides or {}).items():
        if key not in SCHEMA:
            raise ValueError(f"override {quote(key)}: unknown key{did_you_mean(key, SCHEMA)}")
        if value is not None:
            raw[key] = value
    return validate_config(raw, where=f"config {str(path)!r}")


def dump_config(config: Mapping[str, Any]) -> str:
    return yaml.safe_dump(dict(config), sort_keys=False, default_flow_style=None)


def env_kwargs(action_mode: str, overrides: Mapping[str, Any] | None, max_episode_steps: int | None) -> dict:
    """The ``gym.make`` / ``gym.make_vec`` keyword arguments of a run's env settings (overrides checked)."""
    kwargs: dict[str, Any] = {"action_mode": action_mode, **env_overrides("env_overrides", overrides)}
    if max_episode_steps is not None:
        kwargs["max_episode_steps"] = int(max_episode_steps)
    return kwargs
