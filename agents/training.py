"""The training run behind ``train.py``: run folder, callbacks, signals, resume, final comparison.

:func:`train` is the one code path (``train.py`` parses the command line and calls
:func:`main`; the tests call :func:`train` directly). What it guarantees:

* the run folder is locked (``flock`` on ``.lock``) for the whole run: a second
  train.py on the same folder, new or ``--resume``, refuses with a message;
* every file of the run folder is written atomically (:mod:`agents.run_folder`); a new
  folder appears whole (config.yaml + run.json) by one rename;
* the policy (``policy.pt``: weights, optimizer, counters), its statistics
  (``vecnormalize.npz``), SB3's ``model.zip`` + ``vecnormalize.pkl`` and ``run.json``
  are saved at every checkpoint (copies under ``checkpoints/`` first): at the end of
  the session's first rollout, then every ``checkpoint_freq`` total env steps and every
  ``checkpoint_minutes``; at the end; on SIGINT / SIGTERM (first signal: stop after the
  current env step, save, exit with 128 + signal number; a second one aborts the step,
  and the model is still saved); and on a crash (status ``failed``, then the error
  propagates). A run killed in any way (``kill -9`` included) loses at most the steps
  since its last checkpoint;
* ``--resume DIR`` rebuilds the model from ``config.yaml``, loads the newest complete
  save (the latest files, else the newest checkpoint; nothing unpickled) and continues
  the same step counter with the optimizer state (``reset_num_timesteps=False``;
  ``total_timesteps`` is the run's overall target, so the learning-rate schedule and
  the TensorBoard curves continue). A folder left "running" by a process that is gone
  is resumed (its session is marked ``killed``); one that saved nothing yet starts again
  at step 0. Nothing in the folder changes until the resume has loaded everything;
* periodic evaluation (``eval.freq``) on a separate env with the training statistics
  copied in, on the same held-out episodes every time (``eval.seed``); the history (mean
  return and task metrics: success rate, position/attitude RMS, termination reasons, also
  per rollout in TensorBoard: :class:`TaskMetrics`) goes to ``eval.json`` and the best
  model to ``best_policy.pt`` + ``best_vecnormalize.npz``
  (and SB3's ``best_model.zip`` + ``best_vecnormalize.pkl``).
"""

from __future__ import annotations

import argparse
import contextlib
import datetime as _dt
import math
import os
import re
import shlex
import shutil
import signal
import sys
import tempfile
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Self

import numpy as np

from odquad_gym.cli import ArgumentParser, fail, int_in, output_dir
from odquad_gym.config import read_text
from odquad_gym.outputs import timestamped

from . import run_folder as rf
from .config import (
    CLI_OVERRIDES,
    DEFAULT_CONFIG,
    MAX_ENVS,
    MAX_SEED,
    MAX_TIMESTEPS,
    VEC_ENVS,
    dump_config,
    load_config,
    validate_config,
)

SECONDS_PER_MINUTE = 60.0


class TrainingError(ValueError):
    """A training run cannot start (bad run folder, --resume misuse, ...)."""


@dataclass
class TrainResult:
    run_dir: Path
    status: str  # finished | interrupted
    num_timesteps: int
    signal: int | None = None
    comparison: dict | None = None

    @property
    def exit_code(self) -> int:
        return 128 + self.signal if self.signal else 0


def _now() -> str:
    return _dt.datetime.now().astimezone().isoformat(timespec="seconds")


# ------------------------------------------------------------------ signals
class StopFlag:
    """SIGINT/SIGTERM handler: the first signal asks the run to stop and save, a second aborts the step."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.signal: int | None = None
        self._previous: dict[int, Any] = {}

    def _handle(self, signum, frame) -> None:
        if self.signal is not None:
            raise KeyboardInterrupt
        self.signal = signum
        print(
            f"\n[train] {signal.Signals(signum).name}: stopping after the current step and saving "
            "(send again to abort the step)",
            file=sys.stderr,
            flush=True,
        )

    def __enter__(self) -> Self:
        for sig in self.SIGNALS:
            with contextlib.suppress(ValueError):  # not the main thread: no handlers
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)


# ------------------------------------------------------------------ callbacks
def _callbacks():
    """Callback classes (defined lazily: importing SB3/torch is slow)."""
    from stable_baselines3.common.callbacks import BaseCallback, EvalCallback

    class StopOnSignal(BaseCallback):
        def __init__(self, flag: StopFlag) -> None:
            super().__init__()
            self.flag = flag

        def _on_step(self) -> bool:
            return self.flag.signal is None

    class Checkpoint(BaseCallback):
        """Checkpoint copies, then the run's latest files, then run.json (:meth:`RunFolder.checkpoint`).

        Saved at the end of the session's first rollout (so that a run killed early
        resumes), then every ``freq`` total env steps and every ``seconds`` of wall-clock
        time (either 0 = off).
        """

        def __init__(self, run: RunFolder, freq: int, seconds: float) -> None:
            super().__init__()
            self.run, self.freq, self.seconds = run, freq, seconds
            self.next_at = 0
            self.last_save = time.monotonic()
            self.saved = False

        def _on_training_start(self) -> None:
            self.next_at = (self.num_timesteps // self.freq + 1) * self.freq if self.freq else None
            self.last_save = time.monotonic()

        def _save(self) -> None:
            self.run.checkpoint(self.model)
            steps = self.num_timesteps
            if self.freq:
                self.next_at = (steps // self.freq + 1) * self.freq
            self.last_save, self.saved = time.monotonic(), True

        def _on_step(self) -> bool:
            by_steps = self.next_at is not None and self.num_timesteps >= self.next_at
            by_time = self.seconds > 0 and time.monotonic() - self.last_save >= self.seconds
            if by_steps or by_time:
                self._save()
            return True

        def _on_rollout_end(self) -> None:
            if not self.saved:
                self._save()

    class SaveBest(BaseCallback):
        def __init__(self, run: RunFolder) -> None:
            super().__init__()
            self.run = run

        def _on_step(self) -> bool:
            rf.save_artifacts(self.model, self.run.path, rf.BEST_PREFIX)
            self.run.record_best(self.num_timesteps, self.parent.best_mean_reward)
            return True

    class RecordEval(BaseCallback):
        def __init__(self, run: RunFolder) -> None:
            super().__init__()
            self.run = run

        def _on_step(self) -> bool:
            self.run.record_eval(self.num_timesteps, self.parent.last_mean_reward, self.parent.metrics.summary())
            return True

    class SeededEval(EvalCallback):
        """EvalCallback on the same episodes every time (the eval env is reseeded before each evaluation),
        starting from the run's best return: a resumed session replaces best_* only on a better evaluation.
        Each evaluation's task metrics (:class:`TaskMetrics`) go to the logger under ``eval/``."""

        def __init__(self, *args, eval_seed: int, best_mean_reward: float, **kwargs) -> None:
            super().__init__(*args, **kwargs)
            self.eval_seed = eval_seed
            self.best_mean_reward = best_mean_reward
            self.metrics = TaskMetrics()

        def _on_step(self) -> bool:
            if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
                self.eval_env.seed(self.eval_seed)
                self.metrics = TaskMetrics()
            return super()._on_step()

        def _log_success_callback(self, locals_: dict[str, Any], globals_: dict[str, Any]) -> None:
            super()._log_success_callback(locals_, globals_)
            if self.metrics.add(locals_["i"], locals_["info"], locals_["done"]):
                self.metrics.record(self.logger, "eval")  # before EvalCallback dumps the evaluation's line

    class RolloutMetrics(BaseCallback):
        """The task metrics of the training episodes that ended in each rollout, under ``rollout/``."""

        def __init__(self) -> None:
            super().__init__()
            self.metrics = TaskMetrics()

        def _on_step(self) -> bool:
            for index, (info, done) in enumerate(zip(self.locals["infos"], self.locals["dones"], strict=True)):
                self.metrics.add(index, info, bool(done))
            return True

        def _on_rollout_end(self) -> None:
            self.metrics.record(self.logger, "rollout")
            self.metrics.episodes.clear()  # the episodes under way go on into the next rollout

    return StopOnSignal, Checkpoint, SaveBest, RecordEval, SeededEval, RolloutMetrics


class TaskMetrics:
    """What an episode achieved, from the infos of its steps: success (it ran to its time limit), RMS over its
    steps of |pos_error| (mm) and |att_error| (deg), as agents.comparison reports them, and its termination reason.

    :meth:`add` takes each step's info of env ``index``; :meth:`summary` gives the episodes ended so far:
    ``episodes``, ``success_rate``, ``pos_rms_mm`` and ``att_rms_deg`` (means over episodes) and
    ``terminations`` (reason -> episodes; "" is none).
    """

    def __init__(self) -> None:
        self.running: dict[int, list[float]] = {}  # env index -> [sum |pos|^2, sum |att|^2, steps]
        self.episodes: list[tuple[float, float, str]] = []

    def add(self, index: int, info: Mapping[str, Any], done: bool) -> bool:
        """One step of env ``index``; True if it ended an episode."""
        sums = self.running.setdefault(index, [0.0, 0.0, 0])
        sums[0] += float(np.sum(np.square(info["pos_error"])))
        sums[1] += float(np.sum(np.square(info["att_error"])))
        sums[2] += 1
        if done:
            position, attitude, steps = self.running.pop(index)
            self.episodes.append(
                (1e3 * math.sqrt(position / steps), math.degrees(math.sqrt(attitude / steps)), info["termination_reason"])
            )
        return done

    def summary(self) -> dict[str, Any]:
        if not self.episodes:
            return {"episodes": 0}
        position, attitude, reasons = zip(*self.episodes, strict=True)
        return {
            "episodes": len(self.episodes),
            "success_rate": reasons.count("") / len(reasons),
            "pos_rms_mm": float(np.mean(position)),
            "att_rms_deg": float(np.mean(attitude)),
            "terminations": {reason: reasons.count(reason) for reason in sorted(set(reasons)) if reason},
        }

    def record(self, logger, prefix: str) -> None:
        """The summary as scalars of SB3's logger (TensorBoard): the terminations as fractions of the episodes."""
        summary = self.summary()
        if not summary["episodes"]:
            return
        for key in ("success_rate", "pos_rms_mm", "att_rms_deg"):
            logger.record(f"{prefix}/{key}", summary[key])
        for reason, count in summary["terminations"].items():
            logger.record(f"{prefix}/termination_{reason}", count / summary["episodes"])


# ------------------------------------------------------------------ run folder
class RunFolder:
    """The run folder of one training run, locked (see :mod:`agents.run_folder` for its files)."""

    def __init__(self, path: Path, manifest: dict[str, Any], lock: rf.RunLock) -> None:
        self.path = path
        self.manifest = manifest
        self.lock = lock
        self.eval_history: list[dict] = rf.read_eval_history(path)  # a corrupt file is refused, not reset

    @property
    def best_mean_return(self) -> float:
        """The mean return of ``best_policy.pt`` (what a new evaluation must beat); -inf if there is none.

        run.json's ``best``; for a folder of an older version (no ``best``), the best of eval.json.
        """
        if not rf.artifact_paths(self.path, rf.BEST_PREFIX)["policy"].is_file():
            return -math.inf
        best = self.manifest.get("best")
        if isinstance(best, dict) and _is_number(best.get("mean_return")):
            return float(best["mean_return"])
        returns = [entry["mean_return"] for entry in self.eval_history if _is_number(entry["mean_return"])]
        return max(returns, default=-math.inf)

    def record_best(self, timesteps: int, mean_return: float) -> None:
        """After the best_* files are saved: their evaluation in run.json, what a resume restores."""
        self.manifest["best"] = {"timesteps": int(timesteps), "mean_return": float(mean_return)}
        self.write_manifest()

    def write_manifest(self) -> None:
        self.manifest["updated"] = _now()
        rf.atomic_write_json(self.path / rf.MANIFEST_FILE, self.manifest)

    def begin_session(self, config: Mapping[str, Any], command: str, start_steps: int, notes: Sequence[str]) -> None:
        """config.yaml, command.txt, then the new session in run.json: only once everything is loaded."""
        removed = rf.remove_temporary_files(self.path)  # what saves cut short by a kill -9 left
        if removed:
            notes = [*notes, f"removed the temporary files of saves cut short: {removed}"]
        sessions = self.manifest["sessions"]
        if sessions and sessions[-1].get("status") == "running":
            # its process is gone (we hold the lock): killed before it could record its end
            sessions[-1]["status"] = "killed"
        command_file = self.path / rf.COMMAND_FILE
        previous = read_text(command_file, rf.COMMAND_FILE, rf.MAX_MANIFEST_BYTES) if command_file.exists() else ""
        rf.atomic_write(self.path / rf.CONFIG_FILE, dump_config(config))
        rf.atomic_write(self.path / rf.COMMAND_FILE, previous + command + "\n")
        session = {"started": _now(), "command": command, "start_timesteps": int(start_steps), "status": "running"}
        if notes:
            session["notes"] = list(notes)
        sessions.append(session)
        self.manifest["num_timesteps"] = int(start_steps)
        self.manifest["total_timesteps"] = config["total_timesteps"]
        self.manifest["status"] = "running"
        self.write_manifest()

    def save(self, model, status: str) -> None:
        """The latest files (policy.pt + vecnormalize.npz + SB3's pair), then run.json with the step counter."""
        self._check_inside()
        rf.save_artifacts(model, self.path)
        self._record(model, status)

    def checkpoint(self, model) -> None:
        """``checkpoints/ckpt_<steps>_*`` first, then the latest files: a kill at any point leaves a complete save."""
        self._check_inside()
        rf.save_artifacts(model, self.path, f"{rf.CHECKPOINT_DIR}/ckpt_{int(model.num_timesteps)}_")
        self.save(model, "running")

    def _record(self, model, status: str) -> None:
        self.manifest["num_timesteps"] = int(model.num_timesteps)
        self.manifest["status"] = status
        self.manifest["sessions"][-1].update(end_timesteps=int(model.num_timesteps), status=status, ended=_now())
        self.write_manifest()

    def _check_inside(self) -> None:
        # a link made while the run is going would send its next files elsewhere
        for name in (rf.CHECKPOINT_DIR, *rf.artifact_paths(".").values()):
            if (self.path / name).is_symlink():
                raise rf.RunFolderError(f"run folder {str(self.path)!r}: {str(name)!r} became a symbolic link")

    def record_eval(self, timesteps: int, mean_return: float, metrics: Mapping[str, Any] | None = None) -> None:
        """One evaluation in eval.json: its step, mean return and task metrics (:meth:`TaskMetrics.summary`)."""
        self.eval_history.append({"timesteps": int(timesteps), "mean_return": float(mean_return), **(metrics or {})})
        rf.atomic_write_json(self.path / rf.EVAL_FILE, self.eval_history)


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def default_run_dir(config_path: Path) -> Path:
    """``<output root>/<config>-<timestamp>``, absolute; the name never hidden (``..yaml``) nor a path."""
    name = re.sub(r"[^A-Za-z0-9_.=+-]+", "_", config_path.stem).lstrip(".") or "run"
    return timestamped(name)


def _new_manifest(config: Mapping[str, Any], config_name: str, signature: dict, total: int) -> dict[str, Any]:
    return {
        "format": rf.MANIFEST_FORMAT,
        "config_name": config_name,
        "env_id": config["env_id"],
        "env_version": rf.env_version(config["env_id"]),
        "action_mode": config["action_mode"],
        "env_overrides": dict(config["env_overrides"]),
        "max_episode_steps": config["max_episode_steps"],
        "normalize_obs": bool(config["normalize"]["obs"]),
        "normalize_reward": bool(config["normalize"]["reward"]),
        "signature": signature,
        "versions": rf.software_versions(),
        "seed": config["seed"],
        "total_timesteps": total,
        "num_timesteps": 0,
        "status": "created",
        "created": _now(),
        "updated": _now(),
        "files": {
            "policy": rf.POLICY_FILE,
            "vecnormalize": rf.STATS_FILE,
            "config": rf.CONFIG_FILE,
            "sb3_model": rf.MODEL_FILE,
            "sb3_vecnormalize": rf.VECNORMALIZE_FILE,
        },
        "sessions": [],
    }


@dataclass
class Prepared:
    """What :func:`_prepare` read, checked and locked; nothing of the run is written yet (but a new folder)."""

    config: dict[str, Any]
    run: RunFolder
    hover: Any
    state: rf.SavedState | None = None  # the save to continue from (None: start at step 0)
    pickled: bool = False  # --trust-pickle resume from model.zip / vecnormalize.pkl
    notes: list[str] | None = None


def _check_device(device: str) -> None:
    if device == "cuda":
        import torch

        if not torch.cuda.is_available():
            raise TrainingError("device: 'cuda' but torch sees no CUDA GPU on this machine; use cpu or auto")


def _probe(config: Mapping[str, Any]):
    """(signature, hover action) of the config's env."""
    from .ppo import hover_action, make_env

    probe = make_env(config["env_id"], config["action_mode"], config["env_overrides"], config["max_episode_steps"])
    try:
        return rf.env_signature(probe), hover_action(probe), probe
    except BaseException:
        probe.close()
        raise


def _prepare_resume(path: Path, overrides, trust_pickle: bool) -> Prepared:
    where = f"run folder {str(path)!r}"
    manifest = rf.read_manifest(path)
    lock = rf.RunLock(path).acquire()
    try:
        rf.check_no_symlinks(path)
        if not (path / rf.CONFIG_FILE).is_file():
            raise rf.RunFolderError(f"{where} has no {rf.CONFIG_FILE}: nothing to resume")
        config = load_config(path / rf.CONFIG_FILE, overrides)
        _check_device(config["device"])
        rf.check_config_matches(config, manifest, where)
        _, hover, probe = _probe(config)
        try:
            rf.check_compatible(manifest, probe, config["env_id"], where)
        finally:
            probe.close()
        notes: list[str] = []
        if manifest.get("status") == "running":
            notes.append("the previous session's process is gone (killed): resumed from its last save")
        needs_stats = bool(config["normalize"]["obs"] or config["normalize"]["reward"])
        state, skipped = rf.find_state(path, needs_stats, manifest["num_timesteps"])
        notes += skipped
        pickled = False
        if state is None and (path / rf.MODEL_FILE).is_file():
            if not trust_pickle:
                raise rf.RunFolderError(
                    f"{where} has no {rf.POLICY_FILE}, only {rf.MODEL_FILE} (written by an older version): that is a "
                    "pickle, which runs any code its author put in it; pass --trust-pickle only if you trust "
                    "where the folder came from"
                )
            if needs_stats and not (path / rf.VECNORMALIZE_FILE).is_file():
                raise rf.RunFolderError(f"{where} has no {rf.VECNORMALIZE_FILE}: nothing to resume")
            pickled = True
        elif state is None:
            notes.append("the run had saved nothing yet: it starts again at step 0")
        run = RunFolder(path, manifest, lock)
        return Prepared(config, run, hover, state, pickled, notes)
    except BaseException:
        lock.release()
        raise


def _prepare_new(config_path: Path, overrides, run_dir) -> Prepared:
    config = load_config(config_path, overrides)
    _check_device(config["device"])
    path = Path(run_dir).resolve() if run_dir is not None else default_run_dir(config_path)
    where = f"run folder {str(path)!r}"
    if path.exists() and not path.is_dir():
        raise TrainingError(f"{where} is a file, not a folder; choose another --run-dir")
    if (path / rf.MANIFEST_FILE).exists():
        raise TrainingError(f"{where} already holds a run; continue it with --resume {path}")
    if path.exists() and any(path.iterdir()):
        raise TrainingError(f"{where} exists and is not empty; choose another --run-dir")
    signature, hover, probe = _probe(config)
    probe.close()
    manifest = _new_manifest(config, config_path.stem, signature, config["total_timesteps"])
    # The folder appears whole (config.yaml, run.json, .lock held) by one rename: a start
    # killed at any moment leaves either no folder or one that --resume continues.
    path.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".creating", dir=path.parent))
    lock = rf.RunLock(staging).acquire()
    try:
        os.chmod(staging, 0o777 & ~rf._UMASK)  # mkdtemp makes 0700
        rf.atomic_write(staging / rf.CONFIG_FILE, dump_config(config))
        rf.atomic_write_json(staging / rf.MANIFEST_FILE, manifest)
        try:
            os.rename(staging, path)  # onto an empty folder too (rename(2) replaces an empty directory)
        except OSError as error:
            raise TrainingError(f"{where} cannot be created ({error.strerror}); choose another --run-dir") from None
    except BaseException:
        lock.release()
        shutil.rmtree(staging, ignore_errors=True)
        raise
    lock.folder = path
    return Prepared(config, RunFolder(path, manifest, lock), hover, notes=[])


def train(
    config_path: str | os.PathLike | None = DEFAULT_CONFIG,
    *,
    overrides: Mapping[str, Any] | None = None,
    run_dir: str | os.PathLike | None = None,
    resume: str | os.PathLike | None = None,
    progress_bar: bool = True,
    compare: bool = True,
    command: str | None = None,
    handle_signals: bool = True,
    trust_pickle: bool = False,
) -> TrainResult:
    """Train (or continue) a PPO run; returns where it ended. See the module docstring."""
    command = command if command is not None else shlex.join([sys.executable, *sys.argv])
    if resume is not None:
        prepared = _prepare_resume(Path(resume), overrides, trust_pickle)
    else:
        prepared = _prepare_new(Path(config_path), overrides, run_dir)
    try:
        result, config = _run(prepared, command, progress_bar, handle_signals)
    finally:
        prepared.run.lock.release()
    run = prepared.run
    if result.status == "interrupted":
        print(
            f"[train] interrupted at {result.num_timesteps} steps; saved {run.path / rf.POLICY_FILE} and "
            f"{rf.STATS_FILE}. Continue with: python train.py --resume {run.path}",
            file=sys.stderr,
        )
        return result
    print(f"[train] finished at {result.num_timesteps} steps: {run.path / rf.POLICY_FILE}", flush=True)
    if compare and config["comparison"]["episodes"] > 0:
        from .comparison import compare as run_comparison

        scenario = {k: v for k, v in config["env_overrides"].items() if k != "wrench_compensation"}
        try:
            result.comparison = run_comparison(
                [run.path],
                env_id=config["env_id"],
                episodes=config["comparison"]["episodes"],
                seed=config["comparison"]["seed"],
                overrides=scenario,
                max_episode_steps=config["max_episode_steps"],
                out=run.path / "comparison",
            )
        except ValueError as error:
            raise TrainingError(
                f"training finished and {run.path} is saved, but the comparison failed: {error}. Rerun it with: "
                f"python -m agents.evaluate --runs {run.path} --episodes {config['comparison']['episodes']} "
                f"--seed {config['comparison']['seed']}"
            ) from None
    return result


def _run(prepared: Prepared, command: str, progress_bar: bool, handle_signals: bool) -> tuple[TrainResult, dict]:
    """Build the envs and the model, record the session, learn, save (the lock is held throughout)."""
    import torch
    from stable_baselines3.common.utils import set_random_seed

    from .ppo import build_ppo, load_ppo, make_eval_env, make_training_env, restore_ppo

    config, run, state = prepared.config, prepared.run, prepared.state
    if config["torch_threads"] is not None:
        torch.set_num_threads(config["torch_threads"])
    start_steps = state.num_timesteps if state is not None else 0
    if prepared.pickled:
        start_steps = int(run.manifest["num_timesteps"])
    # a resumed session draws new episodes (seed offset by the steps done), reproducibly
    seed = config["seed"] + start_steps
    set_random_seed(seed)
    tb_dir = str(run.path / rf.TENSORBOARD_DIR)
    needs_stats = config["normalize"]["obs"] or config["normalize"]["reward"]
    if prepared.pickled:
        venv = make_training_env(config, seed, stats_path=run.path / rf.VECNORMALIZE_FILE if needs_stats else None)
    else:
        venv = make_training_env(config, seed, stats=state.stats if state is not None else None)
    eval_env = None
    flag = StopFlag()
    model = None
    begun = False  # run.json has this session (before that, a failure leaves the folder as it was)
    try:
        if prepared.pickled:
            model = load_ppo(run.path / rf.MODEL_FILE, config, venv, tensorboard_log=tb_dir)
        elif state is not None:
            model = restore_ppo(config, venv, state, seed=seed, tensorboard_log=tb_dir)
        else:
            model = build_ppo(config, venv, seed=seed, tensorboard_log=tb_dir, hover=prepared.hover)
        start_steps = int(model.num_timesteps)
        continuing = start_steps > 0
        remaining = config["total_timesteps"] - start_steps
        StopOnSignal, Checkpoint, SaveBest, RecordEval, SeededEval, RolloutMetrics = _callbacks()
        callbacks = [StopOnSignal(flag), RolloutMetrics()]
        if config["checkpoint_freq"] > 0 or config["checkpoint_minutes"] > 0:
            callbacks.append(Checkpoint(run, config["checkpoint_freq"], SECONDS_PER_MINUTE * config["checkpoint_minutes"]))
        if config["eval"]["freq"] > 0:
            eval_env = make_eval_env(config)
            callbacks.append(
                SeededEval(
                    eval_env,
                    eval_seed=config["eval"]["seed"],
                    best_mean_reward=run.best_mean_return,
                    n_eval_episodes=config["eval"]["episodes"],
                    eval_freq=max(config["eval"]["freq"] // config["n_envs"], 1),
                    deterministic=config["eval"]["deterministic"],
                    log_path=None,
                    best_model_save_path=None,
                    callback_on_new_best=SaveBest(run),
                    callback_after_eval=RecordEval(run),
                    verbose=config["verbose"],
                    warn=False,
                )
            )
        # everything is loaded: only now does the run folder change
        run.begin_session(config, command, start_steps, prepared.notes or [])
        begun = True
        for note in prepared.notes or []:
            print(f"[train] {run.path}: {note}", file=sys.stderr, flush=True)
        status = "finished"
        if remaining > 0:
            print(
                f"[train] {run.path}: {config['env_id']} ({config['action_mode']}), "
                f"steps {start_steps} -> {config['total_timesteps']}, {config['n_envs']} x {config['vec_env']} envs",
                flush=True,
            )
            with flag if handle_signals else contextlib.nullcontext():
                try:
                    model.learn(
                        remaining,
                        callback=callbacks,
                        reset_num_timesteps=not continuing,
                        tb_log_name="PPO",
                        progress_bar=progress_bar,
                    )
                except KeyboardInterrupt:
                    flag.signal = flag.signal or signal.SIGINT
                if flag.signal is not None:
                    status = "interrupted"
                run.save(model, status)
        else:
            print(f"[train] {run.path}: already at {start_steps} >= total_timesteps {config['total_timesteps']}")
            run.save(model, status)
    except BaseException:
        if begun:
            with contextlib.suppress(Exception):
                run.save(model, "failed" if flag.signal is None else "interrupted")
        raise
    finally:
        venv.close()
        if eval_env is not None:
            eval_env.close()

    return TrainResult(run.path, status, int(model.num_timesteps), flag.signal), config


# ------------------------------------------------------------------ CLI
class _Terminated(KeyboardInterrupt):
    """SIGINT/SIGTERM outside ``learn()`` (StopFlag's handlers are installed there): unwinds like Ctrl-C,
    so the setup's cleanup runs (a staging folder removed, a temporary file unlinked)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


@contextlib.contextmanager
def _terminate_as_interrupt():
    def handle(signum, frame):
        raise _Terminated(signum)

    previous = {sig: signal.signal(sig, handle) for sig in StopFlag.SIGNALS}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def build_parser() -> argparse.ArgumentParser:
    parser = ArgumentParser(
        prog="train.py", description="Train a PPO policy on an ODQuad env from a YAML config (configs/ppo_*.yaml)."
    )
    parser.add_argument(
        "--config",
        type=Path,
        default=None,
        help=f"training config (default {DEFAULT_CONFIG.relative_to(DEFAULT_CONFIG.parent.parent)})",
    )
    parser.add_argument(
        "--total-timesteps", type=int_in(1, MAX_TIMESTEPS), default=None, help="overall target of env steps of the run"
    )
    parser.add_argument("--seed", type=int_in(0, MAX_SEED), default=None)
    parser.add_argument("--n-envs", type=int_in(1, MAX_ENVS), default=None)
    parser.add_argument("--vec-env", choices=VEC_ENVS, default=None)
    parser.add_argument("--run-dir", type=output_dir, default=None, help="run folder (default runs/<config>-<timestamp>)")
    parser.add_argument(
        "--resume",
        type=Path,
        default=None,
        metavar="DIR",
        help="continue the run in DIR (its config.yaml; same step counter)",
    )
    parser.add_argument(
        "--trust-pickle",
        action="store_true",
        help="allow --resume from model.zip / vecnormalize.pkl of a folder without policy.pt (pickles run code: "
        "only for folders you trust)",
    )
    parser.add_argument("--no-progress-bar", action="store_true")
    parser.add_argument(
        "--no-compare", action="store_true", help="skip the final comparison with the analytic controller"
    )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    overrides = {key: getattr(args, key) for key in CLI_OVERRIDES}
    if args.resume is not None and (args.config is not None or args.run_dir is not None):
        return fail(parser.prog, "--resume DIR continues DIR with its own config.yaml; do not pass --config or --run-dir")
    try:
        with _terminate_as_interrupt():
            result = train(
                args.config or DEFAULT_CONFIG,
            overrides=overrides,
            run_dir=args.run_dir,
            resume=args.resume,
                progress_bar=not args.no_progress_bar,
                compare=not args.no_compare,
                trust_pickle=args.trust_pickle,
            )
    except _Terminated as stop:  # SIGINT/SIGTERM outside learn() (during it, StopFlag stops and saves)
        print(
            f"[train] {signal.Signals(stop.signum).name}: stopped outside training; a run folder keeps its last "
            "complete save (--resume continues it)",
            file=sys.stderr,
        )
        return 128 + stop.signum
    except ValueError as error:  # config, run-folder and env-override errors: a message, no traceback
        return fail(parser.prog, str(error))
    except OSError as error:  # a folder that cannot be written (permissions, disk full, a file in its way)
        return fail(parser.prog, f"{error.filename or ''}: {error.strerror or error}")
    return result.exit_code


__all__ = ["TrainResult", "TrainingError", "main", "train", "validate_config"]
