"""Seeds x configs sweeps of ``train.py`` runs on Ray Tune: local by default, a cluster by address.

::

    python -m agents.sweep configs/sweeps/hover_smoke.yaml                 # a private local Ray (never a running cluster)
    python -m agents.sweep configs/sweeps/hover_smoke.yaml --address auto  # an existing cluster (or RAY_ADDRESS)
    python -m agents.evaluate --sweep runs/sweeps/hover_smoke               # IQM and CIs per config

A sweep file (``configs/sweeps/*.yaml``, checked by :func:`load_sweep`; an unknown key
or a bad value is a ``ValueError`` naming it)::

    base_config: configs/ppo_residual_hover.yaml   # a training config (paths: relative to the working folder)
    output: runs/sweeps/hover_smoke                # the sweep folder
    seeds: [0, 1]                                  # training seeds: every config runs once per seed
    total_timesteps: 4096                          # per trial; null: the base config's
    cpus_per_trial: 1                              # Ray resources of one trial (a number > 0)
    max_concurrent: null                           # null: as many trials as the CPUs allow
    configs:                                       # named overrides of the base config ...
      lr3e-4: {}
      lr1e-4: {learning_rate: 1.0e-4, env_overrides.residual_scale: 0.03}
    # grid:                                        # ... or a grid: every combination of the lists
    #   learning_rate: [3.0e-4, 1.0e-4]
    #   n_epochs: [4, 10]

An override key is a training-config key (``agents.config.SCHEMA``) or ``section.key``
for a key inside one of the mapping sections (:data:`SECTIONS`: ``env_overrides``,
``eval``, ``policy_kwargs``, ...); a section given whole is merged into the base's.
``seed`` and ``total_timesteps`` are the sweep's. Every config is checked as a training
config and its ``env_overrides`` against the env's schema before anything runs.

The sweep folder::

    sweep.json                 the index: trial -> config, seed, status, run folder, final metrics, error
    configs/<config>.yaml      each config resolved (the base + its overrides), what its trials train
    runs/<config>/seed_<s>/    one normal train.py run folder per trial (what agents.evaluate reads)
    ray/                       Ray Tune's own experiment records (not needed to resume)

Each trial is :func:`agents.training.train` in a Ray worker (the function train.py
calls: same locking, atomic saves, checkpoints), without the final comparison
(``agents.evaluate --sweep`` compares all trials on the same episodes). Failure and
resume live in the run folders, not in Ray: a trial that raises is ``failed`` in
``sweep.json`` with its error, and the others go on (``FailureConfig(max_failures=0)``:
a deterministic error would only fail again); running the same sweep again skips the
trials whose run folder is finished at the sweep's ``total_timesteps`` and continues
every other one through ``train --resume`` from its newest complete save (a failed trial
is tried again). Ctrl-C stops the sweep: Ray stops the trials, every run folder holds
complete files only (every file is written atomically), and the next run continues
them; the exit status is 130. A trial's run folder must not be changed under it: a
rerun whose resolved config differs from the folder's ``config.yaml`` is refused.

On a cluster every node must see ``output`` at the same path (a shared file system): the
trials write their run folders there, as train.py would.
"""

from __future__ import annotations

import argparse
import contextlib
import datetime as _dt
import itertools
import json
import os
import re
import socket
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from odquad_gym.cli import ArgumentParser, fail, output_dir
from odquad_gym.config import (
    check_keys,
    did_you_mean,
    integer,
    load_yaml,
    number,
    optional,
    quote,
    read_json,
    read_text,
)

from . import run_folder as rf
from .config import MAX_SEED, MAX_TIMESTEPS, SCHEMA, dump_config, load_config, validate_config

SWEEP_FILE = "sweep.json"
SWEEP_FORMAT = 1
CONFIGS_DIR = "configs"
RUNS_DIR = "runs"
RAY_DIR = "ray"
LOCK_FILE = ".sweep.lock"
# the mapping sections of a training config: a config's override of one is merged into the base's
SECTIONS = ("env_overrides", "normalize", "eval", "comparison", "policy_kwargs", "policy_init")
SWEEP_KEYS = ("seed", "total_timesteps")  # set per trial by the sweep, not by a config
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.=+-]{0,99}")
MAX_TRIALS = 10_000  # a grid larger than this is a typo, not a sweep
# each config is checked as a training config and against its env's schema (~1 ms): 1000 configs
# validate in about a second, and no study needs more
MAX_CONFIGS = 1000
EXIT_INTERRUPTED = 130  # 128 + SIGINT, as train.py
MAX_ERROR_CHARS = 2000  # of an error message in sweep.json: its gist, not a whole trace
# trial statuses in sweep.json
PENDING, RUNNING, FINISHED, FAILED, INTERRUPTED = "pending", "running", "finished", "failed", "interrupted"


# ------------------------------------------------------------------ the sweep file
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
    seeds = [integer(0, MAX_SEED)(f"{key}[{i}]", seed) for i, seed in enumerate(value)]
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"{key}: seeds must be distinct, got {quote(value)}")
    return seeds


def _path(key: str, value: Any) -> Path:
    if not isinstance(value, str) or not value.strip():
        raise ValueError(f"{key}: expected a path, got {quote(value)}")
    return Path(value)


def _name(key: str, value: Any) -> str:
    text = str(value)
    if not NAME_PATTERN.fullmatch(text):
        raise ValueError(
            f"{key}: config name {quote(text)} must be 1-100 letters, digits or _.=+- (it names a folder)"
        )
    return text


CPU_STEP = 1.0e-4  # Ray's resolution of a fractional resource


def _cpus(key: str, value: Any) -> float:
    """Ray resources of one trial: a number in (0, 1024], in Ray's steps of 0.0001 CPU (Ray accepts fractions)."""
    cpus = number(0.0, 1024.0, low_open=True)(key, value)
    if cpus < CPU_STEP or abs(cpus / CPU_STEP - round(cpus / CPU_STEP)) > 1e-6:
        raise ValueError(f"{key}: {quote(value)} is not a multiple of {CPU_STEP:g} CPU (Ray's resolution), e.g. 0.5 or 1")
    return cpus


SWEEP_SCHEMA = {
    "base_config": _path,
    "output": _path,
    "seeds": _seeds,
    "total_timesteps": optional(integer(1, MAX_TIMESTEPS)),
    "cpus_per_trial": _cpus,
    "max_concurrent": optional(integer(1)),
    "configs": lambda key, value: value,  # checked by _configs
    "grid": lambda key, value: value,  # checked by _grid
}
SWEEP_REQUIRED = ("base_config", "output", "seeds")
SWEEP_DEFAULTS = {"total_timesteps": None, "cpus_per_trial": 1.0, "max_concurrent": None}


def _override_key(key: str, where: str) -> tuple[str, ...]:
    """``learning_rate`` or ``env_overrides.residual_scale`` as a path into the training config."""
    parts = tuple(str(key).split("."))
    if parts[0] in SWEEP_KEYS and len(parts) == 1:
        raise ValueError(f"{where}.{key}: set by the sweep ('seeds', 'total_timesteps'), not by a config")
    if parts[0] not in SCHEMA:
        raise ValueError(f"{where}.{key}: unknown key{did_you_mean(parts[0], SCHEMA)}; a training-config key")
    if len(parts) > 2 or (len(parts) == 2 and parts[0] not in SECTIONS):
        raise ValueError(f"{where}.{key}: only the sections {list(SECTIONS)} take 'section.key'")
    return parts


def apply_overrides(base: Mapping[str, Any], overrides: Mapping[str, Any], where: str) -> dict[str, Any]:
    """The base training config with ``overrides`` (keys checked; sections merged, other keys replaced)."""
    config = {key: (dict(value) if isinstance(value, Mapping) else value) for key, value in base.items()}
    for key, value in overrides.items():
        parts = _override_key(key, where)
        if len(parts) == 2:
            section = config.get(parts[0])
            config[parts[0]] = {**(section if isinstance(section, Mapping) else {}), parts[1]: value}
        elif parts[0] in SECTIONS and isinstance(value, Mapping) and isinstance(config.get(parts[0]), Mapping):
            config[parts[0]] = {**config[parts[0]], **value}
        else:
            config[parts[0]] = value
    return config


def _configs(key: str, value: Any) -> dict[str, dict[str, Any]]:
    if not isinstance(value, Mapping) or not value:
        raise ValueError(f"{key}: expected a mapping of config names to overrides, got {quote(value)}")
    if len(value) > MAX_CONFIGS:
        raise ValueError(f"{key}: {len(value)} configs, more than the {MAX_CONFIGS} a sweep may have")
    configs = {}
    for name, overrides in value.items():
        name = _name(f"{key}.{name}", name)
        if overrides is None:
            overrides = {}
        if not isinstance(overrides, Mapping):
            raise ValueError(f"{key}.{name}: expected a mapping of overrides, got {quote(overrides)}")
        configs[name] = dict(overrides)
    return configs


def _value_text(value: Any) -> str:
    text = json.dumps(value, sort_keys=True, separators=(",", ":")) if not isinstance(value, str) else value
    return re.sub(r"[^A-Za-z0-9_.+-]+", "_", text).strip("_") or "_"


def _grid(key: str, value: Any) -> dict[str, dict[str, Any]]:
    """Every combination of the grid's lists, each a config named ``k=v,k2=v2`` (short key names)."""
    if not isinstance(value, Mapping) or not value:
        raise ValueError(f"{key}: expected a mapping of override keys to lists of values, got {quote(value)}")
    axes = []
    for name, values in value.items():
        if not isinstance(values, list) or not values:
            raise ValueError(f"{key}.{name}: expected a non-empty list of values, got {quote(values)}")
        axes.append([(str(name), v) for v in values])
    count = 1
    for axis in axes:
        count *= len(axis)
    if count > MAX_CONFIGS:
        raise ValueError(f"{key}: {count} combinations, more than the {MAX_CONFIGS} configs a sweep may have")
    configs: dict[str, dict[str, Any]] = {}
    for combination in itertools.product(*axes):
        name = "_".join(f"{k.split('.')[-1]}={_value_text(v)}" for k, v in combination)[:100]
        if name in configs:
            raise ValueError(f"{key}: two combinations are both named {name!r}; use 'configs' to name them")
        configs[_name(key, name)] = dict(combination)
    return configs


def check_env_overrides(config: Mapping[str, Any], where: str) -> None:
    """The config's ``env_overrides`` against its env's schema, without building the env (no MuJoCo)."""
    import gymnasium as gym

    from odquad_gym.envs.env_config import load_env_config
    from odquad_gym.tasks import TASKS

    task = gym.spec(config["env_id"]).kwargs["task"]
    overrides = dict(config["env_overrides"])
    try:
        load_env_config(task, TASKS[task]().schema, overrides, where=config["env_id"])
    except ValueError as error:
        raise ValueError(f"{where}: env_overrides: {error}") from None


def load_sweep(path: str | os.PathLike, output: str | os.PathLike | None = None) -> Sweep:
    """Read and check a sweep file; ``output`` replaces its ``output``. ValueError naming the bad key."""
    path = Path(path)
    where = f"sweep {str(path)!r}"
    raw = load_yaml(path)
    check_keys(raw, SWEEP_SCHEMA, where, required=SWEEP_REQUIRED)
    values = {**SWEEP_DEFAULTS, **{key: SWEEP_SCHEMA[key](f"{where}: {key}", raw[key]) for key in raw}}
    if ("configs" in raw) == ("grid" in raw):
        raise ValueError(f"{where}: configs: give exactly one of 'configs' (named overrides) and 'grid'")
    configs = _configs(f"{where}: configs", raw["configs"]) if "configs" in raw else _grid(f"{where}: grid", raw["grid"])
    if len(configs) * len(values["seeds"]) > MAX_TRIALS:
        raise ValueError(f"{where}: seeds: {len(configs)} configs x {len(values['seeds'])} seeds is more than {MAX_TRIALS} trials")
    base_path = values["base_config"]
    base = load_config(base_path)  # a ValueError names the base file and its key
    total = values["total_timesteps"] or base["total_timesteps"]
    out = Path(output if output is not None else values["output"]).absolute()
    sweep = Sweep(
        path, base_path, out, values["seeds"], total, values["cpus_per_trial"], values["max_concurrent"], configs, {}
    )
    for name, overrides in configs.items():
        config_where = f"{where}: configs.{name}"
        merged = apply_overrides(base, overrides, config_where)
        merged["total_timesteps"] = total
        config = validate_config(merged, where=config_where)
        check_env_overrides(config, config_where)
        sweep.resolved[name] = config
        for seed in values["seeds"]:
            sweep.trials.append(
                Trial(
                    name=f"{name}/seed_{seed}",
                    config=name,
                    seed=seed,
                    config_file=out / CONFIGS_DIR / f"{name}.yaml",
                    run_dir=out / RUNS_DIR / name / f"seed_{seed}",
                    total_timesteps=total,
                    overrides=overrides,
                )
            )
    return sweep


# ------------------------------------------------------------------ trial state from its run folder
def _comparable(config: Mapping[str, Any]) -> dict[str, Any]:
    return {key: value for key, value in config.items() if key not in SWEEP_KEYS}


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
    if _comparable(saved) != _comparable(resolved) or saved["seed"] != trial.seed:
        changed = sorted(k for k in {**saved, **resolved} if k not in SWEEP_KEYS and saved.get(k) != resolved.get(k))
        raise ValueError(
            f"{where} was trained with another config (differs in {changed or ['seed']}); "
            "the sweep file changed: give the sweep another output folder"
        )
    if manifest.get("status") == FINISHED and manifest["num_timesteps"] >= trial.total_timesteps:
        return "done"
    return "resume"


def run_metrics(run_dir: Path) -> dict[str, Any]:
    """Final figures of a run folder: steps, status, last and best evaluation return."""
    manifest = rf.read_manifest(run_dir)
    metrics: dict[str, Any] = {"num_timesteps": manifest["num_timesteps"], "run_status": manifest.get("status")}
    returns = [e["mean_return"] for e in rf.read_eval_history(run_dir) if isinstance(e["mean_return"], float)]
    if returns:
        metrics["eval_mean_return_last"] = returns[-1]
        metrics["eval_mean_return_best"] = max(returns)
    metrics["sessions"] = len(manifest.get("sessions", []))
    return metrics


# ------------------------------------------------------------------ the trial (runs in a Ray worker)
def run_trial(spec: Mapping[str, Any]) -> dict[str, Any]:
    """One trial: train (or continue) its run folder; the final metrics. Raises what train raises."""
    from .training import train

    run_dir = Path(spec["run_dir"])
    overrides = {"seed": spec["seed"], "total_timesteps": spec["total_timesteps"]}
    command = f"python -m agents.sweep {spec['sweep']}  # trial {spec['name']}"
    start = time.perf_counter()
    resume = (run_dir / rf.MANIFEST_FILE).is_file()
    result = train(
        spec["config_file"],
        overrides={"total_timesteps": spec["total_timesteps"]} if resume else overrides,
        run_dir=None if resume else run_dir,
        resume=run_dir if resume else None,
        progress_bar=False,
        compare=False,  # agents.evaluate --sweep compares every trial on the same episodes
        command=command,
        handle_signals=False,  # Ray stops the trial; a worker thread cannot take signals anyway
    )
    metrics = run_metrics(result.run_dir)
    metrics.update(status=result.status, wall_time_s=time.perf_counter() - start, resumed=resume)
    return metrics


def _tune_trainable(config: dict[str, Any]) -> None:
    """Ray Tune's function trainable: the trial, its error reported as a result before Tune sees it."""
    import ray
    from ray import tune

    spec = config["trial"]
    context = ray.get_runtime_context()
    where = {"node_id": context.get_node_id(), "pid": os.getpid()}  # which Ray node ran it (sweep.json)
    try:
        metrics = {**run_trial(spec), **where}
    except Exception as error:
        message = f"{type(error).__name__}: {' '.join(str(error).split())}"[:MAX_ERROR_CHARS]
        tune.report({"status": FAILED, "error": message, **where})
        raise
    tune.report(metrics)


# ------------------------------------------------------------------ the index
class SweepIndex:
    """``sweep.json``, written atomically at every change (the driver is its only writer)."""

    def __init__(self, sweep: Sweep, address: str | None) -> None:
        self.sweep = sweep
        self.path = sweep.output / SWEEP_FILE
        self.data: dict[str, Any] = {
            "format": SWEEP_FORMAT,
            "sweep_file": str(sweep.path),
            "base_config": str(sweep.base_config),
            "output": str(sweep.output),
            "seeds": sweep.seeds,
            "total_timesteps": sweep.total_timesteps,
            "cpus_per_trial": sweep.cpus_per_trial,
            "ray_address": address,
            "started": _now(),
            "updated": _now(),
            "configs": {
                name: {"overrides": sweep.configs[name], "config_file": f"{CONFIGS_DIR}/{name}.yaml"}
                for name in sweep.configs
            },
            "trials": {
                trial.name: {
                    "config": trial.config,
                    "seed": trial.seed,
                    "overrides": trial.overrides,
                    "run_dir": str(trial.run_dir.relative_to(sweep.output)),
                    "status": PENDING,
                    "error": None,
                    "metrics": None,
                }
                for trial in sweep.trials
            },
        }

    def update(self, name: str, **values: Any) -> None:
        self.data["trials"][name].update(values)
        self.write()

    def write(self) -> None:
        self.data["updated"] = _now()
        counts: dict[str, int] = {}
        for entry in self.data["trials"].values():
            counts[entry["status"]] = counts.get(entry["status"], 0) + 1
        self.data["counts"] = counts
        rf.atomic_write_json(self.path, self.data)


def read_index(folder: str | os.PathLike) -> dict[str, Any]:
    """A sweep folder's ``sweep.json``; ValueError if it is missing or corrupt."""
    folder = Path(folder)
    where = f"sweep folder {str(folder)!r}"
    path = folder / SWEEP_FILE
    if not path.is_file():
        raise ValueError(f"{where} has no {SWEEP_FILE}: not a sweep folder (python -m agents.sweep writes it)")
    try:
        data = read_json(path, SWEEP_FILE, rf.MAX_MANIFEST_BYTES * 16)
    except ValueError as error:
        raise ValueError(f"{where}: {SWEEP_FILE} is corrupt ({quote(str(error))})") from None
    if not isinstance(data, dict) or data.get("format") != SWEEP_FORMAT or not isinstance(data.get("trials"), dict):
        raise ValueError(f"{where}: {SWEEP_FILE} is not a sweep index of format {SWEEP_FORMAT}")
    # every path a reader takes from the index stays inside the folder: a config name is a file name
    # (configs/<config>.yaml, evaluation/<config>/), a run_dir a folder below runs/
    inside = folder.resolve()
    for name, entry in data["trials"].items():
        if not isinstance(entry, dict) or not isinstance(entry.get("config"), str) or not isinstance(entry.get("run_dir"), str):
            raise ValueError(f"{where}: {SWEEP_FILE}: trial {quote(name)} is corrupt")
        if not NAME_PATTERN.fullmatch(entry["config"]):
            raise ValueError(
                f"{where}: {SWEEP_FILE}: trial {quote(name)}: config {quote(entry['config'])} is not a config name "
                "(letters, digits and _.=+-)"
            )
        if inside not in (folder / entry["run_dir"]).resolve().parents:
            raise ValueError(f"{where}: {SWEEP_FILE}: trial {quote(name)}: run_dir {quote(entry['run_dir'])} is outside it")
    return data


def _worker_error(trial) -> str:
    """The error of a trial that could not report it (its worker died): the last line of Ray's trace."""
    text = None
    with contextlib.suppress(Exception):  # Ray's error file may be missing; the sweep must still be recorded
        text = read_text(trial.error_file, "Ray's error file", rf.MAX_MANIFEST_BYTES) if trial.error_file else trial.get_error()
    lines = [line.strip() for line in str(text or "").splitlines() if line.strip()]
    where = f" (Ray's trace: {trial.error_file})" if getattr(trial, "error_file", None) else ""
    return (lines[-1][:MAX_ERROR_CHARS] if lines else "the trial's Ray worker failed") + where


def _now() -> str:
    return _dt.datetime.now().astimezone().isoformat(timespec="seconds")


# ------------------------------------------------------------------ the driver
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
        if self.interrupted:
            return EXIT_INTERRUPTED
        return 1 if any(status != FINISHED for status in self.statuses.values()) else 0


CONNECT_TIMEOUT_S = 3.0  # a head node answers at once; Ray itself would retry for minutes
ADDRESS_PATTERN = re.compile(r"(?P<scheme>ray://)?(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(?P<port>[0-9]{1,5})")
# what an HTTP/2 server (gRPC: Ray's GCS and its client server) answers to a client's connection preface:
# a SETTINGS frame (type 4) on stream 0
HTTP2_PREFACE = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n" + bytes([0, 0, 0, 4, 0, 0, 0, 0, 0])
HTTP2_SETTINGS_TYPE = 4


def check_address(address: str) -> None:
    """ValueError within seconds unless ``address`` is ``auto`` or a gRPC server at ``[ray://]host:port``.

    Ray itself retries a wrong address for minutes (a port out of range, a host with no port,
    an open port that is not Ray); this refuses them before the sweep folder changes.
    """
    if address == "auto":  # the cluster `ray start` left on this machine; Ray fails at once if none
        return
    match = ADDRESS_PATTERN.fullmatch(address)
    if match is None or not 1 <= int(match["port"]) <= 65535:
        raise ValueError(
            f"address: {quote(address)} is not auto, host:port or ray://host:port (port 1-65535), e.g. 10.0.0.1:6379"
        )
    host, port = match["host"].strip("[]"), int(match["port"])
    try:
        with socket.create_connection((host, port), timeout=CONNECT_TIMEOUT_S) as connection:
            if os.environ.get("RAY_USE_TLS", "0") not in ("1", "true"):  # gRPC in the clear: it speaks HTTP/2
                connection.settimeout(CONNECT_TIMEOUT_S)
                connection.sendall(HTTP2_PREFACE)
                frame = connection.recv(9)
                if len(frame) < 9 or frame[3] != HTTP2_SETTINGS_TYPE:
                    raise ValueError(
                        f"address: {quote(address)} answers, but not as a Ray head node (no gRPC server there)"
                    )
    except OSError as error:
        raise ValueError(
            f"address: no Ray head node answers at {quote(address)} ({error.strerror or error}); start one with "
            f"'ray start --head --port {port}'"
        ) from None


def _init_ray(address: str | None) -> bool:
    """Connect to ``address``, else start a private local Ray; whether this call started it."""
    import ray

    if ray.is_initialized():
        return False
    # the workers import this checkout's code (a worktree or an unpacked copy), not another install's
    root = str(Path(__file__).resolve().parent.parent)
    python_path = os.pathsep.join(p for p in (root, os.environ.get("PYTHONPATH", "")) if p)
    try:
        ray.init(
            address=address or "local",  # "local": a new Ray of this process, never a cluster `ray start` left
            include_dashboard=False,  # nothing to set up, no port to open
            runtime_env={"env_vars": {"PYTHONPATH": python_path}},
            logging_level="WARNING",
            log_to_driver=True,
        )
    except ConnectionError as error:  # "auto" with no cluster, a head node that went away
        raise ValueError(f"address: cannot connect to the Ray cluster {quote(address)} ({error})") from None
    return True


def check_resources(sweep: Sweep, cpus: float) -> None:
    """ValueError unless one trial fits the Ray cluster's ``cpus`` (Tune would wait for it forever)."""
    if sweep.cpus_per_trial > cpus:
        raise ValueError(
            f"cpus_per_trial: {sweep.cpus_per_trial:g} is more than the {cpus:g} CPUs of the Ray cluster: "
            "no trial could ever start"
        )


def check_output(output: Path) -> None:
    """ValueError unless ``output`` is new, empty or already a sweep folder: a sweep writes nowhere else."""
    if not output.exists():
        return
    if not output.is_dir():
        raise ValueError(f"output: {str(output)!r} is a file, not a folder")
    if (output / SWEEP_FILE).is_file():
        read_index(output)  # a sweep.json this version reads
        return
    if any(entry.name != LOCK_FILE for entry in output.iterdir()):  # (a lock alone: a sweep killed at its start)
        raise ValueError(
            f"output: {str(output)!r} exists and is not a sweep folder (no {SWEEP_FILE}); a sweep writes only "
            "into a new folder, an empty one or its own"
        )


@contextlib.contextmanager
def sweep_lock(output: Path):
    """The sweep folder's lock (``.sweep.lock``), held by the driver for the whole sweep."""
    from filelock import FileLock, Timeout

    output.mkdir(parents=True, exist_ok=True)
    lock = FileLock(output / LOCK_FILE, timeout=0)
    try:
        lock.acquire()
    except Timeout:
        raise ValueError(
            f"sweep folder {str(output)!r} is in use by another agents.sweep; wait for it to finish or stop it "
            "(Ctrl-C), then run the sweep again"
        ) from None
    try:
        yield
    finally:
        lock.release()


def run_sweep(
    sweep: Sweep | str | os.PathLike,
    address: str | None = None,
    output: str | os.PathLike | None = None,
    verbose: int = 1,
) -> SweepResult:
    """Run every trial not yet finished; returns the index (also in ``<output>/sweep.json``)."""
    if not isinstance(sweep, Sweep):
        sweep = load_sweep(sweep, output)
    # every check first: a refusal leaves the sweep folder as it was (or absent)
    address = address or os.environ.get("RAY_ADDRESS") or None
    if address:
        check_address(address)
    check_output(sweep.output)
    states = {trial.name: trial_state(trial, sweep.resolved[trial.config]) for trial in sweep.trials}
    todo = [trial for trial in sweep.trials if states[trial.name] != "done"]
    started = False
    if todo:
        import ray

        started = _init_ray(address)
    try:
        if todo:
            check_resources(sweep, float(ray.cluster_resources().get("CPU", 0.0)))
        with sweep_lock(sweep.output):
            # under the lock: what another sweep may have done since the checks
            states = {trial.name: trial_state(trial, sweep.resolved[trial.config]) for trial in sweep.trials}
            return _run_locked(sweep, address, states, verbose)
    finally:
        if started:
            ray.shutdown()


def _run_locked(sweep: Sweep, address: str | None, states: Mapping[str, str], verbose: int) -> SweepResult:
    """The sweep, its folder locked and Ray started: sweep.json first (the folder is a sweep folder), configs, trials."""
    index = SweepIndex(sweep, address)
    todo = []
    for trial in sweep.trials:
        if states[trial.name] == "done":
            index.data["trials"][trial.name].update(status=FINISHED, skipped=True, metrics=run_metrics(trial.run_dir))
        else:
            todo.append(trial)
    index.write()
    for name, config in sweep.resolved.items():
        rf.atomic_write(sweep.output / CONFIGS_DIR / f"{name}.yaml", dump_config(config))
    if not todo:
        print(f"[sweep] {sweep.output}: all {len(sweep.trials)} trials are finished", flush=True)
        return SweepResult(sweep.output, index.data)

    from ray import tune

    interrupted = False
    try:
        by_id: dict[str, str] = {}

        class IndexCallback(tune.Callback):
            """Keeps sweep.json current from the driver's side of Tune."""

            def on_trial_start(self, iteration, trials, trial, **info):
                by_id[trial.trial_id] = trial.config["trial"]["name"]
                index.update(by_id[trial.trial_id], status=RUNNING, started=_now(), skipped=False)

            def on_trial_result(self, iteration, trials, trial, result, **info):
                name = trial.config["trial"]["name"]
                if result.get("status") == FAILED:
                    index.update(name, status=FAILED, error=result.get("error"))
                else:
                    keep = ("num_timesteps", "run_status", "eval_mean_return_last", "eval_mean_return_best",
                            "sessions", "wall_time_s", "resumed", "node_id", "pid")
                    index.update(
                        name, status=result.get("status", RUNNING), metrics={k: result[k] for k in keep if k in result}
                    )

            def on_trial_error(self, iteration, trials, trial, **info):
                name = trial.config["trial"]["name"]
                entry = index.data["trials"][name]
                error = entry.get("error") or _worker_error(trial)
                index.update(name, status=FAILED, error=error, ended=_now())

            def on_trial_complete(self, iteration, trials, trial, **info):
                name = trial.config["trial"]["name"]
                index.update(name, ended=_now())

        specs = [
            {
                "name": trial.name,
                "seed": trial.seed,
                "config_file": str(trial.config_file),
                "run_dir": str(trial.run_dir),
                "total_timesteps": trial.total_timesteps,
                "sweep": str(sweep.path),
            }
            for trial in todo
        ]
        trainable = tune.with_resources(_tune_trainable, {"cpu": sweep.cpus_per_trial})
        tuner = tune.Tuner(
            trainable,
            param_space={"trial": tune.grid_search(specs)},
            tune_config=tune.TuneConfig(
                max_concurrent_trials=sweep.max_concurrent,
                # a worker runs its next trial in the same process: the imports (torch, SB3, MuJoCo) and the
                # compiled kernels are paid once per worker, not per trial (train() is re-entrant: the tests
                # run it many times in one process)
                reuse_actors=True,
                trial_name_creator=lambda t: t.config["trial"]["name"].replace("/", "-"),
                trial_dirname_creator=lambda t: t.config["trial"]["name"].replace("/", "-"),
            ),
            run_config=tune.RunConfig(
                name=f"sweep-{_dt.datetime.now().strftime('%Y%m%d-%H%M%S')}",
                storage_path=str(sweep.output / RAY_DIR),
                failure_config=tune.FailureConfig(max_failures=0, fail_fast=False),
                callbacks=[IndexCallback()],
                verbose=verbose,
            ),
        )
        try:
            tuner.fit()
        except KeyboardInterrupt:
            interrupted = True
    finally:
        # the run folders are the truth: a trial the driver did not hear finish is whatever its folder says
        for trial in todo:
            entry = index.data["trials"][trial.name]
            if entry["status"] == FINISHED:
                continue
            if entry["status"] != FAILED:
                interrupted = True
                entry["status"] = INTERRUPTED
            with contextlib.suppress(ValueError):  # no run folder: the trial failed before creating it
                entry["metrics"] = {**(entry.get("metrics") or {}), **run_metrics(trial.run_dir)}
        index.write()
    return SweepResult(sweep.output, index.data, interrupted)


def format_index(index: Mapping[str, Any]) -> str:
    rows = [("trial", "status", "steps", "eval return", "error")]
    for name, entry in index["trials"].items():
        metrics = entry.get("metrics") or {}
        ret = metrics.get("eval_mean_return_last")
        rows.append(
            (
                name,
                entry["status"] + (" (skipped)" if entry.get("skipped") else ""),
                str(metrics.get("num_timesteps", "-")),
                f"{ret:.1f}" if isinstance(ret, float) else "-",
                (entry.get("error") or "")[:100],
            )
        )
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    return "\n".join("  ".join(cell.ljust(w) for cell, w in zip(row, widths)).rstrip() for row in rows)


# ------------------------------------------------------------------ CLI
def build_parser() -> argparse.ArgumentParser:
    parser = ArgumentParser(
        prog="python -m agents.sweep",
        description="Run a seeds x configs sweep of train.py runs on Ray Tune (configs/sweeps/*.yaml).",
    )
    parser.add_argument("sweep", type=Path, help="sweep file (configs/sweeps/<name>.yaml)")
    parser.add_argument(
        "--address",
        default=None,
        help="Ray cluster to run on (e.g. auto or 10.0.0.1:6379; default RAY_ADDRESS, else a private local Ray, never a cluster already running here)",
    )
    parser.add_argument("--output", type=output_dir, default=None, help="sweep folder (default: the file's output)")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        sweep = load_sweep(args.sweep, args.output)
        print(
            f"[sweep] {sweep.output}: {len(sweep.configs)} configs x {len(sweep.seeds)} seeds = {len(sweep.trials)} "
            f"trials of {sweep.total_timesteps} steps, {sweep.cpus_per_trial:g} CPU each",
            flush=True,
        )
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
