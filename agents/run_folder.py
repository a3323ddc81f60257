"""Run folders: atomic writes, safe artifacts, the run manifest (``run.json``), the lock, loading a policy.

A run folder (``runs/<config-name>-<timestamp>/`` by default) holds::

    policy.pt            policy + optimizer weights and the step counters (tensors only)
    vecnormalize.npz     the VecNormalize statistics that go with policy.pt (arrays only)
    config.yaml          the resolved training config (CLI overrides applied)
    model.zip            the same model as SB3's own zip, for SB3 users (PPO.load)
    vecnormalize.pkl     the same statistics as SB3's pickle (VecNormalize.load)
    command.txt          one line per invocation of train.py (first run, then resumes)
    run.json             manifest: env id/version, action mode, env overrides, observation
                         layout signature, package versions, step counter, status, sessions
    best_policy.pt       best model of the periodic evaluation (+ best_vecnormalize.npz,
                         best_model.zip, best_vecnormalize.pkl)
    eval.json            periodic evaluation history (timesteps, mean return, task metrics)
    checkpoints/         ckpt_<steps>_policy.pt + ckpt_<steps>_vecnormalize.npz (+ the SB3 pair)
    tb/                  TensorBoard event files
    comparison/          train.py's final comparison (comparison.json, PNGs)
    .lock                held (``fcntl.flock``) by the train.py that runs in the folder

**What is safe to load.** ``policy.pt`` is read with ``torch.load(weights_only=True)``,
``vecnormalize.npz`` with ``numpy.load(allow_pickle=False)``, ``config.yaml`` and
``run.json`` with the alias-free YAML loader and ``json``: none of them can run code,
and each is bounded in size. The policy is rebuilt from ``config.yaml`` (the same
``PPO(...)`` policy kwargs) and gets the saved weights with ``load_state_dict``.
``model.zip`` and ``vecnormalize.pkl`` are pickles (SB3 / cloudpickle): loading one
runs whatever code its author put in it. The project's loaders (``agents.evaluate``,
``train.py --resume``) read them only with ``--trust-pickle`` (``trust_pickle=True``),
for folders written before ``policy.pt`` existed.

Every file except the TensorBoard event stream is written by :func:`atomic_write`:
to a temporary file in the same folder, flushed and fsync'ed, then ``os.replace``'d onto
its name, so a reader (or a run killed mid-save) sees either the old or the new file,
never half of one. ``policy.pt`` and ``vecnormalize.npz`` both carry the step counter
they were saved at, so a pair from two saves (a run killed between the two files) is
recognized; ``run.json`` is written last. A save at a checkpoint writes the
``checkpoints/`` copies first, so resume always finds a complete pair (:func:`find_state`).

Loading (:func:`load_run`) checks the manifest and the environment: a missing or
unreadable file raises :class:`RunFolderError`, an observation layout, env version or
action space that differs from the installed environment's raises
:class:`IncompatibleRunError` (both are ``ValueError``). A symbolic link anywhere in the
folder is refused (:func:`check_no_symlinks`): it could send the run's writes, or its
reads, outside the folder.
"""

from __future__ import annotations

import errno
import fcntl
import io
import json
import os
import pickle
import platform
import re
import tempfile
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Self

import numpy as np

import odquad_gym
from odquad_gym.config import quote, read_json

from .config import MAX_ARTIFACT_BYTES
from .errors import IncompatibleRunError, IncompleteSaveError, RunFolderBusyError, RunFolderError
from .ppo import apply_stats, build_policy, stats_arrays

MODEL_FILE = "model.zip"
VECNORMALIZE_FILE = "vecnormalize.pkl"
POLICY_FILE = "policy.pt"
STATS_FILE = "vecnormalize.npz"
BEST_PREFIX = "best_"
BEST_MODEL_FILE = BEST_PREFIX + MODEL_FILE
BEST_VECNORMALIZE_FILE = BEST_PREFIX + VECNORMALIZE_FILE
BEST_POLICY_FILE = BEST_PREFIX + POLICY_FILE
BEST_STATS_FILE = BEST_PREFIX + STATS_FILE
CONFIG_FILE = "config.yaml"
COMMAND_FILE = "command.txt"
MANIFEST_FILE = "run.json"
EVAL_FILE = "eval.json"
CHECKPOINT_DIR = "checkpoints"
CHECKPOINT_PATTERN = re.compile(r"ckpt_(\d+)_" + re.escape(POLICY_FILE))
TENSORBOARD_DIR = "tb"
LOCK_FILE = ".lock"
TEMPORARY_PATTERN = re.compile(r"\..+\.[A-Za-z0-9_]{8}\.tmp")  # atomic_write's mkstemp names: .<name>.<random>.tmp
MANIFEST_FORMAT = 1
ARTIFACT_FORMAT = 1
# run.json grows by one session per resume: a few KB; a MiB is thousands of sessions.
MAX_MANIFEST_BYTES = 1 << 20
# eval.json grows by ~50 bytes per evaluation: 16 MiB is 300,000 evaluations.
MAX_HISTORY_BYTES = 16 << 20
STATS_KEYS = ("obs_mean", "obs_var", "obs_count", "ret_mean", "ret_var", "ret_count", "num_timesteps")
_UMASK = os.umask(0o022)
os.umask(_UMASK)


# ------------------------------------------------------------------ atomic writes
def atomic_write(path: str | os.PathLike, data: bytes | str) -> Path:
    """Write ``data`` to ``path`` atomically (temp file in the same folder + fsync + ``os.replace``).

    The folder is created if needed. On any error the temporary file is removed and
    ``path`` is left as it was.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = data.encode("utf-8") if isinstance(data, str) else bytes(data)
    descriptor, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.chmod(temporary, 0o666 & ~_UMASK)  # mkstemp makes 0600; give the file the usual permissions
        with os.fdopen(descriptor, "wb") as handle:
            handle.write(payload)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(temporary, path)
    except BaseException:
        try:
            os.unlink(temporary)
        except FileNotFoundError:
            pass
        raise
    return path


def remove_temporary_files(folder: str | os.PathLike) -> list[str]:
    """Remove what :func:`atomic_write`s cut short (``kill -9``) left in ``folder`` and its ``checkpoints/``.

    Only for the lock's holder: another process's write in progress would lose its file.
    Returns the names removed.
    """
    folder = Path(folder)
    removed = []
    for directory in (folder, folder / CHECKPOINT_DIR):
        if not directory.is_dir() or directory.is_symlink():
            continue
        for entry in directory.iterdir():
            if TEMPORARY_PATTERN.fullmatch(entry.name) and entry.is_file() and not entry.is_symlink():
                entry.unlink()
                removed.append(str(entry.relative_to(folder)))
    return sorted(removed)


def atomic_write_json(path: str | os.PathLike, value: Any) -> Path:
    return atomic_write(path, json.dumps(to_jsonable(value), indent=2, sort_keys=False) + "\n")


def to_jsonable(value: Any) -> Any:
    """Plain JSON types from numpy scalars/arrays, tuples, paths and mappings."""
    if isinstance(value, Mapping):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


# ------------------------------------------------------------------ the folder: symlinks, lock
def check_no_symlinks(folder: str | os.PathLike) -> None:
    """RunFolderError if anything inside ``folder`` (at any depth) is a symbolic link."""
    folder = Path(folder)
    for root, dirs, files in os.walk(folder, followlinks=False):
        for name in dirs + files:
            if os.path.islink(os.path.join(root, name)):
                link = Path(root, name).relative_to(folder)
                raise RunFolderError(
                    f"run folder {str(folder)!r}: {str(link)!r} is a symbolic link; a run folder holds plain "
                    "files only (a link could send the run's files elsewhere)"
                )


class RunLock:
    """Exclusive ``flock`` on ``<folder>/.lock``, held while a train.py works in the folder.

    The kernel releases it when the process ends in any way (``kill -9`` included), so
    a folder whose manifest says "running" but whose lock is free was left by a process
    that is gone.
    """

    def __init__(self, folder: str | os.PathLike) -> None:
        self.folder = Path(folder)
        self._descriptor: int | None = None

    def acquire(self) -> RunLock:
        path = self.folder / LOCK_FILE
        try:
            descriptor = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o666 & ~_UMASK)
        except OSError as error:
            reason = "is a symbolic link" if error.errno == errno.ELOOP else f"cannot be opened ({error.strerror})"
            raise RunFolderError(f"run folder {str(self.folder)!r}: {LOCK_FILE} {reason}") from None
        try:
            fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            owner = os.pread(descriptor, 32, 0).decode("ascii", "replace").strip() or "?"
            os.close(descriptor)
            raise RunFolderBusyError(
                f"run folder {str(self.folder)!r} is in use by another train.py (pid {owner}); "
                "wait for it to finish or stop it (Ctrl-C saves it), then --resume"
            ) from None
        os.ftruncate(descriptor, 0)
        os.pwrite(descriptor, f"{os.getpid()}\n".encode(), 0)
        self._descriptor = descriptor
        return self

    def release(self) -> None:
        if self._descriptor is not None:
            os.close(self._descriptor)  # closing the descriptor releases the flock
            self._descriptor = None

    def __enter__(self) -> Self:
        self.acquire()
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def is_locked(folder: str | os.PathLike) -> bool:
    """Whether a process holds ``folder``'s lock now (a train.py is running in it)."""
    try:
        descriptor = os.open(Path(folder) / LOCK_FILE, os.O_RDONLY | os.O_NOFOLLOW | os.O_CLOEXEC)
    except OSError:
        return False
    try:
        fcntl.flock(descriptor, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(descriptor)
    return False


# ------------------------------------------------------------------ artifacts
def artifact_paths(folder: str | os.PathLike, prefix: str = "") -> dict[str, Path]:
    """The four files of one save: ``policy``/``stats`` (safe), ``model``/``pickle`` (SB3's)."""
    folder = Path(folder)
    return {
        "policy": folder / f"{prefix}{POLICY_FILE}",
        "stats": folder / f"{prefix}{STATS_FILE}",
        "model": folder / f"{prefix}{MODEL_FILE}",
        "pickle": folder / f"{prefix}{VECNORMALIZE_FILE}",
    }


def save_artifacts(model, folder: str | os.PathLike, prefix: str = "") -> None:
    """Save ``model`` (an SB3 PPO) and its VecNormalize: the safe pair, then SB3's zip and pickle.

    Each file is atomic; the safe pair carries ``model.num_timesteps`` so that a reader
    can tell a complete pair from one half-replaced by a killed save.
    """
    import torch

    paths = artifact_paths(folder, prefix)
    steps = int(model.num_timesteps)
    buffer = io.BytesIO()
    torch.save(
        {
            "format": ARTIFACT_FORMAT,
            "num_timesteps": steps,
            "n_updates": int(model._n_updates),
            "policy": model.policy.state_dict(),
            "optimizer": model.policy.optimizer.state_dict(),
        },
        buffer,
    )
    atomic_write(paths["policy"], buffer.getvalue())
    vec_normalize = model.get_vec_normalize_env()
    if vec_normalize is not None:
        buffer = io.BytesIO()
        np.savez(buffer, **stats_arrays(vec_normalize, steps))
        atomic_write(paths["stats"], buffer.getvalue())
    buffer = io.BytesIO()
    model.save(buffer)
    atomic_write(paths["model"], buffer.getvalue())
    if vec_normalize is not None:
        atomic_write(paths["pickle"], pickle.dumps(vec_normalize))


def save_model_and_stats(
    model, vec_normalize, folder: str | os.PathLike, model_name: str = MODEL_FILE, stats_name: str = VECNORMALIZE_FILE
) -> None:
    """SB3's own pair only (``model.save`` zip + VecNormalize pickle), each file atomically."""
    folder = Path(folder)
    buffer = io.BytesIO()
    model.save(buffer)
    atomic_write(folder / model_name, buffer.getvalue())
    if vec_normalize is not None:
        atomic_write(folder / stats_name, pickle.dumps(vec_normalize))


def _check_size(path: Path, where: str, limit: int = MAX_ARTIFACT_BYTES) -> None:
    size = path.stat().st_size
    if size > limit:
        raise RunFolderError(f"{where}: {path.name} is {size} bytes, more than the {limit} a run's file may be")


def read_policy_state(path: Path, where: str) -> dict[str, Any]:
    """``policy.pt`` read with ``weights_only=True``: policy/optimizer state dicts and counters."""
    import torch

    _check_size(path, where)
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:  # noqa: BLE001 - zip, unpickler (refusals included) and torch errors all mean "corrupt"
        raise RunFolderError(
            f"{where}: {path.name} is not a readable weights file ({type(error).__name__}: {quote(str(error))})"
        ) from None
    if not isinstance(state, dict) or state.get("format") != ARTIFACT_FORMAT:
        raise RunFolderError(f"{where}: {path.name} is not a policy file of format {ARTIFACT_FORMAT}")
    for key, kind in (("num_timesteps", int), ("n_updates", int), ("policy", dict), ("optimizer", dict)):
        if not isinstance(state.get(key), kind) or isinstance(state.get(key), bool):
            raise RunFolderError(f"{where}: {path.name}: {key} is missing or not a {kind.__name__}")
    if state["num_timesteps"] < 0:
        raise RunFolderError(f"{where}: {path.name}: num_timesteps {state['num_timesteps']} < 0")
    if not all(isinstance(v, torch.Tensor) for v in state["policy"].values()):
        raise RunFolderError(f"{where}: {path.name}: the policy weights are not all tensors")
    if not all(bool(torch.isfinite(v).all()) for v in state["policy"].values() if v.is_floating_point()):
        raise RunFolderError(f"{where}: {path.name}: the policy weights are not all finite (NaN or inf)")
    _check_optimizer(state["optimizer"], f"{where}: {path.name}")
    return state


def _check_optimizer(optimizer: Mapping[str, Any], where: str) -> None:
    """The shape of a torch optimizer state_dict: ``state`` {int: {name: tensor}}, ``param_groups`` [{...}]."""
    import torch

    state, groups = optimizer.get("state"), optimizer.get("param_groups")
    if not isinstance(state, dict) or not isinstance(groups, list) or not all(isinstance(g, dict) for g in groups):
        raise RunFolderError(f"{where}: the optimizer state is not a torch optimizer's (state, param_groups)")
    for group in groups:
        params = group.get("params")
        if not isinstance(params, list) or not all(type(i) is int for i in params):
            raise RunFolderError(f"{where}: the optimizer's param_groups are corrupt (params: {quote(params)})")
        for key, value in group.items():
            values = value if isinstance(value, (list, tuple)) else [value]
            if key != "params" and not all(v is None or isinstance(v, (bool, int, float)) for v in values):
                raise RunFolderError(f"{where}: the optimizer's param_groups are corrupt ({key}: {quote(value)})")
            if key in ("lr", "eps") and (not isinstance(value, (int, float)) or not np.isfinite(value) or value < 0):
                raise RunFolderError(f"{where}: the optimizer's param_groups are corrupt ({key}: {quote(value)})")
    for index, entry in state.items():
        if type(index) is not int or not isinstance(entry, dict):
            raise RunFolderError(f"{where}: the optimizer's state is corrupt (entry {quote(index)})")
        for value in entry.values():
            if not isinstance(value, (torch.Tensor, int, float)) or (
                isinstance(value, torch.Tensor) and value.is_floating_point() and not bool(torch.isfinite(value).all())
            ):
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
        raise RunFolderError(
            f"{where}: {path.name} is not readable statistics ({type(error).__name__}: {quote(str(error))})"
        ) from None
    for key, value in stats.items():
        if value.dtype.kind not in "iuf" or not np.all(np.isfinite(value)):
            raise RunFolderError(f"{where}: {path.name}: {key} is not finite numbers")
    for key in ("obs_count", "ret_count", "num_timesteps", "ret_mean", "ret_var"):
        if stats[key].ndim != 0:
            raise RunFolderError(f"{where}: {path.name}: {key} is an array of shape {stats[key].shape}, not a number")
    if stats["obs_mean"].ndim != 1 or stats["obs_mean"].size == 0 or stats["obs_var"].shape != stats["obs_mean"].shape:
        raise RunFolderError(f"{where}: {path.name}: obs_mean and obs_var are not one non-empty vector each")
    if np.any(stats["obs_var"] < 0) or np.any(stats["ret_var"] < 0) or stats["obs_count"] < 0:
        raise RunFolderError(f"{where}: {path.name}: negative variance or count")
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


def read_state(folder: str | os.PathLike, prefix: str = "", needs_stats: bool = True) -> SavedState:
    """The safe pair saved with ``prefix``; RunFolderError if missing, corrupt or from two saves."""
    folder = Path(folder)
    paths = artifact_paths(folder, prefix)
    where = f"run folder {str(folder)!r}"
    if not paths["policy"].is_file():
        raise RunFolderError(f"{where} has no {paths['policy'].name}")
    state = read_policy_state(paths["policy"], where)
    stats = None
    if needs_stats:
        if not paths["stats"].is_file():
            raise IncompleteSaveError(
                f"{where} has no {paths['stats'].name} (the observation statistics the policy was trained with)"
            )
        stats = read_stats(paths["stats"], where)
        if int(stats["num_timesteps"]) != state["num_timesteps"]:
            raise IncompleteSaveError(
                f"{where}: {paths['policy'].name} (step {state['num_timesteps']}) and {paths['stats'].name} "
                f"(step {int(stats['num_timesteps'])}) are from different saves (a save was cut short, or one "
                "is being written now)"
            )
    return SavedState(
        str(paths["policy"]), state["num_timesteps"], state["n_updates"], state["policy"], state["optimizer"], stats
    )


def checkpoint_prefixes(folder: str | os.PathLike) -> list[str]:
    """``checkpoints/ckpt_<steps>_`` prefixes (relative to ``folder``), newest first."""
    directory = Path(folder) / CHECKPOINT_DIR
    if not directory.is_dir():
        return []
    steps = sorted(
        (int(m.group(1)) for p in directory.iterdir() if (m := CHECKPOINT_PATTERN.fullmatch(p.name))), reverse=True
    )
    return [f"{CHECKPOINT_DIR}/ckpt_{n}_" for n in steps]


def find_state(
    folder: str | os.PathLike, needs_stats: bool, recorded_steps: int = 0
) -> tuple[SavedState | None, list[str]]:
    """The newest complete save of a run: the latest files, else the newest complete checkpoint.

    Returns (state, or None when the run saved nothing yet; notes on the saves skipped).
    Only a save cut short (:class:`IncompleteSaveError`, what a kill between two files
    leaves) is skipped; a corrupt file is damage, not a kill (every file is written
    atomically), and raises. When no save is complete: None if run.json never recorded one
    (``recorded_steps`` 0: the first save was cut short), else the error.
    """
    folder = Path(folder)
    notes: list[str] = []
    incomplete: IncompleteSaveError | None = None
    for prefix in ["", *checkpoint_prefixes(folder)]:
        if not artifact_paths(folder, prefix)["policy"].is_file():
            continue
        try:
            state = read_state(folder, prefix, needs_stats)
        except IncompleteSaveError as error:
            incomplete = incomplete or error
            notes.append(f"skipped {prefix or 'the latest files'}: {error}")
            continue
        return state, notes
    if incomplete is not None and recorded_steps > 0:
        raise incomplete
    if incomplete is not None:
        notes.append("no save is complete (the first one was cut short)")
    return None, notes


# ------------------------------------------------------------------ env signature
def env_version(env_id: str) -> str:
    """``"v0"`` from ``"ODQuad-Hover-v0"`` (the Gymnasium version suffix)."""
    name, _, version = env_id.rpartition("-v")
    if not name or not version.isdigit():
        raise ValueError(f"env_id: {env_id!r} has no Gymnasium version suffix '-v<N>'")
    return f"v{version}"


def package_version() -> str:
    try:
        from importlib.metadata import version

        return version("odquad-gym")
    except Exception:  # noqa: BLE001 - not installed as a distribution (source checkout)
        return "unknown"


def env_signature(env) -> dict[str, Any]:
    """What a trained policy depends on: observation layout (names, sizes, scales, clip) and action space."""
    base = env.unwrapped
    layout = base.layout
    return {
        "observation": {
            "size": int(layout.size),
            "clip": float(layout.clip),
            "blocks": [[block.name, int(block.size), float(block.scale)] for block in layout.blocks],
        },
        "action": {
            "shape": list(env.action_space.shape),
            "low": float(np.min(env.action_space.low)),
            "high": float(np.max(env.action_space.high)),
        },
        "action_mode": base.action_mode.name,
        "policy_rate_hz": int(base.policy_rate_hz),
    }


def software_versions() -> dict[str, str]:
    import gymnasium
    import stable_baselines3
    import torch

    return {
        "odquad_gym": package_version(),
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
        "gymnasium": gymnasium.__version__,
        "numpy": np.__version__,
        "python": platform.python_version(),
    }


# ------------------------------------------------------------------ loading
@dataclass
class LoadedRun:
    """A policy run ready to evaluate: the model, its frozen VecNormalize, its manifest."""

    path: Path
    name: str
    manifest: dict[str, Any]
    model: Any
    vec_normalize: Any  # VecNormalize (training=False, norm_reward=False) or None

    @property
    def env_id(self) -> str:
        return self.manifest["env_id"]

    @property
    def action_mode(self) -> str:
        return self.manifest["action_mode"]

    @property
    def env_overrides(self) -> dict[str, Any]:
        return dict(self.manifest.get("env_overrides") or {})

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """SB3-style predict on *raw* env observations: the saved statistics are applied here."""
        if self.vec_normalize is not None:
            observation = self.vec_normalize.normalize_obs(np.asarray(observation, dtype=np.float32))
        return self.model.predict(observation, state=state, episode_start=episode_start, deterministic=deterministic)


# the manifest's fields a reader relies on, and their JSON types
MANIFEST_TYPES: dict[str, tuple[type, ...]] = {
    "format": (int,),
    "env_id": (str,),
    "env_version": (str,),
    "action_mode": (str,),
    "signature": (dict,),
    "num_timesteps": (int,),
}
OPTIONAL_MANIFEST_TYPES: dict[str, tuple[type, ...]] = {
    "env_overrides": (dict, type(None)),
    "normalize_obs": (bool,),
    "normalize_reward": (bool,),
    "total_timesteps": (int,),
    "status": (str,),
    "versions": (dict,),
    "sessions": (list,),
    "best": (dict,),  # {"timesteps", "mean_return"} of best_policy.pt (train.py's periodic evaluation)
}


def read_manifest(folder: str | os.PathLike) -> dict[str, Any]:
    folder = Path(folder)
    where = f"run folder {str(folder)!r}"
    if not folder.exists():
        raise RunFolderError(f"{where} does not exist")
    if not folder.is_dir():
        raise RunFolderError(f"{where} is not a folder")
    path = folder / MANIFEST_FILE
    if path.is_symlink():
        raise RunFolderError(f"{where}: {MANIFEST_FILE} is a symbolic link")
    if not path.is_file():
        raise RunFolderError(f"{where} has no {MANIFEST_FILE}: not a train.py run folder")
    try:
        manifest = read_json(path, MANIFEST_FILE, MAX_MANIFEST_BYTES)
    except ValueError as error:  # JSON, nesting, size, encoding
        raise RunFolderError(f"{where}: {MANIFEST_FILE} is corrupt ({quote(str(error))})") from None
    if not isinstance(manifest, dict):
        raise RunFolderError(f"{where}: {MANIFEST_FILE} is corrupt (not a JSON object)")
    missing = [k for k in MANIFEST_TYPES if k not in manifest]
    if missing:
        raise RunFolderError(f"{where}: {MANIFEST_FILE} lacks {missing}")
    if manifest["format"] != MANIFEST_FORMAT:
        raise IncompatibleRunError(f"{where}: manifest format {quote(manifest['format'])}, this version reads {MANIFEST_FORMAT}")
    for key, types in [*MANIFEST_TYPES.items(), *OPTIONAL_MANIFEST_TYPES.items()]:
        if key in manifest and (not isinstance(manifest[key], types) or (bool not in types and isinstance(manifest[key], bool))):
            names = " or ".join("null" if t is type(None) else {"dict": "object", "list": "array", "str": "string"}.get(t.__name__, t.__name__) for t in types)
            raise RunFolderError(f"{where}: {MANIFEST_FILE} is corrupt ({key}: expected {names}, got {quote(manifest[key])})")
    if manifest["num_timesteps"] < 0:
        raise RunFolderError(f"{where}: {MANIFEST_FILE} is corrupt (num_timesteps {manifest['num_timesteps']} < 0)")
    if not all(isinstance(session, dict) for session in manifest.get("sessions", [])):
        raise RunFolderError(f"{where}: {MANIFEST_FILE} is corrupt (sessions: expected an array of objects)")
    return manifest


def read_eval_history(folder: str | os.PathLike) -> list[dict[str, Any]]:
    """``eval.json``: ``[{"timesteps": int, "mean_return": float}, ...]`` ([] if absent); RunFolderError if corrupt."""
    folder = Path(folder)
    path = folder / EVAL_FILE
    if not path.exists():
        return []
    where = f"run folder {str(folder)!r}: {EVAL_FILE}"
    try:
        history = read_json(path, EVAL_FILE, MAX_HISTORY_BYTES)
    except ValueError as error:
        raise RunFolderError(f"{where} is corrupt ({quote(str(error))})") from None
    if not isinstance(history, list):
        raise RunFolderError(f"{where} is corrupt (not a JSON array)")
    for entry in history:
        if (
            not isinstance(entry, dict)
            or type(entry.get("timesteps")) is not int
            or not isinstance(entry.get("mean_return"), (int, float, type(None)))
            or isinstance(entry.get("mean_return"), bool)
        ):
            raise RunFolderError(f"{where} is corrupt (entry {quote(entry)}: expected timesteps and mean_return)")
    return history


def check_compatible(manifest: dict[str, Any], env, env_id: str, where: str) -> list[str]:
    """Raise IncompatibleRunError unless ``env`` gives the policy the observations/actions it was trained on.

    Returns warnings (differences that do not change the interface, e.g. the package version).
    """
    problems = []
    if manifest["env_version"] != env_version(env_id):
        problems.append(f"env version {manifest['env_version']} (trained on {manifest['env_id']}) != {env_id}")
    elif (trained := _task_of(manifest["env_id"])) != (task := _task_of(env_id)):
        problems.append(f"task {trained or 'unknown'} (trained on {manifest['env_id']}) != {task} ({env_id})")
    current = env_signature(env)
    saved = manifest["signature"]
    for key in ("observation", "action", "action_mode"):
        if saved.get(key) != to_jsonable(current[key]):
            if key == "observation":
                problems.append(
                    f"observation layout differs: run {describe_layout(saved.get(key))}, "
                    f"installed env {describe_layout(current[key])}"
                )
            else:
                problems.append(f"{key} differs: run {saved.get(key)!r}, installed env {current[key]!r}")
    if problems:
        raise IncompatibleRunError(f"{where}: incompatible with the installed environment: " + "; ".join(problems))
    warnings = []
    saved_version = manifest.get("versions", {}).get("odquad_gym")
    if saved_version and saved_version != package_version():
        warnings.append(
            f"{where}: trained with odquad_gym {saved_version}, installed {package_version()} "
            "(same observation layout and env version)"
        )
    if saved.get("policy_rate_hz") != current["policy_rate_hz"]:
        warnings.append(
            f"{where}: trained at {saved.get('policy_rate_hz')} Hz, evaluated at {current['policy_rate_hz']} Hz"
        )
    return warnings


def _task_of(env_id: str) -> str | None:
    """The task of an ODQuad id (``ODQuad-Hover-Full-v0``: hover), None for any other id."""
    try:
        return odquad_gym.id_task_and_mode(env_id)[0]
    except ValueError:
        return None


def check_config_matches(config: Mapping[str, Any], manifest: Mapping[str, Any], where: str) -> None:
    """RunFolderError unless the folder's config.yaml and run.json name the same env and action mode."""
    ours = (config["env_id"], config["action_mode"])
    theirs = (manifest["env_id"], manifest["action_mode"])
    if ours != theirs:
        raise RunFolderError(f"{where}: {CONFIG_FILE} ({ours[0]}, {ours[1]}) and {MANIFEST_FILE} "
                             f"({theirs[0]}, {theirs[1]}) disagree on the env or the action mode")


def describe_layout(observation: Any) -> str:
    if not isinstance(observation, Mapping):
        return repr(observation)
    blocks = observation.get("blocks") or []
    names = ", ".join(f"{b[0]}({b[1]})" for b in blocks if isinstance(b, (list, tuple)) and len(b) >= 2)
    return f"{observation.get('size')} values [{names}]"


def load_run(
    folder: str | os.PathLike, env, env_id: str, best: bool = False, trust_pickle: bool = False
) -> tuple[LoadedRun, list[str]]:
    """Load ``folder``'s policy and statistics for evaluation on ``env`` (built by the caller).

    ``env`` must already be made with the run's action mode (``manifest["action_mode"]``).
    Reads ``policy.pt`` + ``vecnormalize.npz`` + ``config.yaml`` (nothing that can run
    code); a folder without them (written by an older version) needs ``trust_pickle``
    to load its ``model.zip`` / ``vecnormalize.pkl``.
    """
    folder = Path(folder)
    manifest = read_manifest(folder)
    where = f"run folder {str(folder)!r}"
    check_no_symlinks(folder)
    warnings = check_compatible(manifest, env, env_id, where)
    prefix = BEST_PREFIX if best else ""
    paths = artifact_paths(folder, prefix)
    needs_stats = bool(manifest.get("normalize_obs", True))
    name = folder.name + ("[best]" if best else "")
    if not paths["policy"].is_file():
        if paths["model"].is_file() and trust_pickle:
            model, vec_normalize = _load_pickled(folder, paths, env, needs_stats, where)
            return LoadedRun(folder, name, manifest, model, vec_normalize), warnings
        if paths["model"].is_file():
            raise RunFolderError(
                f"{where} has no {paths['policy'].name}, only {paths['model'].name} (written by an older version): "
                "that is a pickle, which runs any code its author put in it; pass --trust-pickle "
                "(trust_pickle=True) only if you trust where the folder came from"
            )
        raise RunFolderError(f"{where} has no {paths['policy'].name}")
    if best:
        state = read_state(folder, prefix, needs_stats)
    else:  # the newest complete save: a resume may be writing the latest files now
        state, skipped = find_state(folder, needs_stats, manifest["num_timesteps"])
        if state is None:
            raise RunFolderError(f"{where} has no complete save yet ({'; '.join(skipped)})")
        warnings += [f"{where}: {note}" for note in skipped]
    from .config import load_config

    try:
        config = load_config(folder / CONFIG_FILE)
    except ValueError as error:
        raise RunFolderError(f"{where}: {CONFIG_FILE}: {error}") from None
    check_config_matches(config, manifest, where)  # the policy is built from config.yaml
    model = _policy_from_config(config, state, env, where)
    vec_normalize = None
    if needs_stats:
        vec_normalize = _frozen_vec_normalize(config, env, state.stats, where)
    return LoadedRun(folder, name, manifest, model, vec_normalize), warnings


def _policy_from_config(config: Mapping[str, Any], state: SavedState, env, where: str):
    """The SB3 policy PPO builds from the run's config.yaml, with the saved weights."""
    policy = build_policy(config, env.observation_space, env.action_space)
    try:
        policy.load_state_dict(state.policy)
    except (RuntimeError, KeyError, TypeError) as error:  # missing/unexpected keys, size mismatch
        raise IncompatibleRunError(
            f"{where}: the weights of {Path(state.where).name} do not fit the policy of {CONFIG_FILE} and the env "
            f"({quote(' '.join(str(error).split()))})"
        ) from None
    policy.set_training_mode(False)
    return policy


def _frozen_vec_normalize(config: Mapping[str, Any], env, stats, where: str):
    """A VecNormalize around ``env`` with the saved statistics, frozen, raw rewards."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    vec_normalize = VecNormalize(
        DummyVecEnv([lambda: env]),
        training=False,
        norm_obs=True,
        norm_reward=False,
        clip_obs=config["normalize"]["clip_obs"],
        clip_reward=config["normalize"]["clip_reward"],
        gamma=config["gamma"],
    )
    apply_stats(vec_normalize, stats, where)
    return vec_normalize


def _load_pickled(folder: Path, paths: Mapping[str, Path], env, needs_stats: bool, where: str):
    """The pre-policy.pt way (``--trust-pickle``): SB3's zip and the VecNormalize pickle."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    # Schedules are not needed to predict; replacing them avoids unpickling training-time objects.
    custom = {"learning_rate": 0.0, "lr_schedule": lambda _: 0.0, "clip_range": lambda _: 0.0}
    try:
        model = PPO.load(paths["model"], device="cpu", custom_objects=custom)
    except Exception as error:  # noqa: BLE001 - zip, pickle, torch and KeyError failures all mean "corrupt"
        raise RunFolderError(
            f"{where}: {paths['model'].name} is not a readable SB3 PPO model ({type(error).__name__}: {quote(str(error))})"
        ) from None
    if model.observation_space.shape != env.observation_space.shape:
        raise IncompatibleRunError(
            f"{where}: model observation shape {model.observation_space.shape} != env {env.observation_space.shape}"
        )
    if model.action_space.shape != env.action_space.shape:
        raise IncompatibleRunError(f"{where}: model action shape {model.action_space.shape} != env {env.action_space.shape}")
    if not needs_stats:
        return model, None
    if not paths["pickle"].is_file():
        raise RunFolderError(f"{where} has no {paths['pickle'].name} (the observation statistics the policy was trained with)")
    try:
        with open(paths["pickle"], "rb") as handle:
            vec_normalize = pickle.load(handle)
    except Exception as error:  # noqa: BLE001
        raise RunFolderError(f"{where}: {paths['pickle'].name} is corrupt ({type(error).__name__}: {quote(str(error))})") from None
    if not isinstance(vec_normalize, VecNormalize):
        raise RunFolderError(f"{where}: {paths['pickle'].name} holds a {type(vec_normalize).__name__}, not VecNormalize statistics")
    try:
        vec_normalize.set_venv(DummyVecEnv([lambda: env]))
    except (AssertionError, ValueError) as error:
        raise IncompatibleRunError(f"{where}: {paths['pickle'].name} does not fit the env ({error})") from None
    vec_normalize.training = False
    vec_normalize.norm_reward = False
    return model, vec_normalize
