"""Seeds x configs sweeps of ``train.py`` runs on Ray Tune, local or on a cluster (docs/training.md, "Sweeps on Ray").

Each trial is :func:`agents.training.train` in a Ray worker; ``sweep.json`` comes from Tune's ``ResultGrid``. The run
folders, not Tune's records, are the state: a rerun (whose targets may change, which ``Tuner.restore`` cannot replay)
skips the trials finished at ``total_timesteps`` and resumes the others.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import itertools
import json
import math
import os
import re
import socket
import sys
import time
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from odquad_gym.cli import ArgumentParser, fail, output_dir
from odquad_gym.config import check_keys, did_you_mean, integer, load_yaml, number, optional, quote
from odquad_gym.outputs import atomic_write, write_json

from . import run_folder as rf
from .config import MAX_SEED, MAX_TIMESTEPS, SCHEMA, dump_config, load_config, validate_config

SWEEP_FILE, SWEEP_FORMAT, CONFIGS_DIR, RUNS_DIR, RAY_DIR, LOCK_FILE = "sweep.json", 1, "configs", "runs", "ray", ".sweep.lock"
# the mapping sections of a training config: a config's override of one is merged into the base's
SECTIONS = ("env_overrides", "normalize", "eval", "comparison", "policy_kwargs", "policy_init", "sac")
SWEEP_KEYS = ("seed", "total_timesteps")  # set per trial by the sweep, not by a config
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.=+-]{0,99}")
MAX_TRIALS = 10_000  # a grid larger than this is a typo, not a sweep
MAX_CONFIGS = 1000  # each config validates in ~1 ms against its env's schema: about a second
EXIT_INTERRUPTED = 130  # 128 + SIGINT, as train.py
MAX_ERROR_CHARS = 2000  # of an error in sweep.json: its gist, not a whole trace
CPU_STEP = 1.0e-4  # Ray's resolution of a fractional resource
PENDING, RUNNING, FINISHED, FAILED, INTERRUPTED = "pending", "running", "finished", "failed", "interrupted"
METRIC_KEYS = ("num_timesteps", "run_status", "eval_mean_return_last", "eval_mean_return_best", "sessions",
               "wall_time_s", "resumed", "node_id", "pid")


@dataclass
class Trial:
    name: str  # <config>/seed_<s>
    config: str
    seed: int
    config_file: Path  # the resolved config (absolute)
    run_dir: Path  # absolute
    total_timesteps: int
    overrides: dict[str, Any]


@dataclass
class Sweep:
    path: Path
    base_config: Path
    output: Path  # absolute
    seeds: list[int]
    total_timesteps: int
    cpus_per_trial: float
    max_concurrent: int | None
    configs: dict[str, dict[str, Any]]  # name -> overrides as written
    resolved: dict[str, dict[str, Any]]  # name -> the checked training config
    trials: list[Trial] = field(default_factory=list)


def _seeds(key: str, value: Any) -> list[int]:
    if not isinstance(value, list) or not value:
        raise ValueError(f"{key}: expected a non-empty list of training seeds, got {quote(value)}")
    if len(seeds := [integer(0, MAX_SEED)(f"{key}[{i}]", seed) for i, seed in enumerate(value)]) != len(set(seeds)):
        raise ValueError(f"{key}: seeds must be distinct, got {quote(value)}")
    return seeds


def _path(key: str, value: Any) -> Path:
    if not isinstance(value, str) or not value.strip():
        raise ValueError(f"{key}: expected a path, got {quote(value)}")
    return Path(value)


def _name(key: str, value: Any) -> str:
    if not NAME_PATTERN.fullmatch(str(value)):
        raise ValueError(f"{key}: config name {quote(str(value))} must be 1-100 letters, digits or _.=+- (it names a folder)")
    return str(value)


def _cpus(key: str, value: Any) -> float:
    """A number in (0, 1024], in Ray's steps of 0.0001 CPU."""
    cpus = number(0.0, 1024.0, low_open=True)(key, value)
    if cpus < CPU_STEP or abs(cpus / CPU_STEP - round(cpus / CPU_STEP)) > 1e-6:
        raise ValueError(f"{key}: {quote(value)} is not a multiple of {CPU_STEP:g} CPU (Ray's resolution), e.g. 0.5 or 1")
    return cpus


def _mappings(key: str, value: Any) -> dict:
    """``configs`` (name -> overrides) or ``grid`` (key -> values): a non-empty mapping of at most MAX_CONFIGS."""
    if not isinstance(value, Mapping) or not value:
        raise ValueError(f"{key}: expected a mapping of config names to overrides (configs) or of override keys to "
                         f"lists of values (grid), got {quote(value)}")
    return dict(value)


SWEEP_SCHEMA = {"base_config": _path, "output": _path, "seeds": _seeds, "total_timesteps": optional(integer(1, MAX_TIMESTEPS)),
                "cpus_per_trial": _cpus, "max_concurrent": optional(integer(1)), "configs": _mappings, "grid": _mappings}
SWEEP_DEFAULTS = {"total_timesteps": None, "cpus_per_trial": 1.0, "max_concurrent": None}


def apply_overrides(base: Mapping[str, Any], overrides: Mapping[str, Any], where: str) -> dict[str, Any]:
    """The base training config with ``overrides`` (keys checked; sections merged, other keys replaced)."""
    config = {key: (dict(value) if isinstance(value, Mapping) else value) for key, value in base.items()}
    for key, value in overrides.items():
        parts = tuple(str(key).split("."))
        if parts[0] in SWEEP_KEYS and len(parts) == 1:
            raise ValueError(f"{where}.{key}: set by the sweep ('seeds', 'total_timesteps'), not by a config")
        if parts[0] not in SCHEMA:
            raise ValueError(f"{where}.{key}: unknown key{did_you_mean(parts[0], SCHEMA)}; a training-config key")
        if len(parts) > 2 or (len(parts) == 2 and parts[0] not in SECTIONS):
            raise ValueError(f"{where}.{key}: only the sections {list(SECTIONS)} take 'section.key'")
        section = config.get(parts[0])
        if len(parts) == 2:
            config[parts[0]] = {**(section if isinstance(section, Mapping) else {}), parts[1]: value}
        elif parts[0] in SECTIONS and isinstance(value, Mapping) and isinstance(section, Mapping):
            config[parts[0]] = {**section, **value}
        else:
            config[parts[0]] = value
    return config


def _configs(key: str, value: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    if len(value) > MAX_CONFIGS:
        raise ValueError(f"{key}: {len(value)} configs, more than the {MAX_CONFIGS} a sweep may have")
    configs = {}
    for name, overrides in value.items():
        name = _name(f"{key}.{name}", name)
        if overrides is not None and not isinstance(overrides, Mapping):
            raise ValueError(f"{key}.{name}: expected a mapping of overrides, got {quote(overrides)}")
        configs[name] = dict(overrides or {})
    return configs


def _grid(key: str, value: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """Every combination of the grid's lists, each a config named ``k=v_k2=v2`` (short key names)."""
    for name, values in value.items():
        if not isinstance(values, list) or not values:
            raise ValueError(f"{key}.{name}: expected a non-empty list of values, got {quote(values)}")
    if (count := math.prod(len(values) for values in value.values())) > MAX_CONFIGS:
        raise ValueError(f"{key}: {count} combinations, more than the {MAX_CONFIGS} configs a sweep may have")

    def text(v: Any) -> str:
        return re.sub(r"[^A-Za-z0-9_.+-]+", "_", v if isinstance(v, str) else json.dumps(v, sort_keys=True)).strip("_") or "_"

    configs: dict[str, dict[str, Any]] = {}
    for combination in itertools.product(*([(str(name), v) for v in values] for name, values in value.items())):
        name = "_".join(f"{k.split('.')[-1]}={text(v)}" for k, v in combination)[:100]
        if name in configs:
            raise ValueError(f"{key}: two combinations are both named {name!r}; use 'configs' to name them")
        configs[_name(key, name)] = dict(combination)
    return configs


def check_env_overrides(config: Mapping[str, Any], where: str) -> None:
    """The config's ``env_overrides`` against its env's schema, without building the env."""
    import gymnasium as gym

    from odquad_gym.envs.env_config import load_env_config
    from odquad_gym.tasks import TASKS

    task = gym.spec(config["env_id"]).kwargs["task"]
    try:
        load_env_config(task, TASKS[task]().schema, dict(config["env_overrides"]), where=config["env_id"])
    except ValueError as error:
        raise ValueError(f"{where}: env_overrides: {error}") from None


def load_sweep(path: str | os.PathLike, output: str | os.PathLike | None = None) -> Sweep:
    """Read and check a sweep file; ``output`` replaces its ``output``. ValueError naming the bad key."""
    path = Path(path)
    where = f"sweep {str(path)!r}"
    raw = load_yaml(path)
    check_keys(raw, SWEEP_SCHEMA, where, required=("base_config", "output", "seeds"))
    values = {**SWEEP_DEFAULTS, **{key: SWEEP_SCHEMA[key](f"{where}: {key}", raw[key]) for key in raw}}
    if ("configs" in raw) == ("grid" in raw):
        raise ValueError(f"{where}: configs: give exactly one of 'configs' (named overrides) and 'grid'")
    kind = "configs" if "configs" in raw else "grid"
    configs = (_configs if kind == "configs" else _grid)(f"{where}: {kind}", values[kind])
    if len(configs) * len(values["seeds"]) > MAX_TRIALS:
        raise ValueError(f"{where}: seeds: {len(configs)} configs x {len(values['seeds'])} seeds is more than "
                         f"{MAX_TRIALS} trials")
    base = load_config(values["base_config"])  # a ValueError names the base file and its key
    total = values["total_timesteps"] or base["total_timesteps"]
    out = Path(output if output is not None else values["output"]).absolute()
    sweep = Sweep(path, values["base_config"], out, values["seeds"], total, values["cpus_per_trial"],
                  values["max_concurrent"], configs, {})
    for name, overrides in configs.items():
        config_where = f"{where}: configs.{name}"
        config = validate_config({**apply_overrides(base, overrides, config_where), "total_timesteps": total},
                                 where=config_where)
        check_env_overrides(config, config_where)
        sweep.resolved[name] = config
        sweep.trials += [Trial(f"{name}/seed_{seed}", name, seed, out / CONFIGS_DIR / f"{name}.yaml",
                               out / RUNS_DIR / name / f"seed_{seed}", total, overrides) for seed in values["seeds"]]
    return sweep


# ------------------------------------------------------------------ trials and their run folders
def trial_state(trial: Trial, resolved: Mapping[str, Any]) -> str:
    """``new`` (no run folder), ``done`` (finished at the target) or ``resume``; ValueError if it is another run."""
    if not (trial.run_dir / rf.MANIFEST_FILE).is_file():
        return "new"  # (a file in the way of the folder is train()'s to report, as the trial's error)
    manifest = rf.read_manifest(trial.run_dir)
    where = f"trial {trial.name}: run folder {str(trial.run_dir)!r}"
    try:
        saved = load_config(trial.run_dir / rf.CONFIG_FILE)
    except ValueError as error:
        raise ValueError(f"{where}: {error}") from None
    changed = sorted(k for k in {**saved, **resolved} if k not in SWEEP_KEYS and saved.get(k) != resolved.get(k))
    if changed or saved["seed"] != trial.seed:
        raise ValueError(f"{where} was trained with another config (differs in {changed or ['seed']}); the sweep file "
                         "changed: give the sweep another output folder")
    return "done" if manifest.get("status") == FINISHED and manifest["num_timesteps"] >= trial.total_timesteps else "resume"


def run_metrics(run_dir: Path) -> dict[str, Any]:
    """Final figures of a run folder: steps, status, last and best evaluation return, sessions."""
    manifest = rf.read_manifest(run_dir)
    metrics: dict[str, Any] = {"num_timesteps": manifest["num_timesteps"], "run_status": manifest.get("status")}
    if returns := [e["mean_return"] for e in rf.read_eval_history(run_dir) if isinstance(e["mean_return"], float)]:
        metrics.update(eval_mean_return_last=returns[-1], eval_mean_return_best=max(returns))
    return {**metrics, "sessions": len(manifest.get("sessions", []))}


def run_trial(spec: Mapping[str, Any]) -> dict[str, Any]:
    """One trial: train (or continue) its run folder; the final metrics. Raises what train raises."""
    from .training import train

    run_dir, start = Path(spec["run_dir"]), time.perf_counter()
    resume = (run_dir / rf.MANIFEST_FILE).is_file()
    _limit_physics_threads(spec["cpus"])
    result = train(spec["config_file"], overrides={"total_timesteps": spec["total_timesteps"],
                                                   **({} if resume else {"seed": spec["seed"]})},
                   run_dir=None if resume else run_dir, resume=run_dir if resume else None, progress_bar=False,
                   compare=False,  # agents.evaluate --sweep compares every trial on the same episodes
                   command=f"python -m agents.sweep {spec['sweep']}  # trial {spec['name']}",
                   handle_signals=False)  # Ray stops the trial; a worker thread cannot take signals anyway
    return {**run_metrics(result.run_dir), "status": result.status, "wall_time_s": time.perf_counter() - start,
            "resumed": resume}


def _limit_physics_threads(cpus: float) -> None:
    """The batched envs' Numba threads (in this thread, the one that trains) to the trial's CPUs: Numba starts a thread
    per core in every trial, and its OpenMP threads spin while they wait (docs/speed.md: 105 against 889 steps/s)."""
    import numba

    numba.set_num_threads(max(1, min(int(cpus), numba.config.NUMBA_NUM_THREADS)))


def _tune_trainable(config: dict[str, Any]) -> None:
    """Ray Tune's function trainable: the trial; its error reported as a result before Tune sees it."""
    import ray
    from ray import tune

    where = {"node_id": ray.get_runtime_context().get_node_id(), "pid": os.getpid()}  # which Ray node ran it
    try:
        metrics = {**run_trial(config["trial"]), **where}
    except Exception as error:
        tune.report({"status": FAILED, "error": _one_line(f"{type(error).__name__}: {error}"), **where})
        raise
    tune.report(metrics)


def _one_line(text: Any) -> str:
    return " ".join(str(text).split())[:MAX_ERROR_CHARS]


# ------------------------------------------------------------------ the index
class SweepIndex:
    """``sweep.json``, written atomically at every change (the driver is its only writer)."""

    def __init__(self, sweep: Sweep, address: str | None) -> None:
        self.path = sweep.output / SWEEP_FILE
        self.data: dict[str, Any] = {
            "format": SWEEP_FORMAT, "sweep_file": str(sweep.path), "base_config": str(sweep.base_config),
            "output": str(sweep.output), "seeds": sweep.seeds, "total_timesteps": sweep.total_timesteps,
            "cpus_per_trial": sweep.cpus_per_trial, "ray_address": address, "started": rf.now(), "updated": rf.now(),
            "configs": {name: {"overrides": overrides, "config_file": f"{CONFIGS_DIR}/{name}.yaml"}
                        for name, overrides in sweep.configs.items()},
            "trials": {t.name: {"config": t.config, "seed": t.seed, "overrides": t.overrides, "status": PENDING,
                                "run_dir": str(t.run_dir.relative_to(sweep.output)), "error": None, "metrics": None}
                       for t in sweep.trials},
        }

    def write(self) -> None:
        self.data.update(updated=rf.now(), counts=dict(Counter(entry["status"] for entry in self.data["trials"].values())))
        write_json(self.path, self.data)


def read_index(folder: str | os.PathLike) -> dict[str, Any]:
    """A sweep folder's ``sweep.json``; ValueError if missing or corrupt, or if a path in it leads outside."""
    folder = Path(folder)
    where = f"sweep folder {str(folder)!r}"
    if not (folder / SWEEP_FILE).is_file():
        raise ValueError(f"{where} has no {SWEEP_FILE}: not a sweep folder (python -m agents.sweep writes it)")
    data = rf.read_json_file(folder / SWEEP_FILE, rf.MAX_MANIFEST_BYTES * 16, where)
    if data.get("format") != SWEEP_FORMAT or not isinstance(data.get("trials"), dict):
        raise ValueError(f"{where}: {SWEEP_FILE} is not a sweep index of format {SWEEP_FORMAT}")
    # a config name is a file name (configs/<config>.yaml, evaluation/<config>/), a run_dir a folder below
    for name, entry in data["trials"].items():
        if not isinstance(entry, dict) or not isinstance(entry.get("config"), str) or not isinstance(entry.get("run_dir"), str):
            raise ValueError(f"{where}: {SWEEP_FILE}: trial {quote(name)} is corrupt")
        if not NAME_PATTERN.fullmatch(entry["config"]):
            raise ValueError(f"{where}: {SWEEP_FILE}: trial {quote(name)}: config {quote(entry['config'])} is not a "
                             "config name (letters, digits and _.=+-)")
        if folder.resolve() not in (folder / entry["run_dir"]).resolve().parents:
            raise ValueError(f"{where}: {SWEEP_FILE}: trial {quote(name)}: run_dir {quote(entry['run_dir'])} is outside it")
    return data


# ------------------------------------------------------------------ Ray
CONNECT_TIMEOUT_S = 3.0  # a head node answers at once; Ray itself would retry for minutes
ADDRESS_PATTERN = re.compile(r"(?P<scheme>ray://)?(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(?P<port>[0-9]{1,5})")
# an HTTP/2 server (gRPC: Ray's GCS and client server) answers a client's preface with a SETTINGS frame (type 4)
HTTP2_PREFACE = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n" + bytes([0, 0, 0, 4, 0, 0, 0, 0, 0])


def check_address(address: str) -> None:
    """ValueError within seconds unless ``address`` is ``auto`` or a gRPC server at ``[ray://]host:port``
    (Ray itself retries a wrong address for minutes)."""
    if address == "auto":  # the cluster `ray start` left on this machine; Ray fails at once if none
        return
    match = ADDRESS_PATTERN.fullmatch(address)
    if match is None or not 1 <= int(match["port"]) <= 65535:
        raise ValueError(f"address: {quote(address)} is not auto, host:port or ray://host:port (port 1-65535), e.g. "
                         "10.0.0.1:6379")
    try:
        with socket.create_connection((match["host"].strip("[]"), int(match["port"])), CONNECT_TIMEOUT_S) as connection:
            if os.environ.get("RAY_USE_TLS", "0") not in ("1", "true"):  # gRPC in the clear speaks HTTP/2
                connection.settimeout(CONNECT_TIMEOUT_S)
                connection.sendall(HTTP2_PREFACE)
                frame = connection.recv(9)
                if len(frame) < 9 or frame[3] != 4:
                    raise ValueError(f"address: {quote(address)} answers, but not as a Ray head node (no gRPC server there)")
    except OSError as error:
        raise ValueError(f"address: no Ray head node answers at {quote(address)} ({error.strerror or error}); start one "
                         f"with 'ray start --head --port {match['port']}'") from None


def _init_ray(address: str | None) -> bool:
    """Connect to ``address``, else start a private local Ray; whether this call started it."""
    import ray

    if ray.is_initialized():
        return False
    # the workers import this checkout's code (a worktree or an unpacked copy), not another install's
    python_path = os.pathsep.join(p for p in (str(Path(__file__).resolve().parent.parent), os.environ.get("PYTHONPATH"))
                                  if p)
    try:
        ray.init(address=address or "local",  # "local": a new Ray of this process, never a cluster `ray start` left
                 include_dashboard=False, runtime_env={"env_vars": {"PYTHONPATH": python_path}},
                 logging_level="WARNING", log_to_driver=True)
    except ConnectionError as error:  # "auto" with no cluster, a head node that went away
        raise ValueError(f"address: cannot connect to the Ray cluster {quote(address)} ({error})") from None
    return True


def check_output(output: Path) -> None:
    """ValueError unless ``output`` is new, empty or already a sweep folder: a sweep writes nowhere else."""
    if output.exists() and not output.is_dir():
        raise ValueError(f"output: {str(output)!r} is a file, not a folder")
    if (output / SWEEP_FILE).is_file():
        read_index(output)  # a sweep.json this version reads
    elif output.exists() and any(entry.name != LOCK_FILE for entry in output.iterdir()):  # a lock: killed at its start
        raise ValueError(f"output: {str(output)!r} exists and is not a sweep folder (no {SWEEP_FILE}); a sweep writes "
                         "only into a new folder, an empty one or its own")


def run_sweep(sweep: Sweep | str | os.PathLike, address: str | None = None, output: str | os.PathLike | None = None,
              verbose: int = 1) -> SweepResult:
    """Run every trial not yet finished; returns the index (also in ``<output>/sweep.json``)."""
    if not isinstance(sweep, Sweep):
        sweep = load_sweep(sweep, output)
    # every check first: a refusal leaves the sweep folder as it was (or absent)
    if address := address or os.environ.get("RAY_ADDRESS") or None:
        check_address(address)
    check_output(sweep.output)
    todo = [t for t in sweep.trials if trial_state(t, sweep.resolved[t.config]) != "done"]
    started = False
    if todo:
        import ray

        started = _init_ray(address)
    try:
        if todo and sweep.cpus_per_trial > (cpus := float(ray.cluster_resources().get("CPU", 0.0))):
            raise ValueError(f"cpus_per_trial: {sweep.cpus_per_trial:g} is more than the {cpus:g} CPUs of the Ray "
                             "cluster: no trial could ever start")
        sweep.output.mkdir(parents=True, exist_ok=True)
        lock = rf.lock_folder(sweep.output, LOCK_FILE, f"sweep folder {str(sweep.output)!r} is in use by another "
                              "agents.sweep; wait for it to finish or stop it (Ctrl-C), then run the sweep again")
        try:  # under the lock: what another sweep may have done since the checks
            states = {t.name: trial_state(t, sweep.resolved[t.config]) for t in sweep.trials}
            return _run_locked(sweep, address, states, verbose)
        finally:
            lock.release()
    finally:
        if started:
            ray.shutdown()


def _run_locked(sweep: Sweep, address: str | None, states: Mapping[str, str], verbose: int) -> SweepResult:
    """The sweep, its folder locked and Ray started: sweep.json first (the folder is a sweep folder), configs, trials."""
    index = SweepIndex(sweep, address)
    trials = index.data["trials"]
    todo = [trial for trial in sweep.trials if states[trial.name] != "done"]
    for trial in sweep.trials:
        if states[trial.name] == "done":
            trials[trial.name].update(status=FINISHED, skipped=True, metrics=run_metrics(trial.run_dir))
    index.write()
    for name, config in sweep.resolved.items():
        atomic_write(sweep.output / CONFIGS_DIR / f"{name}.yaml", dump_config(config))
    if not todo:
        print(f"[sweep] {sweep.output}: all {len(sweep.trials)} trials are finished", flush=True)
        return SweepResult(sweep.output, index.data)

    from ray import tune

    specs = [{"name": t.name, "seed": t.seed, "config_file": str(t.config_file), "run_dir": str(t.run_dir),
              "total_timesteps": t.total_timesteps, "sweep": str(sweep.path),
              "cpus": sweep.cpus_per_trial} for t in todo]
    tuner = tune.Tuner(
        tune.with_resources(_tune_trainable, {"cpu": sweep.cpus_per_trial}),
        param_space={"trial": tune.grid_search(specs)},
        # reuse_actors: a worker runs its next trial in the same process (imports and compiled kernels paid once)
        tune_config=tune.TuneConfig(max_concurrent_trials=sweep.max_concurrent, reuse_actors=True,
                                    trial_name_creator=lambda t: t.config["trial"]["name"].replace("/", "-"),
                                    trial_dirname_creator=lambda t: t.config["trial"]["name"].replace("/", "-")),
        run_config=tune.RunConfig(name=f"sweep-{_dt.datetime.now().strftime('%Y%m%d-%H%M%S')}",
                                  storage_path=str(sweep.output / RAY_DIR), verbose=verbose,
                                  failure_config=tune.FailureConfig(max_failures=0, fail_fast=False)))
    for trial in todo:
        trials[trial.name].update(status=RUNNING, started=rf.now(), skipped=False)
    index.write()
    interrupted = False
    try:
        for result in tuner.fit():  # a ResultGrid: every trial's last report and error
            entry, metrics = trials[result.config["trial"]["name"]], result.metrics or {}
            if result.error is not None or metrics.get("status") == FAILED:  # a worker that died reported nothing
                entry.update(status=FAILED, error=metrics.get("error") or _one_line(result.error))
            elif metrics.get("status") in (FINISHED, INTERRUPTED):
                entry.update(status=metrics["status"], metrics={k: metrics[k] for k in METRIC_KEYS if k in metrics})
            entry["ended"] = rf.now()
    except KeyboardInterrupt:  # a second Ctrl-C (Tune itself ends the run on the first)
        interrupted = True
    finally:
        # the run folders are the truth: a trial the driver did not hear finish is whatever its folder says
        for trial in todo:
            entry = trials[trial.name]
            if entry["status"] not in (FINISHED, FAILED):
                interrupted, entry["status"] = True, INTERRUPTED
            if entry["status"] != FINISHED:
                with contextlib.suppress(ValueError):  # no run folder: the trial failed before creating it
                    entry["metrics"] = {**(entry.get("metrics") or {}), **run_metrics(trial.run_dir)}
        index.write()
    return SweepResult(sweep.output, index.data, interrupted)


@dataclass
class SweepResult:
    output: Path
    index: dict[str, Any]
    interrupted: bool = False

    @property
    def statuses(self) -> dict[str, str]:
        return {name: entry["status"] for name, entry in self.index["trials"].items()}

    @property
    def exit_code(self) -> int:
        return EXIT_INTERRUPTED if self.interrupted else int(any(s != FINISHED for s in self.statuses.values()))


def format_index(index: Mapping[str, Any]) -> str:
    from .protocol import align

    rows = [["trial", "status", "steps", "eval return", "error"]]
    for name, entry in index["trials"].items():
        metrics = entry.get("metrics") or {}
        value = metrics.get("eval_mean_return_last")
        rows.append([name, entry["status"] + (" (skipped)" if entry.get("skipped") else ""),
                     str(metrics.get("num_timesteps", "-")), f"{value:.1f}" if isinstance(value, float) else "-",
                     (entry.get("error") or "")[:100]])
    return "\n".join(align(rows, 1))


def main(argv: Sequence[str] | None = None) -> int:
    parser = ArgumentParser(prog="python -m agents.sweep",
                            description="Run a seeds x configs sweep of train.py runs on Ray Tune (configs/sweeps/*.yaml).")
    parser.add_argument("sweep", type=Path, help="sweep file (configs/sweeps/<name>.yaml)")
    parser.add_argument("--address", default=None, help="Ray cluster to run on (e.g. auto or 10.0.0.1:6379; default "
                        "RAY_ADDRESS, else a private local Ray, never a cluster already running here)")
    parser.add_argument("--output", type=output_dir, default=None, help="sweep folder (default: the file's output)")
    args = parser.parse_args(argv)
    try:
        sweep = load_sweep(args.sweep, args.output)
        print(f"[sweep] {sweep.output}: {len(sweep.configs)} configs x {len(sweep.seeds)} seeds = {len(sweep.trials)} "
              f"trials of {sweep.total_timesteps} steps, {sweep.cpus_per_trial:g} CPU each", flush=True)
        result = run_sweep(sweep, address=args.address)
    except ValueError as error:  # sweep file, base config, a run folder of another config
        return fail(parser.prog, str(error))
    except ConnectionError as error:  # a Ray cluster that went away (an OSError: before the OSError branch)
        return fail(parser.prog, f"cannot connect to the Ray cluster: {error}")
    except OSError as error:  # the sweep folder cannot be written
        return fail(parser.prog, f"{error.filename or ''}: {error.strerror or error}")
    print(format_index(result.index), flush=True)
    print(f"[sweep] wrote {result.output / SWEEP_FILE}", flush=True)
    if result.interrupted:
        print(f"[sweep] interrupted; run the same command again to continue: python -m agents.sweep {args.sweep}",
              file=sys.stderr)
    return result.exit_code


if __name__ == "__main__":
    sys.exit(main())


__all__ = ["Sweep", "SweepResult", "Trial", "apply_overrides", "load_sweep", "main", "read_index", "run_sweep"]
