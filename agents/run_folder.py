"""Run folders (docs/training.md): atomic writes, the safe artifacts, ``run.json``, the lock, loading a policy.

``policy.pt`` is read with ``weights_only=True`` and ``vecnormalize.npz`` with ``allow_pickle=False``, each
file bounded in size, and the policy is rebuilt from ``config.yaml``. SB3's ``model.zip`` and
``vecnormalize.pkl`` are pickles that run their author's code: read only with ``trust_pickle``, for
folders written before ``policy.pt``. The safe pair carries the step it was saved at, so a pair of two
saves (a kill between the files) is recognized, and checkpoints are written first: :func:`find_state`
finds the newest complete save. A symbolic link anywhere in the folder is refused.
"""

from __future__ import annotations

import datetime as _dt
import os
import pickle
import platform
import re
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import odquad_gym
from odquad_gym.config import quote, read_json
from odquad_gym.outputs import atomic_write, to_jsonable

from .config import MAX_ARTIFACT_BYTES, env_kwargs
from .errors import IncompatibleRunError, IncompleteSaveError, RunFolderBusyError, RunFolderError
from .ppo import STATS_KEYS, apply_stats, build_policy, make_env, normalized, optimizers, stats_arrays

MODEL_FILE, VECNORMALIZE_FILE, POLICY_FILE, STATS_FILE = "model.zip", "vecnormalize.pkl", "policy.pt", "vecnormalize.npz"
BEST_PREFIX = "best_"
BEST_MODEL_FILE, BEST_VECNORMALIZE_FILE = BEST_PREFIX + MODEL_FILE, BEST_PREFIX + VECNORMALIZE_FILE
BEST_POLICY_FILE, BEST_STATS_FILE = BEST_PREFIX + POLICY_FILE, BEST_PREFIX + STATS_FILE
CONFIG_FILE, COMMAND_FILE, MANIFEST_FILE, EVAL_FILE = "config.yaml", "command.txt", "run.json", "eval.json"
CHECKPOINT_DIR, TENSORBOARD_DIR, LOCK_FILE = "checkpoints", "tb", ".lock"
CHECKPOINT_PATTERN = re.compile(r"ckpt_(\d+)_" + re.escape(POLICY_FILE))
TEMPORARY_PATTERN = re.compile(r"\..+\.[A-Za-z0-9_]{8}\.tmp")  # atomic_write's mkstemp names: .<name>.<random>.tmp
MANIFEST_FORMAT = ARTIFACT_FORMAT = 1
MAX_MANIFEST_BYTES = 1 << 20  # run.json grows by a session per resume, a few KB
MAX_HISTORY_BYTES = 16 << 20  # eval.json grows by ~50 bytes per evaluation


def now() -> str:
    """The local time with its offset, to the second: the timestamps of run.json and sweep.json."""
    return _dt.datetime.now().astimezone().isoformat(timespec="seconds")


# ------------------------------------------------------------------ writing
def remove_temporary_files(folder: str | os.PathLike) -> list[str]:
    """Remove what atomic writes cut short (``kill -9``) left in ``folder`` and ``checkpoints/`` (the lock's
    holder only: another process's write would lose its file); the names removed."""
    folder, removed = Path(folder), []
    for directory in (folder, folder / CHECKPOINT_DIR):
        if directory.is_dir() and not directory.is_symlink():
            for entry in directory.iterdir():
                if TEMPORARY_PATTERN.fullmatch(entry.name) and entry.is_file() and not entry.is_symlink():
                    entry.unlink()
                    removed.append(str(entry.relative_to(folder)))
    return sorted(removed)


def artifact_paths(folder: str | os.PathLike, prefix: str = "") -> dict[str, Path]:
    """The four files of one save: ``policy``/``stats`` (safe), ``model``/``pickle`` (SB3's)."""
    names = {"policy": POLICY_FILE, "stats": STATS_FILE, "model": MODEL_FILE, "pickle": VECNORMALIZE_FILE}
    return {key: Path(folder) / f"{prefix}{name}" for key, name in names.items()}


def save_artifacts(model, folder: str | os.PathLike, prefix: str = "", sb3: bool = True) -> None:
    """Save an SB3 PPO or SAC and its VecNormalize: the safe pair (both with ``model.num_timesteps``), then SB3's pair."""
    import torch

    paths, steps = artifact_paths(folder, prefix), int(model.num_timesteps)
    others = {name: optimizer.state_dict() for name, optimizer in optimizers(model).items()}
    state = {"format": ARTIFACT_FORMAT, "num_timesteps": steps, "n_updates": model.n_updates,  # ppo.algorithm_class
             "policy": model.policy.state_dict(), "optimizer": others.pop("policy")}
    if others:  # SAC: its critic's and entropy coefficient's optimizers, and the coefficient
        state["optimizers"] = others
    if (log_ent_coef := getattr(model, "log_ent_coef", None)) is not None:
        state["log_ent_coef"] = log_ent_coef.detach().clone()
    atomic_write(paths["policy"], lambda handle: torch.save(state, handle))
    vec_normalize = model.get_vec_normalize_env()
    if vec_normalize is not None:
        atomic_write(paths["stats"], lambda handle: np.savez(handle, **stats_arrays(vec_normalize, steps)))
    if sb3:
        atomic_write(paths["model"], model.save)
        if vec_normalize is not None:
            atomic_write(paths["pickle"], pickle.dumps(vec_normalize))


# ------------------------------------------------------------------ the folder: symlinks, lock
def check_no_symlinks(folder: str | os.PathLike) -> None:
    """RunFolderError if anything inside ``folder`` (at any depth) is a symbolic link."""
    for root, dirs, files in os.walk(folder, followlinks=False):
        for name in dirs + files:
            if os.path.islink(os.path.join(root, name)):
                raise RunFolderError(f"run folder {str(folder)!r}: {str(Path(root, name).relative_to(folder))!r} is a "
                                     "symbolic link; a run folder holds plain files only (a link could send the run's "
                                     "files elsewhere)")


def _write_pid(descriptor: int) -> None:
    os.ftruncate(descriptor, 0)
    os.pwrite(descriptor, f"{os.getpid()}\n".encode(), 0)


def lock_folder(folder: str | os.PathLike, name: str = LOCK_FILE, busy: str = "") -> Any:
    """The folder's lock file ``name`` (filelock's ``flock``), acquired, the holder's pid in it. RunFolderBusyError
    if another process (or lock) holds it: ``busy`` says so, else the run folder's message. The kernel releases
    it when the process ends, ``kill -9`` included."""
    from filelock import FileLock, Timeout

    lock = FileLock(Path(folder) / name, timeout=0, preserve_lock_file=True, on_acquired=_write_pid)
    try:
        lock.acquire()
    except Timeout:
        owner = (Path(folder) / name).read_text(errors="replace").strip()[:32] or "?"
        raise RunFolderBusyError(busy or f"run folder {str(folder)!r} is in use by another train.py (pid {owner}); "
                                 "wait for it to finish or stop it (Ctrl-C saves it), then --resume") from None
    except OSError as error:  # O_NOFOLLOW: a link
        raise RunFolderError(f"run folder {str(folder)!r}: {name} cannot be opened ({error.strerror})") from None
    return lock


def is_locked(folder: str | os.PathLike) -> bool:
    """Whether a process holds ``folder``'s lock now (a train.py runs in it)."""
    from filelock import FileLock, Timeout

    if not (Path(folder) / LOCK_FILE).is_file():
        return False
    lock = FileLock(Path(folder) / LOCK_FILE, timeout=0, preserve_lock_file=True)  # a probe: writes no pid
    try:
        lock.acquire()
    except Timeout:
        return True
    lock.release()
    return False


# ------------------------------------------------------------------ reading a save
def _check_size(path: Path, where: str) -> None:
    if (size := path.stat().st_size) > MAX_ARTIFACT_BYTES:
        raise RunFolderError(f"{where}: {path.name} is {size} bytes, more than the {MAX_ARTIFACT_BYTES} a run's file may be")


def read_policy_state(path: Path, where: str) -> dict[str, Any]:
    """``policy.pt`` read with ``weights_only=True``, its structure and values checked."""
    import torch

    _check_size(path, where)
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:  # noqa: BLE001 - zip, unpickler (refusals included), torch: all "corrupt"
        raise RunFolderError(f"{where}: {path.name} is not a readable weights file "
                             f"({type(error).__name__}: {quote(str(error))})") from None
    where = f"{where}: {path.name}"
    if not isinstance(state, dict) or state.get("format") != ARTIFACT_FORMAT:
        raise RunFolderError(f"{where} is not a policy file of format {ARTIFACT_FORMAT}")
    for key, kind in (("num_timesteps", int), ("n_updates", int), ("policy", dict), ("optimizer", dict)):
        if not isinstance(state.get(key), kind) or isinstance(state.get(key), bool):
            raise RunFolderError(f"{where}: {key} is missing or not a {kind.__name__}")
    if state["num_timesteps"] < 0:
        raise RunFolderError(f"{where}: num_timesteps {state['num_timesteps']} < 0")
    if not all(isinstance(v, torch.Tensor) for v in state["policy"].values()):
        raise RunFolderError(f"{where}: the policy weights are not all tensors")
    if not all(bool(torch.isfinite(v).all()) for v in state["policy"].values() if v.is_floating_point()):
        raise RunFolderError(f"{where}: the policy weights are not all finite (NaN or inf)")
    others = state.setdefault("optimizers", {})
    if not isinstance(others, dict) or not all(isinstance(name, str) for name in others):
        raise RunFolderError(f"{where}: optimizers is not a mapping of names to optimizer states")
    for optimizer in (state["optimizer"], *others.values()):
        check_optimizer_state(optimizer, where)
    log_ent_coef = state.setdefault("log_ent_coef", None)
    if log_ent_coef is not None and not (isinstance(log_ent_coef, torch.Tensor) and log_ent_coef.is_floating_point()
                                         and bool(torch.isfinite(log_ent_coef).all())):
        raise RunFolderError(f"{where}: log_ent_coef is not a finite tensor")
    return state


def check_optimizer_state(optimizer: Any, where: str) -> None:
    """RunFolderError unless ``optimizer`` has the shape of a torch optimizer's state_dict: state {int: {name:
    finite tensor or number}}, param_groups [{params: [int], lr, eps >= 0, other plain values}]."""
    import torch

    if not isinstance(optimizer, dict):
        raise RunFolderError(f"{where}: the optimizer state is not a torch optimizer's (state, param_groups)")
    optimizer_state, groups = optimizer.get("state"), optimizer.get("param_groups")
    if not isinstance(optimizer_state, dict) or not isinstance(groups, list) or not all(isinstance(g, dict) for g in groups):
        raise RunFolderError(f"{where}: the optimizer state is not a torch optimizer's (state, param_groups)")
    for group in groups:
        for key, value in group.items():
            values = value if isinstance(value, (list, tuple)) else [value]
            if ((key == "params" and not (isinstance(value, list) and all(type(i) is int for i in value)))
                    or (key != "params" and not all(v is None or isinstance(v, (bool, int, float)) for v in values))
                    or (key in ("lr", "eps") and (not isinstance(value, (int, float)) or not value >= 0
                                                  or not np.isfinite(value)))):
                raise RunFolderError(f"{where}: the optimizer's param_groups are corrupt ({key}: {quote(value)})")
    for index, entry in optimizer_state.items():
        if type(index) is not int or not isinstance(entry, dict) or not all(
                isinstance(v, (int, float)) or (isinstance(v, torch.Tensor)
                                                and (not v.is_floating_point() or bool(torch.isfinite(v).all())))
                for v in entry.values()):
            raise RunFolderError(f"{where}: the optimizer's state is corrupt (not finite tensors)")


def read_stats(path: Path, where: str) -> dict[str, np.ndarray]:
    """``vecnormalize.npz`` read with ``allow_pickle=False`` (members bounded in size, values finite)."""
    _check_size(path, where)
    try:
        with zipfile.ZipFile(path) as archive:  # an npz is a zip: bound what its members inflate to
            if sum(info.file_size for info in archive.infolist()) > MAX_ARTIFACT_BYTES:
                raise RunFolderError(f"{where}: {path.name} inflates to more than {MAX_ARTIFACT_BYTES} bytes")
        with np.load(path, allow_pickle=False) as data:
            stats = {key: np.asarray(data[key]) for key in STATS_KEYS}
    except RunFolderError:
        raise
    except Exception as error:  # noqa: BLE001 - zip, format, missing key, object arrays: all "corrupt"
        raise RunFolderError(f"{where}: {path.name} is not readable statistics "
                             f"({type(error).__name__}: {quote(str(error))})") from None
    where = f"{where}: {path.name}"
    for key, value in stats.items():
        if value.dtype.kind not in "iuf" or not np.all(np.isfinite(value)):
            raise RunFolderError(f"{where}: {key} is not finite numbers")
        if key not in ("obs_mean", "obs_var") and value.ndim != 0:
            raise RunFolderError(f"{where}: {key} is an array of shape {value.shape}, not a number")
    if stats["obs_mean"].ndim != 1 or stats["obs_mean"].size == 0 or stats["obs_var"].shape != stats["obs_mean"].shape:
        raise RunFolderError(f"{where}: obs_mean and obs_var are not one non-empty vector each")
    if np.any(stats["obs_var"] < 0) or stats["ret_var"] < 0 or stats["obs_count"] < 0:
        raise RunFolderError(f"{where}: negative variance or count")
    return stats


@dataclass
class SavedState:
    """One complete save, read safely: what resume and evaluation restore."""

    where: str  # the file it came from, for messages
    num_timesteps: int
    n_updates: int
    policy: dict[str, Any]
    optimizer: dict[str, Any]
    stats: dict[str, np.ndarray] | None
    optimizers: dict[str, dict[str, Any]] = field(default_factory=dict)  # SAC's critic's and ent_coef's
    log_ent_coef: Any = None  # SAC's learned entropy coefficient (a tensor), None for PPO


def read_state(folder: str | os.PathLike, prefix: str = "", needs_stats: bool = True) -> SavedState:
    """The safe pair saved with ``prefix``; RunFolderError if missing or corrupt, IncompleteSaveError if from two saves."""
    paths, where = artifact_paths(folder, prefix), f"run folder {str(folder)!r}"
    if not paths["policy"].is_file():
        raise RunFolderError(f"{where} has no {paths['policy'].name}")
    state = read_policy_state(paths["policy"], where)
    stats = None
    if needs_stats:
        if not paths["stats"].is_file():
            raise IncompleteSaveError(f"{where} has no {paths['stats'].name} (the observation statistics the policy "
                                      "was trained with)")
        stats = read_stats(paths["stats"], where)
        if int(stats["num_timesteps"]) != state["num_timesteps"]:
            raise IncompleteSaveError(
                f"{where}: {paths['policy'].name} (step {state['num_timesteps']}) and {paths['stats'].name} (step "
                f"{int(stats['num_timesteps'])}) are from different saves (a save was cut short, or one is being "
                "written now)")
    return SavedState(str(paths["policy"]), state["num_timesteps"], state["n_updates"], state["policy"],
                      state["optimizer"], stats, state["optimizers"], state["log_ent_coef"])


def read_pickled_state(folder: str | os.PathLike, prefix: str, needs_stats: bool, trust_pickle: bool) -> SavedState:
    """The save of a folder written before ``policy.pt``: SB3's zip and VecNormalize pickle, with ``trust_pickle``."""
    from stable_baselines3.common.save_util import load_from_zip_file
    from stable_baselines3.common.vec_env import VecNormalize

    paths, where = artifact_paths(folder, prefix), f"run folder {str(folder)!r}"
    if not paths["model"].is_file():
        raise RunFolderError(f"{where} has no {paths['policy'].name}")
    if not trust_pickle:
        raise RunFolderError(f"{where} has no {paths['policy'].name}, only {paths['model'].name} (written by an older "
                             "version): that is a pickle, which runs any code its author put in it; pass --trust-pickle "
                             "(trust_pickle=True) only if you trust where the folder came from")
    # the schedules are not needed: replacing them avoids unpickling training-time objects
    custom = {"learning_rate": 0.0, "lr_schedule": lambda _: 0.0, "clip_range": lambda _: 0.0}
    try:
        data, params, _ = load_from_zip_file(paths["model"], device="cpu", custom_objects=custom)
        steps, policy = int(data["num_timesteps"]), params["policy"]
    except Exception as error:  # noqa: BLE001 - zip, pickle, torch and KeyError failures all mean "corrupt"
        raise RunFolderError(f"{where}: {paths['model'].name} is not a readable SB3 PPO model "
                             f"({type(error).__name__}: {quote(str(error))})") from None
    stats = None
    if needs_stats:
        if not paths["pickle"].is_file():
            raise RunFolderError(f"{where} has no {paths['pickle'].name} (the observation statistics the policy was "
                                 "trained with)")
        try:
            vec_normalize = pickle.loads(paths["pickle"].read_bytes())
        except Exception as error:  # noqa: BLE001
            raise RunFolderError(f"{where}: {paths['pickle'].name} is corrupt ({type(error).__name__}: "
                                 f"{quote(str(error))})") from None
        if not isinstance(vec_normalize, VecNormalize):
            raise RunFolderError(f"{where}: {paths['pickle'].name} holds a {type(vec_normalize).__name__}, not "
                                 "VecNormalize statistics")
        stats = stats_arrays(vec_normalize, steps)
    return SavedState(str(paths["model"]), steps, int(data.get("_n_updates", 0)), policy,
                      params.get("policy.optimizer", {}), stats)


def checkpoint_prefixes(folder: str | os.PathLike) -> list[str]:
    """``checkpoints/ckpt_<steps>_`` prefixes (relative to ``folder``), newest first."""
    directory = Path(folder) / CHECKPOINT_DIR
    entries = directory.iterdir() if directory.is_dir() else ()
    found = [int(m.group(1)) for p in entries if (m := CHECKPOINT_PATTERN.fullmatch(p.name))]
    return [f"{CHECKPOINT_DIR}/ckpt_{n}_" for n in sorted(found, reverse=True)]


def find_state(folder: str | os.PathLike, needs_stats: bool, recorded_steps: int = 0) -> tuple[SavedState | None, list[str]]:
    """The newest complete save: the latest files, else the newest complete checkpoint; (state or None, notes).

    Only a save cut short (a kill between two files) is skipped; a corrupt file is damage and raises. When no
    save is complete: None if run.json recorded none (``recorded_steps`` 0), else the error."""
    notes: list[str] = []
    incomplete = None
    for prefix in ["", *checkpoint_prefixes(folder)]:
        if artifact_paths(folder, prefix)["policy"].is_file():
            try:
                return read_state(folder, prefix, needs_stats), notes
            except IncompleteSaveError as error:
                incomplete = incomplete or error
                notes.append(f"skipped {prefix or 'the latest files'}: {error}")
    if incomplete is not None and recorded_steps > 0:
        raise incomplete
    if incomplete is not None:
        notes.append("no save is complete (the first one was cut short)")
    return None, notes


# ------------------------------------------------------------------ the manifest and the env signature
def env_version(env_id: str) -> str:
    """``"v0"`` from ``"ODQuad-Hover-v0"``."""
    name, _, version = env_id.rpartition("-v")
    if not name or not version.isdigit():
        raise ValueError(f"env_id: {env_id!r} has no Gymnasium version suffix '-v<N>'")
    return f"v{version}"


def package_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("odquad-gym")
    except PackageNotFoundError:  # a source checkout
        return "unknown"


def env_signature(env) -> dict[str, Any]:
    """What a trained policy depends on: the observation layout (names, sizes, scales, clip) and the action space."""
    base, space = env.unwrapped, env.action_space
    return {
        # the size counts every stacked step (env key observation_history); the blocks are one step's
        "observation": {"size": int(env.observation_space.shape[0]), "clip": float(base.layout.clip),
                        "blocks": [[b.name, int(b.size), float(b.scale)] for b in base.layout.blocks]},
        "action": {"shape": list(space.shape), "low": float(np.min(space.low)), "high": float(np.max(space.high))},
        "action_mode": base.action_mode.name,
        "policy_rate_hz": int(base.policy_rate_hz),
    }


def software_versions() -> dict[str, str]:
    import gymnasium
    import stable_baselines3
    import torch

    return {"odquad_gym": package_version(), "stable_baselines3": stable_baselines3.__version__,
            "torch": torch.__version__, "gymnasium": gymnasium.__version__, "numpy": np.__version__,
            "python": platform.python_version()}


# the manifest's fields: JSON types, and whether a reader needs them
MANIFEST_TYPES: dict[str, tuple[tuple[type, ...], bool]] = {
    "format": ((int,), True), "env_id": ((str,), True), "env_version": ((str,), True),
    "action_mode": ((str,), True), "signature": ((dict,), True), "num_timesteps": ((int,), True),
    "env_overrides": ((dict, type(None)), False), "normalize_obs": ((bool,), False),
    "normalize_reward": ((bool,), False), "total_timesteps": ((int,), False), "status": ((str,), False),
    "versions": ((dict,), False), "sessions": ((list,), False),
    "best": ((dict,), False),  # {"timesteps", "mean_return"} of best_policy.pt
}
JSON_NAMES = {"dict": "object", "list": "array", "str": "string", "NoneType": "null"}


def read_json_file(path: Path, limit: int, where: str, kind: type = dict) -> Any:
    """The JSON of ``path`` (at most ``limit`` bytes), a ``kind`` (dict or list); RunFolderError if it is not."""
    try:
        value = read_json(path, path.name, limit)
    except ValueError as error:  # JSON, nesting, size, encoding
        raise RunFolderError(f"{where}: {path.name} is corrupt ({quote(str(error))})") from None
    if not isinstance(value, kind):
        raise RunFolderError(f"{where}: {path.name} is corrupt (not a JSON {JSON_NAMES[kind.__name__]})")
    return value


def read_manifest(folder: str | os.PathLike) -> dict[str, Any]:
    folder = Path(folder)
    where = f"run folder {str(folder)!r}"
    path = folder / MANIFEST_FILE
    if not folder.is_dir():
        raise RunFolderError(f"{where} {'is not a folder' if folder.exists() else 'does not exist'}")
    if path.is_symlink():
        raise RunFolderError(f"{where}: {MANIFEST_FILE} is a symbolic link")
    if not path.is_file():
        raise RunFolderError(f"{where} has no {MANIFEST_FILE}: not a train.py run folder")
    manifest = read_json_file(path, MAX_MANIFEST_BYTES, where)
    if missing := [key for key, (_, required) in MANIFEST_TYPES.items() if required and key not in manifest]:
        raise RunFolderError(f"{where}: {MANIFEST_FILE} lacks {missing}")
    if manifest["format"] != MANIFEST_FORMAT:
        raise IncompatibleRunError(f"{where}: manifest format {quote(manifest['format'])}, this version reads "
                                   f"{MANIFEST_FORMAT}")
    for key, (types, _) in MANIFEST_TYPES.items():
        value = manifest.get(key)
        if key in manifest and (not isinstance(value, types) or (bool not in types and isinstance(value, bool))):
            names = " or ".join(JSON_NAMES.get(t.__name__, t.__name__) for t in types)
            raise RunFolderError(f"{where}: {MANIFEST_FILE} is corrupt ({key}: expected {names}, got {quote(value)})")
    if manifest["num_timesteps"] < 0:
        raise RunFolderError(f"{where}: {MANIFEST_FILE} is corrupt (num_timesteps {manifest['num_timesteps']} < 0)")
    if not all(isinstance(session, dict) for session in manifest.get("sessions", [])):
        raise RunFolderError(f"{where}: {MANIFEST_FILE} is corrupt (sessions: expected an array of objects)")
    return manifest


def read_eval_history(folder: str | os.PathLike) -> list[dict[str, Any]]:
    """``eval.json``: ``[{"timesteps": int, "mean_return": float, ...}, ...]`` ([] if absent); RunFolderError if corrupt."""
    path = Path(folder) / EVAL_FILE
    if not path.exists():
        return []
    history = read_json_file(path, MAX_HISTORY_BYTES, f"run folder {str(folder)!r}", list)
    for entry in history:
        if (not isinstance(entry, dict) or type(entry.get("timesteps")) is not int
                or not isinstance(entry.get("mean_return"), (int, float, type(None)))
                or isinstance(entry.get("mean_return"), bool)):
            raise RunFolderError(f"run folder {str(folder)!r}: {EVAL_FILE} is corrupt (entry {quote(entry)}: expected "
                                 "timesteps and mean_return)")
    return history


def _task_of(env_id: str) -> str | None:
    try:
        return odquad_gym.id_task_and_mode(env_id)[0]
    except ValueError:
        return None


def describe_layout(observation: Any) -> str:
    if not isinstance(observation, Mapping):
        return repr(observation)
    blocks = observation.get("blocks") or []
    names = ", ".join(f"{b[0]}({b[1]})" for b in blocks if isinstance(b, (list, tuple)) and len(b) >= 2)
    return f"{observation.get('size')} values [{names}]"


def check_compatible(manifest: dict[str, Any], env, env_id: str, where: str) -> list[str]:
    """IncompatibleRunError unless ``env`` gives the policy the observations and actions it was trained on;
    the warnings (differences that keep the interface: package version, policy rate)."""
    problems = []
    if manifest["env_version"] != env_version(env_id):
        problems.append(f"env version {manifest['env_version']} (trained on {manifest['env_id']}) != {env_id}")
    elif (trained := _task_of(manifest["env_id"])) != (task := _task_of(env_id)):
        problems.append(f"task {trained or 'unknown'} (trained on {manifest['env_id']}) != {task} ({env_id})")
    current, saved = env_signature(env), manifest["signature"]
    if saved.get("observation") != to_jsonable(current["observation"]):
        problems.append(f"observation layout differs: run {describe_layout(saved.get('observation'))}, installed env "
                        f"{describe_layout(current['observation'])}")
    for key in ("action", "action_mode"):
        if saved.get(key) != to_jsonable(current[key]):
            problems.append(f"{key} differs: run {saved.get(key)!r}, installed env {current[key]!r}")
    if problems:
        raise IncompatibleRunError(f"{where}: incompatible with the installed environment: " + "; ".join(problems))
    warnings = []
    if (version := manifest.get("versions", {}).get("odquad_gym")) and version != package_version():
        warnings.append(f"{where}: trained with odquad_gym {version}, installed {package_version()} (same observation "
                        "layout and env version)")
    if saved.get("policy_rate_hz") != current["policy_rate_hz"]:
        warnings.append(f"{where}: trained at {saved.get('policy_rate_hz')} Hz, evaluated at {current['policy_rate_hz']} Hz")
    return warnings


def check_config_matches(config: Mapping[str, Any], manifest: Mapping[str, Any], where: str) -> None:
    """RunFolderError unless config.yaml and run.json name the same env and action mode."""
    ours, theirs = (config["env_id"], config["action_mode"]), (manifest["env_id"], manifest["action_mode"])
    if ours != theirs:
        raise RunFolderError(f"{where}: {CONFIG_FILE} ({ours[0]}, {ours[1]}) and {MANIFEST_FILE} ({theirs[0]}, "
                             f"{theirs[1]}) disagree on the env or the action mode")


# ------------------------------------------------------------------ loading a policy
@dataclass
class LoadedRun:
    """A policy ready to fly: ``run(obs) -> action`` (deterministic, on raw env observations), its SB3 policy and
    frozen VecNormalize (or None), the manifest, the env it was trained on, the warnings of its loading."""

    path: Path
    name: str
    manifest: dict[str, Any]
    model: Any
    vec_normalize: Any
    warnings: list[str] = field(default_factory=list)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """SB3-style predict on *raw* env observations (the saved statistics are applied here)."""
        if self.vec_normalize is not None:
            observation = self.vec_normalize.normalize_obs(np.asarray(observation, dtype=np.float32))
        return self.model.predict(observation, state=state, episode_start=episode_start, deterministic=deterministic)

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        return self.predict(observation, deterministic=True)[0]

    @property
    def gym_id(self) -> str:
        """The registered id the policy flies (its task in its action mode)."""
        return odquad_gym.env_id_for_mode(self.manifest["env_id"], self.manifest["action_mode"])

    @property
    def gym_kwargs(self) -> dict:
        """The ``gym.make`` keywords of its env: the action mode, the overrides and the time limit it was trained with."""
        return env_kwargs(*env_settings(self.manifest))

    def make_env(self, **overrides):
        """``gym.make`` of the env the policy was trained on; ``overrides`` change its config keys."""
        action_mode, trained, steps = env_settings(self.manifest)
        return make_env(self.manifest["env_id"], action_mode, {**trained, **overrides}, steps)

    def __repr__(self) -> str:
        return f"LoadedRun({str(self.path)!r}, {self.manifest['env_id']}, {self.manifest['action_mode']})"


def env_settings(manifest: Mapping[str, Any]) -> tuple[str, dict, int | None]:
    """The action mode, env overrides and time limit a run was trained with."""
    return manifest["action_mode"], dict(manifest.get("env_overrides") or {}), manifest.get("max_episode_steps")


def load_run(folder: str | os.PathLike, env, env_id: str, best: bool = False,
             trust_pickle: bool = False) -> tuple[LoadedRun, list[str]]:
    """``folder``'s policy and statistics for evaluation on ``env`` (made with the run's action mode), and warnings."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    from .config import load_config

    folder = Path(folder)
    manifest, where = read_manifest(folder), f"run folder {str(folder)!r}"
    check_no_symlinks(folder)
    warnings = check_compatible(manifest, env, env_id, where)
    prefix = BEST_PREFIX if best else ""
    needs_stats = bool(manifest.get("normalize_obs", True))
    if not artifact_paths(folder, prefix)["policy"].is_file():
        state = read_pickled_state(folder, prefix, needs_stats, trust_pickle)
    elif best:
        state = read_state(folder, prefix, needs_stats)
    else:  # the newest complete save: a resume may be writing the latest files now
        state, skipped = find_state(folder, needs_stats, manifest["num_timesteps"])
        if state is None:
            raise RunFolderError(f"{where} has no complete save yet ({'; '.join(skipped)})")
        warnings += [f"{where}: {note}" for note in skipped]
    try:
        config = load_config(folder / CONFIG_FILE)
    except ValueError as error:
        raise RunFolderError(f"{where}: {CONFIG_FILE}: {error}") from None
    check_config_matches(config, manifest, where)
    policy = build_policy(config, env.observation_space, env.action_space)
    try:
        policy.load_state_dict(state.policy)
    except (RuntimeError, KeyError, TypeError) as error:  # missing/unexpected keys, size mismatch
        raise IncompatibleRunError(f"{where}: the weights of {Path(state.where).name} do not fit the policy of "
                                   f"{CONFIG_FILE} and the env ({quote(' '.join(str(error).split()))})") from None
    policy.set_training_mode(False)
    vec_normalize = None
    if needs_stats:
        vec_normalize = normalized(config, DummyVecEnv([lambda: env]), training=False)
        apply_stats(vec_normalize, state.stats, where)
    run = LoadedRun(folder, folder.name + ("[best]" if best else ""), manifest, policy, vec_normalize, warnings)
    return run, warnings
