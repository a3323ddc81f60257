"""The training run behind ``train.py`` (docs/training.md): run folder, callbacks, signals, resume, comparison.

The folder is locked for the whole run and appears whole by one rename. Saves (copies under
``checkpoints/`` first) at the session's first rollout end, every ``checkpoint_freq`` steps and
``checkpoint_minutes``, at the end, on SIGINT/SIGTERM (exit 128 + signal) and on a crash (``failed``).
``--resume`` continues the newest complete save; nothing changes in the folder until all is loaded.
The periodic evaluation runs the same episodes each time; a resumed session replaces ``best_*``
only on a better evaluation.
"""

from __future__ import annotations

import argparse
import contextlib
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
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Self

import numpy as np

from odquad_gym.cli import ArgumentParser, fail, int_in, output_dir
from odquad_gym.config import is_number, read_text
from odquad_gym.outputs import UMASK, atomic_write, timestamped, write_json

from . import run_folder as rf
from .config import CLI_OVERRIDES, DEFAULT_CONFIG, MAX_ENVS, MAX_SEED, MAX_TIMESTEPS, VEC_ENVS, dump_config, load_config

SIGNALS = (signal.SIGINT, signal.SIGTERM)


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


class Terminated(KeyboardInterrupt):
    """A SIGINT/SIGTERM that unwinds like Ctrl-C, so that the setup's cleanup runs."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


class StopFlag:
    """SIGINT/SIGTERM handlers: with ``at_once`` (outside ``learn()``) a signal raises :class:`Terminated`;
    during ``learn()`` the first asks the run to stop after the current step and save, a second aborts the step."""

    def __init__(self, at_once: bool = False) -> None:
        self.at_once, self.signal, self.previous = at_once, None, {}

    def handle(self, signum, frame) -> None:
        if self.at_once or self.signal is not None:
            raise Terminated(signum)
        self.signal = signum
        print(f"\n[train] {signal.Signals(signum).name}: stopping after the current step and saving (send again to "
              "abort the step)", file=sys.stderr, flush=True)

    def __enter__(self) -> Self:
        for sig in SIGNALS:
            with contextlib.suppress(ValueError):  # not the main thread: no handlers
                self.previous[sig] = signal.signal(sig, self.handle)
        return self

    def __exit__(self, *exc) -> None:
        for sig, handler in self.previous.items():
            signal.signal(sig, handler)


class TaskMetrics:
    """What episodes achieved, from their steps' infos: success (ran to the time limit), RMS over the steps of
    |pos_error| (mm) and |att_error| (deg) as agents.comparison reports them, and the termination reasons."""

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
            self.episodes.append((1e3 * math.sqrt(position / steps), math.degrees(math.sqrt(attitude / steps)),
                                  info["termination_reason"]))
        return done

    def summary(self) -> dict[str, Any]:
        """``episodes``, ``success_rate``, ``pos_rms_mm`` / ``att_rms_deg`` (means) and ``terminations`` (reason -> count)."""
        if not self.episodes:
            return {"episodes": 0}
        position, attitude, reasons = zip(*self.episodes, strict=True)
        return {"episodes": len(reasons), "success_rate": reasons.count("") / len(reasons),
                "pos_rms_mm": float(np.mean(position)), "att_rms_deg": float(np.mean(attitude)),
                "terminations": {r: reasons.count(r) for r in sorted(set(reasons)) if r}}

    def record(self, logger, prefix: str) -> None:
        """The summary as SB3 logger scalars (TensorBoard), the terminations as fractions of the episodes."""
        summary = self.summary()
        if summary["episodes"]:
            for key in ("success_rate", "pos_rms_mm", "att_rms_deg"):
                logger.record(f"{prefix}/{key}", summary[key])
            for reason, count in summary["terminations"].items():
                logger.record(f"{prefix}/termination_{reason}", count / summary["episodes"])


def _callbacks():
    """The callback classes (defined on first use: importing SB3 is slow)."""
    from stable_baselines3.common.callbacks import BaseCallback, EvalCallback

    class Progress(BaseCallback):
        """Stops on a signal; the task metrics of the training episodes that ended in each rollout, under ``rollout/``."""

        def __init__(self, flag: StopFlag) -> None:
            super().__init__()
            self.flag, self.metrics = flag, TaskMetrics()

        def _on_step(self) -> bool:
            for index, (info, done) in enumerate(zip(self.locals["infos"], self.locals["dones"], strict=True)):
                self.metrics.add(index, info, bool(done))
            return self.flag.signal is None

        def _on_rollout_end(self) -> None:
            self.metrics.record(self.logger, "rollout")
            self.metrics.episodes.clear()  # the episodes under way go on into the next rollout

    class Checkpoint(BaseCallback):
        """:meth:`RunFolder.checkpoint` at the session's first rollout end (a run killed early resumes), then every
        ``freq`` total env steps and every ``seconds`` (either 0: off)."""

        def __init__(self, run: RunFolder, freq: int, seconds: float) -> None:
            super().__init__()
            self.run, self.freq, self.seconds, self.saved, self.period, self.last_save = run, freq, seconds, False, 0, 0.0

        def _period(self) -> int:
            """How many multiples of ``freq`` the run's step counter has passed (a resume keeps the same points)."""
            return self.num_timesteps // self.freq if self.freq else 0

        def _on_training_start(self) -> None:
            self.period, self.last_save = self._period(), time.monotonic()

        def _save(self) -> None:
            self.run.checkpoint(self.model)
            self.period, self.last_save, self.saved = self._period(), time.monotonic(), True

        def _on_step(self) -> bool:
            if self._period() > self.period or (self.seconds > 0 and time.monotonic() - self.last_save >= self.seconds):
                self._save()
            return True

        def _on_rollout_end(self) -> None:
            if not self.saved:
                self._save()

    class SeededEval(EvalCallback):
        """EvalCallback on the same episodes every time (the eval env reseeded), starting from the run's best return;
        each evaluation goes to eval.json with its task metrics (also under ``eval/``), a new best to ``best_*``."""

        def __init__(self, run: RunFolder, eval_env, config: Mapping[str, Any]) -> None:
            spec = config["eval"]
            super().__init__(eval_env, n_eval_episodes=spec["episodes"], eval_freq=max(spec["freq"] // config["n_envs"], 1),
                             deterministic=spec["deterministic"], best_model_save_path=str(run.path),
                             verbose=config["verbose"], warn=False)
            self.run, self.seed, self.best_mean_reward, self.metrics = run, spec["seed"], run.best_mean_return, None

        def _on_step(self) -> bool:
            if self.n_calls % self.eval_freq:
                return True
            self.eval_env.seed(self.seed)
            self.metrics, best = TaskMetrics(), self.best_mean_reward
            result = super()._on_step()  # SB3 saves best_model.zip itself
            if self.best_mean_reward > best:
                rf.save_artifacts(self.model, self.run.path, rf.BEST_PREFIX)
                self.run.record_best(self.num_timesteps, self.best_mean_reward)
            self.run.record_eval(self.num_timesteps, self.last_mean_reward, self.metrics.summary())
            return result

        # evaluate_policy's per-step hook; SB3 has no public one for the episodes' infos
        def _log_success_callback(self, locals_: dict[str, Any], globals_: dict[str, Any]) -> None:
            super()._log_success_callback(locals_, globals_)
            if self.metrics.add(locals_["i"], locals_["info"], locals_["done"]):
                self.metrics.record(self.logger, "eval")  # before EvalCallback dumps the evaluation's line

    return Progress, Checkpoint, SeededEval


class RunFolder:
    """The locked run folder of one training run (:mod:`agents.run_folder` for its files)."""

    def __init__(self, path: Path, manifest: dict[str, Any], lock) -> None:
        self.path, self.manifest, self.lock = path, manifest, lock
        self.eval_history: list[dict] = rf.read_eval_history(path)  # a corrupt file is refused, not reset

    @property
    def best_mean_return(self) -> float:
        """The return of ``best_policy.pt`` (what a new evaluation must beat; -inf if none): run.json's ``best``,
        else (a folder of an older version) the best of eval.json."""
        if not (self.path / rf.BEST_POLICY_FILE).is_file():
            return -math.inf
        if isinstance(best := self.manifest.get("best"), dict) and is_number(best.get("mean_return")):
            return float(best["mean_return"])
        return max((e["mean_return"] for e in self.eval_history if is_number(e["mean_return"])), default=-math.inf)

    def record_best(self, timesteps: int, mean_return: float) -> None:
        self.manifest["best"] = {"timesteps": int(timesteps), "mean_return": float(mean_return)}
        self.write_manifest()

    def record_eval(self, timesteps: int, mean_return: float, metrics: Mapping[str, Any]) -> None:
        self.eval_history.append({"timesteps": int(timesteps), "mean_return": float(mean_return), **metrics})
        write_json(self.path / rf.EVAL_FILE, self.eval_history)

    def write_manifest(self) -> None:
        self.manifest["updated"] = rf.now()
        write_json(self.path / rf.MANIFEST_FILE, self.manifest)

    def begin_session(self, config: Mapping[str, Any], command: str, start_steps: int, notes: list[str]) -> None:
        """config.yaml, command.txt, then the new session in run.json: only once everything is loaded."""
        if removed := rf.remove_temporary_files(self.path):  # what saves cut short by a kill -9 left
            notes = [*notes, f"removed the temporary files of saves cut short: {removed}"]
        sessions = self.manifest["sessions"]
        if sessions and sessions[-1].get("status") == "running":  # its process is gone: we hold the lock
            sessions[-1]["status"] = "killed"
        command_file = self.path / rf.COMMAND_FILE
        previous = read_text(command_file, rf.COMMAND_FILE, rf.MAX_MANIFEST_BYTES) if command_file.exists() else ""
        atomic_write(self.path / rf.CONFIG_FILE, dump_config(config))
        atomic_write(command_file, previous + command + "\n")
        sessions.append({"started": rf.now(), "command": command, "start_timesteps": int(start_steps), "status": "running",
                         **({"notes": list(notes)} if notes else {})})
        self.manifest.update(num_timesteps=int(start_steps), total_timesteps=config["total_timesteps"], status="running")
        self.write_manifest()

    def _check_inside(self) -> None:
        # a link made while the run is going would send its next files elsewhere
        for name in (rf.CHECKPOINT_DIR, *rf.artifact_paths(".").values()):
            if (self.path / name).is_symlink():
                raise rf.RunFolderError(f"run folder {str(self.path)!r}: {str(name)!r} became a symbolic link")

    def save(self, model, status: str) -> None:
        """The latest files (the safe pair + SB3's), then run.json with the step counter and status."""
        self._check_inside()
        rf.save_artifacts(model, self.path)
        steps = int(model.num_timesteps)
        self.manifest.update(num_timesteps=steps, status=status)
        self.manifest["sessions"][-1].update(end_timesteps=steps, status=status, ended=rf.now())
        self.write_manifest()

    def checkpoint(self, model) -> None:
        """``checkpoints/ckpt_<steps>_*`` first, then the latest files: a kill at any point leaves a complete save."""
        self._check_inside()
        rf.save_artifacts(model, self.path, f"{rf.CHECKPOINT_DIR}/ckpt_{int(model.num_timesteps)}_", sb3=False)
        self.save(model, "running")


def default_run_dir(config_path: Path) -> Path:
    """``<output root>/<config>-<timestamp>``; the name never hidden (``..yaml``) nor a path."""
    return timestamped(re.sub(r"[^A-Za-z0-9_.=+-]+", "_", config_path.stem).lstrip(".") or "run")


def _new_manifest(config: Mapping[str, Any], config_name: str, signature: dict) -> dict[str, Any]:
    return {
        "format": rf.MANIFEST_FORMAT, "config_name": config_name, "env_id": config["env_id"],
        "env_version": rf.env_version(config["env_id"]), "action_mode": config["action_mode"],
        "env_overrides": dict(config["env_overrides"]), "max_episode_steps": config["max_episode_steps"],
        "normalize_obs": bool(config["normalize"]["obs"]), "normalize_reward": bool(config["normalize"]["reward"]),
        "signature": signature, "versions": rf.software_versions(), "seed": config["seed"],
        "total_timesteps": config["total_timesteps"], "num_timesteps": 0, "status": "created", "created": rf.now(),
        "updated": rf.now(), "sessions": [],
        "files": {"policy": rf.POLICY_FILE, "vecnormalize": rf.STATS_FILE, "config": rf.CONFIG_FILE,
                  "sb3_model": rf.MODEL_FILE, "sb3_vecnormalize": rf.VECNORMALIZE_FILE},
    }


@dataclass
class Prepared:
    """What a start read, checked and locked; nothing of the run is written yet (but a new folder)."""

    config: dict[str, Any]
    run: RunFolder
    hover: Any
    state: rf.SavedState | None = None  # the save to continue from (None: step 0)
    notes: list[str] = field(default_factory=list)


def _check_config(config: Mapping[str, Any], manifest: Mapping[str, Any] | None = None, where: str = ""):
    """The config's env signature and hover action (the device checked; with ``manifest``, that the run's policy
    fits the env)."""
    from .ppo import hover_action, make_env

    if config["device"] == "cuda":
        import torch

        if not torch.cuda.is_available():
            raise TrainingError("device: 'cuda' but torch sees no CUDA GPU on this machine; use cpu or auto")
    with make_env(config["env_id"], config["action_mode"], config["env_overrides"], config["max_episode_steps"]) as probe:
        if manifest is not None:
            rf.check_compatible(manifest, probe, config["env_id"], where)
        return rf.env_signature(probe), hover_action(probe)


def _prepare_resume(path: Path, overrides, trust_pickle: bool) -> Prepared:
    where = f"run folder {str(path)!r}"
    manifest = rf.read_manifest(path)
    rf.check_no_symlinks(path)
    lock = rf.lock_folder(path)
    try:
        if not (path / rf.CONFIG_FILE).is_file():
            raise rf.RunFolderError(f"{where} has no {rf.CONFIG_FILE}: nothing to resume")
        config = load_config(path / rf.CONFIG_FILE, overrides)
        rf.check_config_matches(config, manifest, where)
        _, hover = _check_config(config, manifest, where)
        notes = []
        if manifest.get("status") == "running":
            notes.append("the previous session's process is gone (killed): resumed from its last save")
        needs_stats = bool(config["normalize"]["obs"] or config["normalize"]["reward"])
        state, skipped = rf.find_state(path, needs_stats, manifest["num_timesteps"])
        notes += skipped
        if state is None and (path / rf.MODEL_FILE).is_file():
            state = rf.read_pickled_state(path, "", needs_stats, trust_pickle)
        elif state is None:
            notes.append("the run had saved nothing yet: it starts again at step 0")
        if state is not None and config["algorithm"] == "sac":
            notes.append("SAC's replay buffer is not saved (safe formats only): this session starts with an empty one")
        return Prepared(config, RunFolder(path, manifest, lock), hover, state, notes)
    except BaseException:
        lock.release()
        raise


def _prepare_new(config_path: Path, overrides, run_dir) -> Prepared:
    config = load_config(config_path, overrides)
    path = Path(run_dir).resolve() if run_dir is not None else default_run_dir(config_path)
    where = f"run folder {str(path)!r}"
    if path.exists() and not path.is_dir():
        raise TrainingError(f"{where} is a file, not a folder; choose another --run-dir")
    if (path / rf.MANIFEST_FILE).exists():
        raise TrainingError(f"{where} already holds a run; continue it with --resume {path}")
    if path.exists() and any(path.iterdir()):
        raise TrainingError(f"{where} exists and is not empty; choose another --run-dir")
    signature, hover = _check_config(config)
    # the folder appears whole (config.yaml, run.json, .lock held) by one rename: a start killed at any
    # moment leaves either no folder or one that --resume continues
    path.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".creating", dir=path.parent))
    lock = rf.lock_folder(staging)
    manifest = _new_manifest(config, config_path.stem, signature)
    try:
        os.chmod(staging, 0o777 & ~UMASK)  # mkdtemp makes 0700
        atomic_write(staging / rf.CONFIG_FILE, dump_config(config))
        write_json(staging / rf.MANIFEST_FILE, manifest)
        try:
            os.rename(staging, path)  # onto an empty folder too
        except OSError as error:
            raise TrainingError(f"{where} cannot be created ({error.strerror}); choose another --run-dir") from None
    except BaseException:
        lock.release()
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return Prepared(config, RunFolder(path, manifest, lock), hover)


def train(config_path: str | os.PathLike | None = DEFAULT_CONFIG, *, overrides: Mapping[str, Any] | None = None,
          run_dir: str | os.PathLike | None = None, resume: str | os.PathLike | None = None, progress_bar: bool = True,
          compare: bool = True, command: str | None = None, handle_signals: bool = True,
          trust_pickle: bool = False) -> TrainResult:
    """Train (or continue) a PPO or SAC run; returns where it ended. See the module docstring."""
    command = command if command is not None else shlex.join([sys.executable, *sys.argv])
    if resume is not None:
        prepared = _prepare_resume(Path(resume), overrides, trust_pickle)
    else:
        prepared = _prepare_new(Path(config_path), overrides, run_dir)
    try:
        result = _run(prepared, command, progress_bar, handle_signals)
    finally:
        prepared.run.lock.release()
    config, path = prepared.config, prepared.run.path
    if result.status == "interrupted":
        print(f"[train] interrupted at {result.num_timesteps} steps; saved {path / rf.POLICY_FILE} and {rf.STATS_FILE}. "
              f"Continue with: python train.py --resume {path}", file=sys.stderr)
        return result
    print(f"[train] finished at {result.num_timesteps} steps: {path / rf.POLICY_FILE}", flush=True)
    episodes, seed = config["comparison"]["episodes"], config["comparison"]["seed"]
    if compare and episodes > 0:
        from .comparison import compare as run_comparison

        try:  # the controller rows fly the run's own plant and task (compare's default)
            result.comparison = run_comparison([path], env_id=config["env_id"], episodes=episodes, seed=seed,
                                               max_episode_steps=config["max_episode_steps"], out=path / "comparison")
        except ValueError as error:
            raise TrainingError(f"training finished and {path} is saved, but the comparison failed: {error}. Rerun it "
                                f"with: python -m agents.evaluate --runs {path} --episodes {episodes} --seed {seed}") from None
        (policy,) = [entry for entry in result.comparison["agents"].values() if entry["kind"] == "policy"]
        change = policy["delta_vs_analytic_pct"]
        print(f"[train] on {episodes} held-out episodes (seeds {seed}..{seed + episodes - 1}, never trained on), the "
              f"policy's position RMS is {change['pos_rms_mm']:+.1f} % and its attitude RMS {change['att_rms_deg']:+.1f} "
              "% against the analytic controller alone on the same episodes", flush=True)
    return result


def _run(prepared: Prepared, command: str, progress_bar: bool, handle_signals: bool) -> TrainResult:
    """Build the envs and the model, record the session, learn, save (the lock is held throughout)."""
    import torch
    from stable_baselines3.common.callbacks import CheckpointCallback
    from stable_baselines3.common.utils import set_random_seed

    from . import ppo

    config, run, state = prepared.config, prepared.run, prepared.state
    if config["torch_threads"] is not None:
        torch.set_num_threads(config["torch_threads"])
    start_steps = state.num_timesteps if state is not None else 0
    seed = config["seed"] + start_steps  # a resumed session draws new episodes, reproducibly
    set_random_seed(seed)
    tb_dir = str(run.path / rf.TENSORBOARD_DIR)
    venv = ppo.make_training_env(config, seed, stats=state.stats if state is not None else None)
    eval_env, flag, model, begun = None, StopFlag(), None, False  # begun: run.json has this session
    try:
        if state is not None:
            model = ppo.restore_model(config, venv, state, seed=seed, tensorboard_log=tb_dir)
        else:
            model = ppo.build_model(config, venv, seed=seed, tensorboard_log=tb_dir, hover=prepared.hover)
        Progress, Checkpoint, SeededEval = _callbacks()
        callbacks = [Progress(flag)]
        if config["checkpoint_freq"] > 0 or config["checkpoint_minutes"] > 0:
            callbacks.append(Checkpoint(run, config["checkpoint_freq"], 60.0 * config["checkpoint_minutes"]))
        if config["checkpoint_freq"] > 0:  # SB3's own checkpoints (model zip + VecNormalize pickle), for SB3 users
            callbacks.append(CheckpointCallback(max(config["checkpoint_freq"] // config["n_envs"], 1),
                                                str(run.path / rf.CHECKPOINT_DIR), "ckpt", save_vecnormalize=True))
        if config["eval"]["freq"] > 0:
            eval_env = ppo.make_eval_env(config)
            callbacks.append(SeededEval(run, eval_env, config))
        run.begin_session(config, command, start_steps, prepared.notes)  # everything is loaded: now the folder changes
        begun = True
        for note in prepared.notes:
            print(f"[train] {run.path}: {note}", file=sys.stderr, flush=True)
        if state is None and config["behaviour_cloning"] is not None:  # a resume continues the cloned policy
            from .cloning import clone_expert

            run.manifest["behaviour_cloning"] = clone_expert(model, venv, config["behaviour_cloning"], seed)
            run.checkpoint(model)
        status, remaining = "finished", config["total_timesteps"] - start_steps
        if remaining > 0:
            print(f"[train] {run.path}: {config['env_id']} ({config['action_mode']}), steps {start_steps} -> "
                  f"{config['total_timesteps']}, {config['n_envs']} x {config['vec_env']} envs", flush=True)
            with flag if handle_signals else contextlib.nullcontext():
                try:
                    model.learn(remaining, callback=callbacks, reset_num_timesteps=start_steps == 0,
                                tb_log_name=config["algorithm"].upper(),
                                progress_bar=progress_bar)
                except KeyboardInterrupt:
                    flag.signal = flag.signal or signal.SIGINT
            status = "interrupted" if flag.signal is not None else status
        elif config["total_timesteps"] > 0:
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
    return TrainResult(run.path, status, int(model.num_timesteps), flag.signal)


def build_parser() -> argparse.ArgumentParser:
    parser = ArgumentParser(prog="train.py",
                            description="Train a PPO (or SAC) policy on an ODQuad env from a YAML config (configs/ppo_*.yaml).")
    default = DEFAULT_CONFIG.relative_to(DEFAULT_CONFIG.parent.parent)
    parser.add_argument("--config", type=Path, default=None, help=f"training config (default {default})")
    parser.add_argument("--total-timesteps", type=int_in(1, MAX_TIMESTEPS), default=None,
                        help="overall target of env steps of the run")
    parser.add_argument("--seed", type=int_in(0, MAX_SEED), default=None)
    parser.add_argument("--n-envs", type=int_in(1, MAX_ENVS), default=None)
    parser.add_argument("--vec-env", choices=VEC_ENVS, default=None)
    parser.add_argument("--run-dir", type=output_dir, default=None, help="run folder (default runs/<config>-<timestamp>)")
    parser.add_argument("--resume", type=Path, default=None, metavar="DIR",
                        help="continue the run in DIR (its config.yaml; same step counter)")
    parser.add_argument("--trust-pickle", action="store_true",
                        help="allow --resume from model.zip / vecnormalize.pkl of a folder without policy.pt (pickles "
                        "run code: only for folders you trust)")
    parser.add_argument("--no-progress-bar", action="store_true")
    parser.add_argument("--no-compare", action="store_true", help="skip the final comparison with the analytic controller")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.resume is not None and (args.config is not None or args.run_dir is not None):
        return fail(parser.prog, "--resume DIR continues DIR with its own config.yaml; do not pass --config or --run-dir")
    try:
        with StopFlag(at_once=True):  # learn() installs its own (stop and save); elsewhere a signal unwinds
            result = train(args.config or DEFAULT_CONFIG, overrides={key: getattr(args, key) for key in CLI_OVERRIDES},
                           run_dir=args.run_dir, resume=args.resume, progress_bar=not args.no_progress_bar,
                           compare=not args.no_compare, trust_pickle=args.trust_pickle)
    except Terminated as stop:
        print(f"[train] {signal.Signals(stop.signum).name}: stopped outside training; a run folder keeps its last "
              "complete save (--resume continues it)", file=sys.stderr)
        return 128 + stop.signum
    except ValueError as error:  # config, run-folder and env-override errors: a message, no traceback
        return fail(parser.prog, str(error))
    except OSError as error:  # a folder that cannot be written (permissions, disk full, a file in its way)
        return fail(parser.prog, f"{error.filename or ''}: {error.strerror or error}")
    return result.exit_code


__all__ = ["TrainResult", "TrainingError", "main", "train"]
