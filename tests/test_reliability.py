"""Issue 24: nothing lost on resume, nothing written outside the sweep, no hang.

One test (or a parametrized family) per item of the issue; each names the item it checks.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import numpy as np
import pytest
import torch

from agents import run_folder as rf
from agents.training import main as train_main
from tests.test_safety import cli_exit, manifest, one_line_error, quiet_train, write_config

# the agents stack end to end (training runs, run folders, sweeps): CI runs it, the edit loop skips it
pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parent.parent
EVAL_EVERY_ROLLOUT = {"freq": 128, "episodes": 1, "deterministic": True, "seed": 0}


def best_steps(run_dir: Path) -> int:
    return int(torch.load(run_dir / rf.BEST_POLICY_FILE, weights_only=True)["num_timesteps"])


@pytest.fixture(scope="module")
def evaluated_run(tmp_path_factory):
    """A 256-step run evaluated at 128 and 256 steps (best_* files saved), a checkpoint at 128."""
    folder = tmp_path_factory.mktemp("evaluated")
    config = write_config(folder, total_timesteps=256, eval=EVAL_EVERY_ROLLOUT, checkpoint_minutes=5.0)
    return quiet_train(config, run_dir=folder / "run").run_dir


# ------------------------------------------------------------------ severe: a resume keeps the best model
@pytest.mark.parametrize("recorded, replaced", [(1.0e9, False), (-1.0e9, True)])
def test_resume_replaces_the_best_model_only_on_a_better_evaluation(evaluated_run, tmp_path, recorded, replaced):
    run_dir = tmp_path / "run"
    import shutil

    shutil.copytree(evaluated_run, run_dir)
    data = manifest(run_dir)
    assert data["best"]["timesteps"] == best_steps(run_dir)  # the best's evaluation is persisted
    data["best"]["mean_return"] = recorded  # the resumed session must beat this return
    (run_dir / rf.MANIFEST_FILE).write_text(json.dumps(data))
    before = best_steps(run_dir)
    quiet_train(resume=run_dir, overrides={"total_timesteps": 384})
    history = rf.read_eval_history(run_dir)
    assert [entry["timesteps"] for entry in history] == [128, 256, 384]
    if replaced:
        assert best_steps(run_dir) == 384
        assert manifest(run_dir)["best"] == {"timesteps": 384, "mean_return": history[-1]["mean_return"]}
    else:
        assert best_steps(run_dir) == before
        assert manifest(run_dir)["best"]["mean_return"] == recorded


def test_a_folder_without_a_recorded_best_restores_the_best_of_eval_json(evaluated_run):
    from agents.training import RunFolder

    data = manifest(evaluated_run)
    returns = [entry["mean_return"] for entry in rf.read_eval_history(evaluated_run)]
    assert RunFolder(evaluated_run, data, lock=None).best_mean_return == data["best"]["mean_return"] == max(returns)
    data.pop("best")  # written by a version before the best was persisted
    assert RunFolder(evaluated_run, data, lock=None).best_mean_return == max(returns)


# ------------------------------------------------------------------ medium 1: evaluate --sweep stays inside the sweep
def write_index(folder: Path, **trial) -> Path:
    entry = {"config": "base", "seed": 0, "run_dir": "runs/base/seed_0", "status": "finished", **trial}
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "sweep.json").write_text(json.dumps({"format": 1, "trials": {"base/seed_0": entry}}))
    return folder


@pytest.mark.parametrize("config", ["../../outside", "/tmp/odquad-outside", "a/b"])
def test_evaluate_sweep_refuses_a_config_name_that_is_a_path(tmp_path, capsys, config):
    from agents.evaluate import main as evaluate_main

    outside = tmp_path / "outside.yaml"
    outside.write_text((ROOT / "configs" / "ppo_residual_hover.yaml").read_text())
    sweep = write_index(tmp_path / "a" / "sweep", config=config)
    before = sorted(tmp_path.rglob("*"))
    assert cli_exit(evaluate_main, ["--sweep", str(sweep), "--episodes", "1"]) == 2
    assert "is not a config name" in one_line_error(capsys)
    assert sorted(tmp_path.rglob("*")) == before and not Path("/tmp/odquad-outside").exists()


def test_evaluate_sweep_refuses_a_run_dir_outside(tmp_path, capsys):
    from agents.evaluate import main as evaluate_main

    sweep = write_index(tmp_path / "sweep", run_dir="../elsewhere")
    assert cli_exit(evaluate_main, ["--sweep", str(sweep)]) == 2
    assert "is outside it" in one_line_error(capsys)


# ------------------------------------------------------------------ medium 6 + minors: every JSON read is bounded
def sparse(path: Path, size: int) -> Path:
    with path.open("wb") as handle:
        handle.truncate(size)
    return path


def test_a_huge_eval_json_is_refused_on_resume_without_reading_it(evaluated_run, tmp_path, capsys):
    import shutil
    import tracemalloc

    run_dir = shutil.copytree(evaluated_run, tmp_path / "run")
    sparse(run_dir / rf.EVAL_FILE, 3 << 30)
    tracemalloc.start()
    code = cli_exit(train_main, ["--resume", str(run_dir), "--total-timesteps", "384", "--no-compare"])
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert code == 2 and peak < 200 << 20
    assert "eval.json" in one_line_error(capsys)
    assert manifest(run_dir) == manifest(evaluated_run)  # nothing written


@pytest.mark.parametrize("content", ["[1, 2", '{"timesteps": 1}', '[{"timesteps": "x", "mean_return": 1.0}]',
                                     "[" * 100_000 + "]" * 100_000], ids=["truncated", "object", "string", "nested"])
def test_a_corrupt_eval_json_is_refused_not_reset(evaluated_run, tmp_path, capsys, content):
    import shutil

    run_dir = shutil.copytree(evaluated_run, tmp_path / "run")
    (run_dir / rf.EVAL_FILE).write_text(content)
    assert cli_exit(train_main, ["--resume", str(run_dir), "--total-timesteps", "384", "--no-compare"]) == 2
    assert "eval.json is corrupt" in one_line_error(capsys)
    assert (run_dir / rf.EVAL_FILE).read_text() == content


def test_sweep_json_and_sweep_evaluations_are_read_bounded(tmp_path, capsys):
    from agents import sweep as sw
    from agents.sweep_eval import main as sweep_eval_main

    folder = tmp_path / "sweep"
    folder.mkdir()
    (folder / "sweep.json").write_text("[" * 100_000 + "]" * 100_000)  # RecursionError before
    with pytest.raises(ValueError, match="nested too deeply"):
        sw.read_index(folder)
    assert cli_exit(sweep_eval_main, ["/dev/zero"]) == 2  # grew without bound before
    assert "is not a file" in one_line_error(capsys)
    huge = sparse(tmp_path / "sweep_evaluation.json", 3 << 30)
    assert cli_exit(sweep_eval_main, [str(huge)]) == 2
    assert "larger than" in one_line_error(capsys)
    nested = tmp_path / "nested" / "sweep_evaluation.json"
    nested.parent.mkdir()
    nested.write_text("[" * 100_000 + "]" * 100_000)
    assert cli_exit(sweep_eval_main, [str(nested)]) == 2
    assert "nested too deeply" in one_line_error(capsys)


def test_sweep_metrics_read_eval_json_bounded(evaluated_run, tmp_path):
    import shutil

    from agents.sweep import run_metrics

    run_dir = shutil.copytree(evaluated_run, tmp_path / "run")
    assert run_metrics(run_dir)["eval_mean_return_best"] == manifest(run_dir)["best"]["mean_return"]
    sparse(run_dir / rf.EVAL_FILE, 3 << 30)
    with pytest.raises(ValueError, match="eval.json"):
        run_metrics(run_dir)


# ------------------------------------------------------------------ sweeps: refused in seconds, before writing
def write_sweep(folder: Path, **changes) -> Path:
    import yaml

    from tests.test_sweep import write_sweep as write_test_sweep

    path = write_test_sweep(folder)
    raw = {key: value for key, value in {**yaml.safe_load(path.read_text()), **changes}.items() if value is not None}
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    return path


def sweep_cli(argv, capsys) -> tuple[int, str, float]:
    import time

    from agents.sweep import main as sweep_main

    start = time.perf_counter()
    code = cli_exit(sweep_main, argv)
    return code, one_line_error(capsys), time.perf_counter() - start


def test_a_sweep_writes_only_into_a_new_folder_or_its_own(tmp_path, capsys):
    """Medium 2: `output: .` with a config named like the base rewrote configs/ppo_residual_hover.yaml."""
    target = tmp_path / "project"
    (target / "configs").mkdir(parents=True)
    keep = target / "configs" / "base.yaml"
    keep.write_text("# a file of the project\n")
    path = write_sweep(tmp_path, output=str(target))
    code, error, _ = sweep_cli([str(path)], capsys)
    assert code == 2 and "is not a sweep folder" in error
    assert keep.read_text() == "# a file of the project\n" and sorted(target.rglob("*")) == [target / "configs", keep]


def test_no_address_starts_a_private_local_ray(monkeypatch):
    """Medium 3: ray.init(address=None) joins the cluster `ray start` left on the machine."""
    import ray

    from agents import sweep as sw

    calls = []
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    monkeypatch.setattr(ray, "is_initialized", lambda: False)
    monkeypatch.setattr(ray, "init", lambda **kwargs: calls.append(kwargs))
    assert sw._init_ray(None) is True
    assert calls[0]["address"] == "local"


@pytest.mark.parametrize(
    "address, match",
    [
        ("127.0.0.1:-5", "is not auto, host:port"),  # hung > 150 s
        ("localhost", "is not auto, host:port"),  # 9 s
        ("127.0.0.1:70000", "is not auto, host:port"),
        ("ray://127.0.0.1:1", "no Ray head node answers"),  # 40 s
        ("silent", "not as a Ray head node|no Ray head node answers"),  # an open port that is not Ray: 33 s
        ("http", "not as a Ray head node"),
    ],
)
def test_a_bad_address_is_refused_in_seconds_before_writing(tmp_path, capsys, address, match):
    import socket
    import threading

    server = socket.create_server(("127.0.0.1", 0))
    port, http = server.getsockname()[1], address == "http"

    def answer() -> None:  # "silent" accepts and says nothing; "http" answers as an HTTP/1.1 server
        connection, _ = server.accept()
        if http:
            connection.recv(1024)
            connection.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n")
        threading.Event().wait(5)
        connection.close()

    threading.Thread(target=answer, daemon=True).start()
    path = write_sweep(tmp_path)
    if address in ("silent", "http"):
        address = f"127.0.0.1:{port}"
    code, error, seconds = sweep_cli([str(path), "--address", address], capsys)
    server.close()
    assert code == 2 and seconds < 10
    assert re.search(match, error) and not error.startswith(": ")
    assert not (tmp_path / "sweep").exists()


def test_a_grpc_server_passes_the_address_check():
    grpc = pytest.importorskip("grpc")
    from concurrent import futures

    from agents.sweep import check_address

    server = grpc.server(futures.ThreadPoolExecutor(max_workers=1))
    port = server.add_insecure_port("127.0.0.1:0")
    server.start()
    try:
        check_address(f"127.0.0.1:{port}")
        check_address(f"ray://127.0.0.1:{port}")
    finally:
        server.stop(0)


def test_auto_without_a_cluster_is_one_line_naming_ray(tmp_path, capsys, monkeypatch):
    """Minor: the ConnectionError branch was dead (ConnectionError is an OSError): the line began with ': '."""
    import ray

    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    monkeypatch.setattr(ray, "init", lambda **kwargs: (_ for _ in ()).throw(ConnectionError("no Ray instance")))
    code, error, _ = sweep_cli([str(write_sweep(tmp_path)), "--address", "auto"], capsys)
    assert code == 2 and "cannot connect to the Ray cluster" in error and "no Ray instance" in error
    assert "error: :" not in error
    assert not (tmp_path / "sweep").exists()


def test_cpus_per_trial_finer_than_ray_counts_is_refused(tmp_path):
    from agents import sweep as sw

    with pytest.raises(ValueError, match=r"cpus_per_trial: 1e-05 is not a multiple of 0.0001"):
        sw.load_sweep(write_sweep(tmp_path, cpus_per_trial=1.0e-5))
    assert sw.load_sweep(write_sweep(tmp_path, cpus_per_trial=0.25)).cpus_per_trial == 0.25


def test_a_trial_larger_than_the_cluster_and_a_locked_sweep_are_refused_before_writing(tmp_path, capsys):
    """Medium 4: `cpus_per_trial: 4` on 2 cores stayed PENDING forever; minor: two sweeps of one folder at once."""
    from filelock import FileLock

    from agents import sweep as sw

    path = write_sweep(tmp_path, cpus_per_trial=float((os.cpu_count() or 1) + 1))
    code, error, seconds = sweep_cli([str(path)], capsys)
    assert code == 2 and "is more than the" in error and "CPUs of the Ray cluster" in error and seconds < 30
    assert not (tmp_path / "sweep").exists()
    path = write_sweep(tmp_path)
    (tmp_path / "sweep").mkdir()
    with FileLock(tmp_path / "sweep" / sw.LOCK_FILE, timeout=0):  # another agents.sweep runs the folder
        code, error, seconds = sweep_cli([str(path)], capsys)
    assert code == 2 and "is in use by another agents.sweep" in error
    assert [p.name for p in (tmp_path / "sweep").iterdir()] == [sw.LOCK_FILE]


# ------------------------------------------------------------------ medium 5: validation in seconds
def test_a_sweep_the_limits_accept_validates_in_seconds(tmp_path):
    """A 100 x 100 grid (10,000 configs) re-parsed the env YAMLs per config: about 30 min."""
    import time

    from agents import sweep as sw

    grid = {"learning_rate": [1.0e-4 * (i + 1) for i in range(100)],
            "env_overrides.episode_duration": [1.0 + 0.01 * i for i in range(100)]}
    start = time.perf_counter()
    with pytest.raises(ValueError, match=r"grid: 10000 combinations, more than the 1000 configs"):
        sw.load_sweep(write_sweep(tmp_path, configs=None, grid=grid))
    grid = {key: values[: int(np.sqrt(sw.MAX_CONFIGS))] for key, values in grid.items()}
    grid["n_epochs"] = [1, 2][: sw.MAX_CONFIGS // len(grid["learning_rate"]) ** 2 or 1]
    sweep = sw.load_sweep(write_sweep(tmp_path, configs=None, grid=grid, seeds=[0]))
    assert len(sweep.configs) >= 0.9 * sw.MAX_CONFIGS  # about the largest sweep the limits accept
    assert time.perf_counter() - start < 10
    configs = {f"c{i}": {} for i in range(sw.MAX_CONFIGS + 1)}
    with pytest.raises(ValueError, match="1001 configs, more than the 1000"):
        sw.load_sweep(write_sweep(tmp_path, configs=configs))


def test_load_yaml_reads_an_edited_file_again(tmp_path):
    from odquad_gym.config import load_yaml

    path = tmp_path / "a.yaml"
    path.write_text("a: 1\n")
    first = load_yaml(path)
    first["a"] = 2  # each call gets its own copy
    assert load_yaml(path) == {"a": 1}
    path.write_text("a: 3\nb: 4\n")
    assert load_yaml(path) == {"a": 3, "b": 4}


# ------------------------------------------------------------------ medium 7: what the trainer writes is loadable
def test_a_policy_too_large_to_read_back_is_refused_before_training(tmp_path, capsys):
    import yaml
    from stable_baselines3 import PPO

    from agents.config import OBSERVATION_SIZE_BOUND, load_config, policy_parameters

    kwargs = yaml.safe_load((ROOT / "configs" / "ppo_residual_hover.yaml").read_text())["policy_kwargs"]
    config = write_config(tmp_path, "huge", policy_kwargs={**kwargs, "net_arch": [4096] * 4})  # 1.2 GB policy.pt
    assert cli_exit(train_main, ["--config", str(config), "--run-dir", str(tmp_path / "run")]) == 2
    assert "policy_kwargs.net_arch" in one_line_error(capsys) and not (tmp_path / "run").exists()
    wide = load_config(write_config(tmp_path, "wide", policy_kwargs={**kwargs, "net_arch": [4096] * 3}))  # 0.8 GB
    assert wide["policy_kwargs"]["net_arch"] == [4096] * 3
    # the count is SB3's (a small net built for real), and the bound leaves the envs' 44 observations room
    arch = {"pi": [8, 5], "vf": [3]}
    model = PPO("MlpPolicy", "Pendulum-v1", policy_kwargs={"net_arch": arch}, device="cpu")
    assert sum(p.numel() for p in model.policy.parameters()) == policy_parameters(arch, 3, 1)
    assert OBSERVATION_SIZE_BOUND >= 44


# ------------------------------------------------------------------ medium 8: resources bounded
def test_envelope_workers_are_capped_at_the_cpu_count(monkeypatch):
    from odquad_gym.scenarios import envelope

    pools = []

    class Pool:  # records the pool size; flies the cells here
        def __init__(self, max_workers):
            pools.append(max_workers)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return False

        def map(self, function, *iterables):
            return map(function, *iterables)

    monkeypatch.setattr(envelope, "ProcessPoolExecutor", Pool)
    monkeypatch.setattr(envelope, "fly_cell", lambda cell, seeds, overrides: {"cell": cell})
    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    cells = envelope.fly_envelope([0.0, 5.0], [0.0], [0], workers=100_000)
    assert pools == [2] and len(cells) == 4


def test_the_gif_writer_streams_frames_to_the_file(tmp_path):
    from PIL import Image

    from odquad_gym.envs.record import _GifWriter

    path = tmp_path / "a.gif"
    writer = _GifWriter(path, fps=25.0)
    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 255, (48, 64, 3), dtype=np.uint8) for _ in range(6)]
    sizes = []
    for frame in frames:
        writer.append(frame)
        sizes.append(path.stat().st_size if path.exists() else 0)
    assert 0 < sizes[0] < sizes[-1]  # on disk as they come (a 43 s episode held ~7 GB before)
    assert not any(isinstance(v, list) for v in vars(writer).values())
    writer.close()
    with Image.open(path) as image:
        assert image.n_frames == 6 and image.info["duration"] == 40 and image.info["loop"] == 0
        image.seek(3)
        assert np.abs(np.asarray(image.convert("RGB"), dtype=int) - frames[3]).mean() < 40


# ------------------------------------------------------------------ minors: crafted run-folder files, one line naming them
def copy_of(run: Path, target: Path) -> Path:
    import shutil

    return Path(shutil.copytree(run, target))


def rewrite_stats(path: Path, **changes) -> None:
    with np.load(path) as data:
        arrays = {key: data[key] for key in data.files}
    arrays.update(changes)
    np.savez(path, **{k: v for k, v in arrays.items() if v is not None})


def rewrite_policy(path: Path, change) -> None:
    state = torch.load(path, weights_only=True)
    change(state)
    torch.save(state, path)


def evaluate_error(run_dir: Path, tmp_path: Path, capsys) -> str:
    from agents.evaluate import main as evaluate_main

    argv = ["--runs", str(run_dir), "--episodes", "1", "--no-plots", "--out", str(tmp_path / "out")]
    assert cli_exit(evaluate_main, argv) == 2
    return one_line_error(capsys)


def nan_weight(state) -> None:
    next(iter(state["policy"].values())).view(-1)[0] = float("nan")


@pytest.mark.parametrize(
    "damage, match",
    [
        ({"obs_count": np.array([1.0, 2.0])}, "obs_count is an array"),  # a traceback before
        ({"num_timesteps": np.array([256, 256])}, "num_timesteps is an array"),
        ({"obs_mean": np.zeros(0), "obs_var": np.zeros(0)}, "obs_mean and obs_var"),
        ("empty", "vecnormalize.npz is not readable statistics"),
        ("nan", "policy.pt: the policy weights are not all finite"),
    ],
)
def test_crafted_statistics_and_weights_are_refused_naming_the_file(evaluated_run, tmp_path, capsys, damage, match):
    run_dir = copy_of(evaluated_run, tmp_path / "run")
    if damage == "empty":
        np.savez(run_dir / rf.STATS_FILE)
    elif damage == "nan":
        rewrite_policy(run_dir / rf.POLICY_FILE, nan_weight)
    else:
        rewrite_stats(run_dir / rf.STATS_FILE, **damage)
    assert re.search(match, evaluate_error(run_dir, tmp_path, capsys))


@pytest.mark.parametrize(
    "change",
    [
        lambda state: state["optimizer"]["param_groups"][0].update(lr="x"),
        lambda state: state["optimizer"]["param_groups"][0].update(params="x"),
        lambda state: state["optimizer"].update(state={0: {"step": "x"}}),
        lambda state: state["optimizer"].update(param_groups={}),
    ],
)
def test_a_crafted_optimizer_state_is_refused_on_resume(evaluated_run, tmp_path, capsys, change):
    run_dir = copy_of(evaluated_run, tmp_path / "run")
    for prefix in ["", *rf.checkpoint_prefixes(run_dir)]:
        rewrite_policy(rf.artifact_paths(run_dir, prefix)["policy"], change)
    assert cli_exit(train_main, ["--resume", str(run_dir), "--total-timesteps", "384", "--no-compare"]) == 2
    assert "policy.pt: the optimizer" in one_line_error(capsys)
    assert manifest(run_dir) == manifest(evaluated_run)


def test_evaluate_reads_the_newest_complete_save_while_a_resume_writes(evaluated_run, tmp_path):
    """A resume killed (or busy) between policy.pt and vecnormalize.npz: evaluate used to fail."""
    from agents.ppo import make_env

    run_dir = copy_of(evaluated_run, tmp_path / "run")
    rewrite_stats(run_dir / rf.STATS_FILE, num_timesteps=np.asarray(384))  # the next save half written
    env = make_env("ODQuad-Hover-v0", "residual")
    try:
        loaded, warnings = rf.load_run(run_dir, env, "ODQuad-Hover-v0")
    finally:
        env.close()
    assert loaded.model is not None
    assert any("skipped the latest files" in w for w in warnings)


def test_a_resume_removes_the_temporary_files_of_saves_cut_short(evaluated_run, tmp_path):
    run_dir = copy_of(evaluated_run, tmp_path / "run")
    left = [run_dir / ".policy.pt.k3j_9xq2.tmp", run_dir / rf.CHECKPOINT_DIR / ".ckpt_128_policy.pt.abcdefgh.tmp"]
    for path in left:
        path.write_bytes(b"half a save")
    keep = run_dir / ".notes.tmp"  # not a name atomic_write makes
    keep.write_text("mine")
    quiet_train(resume=run_dir, overrides={"total_timesteps": 384})
    assert not any(path.exists() for path in left) and keep.exists()
    assert "removed the temporary files" in " ".join(manifest(run_dir)["sessions"][-1]["notes"])


# ------------------------------------------------------------------ minors: training-config values
@pytest.mark.parametrize(
    "changes, match",
    [
        ({"learning_rate": 1.0e300}, r"learning_rate: 1e\+300 is outside the allowed range"),
        ({"learning_rate": {"type": "linear", "initial": 1.0e-3, "final": 1.0e300}}, "learning_rate.final"),
        ({"n_steps": 100_000_000, "batch_size": 64}, "n_steps: the rollout of"),
    ],
)
def test_values_that_cannot_train_are_refused(tmp_path, changes, match):
    from agents.config import load_config

    with pytest.raises(ValueError, match=match):
        load_config(write_config(tmp_path, **changes))


def test_duplicate_yaml_keys_are_refused(tmp_path):
    from agents.config import load_config

    path = write_config(tmp_path)
    path.write_text(path.read_text() + "learning_rate: 0.001\n")  # silently won before
    with pytest.raises(ValueError, match="duplicate key 'learning_rate'"):
        load_config(path)


def test_a_config_named_dot_yaml_makes_no_hidden_run_folder():
    from agents.training import default_run_dir

    for name in ("..yaml", ".hidden.yaml", "a b.yaml"):
        folder = default_run_dir(Path(name))
        assert not folder.name.startswith(".") and " " not in folder.name


def test_sigterm_before_training_exits_with_a_line_and_leaves_no_temporary_files(tmp_path):
    import signal
    import time

    from tests.conftest import start_train_process

    config = write_config(tmp_path, total_timesteps=10_000_000)
    process = start_train_process(["--config", str(config), "--run-dir", str(tmp_path / "run")])
    deadline = time.monotonic() + 120
    while not (tmp_path / "run").exists() and time.monotonic() < deadline and process.poll() is None:
        time.sleep(0.01)
    process.send_signal(signal.SIGTERM)  # while the envs and the model are built
    output, _ = process.communicate(timeout=120)
    assert process.returncode == 128 + signal.SIGTERM, output  # killed silently (-15) before
    assert "SIGTERM" in output and "Traceback" not in output
    assert not [p for p in tmp_path.rglob("*") if p.name.endswith((".tmp", ".creating"))]


# ------------------------------------------------------------------ minors: CLIs refuse before running
def test_bench_refuses_a_bad_ppo_config_before_running(capsys):
    import time

    from agents.bench import main as bench_main

    start = time.perf_counter()
    assert cli_exit(bench_main, ["--ppo-config", "/etc/passwd"]) == 2  # a traceback after the benchmark before
    assert "--ppo-config" in one_line_error(capsys) and time.perf_counter() - start < 20


def test_report_without_any_metrics_is_refused(tmp_path, capsys):
    from odquad_gym.scenarios import report

    argv = ["--free", str(tmp_path / "a"), "--grasp", str(tmp_path / "b"), "--grasp-off", str(tmp_path / "c")]
    assert cli_exit(report.main, argv) == 2  # exit 0 with a table of dashes before
    assert "no metrics.json" in one_line_error(capsys)
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "metrics.json").write_text("[" * 100_000 + "]" * 100_000)
    assert cli_exit(report.main, argv) == 2
    assert "nested too deeply" in one_line_error(capsys)


# ------------------------------------------------------------------ minors: tables and terminals
def test_tables_show_no_nan_and_no_raw_pipes_newlines_or_escapes():
    from agents.comparison import _short
    from agents.sweep_eval import format_sweep_table, markdown_table

    def estimate(value):
        return {"value": value, "ci_low": value, "ci_high": value}

    nan = float("nan")
    row = {"seeds": 1, "episodes": 2, "success": estimate(50.0), "analytic_success": nan, "success_iqm": estimate(nan),
           "pos_rms_mm": estimate(nan), "analytic_pos_rms_mm": nan, "att_rms_deg": estimate(1.0),
           "analytic_att_rms_deg": 1.0, "d_pos_rms_pct": None, "d_att_rms_pct": None, "p_improve_pos": None,
           "p_improve_att": None}
    name = "a|b\n\x1b[31mred"
    table = markdown_table({"st|udy": {"configs": {name: row}}})
    line = table.splitlines()[2]
    assert "nan" not in table and "\x1b" not in table and "\n| " not in line
    assert line.startswith(r"| st\|udy / a\|b??[31mred |") and line.count(" | ") == 9
    text = format_sweep_table({"sweep": "s\x1b", "episodes": 2, "seed": 0, "configs": {name: row}})
    assert "nan" not in text and "\x1b" not in text and len(text.splitlines()) == 4
    assert "\n" not in _short("run\nwith\x1b[2J") and "\x1b" not in _short("x\x1b[2J")


# ------------------------------------------------------------------ minors: env arguments refused where they are given
def test_a_zero_rotor_time_constant_is_refused_at_validation():
    import gymnasium as gym

    import odquad_gym  # noqa: F401  (registers the ids)
    from odquad_gym.mismatch import model_mismatch

    block = {**gym.make("ODQuad-Hover-v0").unwrapped.config["model_mismatch"].ranges, "enabled": True,
             "com_offset_max": 0.0}
    for bad in ([0.0, 0.0], [0.0, 0.02]):  # passed validation and failed at reset before
        with pytest.raises(ValueError, match=r"model_mismatch\.rotor_time_constant: .* outside the allowed range \(0"):
            model_mismatch("model_mismatch", {**block, "rotor_time_constant": bad})
        with pytest.raises(ValueError, match=r"model_mismatch\.rotor_time_constant"):
            gym.make("ODQuad-Hover-v0", model_mismatch={"enabled": True, "rotor_time_constant": bad})
    assert model_mismatch("model_mismatch", {**block, "rotor_time_constant": [1e-3, 0.02]}).enabled


@pytest.fixture(scope="module")
def hover_envs():
    import gymnasium as gym

    import odquad_gym  # noqa: F401

    single, vector = gym.make("ODQuad-Hover-v0", episode_duration=0.1), gym.make_vec("ODQuad-Hover-v0", num_envs=3)
    yield single, vector
    single.close()
    vector.close()


@pytest.mark.parametrize("mask", [np.array([1, 0, 1]), np.array(["a", "", "b"]), np.array([np.nan, 0.0, 1.0]),
                                  [True, False, True], np.ones(2, dtype=bool), np.ones((3, 1), dtype=bool)],
                         ids=["ints", "strings", "nan", "list", "short", "2d"])
def test_the_vector_reset_mask_is_a_bool_array_of_one_entry_per_env(hover_envs, mask):
    _, vector = hover_envs
    with pytest.raises(ValueError, match="reset_mask"):  # ints, strings and NaN were cast to bool before
        vector.reset(options={"reset_mask": mask})
    vector.reset(seed=0)
    vector.reset(options={"reset_mask": np.array([False, True, False])})


@pytest.mark.parametrize("seed", [1.5, True, "abcd", -1, np.float64(2.0)])
def test_a_seed_that_is_not_an_integer_is_refused(hover_envs, seed):
    single, vector = hover_envs
    with pytest.raises(ValueError, match="seed"):  # gymnasium.error.Error, or True taken as 1, before
        single.reset(seed=seed)
    with pytest.raises(ValueError, match="seed"):
        vector.reset(seed=seed)
    with pytest.raises(ValueError, match=r"seed\[1\]"):
        vector.reset(seed=[0, seed, 2])


def test_none_and_integer_seeds_still_reset(hover_envs):
    single, vector = hover_envs
    first, _ = single.reset(seed=np.int64(7))  # a numpy integer was refused by gymnasium's seeding before
    assert np.array_equal(first, single.reset(seed=7)[0])
    single.reset(seed=None)
    batch, _ = vector.reset(seed=np.int64(7))
    assert np.array_equal(batch, vector.reset(seed=[7, 8, 9])[0])
    assert np.array_equal(batch, vector.reset(seed=np.arange(7, 10))[0])
    vector.reset(seed=[None, 1, None])
    vector.reset()


def test_full_actions_on_a_residual_id_whose_limit_ends_the_episode_early_are_refused():
    import gymnasium as gym

    import odquad_gym  # noqa: F401

    full_id = r"make ODQuad-Hover-Full-v0"
    with pytest.raises(ValueError, match=rf"action_mode: 'full' on ODQuad-Hover-v0 .* after 1 s of its 10 s.*{full_id}"):
        gym.make("ODQuad-Hover-v0", action_mode="full")  # truncated silently at 1 s before
    with pytest.raises(ValueError, match=full_id):
        gym.make_vec("ODQuad-Hover-v0", num_envs=2, action_mode="full")  # a warning before
    # within the id's limit the override is no truncation, and the Full id with residual
    # actions keeps its 10 s (its 5000 steps are more than the residual episode's 500)
    assert gym.make("ODQuad-Hover-v0", action_mode="full", episode_duration=1.0).unwrapped.max_episode_steps == 500
    env = gym.make("ODQuad-Hover-Full-v0", action_mode="residual")
    assert env.unwrapped.max_episode_steps == 500 <= env.spec.max_episode_steps
    with pytest.raises(ValueError, match=r"make ODQuad-Hover-v0 with max_episode_steps=10000"):
        gym.make("ODQuad-Hover-Full-v0", action_mode="residual", episode_duration=200.0)


@pytest.mark.parametrize("env_id, task, use", [("ODQuad-Hover-v0", "grasp_transport", "ODQuad-GraspTransport-v0"),
                                               ("ODQuad-Track-Full-v0", "hover", "ODQuad-Hover-Full-v0")])
def test_a_task_override_other_than_the_ids_is_refused(env_id, task, use):
    import gymnasium as gym

    import odquad_gym  # noqa: F401

    with pytest.raises(ValueError, match=rf"task: {env_id} is the .* task.* make {use}"):
        gym.make(env_id, task=task)  # ran under the other id's time limit before
    with pytest.raises(ValueError, match=rf"task: .* make {use}"):
        gym.make_vec(env_id, num_envs=2, task=task)
    gym.make(env_id, task=gym.spec(env_id).kwargs["task"]).close()  # the id's own task, as given by the registry


# ------------------------------------------------------------------ minors: a run evaluated on the env it names
def evaluate_cli(argv, tmp_path, capsys) -> tuple[int, str]:
    from agents.evaluate import main as evaluate_main

    code = cli_exit(evaluate_main, [*argv, "--episodes", "1", "--no-plots", "--out", str(tmp_path / "out")])
    return code, (one_line_error(capsys) if code else "")


def rewrite_manifest(run_dir: Path, **changes) -> None:
    (run_dir / rf.MANIFEST_FILE).write_text(json.dumps({**manifest(run_dir), **changes}))


def test_a_run_is_evaluated_only_on_its_own_task(evaluated_run, tmp_path, capsys):
    code, line = evaluate_cli(["--runs", str(evaluated_run), "--env", "ODQuad-Track-v0"], tmp_path, capsys)
    assert code == 2 and "task hover (trained on ODQuad-Hover-v0) != track (ODQuad-Track-v0)" in line  # ran before
    other = copy_of(evaluated_run, tmp_path / "other")
    rewrite_manifest(other, env_id="CartPole-v0")  # a traceback from gym.make before
    code, line = evaluate_cli(["--runs", str(other)], tmp_path, capsys)
    assert code == 2 and "run.json env_id: 'CartPole-v0' is not an ODQuad environment" in line
    assert not (tmp_path / "out").exists()


def test_an_env_overrides_task_is_refused(evaluated_run, tmp_path, capsys):
    from agents.config import load_config

    with pytest.raises(ValueError, match=r"env_overrides\.task: 'track' is not an env config key; the run's env_id"):
        load_config(write_config(tmp_path, env_overrides={"task": "track"}))  # trained on Track under Hover's limit
    with pytest.raises(ValueError, match=r"env_overrides\.action_mode"):
        load_config(write_config(tmp_path, env_overrides={"action_mode": "full"}))  # won over action_mode
    run_dir = copy_of(evaluated_run, tmp_path / "run")
    rewrite_manifest(run_dir, env_overrides={**manifest(run_dir)["env_overrides"], "task": "track"})
    code, line = evaluate_cli(["--runs", str(run_dir)], tmp_path, capsys)
    assert code == 2 and "env_overrides.task" in line
    code, line = evaluate_cli(["--runs", str(evaluated_run), "--override", "task=track"], tmp_path, capsys)
    assert code == 2 and "env_overrides.task" in line


def test_a_config_yaml_naming_another_env_than_run_json_is_refused(evaluated_run, tmp_path, capsys):
    run_dir = copy_of(evaluated_run, tmp_path / "run")
    config = run_dir / rf.CONFIG_FILE
    config.write_text(config.read_text().replace("env_id: ODQuad-Hover-v0", "env_id: ODQuad-Track-v0"))
    code, line = evaluate_cli(["--runs", str(run_dir)], tmp_path, capsys)  # evaluated without a word before
    assert code == 2
    assert "config.yaml (ODQuad-Track-v0, residual) and run.json (ODQuad-Hover-v0, residual) disagree" in line


@pytest.mark.parametrize("bad", ["file/below", "readonly/sub"])
def test_evaluate_checks_its_output_folder_before_running(evaluated_run, tmp_path, capsys, monkeypatch, bad):
    import time

    from agents import comparison, evaluate

    (tmp_path / "file").write_text("x")
    (tmp_path / "readonly").mkdir()
    if bad.startswith("readonly"):
        (tmp_path / "readonly").chmod(0o500)
        if os.access(tmp_path / "readonly", os.W_OK):  # root writes anywhere: a read-only place instead
            bad = "/proc/odquad-out"
    monkeypatch.setenv("ODQUAD_OUTPUT_DIR", str(tmp_path / bad))
    ran = []
    monkeypatch.setattr(comparison, "evaluate_agent", lambda *args, **kwargs: ran.append(1) or [])
    start = time.perf_counter()
    code = cli_exit(evaluate.main, ["--runs", str(evaluated_run), "--episodes", "1", "--no-plots"])
    assert code == 2 and not ran and time.perf_counter() - start < 30  # every episode ran, then it failed, before
    assert "cannot be written" in one_line_error(capsys)
    assert not (tmp_path / "readonly" / "sub").exists()
    (tmp_path / "readonly").chmod(0o700)
