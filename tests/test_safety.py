"""Issue 15: run folders safe to share and impossible to corrupt; no input that crashes or hangs.

One test (or a parametrized family) per numbered defect of the issue:

1. loading a run folder never unpickles anything (crafted pickles are not executed)
2. the YAML alias bomb is refused at once, with bounded memory; messages quote values short
3. a run folder is locked: a second train.py on it refuses
4. a run killed at any moment resumes (kill -9 before and after the first checkpoint)
5. a failed --resume leaves run.json as it was
6. any exception of a trajectory callable ends the episode
7. bad files and arguments give one line and exit status 2, never a traceback
8. values accepted but wrong before (inf learning rate, cuda without GPU, overflowing
   noise, cut-off above Nyquist, --skip past the episode, strings/bools in lists,
   complex actions) are refused
9. symbolic links inside a run folder are refused
"""

from __future__ import annotations

import argparse
import base64
import io
import json
import os
import pickle
import shutil
import signal
import subprocess
import sys
import time
import tracemalloc
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
import yaml

import odquad_gym  # noqa: F401 - registers the envs
from agents import RunFolderError
from agents import comparison as ev
from agents import evaluate as evaluate_cli
from agents import run_folder as rf
from agents.config import CONFIG_DIR, load_config, validate_config
from agents.training import TrainingError, train
from agents.training import main as train_main
from odquad_gym import outputs
from odquad_gym.cli import key_value
from odquad_gym.config import MAX_YAML_BYTES, QUOTE_CHARS, load_yaml, parse_yaml, quote
from odquad_gym.params import ODQuadParams
from tests.conftest import start_train_process, write_training_config

# the agents stack end to end (training runs, run folders, sweeps): CI runs it, the edit loop skips it
pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parent.parent
HOVER = "ODQuad-Hover-v0"
SHORT = {"episode_duration": 0.5}
NO_EVAL = {"freq": 0, "episodes": 1, "deterministic": True, "seed": 0}
TINY = {
    "n_envs": 2,
    "vec_env": "dummy",
    "n_steps": 64,  # rollout 128 steps
    "batch_size": 64,
    "n_epochs": 1,
    "checkpoint_freq": 0,
    "checkpoint_minutes": 0.0,
    "eval": NO_EVAL,
    "comparison": {"episodes": 0, "seed": 1000},
}
torch.set_num_threads(1)


def write_config(folder: Path, name: str = "ppo_safety", **changes) -> Path:
    return write_training_config(folder, name, TINY, **changes)


def quiet_train(*args, **kwargs):
    kwargs.setdefault("progress_bar", False)
    kwargs.setdefault("command", "pytest")
    kwargs.setdefault("compare", False)
    return train(*args, **kwargs)


def manifest(run_dir: Path) -> dict:
    return json.loads((run_dir / rf.MANIFEST_FILE).read_text())


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """A finished 256-step run with a checkpoint (first rollout end): the folder the tests below copy."""
    folder = tmp_path_factory.mktemp("tiny")
    config = write_config(folder, total_timesteps=256, checkpoint_minutes=5.0)
    return quiet_train(config, run_dir=folder / "run").run_dir


def copy_run(tiny_run: Path, target: Path) -> Path:
    shutil.copytree(tiny_run, target)
    return target


def one_line_error(capsys) -> str:
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err + captured.out
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    return lines[0]


def cli_exit(main, argv) -> int:
    """A CLI main's exit status, whether it returns it or argparse raises SystemExit."""
    try:
        return main(argv)
    except SystemExit as stop:
        return stop.code


# ------------------------------------------------------------------ 1. no unpickling
class _Marker:
    """Unpickling this creates ``path``: proof that a pickle was executed."""

    def __init__(self, path: Path) -> None:
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


def plant_crafted_pickles(folder: Path, marker: Path) -> None:
    """vecnormalize.pkl + best_vecnormalize.pkl as crafted pickles; model.zip with a crafted object in its data."""
    payload = pickle.dumps(_Marker(marker))
    for name in (rf.VECNORMALIZE_FILE, rf.BEST_VECNORMALIZE_FILE):
        (folder / name).write_bytes(payload)
    for name in (rf.MODEL_FILE, rf.BEST_MODEL_FILE):
        path = folder / name
        if not path.is_file():
            continue
        with zipfile.ZipFile(path) as archive:
            members = {info.filename: archive.read(info.filename) for info in archive.infolist()}
        data = json.loads(members["data"])
        # SB3 unpickles every ":serialized:" entry of "data", custom_objects or not
        data["evil"] = {":type:": "<class 'x'>", ":serialized:": base64.b64encode(payload).decode()}
        data["learning_rate"] = data["evil"]
        members["data"] = json.dumps(data).encode()
        with zipfile.ZipFile(path, "w") as archive:
            for member, content in members.items():
                archive.writestr(member, content)


def test_crafted_pickles_are_never_executed_by_evaluate_or_resume(tiny_run, tmp_path, capsys):
    folder = copy_run(tiny_run, tmp_path / "shared")
    marker = tmp_path / "pwned"
    plant_crafted_pickles(folder, marker)
    comparison = ev.compare([folder], episodes=1, overrides=SHORT, stream=io.StringIO())
    assert comparison["agents"]["shared"]["summary"]["episodes"] == 1
    assert evaluate_cli.main(["--runs", str(folder), "--episodes", "1", "--override", "episode_duration=0.5",
                    "--out", str(tmp_path / "out"), "--no-plots"]) == 0
    resumed = quiet_train(resume=folder, overrides={"total_timesteps": 384})
    assert resumed.num_timesteps >= 384
    assert not marker.exists()
    # the SB3 pair is still written for SB3 users
    assert (folder / rf.MODEL_FILE).is_file() and (folder / rf.VECNORMALIZE_FILE).is_file()

    # a folder of an older version (no policy.pt): refused, unless the user trusts it
    legacy = copy_run(tiny_run, tmp_path / "legacy")
    plant_crafted_pickles(legacy, marker)
    for path in legacy.rglob(f"*{rf.POLICY_FILE}"):
        path.unlink()
    with pytest.raises(RunFolderError, match="--trust-pickle"):
        ev.compare([legacy], episodes=1, overrides=SHORT, stream=io.StringIO())
    with pytest.raises(RunFolderError, match="--trust-pickle"):
        quiet_train(resume=legacy, overrides={"total_timesteps": 384})
    assert not marker.exists()
    with pytest.raises(RunFolderError):  # what --trust-pickle means: the pickle runs
        ev.compare([legacy], episodes=1, overrides=SHORT, stream=io.StringIO(), trust_pickle=True)
    assert marker.exists()


def test_trust_pickle_still_reads_folders_of_older_versions(tiny_run, tmp_path):
    legacy = copy_run(tiny_run, tmp_path / "legacy")
    for path in legacy.rglob(f"*{rf.POLICY_FILE}"):
        path.unlink()
    comparison = ev.compare([legacy], episodes=1, overrides=SHORT, stream=io.StringIO(), trust_pickle=True)
    assert comparison["agents"]["legacy"]["summary"]["episodes"] == 1
    resumed = quiet_train(resume=legacy, overrides={"total_timesteps": 384}, trust_pickle=True)
    assert resumed.num_timesteps >= 384 and (legacy / rf.POLICY_FILE).is_file()  # and now it has the safe files


def test_checkpoints_by_wall_clock_time(tmp_path):
    config = write_config(tmp_path, total_timesteps=1280, checkpoint_freq=0, checkpoint_minutes=0.005)
    quiet_train(config, run_dir=tmp_path / "run")
    saved = rf.checkpoint_prefixes(tmp_path / "run")
    assert len(saved) > 1, saved  # the first rollout's, then by time
    assert all(rf.read_state(tmp_path / "run", prefix).num_timesteps > 0 for prefix in saved)


def test_policy_file_is_read_with_weights_only(tiny_run, tmp_path):
    folder = copy_run(tiny_run, tmp_path / "run")
    marker = tmp_path / "pwned"
    buffer = io.BytesIO()
    torch.save({"format": 1, "evil": _Marker(marker)}, buffer)
    (folder / rf.POLICY_FILE).write_bytes(buffer.getvalue())
    with pytest.raises(RunFolderError, match="policy.pt is not a readable weights file"):
        ev.compare([folder], episodes=1, overrides=SHORT, stream=io.StringIO())
    with pytest.raises(RunFolderError, match="policy.pt is not a readable weights file"):
        quiet_train(resume=folder, overrides={"total_timesteps": 384})
    assert not marker.exists()


def test_resume_restores_optimizer_and_counters(tiny_run, tmp_path):
    folder = copy_run(tiny_run, tmp_path / "run")
    saved = rf.read_state(folder)
    assert saved.num_timesteps == 256 and saved.n_updates > 0
    assert saved.optimizer["state"], "Adam moments are saved"
    from agents.ppo import make_training_env, restore_model

    config = load_config(folder / rf.CONFIG_FILE)
    venv = make_training_env(config, seed=0, stats=saved.stats)
    try:
        model = restore_model(config, venv, saved, seed=0)
        assert model.num_timesteps == 256 and model.n_updates == saved.n_updates
        restored = model.policy.optimizer.state_dict()
        for key, moments in saved.optimizer["state"].items():
            for name, value in moments.items():
                assert torch.equal(torch.as_tensor(restored["state"][key][name]), torch.as_tensor(value)), name
        for name, value in saved.policy.items():
            assert torch.equal(model.policy.state_dict()[name], value), name
        np.testing.assert_array_equal(venv.obs_rms.mean, saved.stats["obs_mean"])
        assert venv.obs_rms.count == float(saved.stats["obs_count"])
    finally:
        venv.close()
    resumed = quiet_train(resume=folder, overrides={"total_timesteps": 384})
    assert resumed.num_timesteps == 384
    assert rf.read_state(folder).n_updates > saved.n_updates
    assert [p.name for p in (folder / rf.TENSORBOARD_DIR).iterdir()] == ["PPO_1"]  # one curve, continued


# ------------------------------------------------------------------ 2. YAML bomb, short messages
BOMB = "\n".join(
    ["a: &a [lol, lol, lol, lol, lol, lol, lol, lol, lol]"]
    + [f"{chr(98 + i)}: &{chr(98 + i)} [{', '.join(['*' + chr(97 + i)] * 9)}]" for i in range(8)]
)


def refused_fast(call, match: str, kind: type[Exception] = ValueError) -> None:
    tracemalloc.start()
    start = time.perf_counter()
    try:
        with pytest.raises(kind, match=match):
            call()
    finally:
        elapsed = time.perf_counter() - start
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
    assert elapsed < 1.0, elapsed
    assert peak < 16 * 2**20, peak  # bounded: MiB, not the GB the expansion takes


def test_alias_bomb_is_refused_fast_everywhere(tmp_path):
    assert len(BOMB) < 1024  # 9^9 = 387 million strings once expanded
    path = tmp_path / "bomb.yaml"
    path.write_text(BOMB)
    refused_fast(lambda: load_yaml(path), "anchors and aliases")
    refused_fast(lambda: load_config(path), "anchors and aliases")
    refused_fast(lambda: ODQuadParams.from_yaml(path), "anchors and aliases")
    refused_fast(lambda: parse_yaml(BOMB, "--override x"), "anchors and aliases")
    flow = "{" + BOMB.replace("\n", ", ") + "}"
    refused_fast(lambda: key_value("--override")(f"episode_duration={flow}"), "anchors and aliases", argparse.ArgumentTypeError)


def test_yaml_size_and_depth_are_bounded(tmp_path):
    big = tmp_path / "big.yaml"
    big.write_text("a: [" + "1, " * (MAX_YAML_BYTES // 3) + "1]")
    with pytest.raises(ValueError, match="larger than"):
        load_yaml(big)
    with pytest.raises(ValueError, match="nested deeper"):
        parse_yaml("[" * 10_000 + "]" * 10_000, "x")


def test_error_messages_quote_values_short():
    huge = ["lol"] * 100_000
    raw = yaml.safe_load((CONFIG_DIR / "ppo_residual_hover.yaml").read_text())
    for call in (
        lambda: validate_config({**raw, "env_id": huge}),
        lambda: validate_config({**raw, "learning_rate": huge}),
        lambda: gym.make(HOVER, joint_friction_range=huge),
        lambda: gym.make(HOVER, residual_scale="x" * 100_000),
    ):
        with pytest.raises(ValueError) as error:
            call()
        assert len(str(error.value)) < 1000, len(str(error.value))
    assert len(quote("y" * 10**6)) == QUOTE_CHARS


def test_misspelled_keys_get_a_suggestion():
    with pytest.raises(ValueError, match="did you mean 'learning_rate'"):
        validate_config({"learning_rat": 3.0e-4})
    with pytest.raises(ValueError, match="did you mean 'residual_scale'"):
        gym.make(HOVER, residual_scal=0.1)


# ------------------------------------------------------------------ 3. lock
def test_a_locked_run_folder_refuses_a_second_run(tiny_run, tmp_path, capsys):
    folder = copy_run(tiny_run, tmp_path / "run")
    before = (folder / rf.MANIFEST_FILE).read_bytes()
    lock = rf.lock_folder(folder)  # what a running train.py holds
    try:
        assert rf.is_locked(folder)
        with pytest.raises(rf.RunFolderBusyError, match=f"in use by another train.py \\(pid {os.getpid()}\\)"):
            quiet_train(resume=folder, overrides={"total_timesteps": 384})
        assert train_main(["--resume", str(folder), "--no-progress-bar", "--no-compare"]) == 2
        assert "in use by another train.py" in one_line_error(capsys)
        with pytest.raises(TrainingError, match="already holds a run"):
            quiet_train(write_config(tmp_path), run_dir=folder)
    finally:
        lock.release()
    assert not rf.is_locked(folder)
    assert (folder / rf.MANIFEST_FILE).read_bytes() == before


def test_two_concurrent_processes_on_one_folder(tmp_path):
    config = write_config(tmp_path, total_timesteps=10_000_000, checkpoint_minutes=5.0)
    run_dir = tmp_path / "run"
    first = start_train(["--config", str(config), "--run-dir", str(run_dir)])
    try:
        wait_until(lambda: (run_dir / rf.MANIFEST_FILE).is_file() and manifest(run_dir)["sessions"], first)
        assert rf.is_locked(run_dir)
        second = subprocess.run(
            [sys.executable, str(ROOT / "train.py"), "--resume", str(run_dir), "--no-progress-bar"],
            cwd=ROOT, capture_output=True, text=True, timeout=120, check=False,
        )
        assert second.returncode == 2, second.stderr
        assert "in use by another train.py" in second.stderr and "Traceback" not in second.stderr
        third = subprocess.run(
            [sys.executable, str(ROOT / "train.py"), "--config", str(config), "--run-dir", str(run_dir),
             "--no-progress-bar"],
            cwd=ROOT, capture_output=True, text=True, timeout=120, check=False,
        )
        assert third.returncode == 2 and "already holds a run" in third.stderr
    finally:
        first.kill()
        first.communicate(timeout=60)
    assert len(manifest(run_dir)["sessions"]) == 1


# ------------------------------------------------------------------ 4. kill -9 at any moment
def start_train(args: list[str]) -> subprocess.Popen:
    return start_train_process(args)


def wait_until(condition, process: subprocess.Popen, timeout: float = 120.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        with_error = None
        try:
            if condition():
                return
        except (OSError, ValueError) as error:  # a file being replaced
            with_error = error
        if process.poll() is not None:
            pytest.fail(f"train.py ended early ({process.returncode}): {process.stdout.read()} {with_error}")
        time.sleep(0.02)
    process.kill()
    pytest.fail("condition not reached within the timeout")


def kill_and_resume(tmp_path: Path, name: str, when) -> tuple[int, int]:
    """Start a run, wait for ``when(run_dir)``, kill -9 it, resume; (steps recorded at the kill, resumed from)."""
    config = write_config(tmp_path, name=name, total_timesteps=10_000_000, checkpoint_minutes=5.0)
    run_dir = tmp_path / name
    process = start_train(["--config", str(config), "--run-dir", str(run_dir)])
    try:
        wait_until(lambda: when(run_dir), process)
    finally:
        os.killpg(process.pid, signal.SIGKILL)
        process.communicate(timeout=60)
    assert process.returncode == -signal.SIGKILL
    recorded = manifest(run_dir)["num_timesteps"] if (run_dir / rf.MANIFEST_FILE).is_file() else 0
    if not run_dir.exists():  # killed before the folder appeared: nothing to resume, a fresh start works
        return recorded, quiet_train(config, run_dir=run_dir, overrides={"total_timesteps": 128}).num_timesteps
    assert not rf.is_locked(run_dir)  # the kernel released the lock with the process
    result = quiet_train(resume=run_dir, overrides={"total_timesteps": recorded + 256})
    assert result.status == "finished" and result.num_timesteps >= recorded + 256
    info = manifest(run_dir)
    started = info["sessions"][-1]["start_timesteps"]
    assert started >= recorded  # at most what followed the last recorded save is lost
    if len(info["sessions"]) > 1:
        assert info["sessions"][-2]["status"] == "killed"
    return recorded, started


def test_kill_9_before_the_first_checkpoint_resumes(tmp_path):
    recorded, started = kill_and_resume(tmp_path, "early", lambda d: (d / rf.MANIFEST_FILE).is_file())
    assert recorded == 0 and started == 0


def test_kill_9_after_a_checkpoint_resumes_from_it(tmp_path):
    def saved(run_dir: Path) -> bool:
        return (run_dir / rf.MANIFEST_FILE).is_file() and manifest(run_dir)["num_timesteps"] > 0

    recorded, started = kill_and_resume(tmp_path, "late", saved)
    assert recorded > 0 and started >= recorded


@pytest.mark.slow
def test_kill_9_at_any_moment_resumes(tmp_path):
    """One run killed again and again at random moments (setup, rollouts, saves of every rollout, resumes).

    After every kill the folder is unlocked and its recorded step counter never went
    back; the last resume finishes the run.
    """
    config = write_config(tmp_path, total_timesteps=10_000_000, checkpoint_freq=128, checkpoint_minutes=5.0)
    run_dir = tmp_path / "run"
    rng = np.random.default_rng(15)
    recorded = []
    for _ in range(10):
        args = ["--resume", str(run_dir)] if (run_dir / rf.MANIFEST_FILE).is_file() else [
            "--config", str(config), "--run-dir", str(run_dir)]
        process = start_train(args)
        time.sleep(float(rng.uniform(0.0, 12.0)))  # start-up takes a few s: kills in setup and in training
        os.killpg(process.pid, signal.SIGKILL)
        output, _ = process.communicate(timeout=60)
        assert process.returncode == -signal.SIGKILL, output
        if run_dir.exists():
            assert not rf.is_locked(run_dir)
            recorded.append(manifest(run_dir)["num_timesteps"])
    assert recorded == sorted(recorded), recorded
    result = quiet_train(resume=run_dir, overrides={"total_timesteps": recorded[-1] + 256})
    assert result.status == "finished"
    assert manifest(run_dir)["sessions"][-1]["start_timesteps"] >= recorded[-1]


def test_a_save_cut_short_resumes_from_the_checkpoint(tiny_run, tmp_path):
    folder = copy_run(tiny_run, tmp_path / "run")
    # what a kill between policy.pt and vecnormalize.npz leaves: the two files of two saves
    stats = dict(np.load(folder / rf.STATS_FILE))
    stats["num_timesteps"] = np.asarray(999_999)
    buffer = io.BytesIO()
    np.savez(buffer, **stats)
    (folder / rf.STATS_FILE).write_bytes(buffer.getvalue())
    resumed = quiet_train(resume=folder, overrides={"total_timesteps": 384})
    session = manifest(folder)["sessions"][-1]
    assert session["start_timesteps"] == 128  # checkpoints/ckpt_128_*, the first rollout's end
    assert any("different saves" in note for note in session["notes"])
    assert resumed.num_timesteps >= 384


def test_ctrl_c_during_setup_leaves_a_resumable_folder(tmp_path, monkeypatch):
    import agents.ppo

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    config = write_config(tmp_path, total_timesteps=128)
    monkeypatch.setattr(agents.ppo, "build_model", interrupted)
    with pytest.raises(KeyboardInterrupt):
        quiet_train(config, run_dir=tmp_path / "run")
    monkeypatch.undo()
    assert manifest(tmp_path / "run")["status"] == "created"
    assert quiet_train(resume=tmp_path / "run").num_timesteps >= 128


# ------------------------------------------------------------------ 5. a failed resume writes nothing
@pytest.mark.parametrize("damage", ["truncated_policy", "bad_config"])
def test_failed_resume_leaves_the_folder_as_it_was(tiny_run, tmp_path, damage):
    folder = copy_run(tiny_run, tmp_path / "run")
    if damage == "truncated_policy":
        data = (folder / rf.POLICY_FILE).read_bytes()
        (folder / rf.POLICY_FILE).write_bytes(data[: len(data) // 2])
    else:
        text = (folder / rf.CONFIG_FILE).read_text()
        (folder / rf.CONFIG_FILE).write_text(text.replace("gamma: 0.99", "gamma: 1.5"))
    # every file but the lock (whose holder's pid is the one thing a resume writes first)
    before = {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file() and p.name != rf.LOCK_FILE}
    with pytest.raises(ValueError):
        quiet_train(resume=folder, overrides={"total_timesteps": 4096})
    after = {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file() and p.name != rf.LOCK_FILE}
    assert after == before


# ------------------------------------------------------------------ 6. trajectory errors
@pytest.mark.parametrize("error", [RuntimeError("bug"), KeyError("k"), ZeroDivisionError()])
def test_any_trajectory_exception_ends_the_episode(error):
    from odquad_gym.trajectories import Hover

    hover = Hover([0.0, 0.0, 1.0])
    broken = {"on": False}

    def trajectory(t):
        if broken["on"]:
            raise error
        return hover(t)

    env = gym.make(HOVER, trajectory=trajectory, **SHORT)
    env.reset(seed=0)
    env.step(np.zeros(6))
    broken["on"] = True
    with pytest.raises(type(error)):
        env.step(np.zeros(6))
    with pytest.raises(RuntimeError, match="bad trajectory output.*call reset"):
        env.unwrapped.step(np.zeros(6))
    broken["on"] = False
    env.reset(seed=0)
    observation, _, terminated, _, _ = env.step(np.zeros(6))
    assert np.all(np.isfinite(observation)) and not terminated


# ------------------------------------------------------------------ 7. one line, exit 2
def test_bad_run_folders_and_configs_give_one_line(tiny_run, tmp_path, capsys):
    folder = copy_run(tiny_run, tmp_path / "run")
    (folder / rf.STATS_FILE).write_bytes(b"damaged")
    assert train_main(["--resume", str(folder), "--no-progress-bar"]) == 2
    assert "vecnormalize.npz is not readable" in one_line_error(capsys)

    sessions = copy_run(tiny_run, tmp_path / "sessions")
    info = manifest(sessions)
    info["sessions"] = "x"
    outputs.write_json(sessions / rf.MANIFEST_FILE, info)
    assert train_main(["--resume", str(sessions), "--no-progress-bar"]) == 2
    assert "sessions: expected array" in one_line_error(capsys)
    assert evaluate_cli.main(["--runs", str(sessions), "--episodes", "1", "--out", str(tmp_path / "o")]) == 2
    assert "sessions" in one_line_error(capsys)

    a_file = tmp_path / "file"
    a_file.write_text("x")
    assert cli_exit(train_main, ["--run-dir", str(a_file), "--no-progress-bar"]) == 2
    assert "is a file" in one_line_error(capsys)
    assert cli_exit(evaluate_cli.main, ["--episodes", "1", "--out", str(a_file)]) == 2
    assert "is a file" in one_line_error(capsys)

    cartpole = write_config(tmp_path, name="cartpole", env_id="CartPole-v1")
    assert train_main(["--config", str(cartpole), "--run-dir", str(tmp_path / "c"), "--no-progress-bar"]) == 2
    assert "not an ODQuad environment" in one_line_error(capsys)
    assert not (tmp_path / "c").exists()

    assert train_main(["--config", "configs/ppo_residual_hovr.yaml", "--no-progress-bar"]) == 2
    line = one_line_error(capsys)
    assert "looked at" in line and "ppo_residual_hover.yaml" in line


@pytest.mark.parametrize(
    ("module", "argv", "match"),
    [
        ("odquad_gym.soak", ["--steps", "0"], "--steps: 0 is outside"),
        ("odquad_gym.soak", ["--steps", "10", "--chunk", "0"], "--chunk: 0 is outside"),
        ("odquad_gym.soak", ["--steps", "10", "--ids", "ODQuad-Nope-v0"], "invalid choice"),
        ("odquad_gym.soak", ["--steps", "10", "--episode-duration", "nan"], "--episode-duration: nan"),
        ("odquad_gym.soak", ["--steps", "10", "--max-rss-growth-mib", "-1"], "--max-rss-growth-mib"),
        ("agents.bench", ["--ppo-config", "/nonexistent.yaml"], "does not exist"),  # the PPO row lives there
        ("odquad_gym.bench", ["--json", "/"], "is a folder"),
        ("agents.bench", ["--skip", "nope"], "invalid choice"),
        ("agents.evaluate", ["--episodes", "0"], "--episodes: 0 is outside"),
        ("agents.evaluate", ["--skip", "nan"], "--skip: nan"),
        ("agents.evaluate", ["--seed", "-1"], "--seed: -1 is outside"),
        ("agents.evaluate", ["--override", "residual_scale"], "expected KEY=VALUE"),
        ("agents.evaluate", ["--override", "x=[1, *a]"], "anchors and aliases"),
        ("agents.curves", ["--runs", "/nonexistent", "--out", "x.png"], "does not exist"),
        ("agents.curves", ["--runs", ".", "--out", "/"], "is a folder"),
        ("agents.training", ["--n-envs", "0"], "--n-envs: 0 is outside"),
        ("agents.training", ["--total-timesteps", "x"], "'x' is not an integer"),
        ("agents.training", ["--resume", "/nonexistent"], "does not exist"),
        ("odquad_gym.envs.record", ["--seconds", "-1"], "--seconds: -1.0 is outside"),
        ("odquad_gym.envs.record", ["--env", "CartPole-v1"], "is not an ODQuad id"),
        ("odquad_gym.envs.record", ["--out", "x.avi"], "expected a file ending in one of"),
        ("odquad_gym.scenarios.envelope", ["--out", "x", "--tilts", "a"], "comma-separated degrees"),
        ("odquad_gym.scenarios.faults", ["--out", "x", "--controller", "novalue"], "expected KEY=VALUE"),
        ("odquad_gym.analysis.saturation", ["--seeds", "5:1"], "at least one non-negative seed"),
        ("odquad_gym.analysis.linearize", ["--settle", "0"], "outside [0.1, 60]"),
    ],
)
def test_every_cli_refuses_bad_arguments_in_one_line(module, argv, match, capsys):
    import importlib

    main = importlib.import_module(module).main
    assert cli_exit(main, argv) == 2
    line = one_line_error(capsys)
    assert match in line, line


def test_soak_cli_in_a_subprocess_is_one_line():
    result = subprocess.run(
        [sys.executable, "-m", "odquad_gym.soak", "--steps", "0"],
        cwd=ROOT, capture_output=True, text=True, timeout=120, check=False,
    )
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1, result.stderr


# ------------------------------------------------------------------ 8. accepted but wrong
def test_non_finite_learning_rate_is_refused():
    raw = yaml.safe_load((CONFIG_DIR / "ppo_residual_hover.yaml").read_text())
    for value in (float("inf"), float("nan"), {"type": "linear", "initial": float("inf"), "final": 0.0}):
        with pytest.raises(ValueError, match="learning_rate"):
            validate_config({**raw, "learning_rate": value})


@pytest.mark.skipif(torch.cuda.is_available(), reason="needs a machine without a CUDA GPU")
def test_cuda_without_a_gpu_is_refused(tmp_path, capsys):
    config = write_config(tmp_path, device="cuda")
    assert train_main(["--config", str(config), "--run-dir", str(tmp_path / "run"), "--no-progress-bar"]) == 2
    assert "no CUDA GPU" in one_line_error(capsys)
    assert not (tmp_path / "run").exists()


def test_a_run_trained_on_a_gpu_evaluates_on_a_cpu(tiny_run, tmp_path):
    folder = copy_run(tiny_run, tmp_path / "gpu_run")
    text = (folder / rf.CONFIG_FILE).read_text()
    (folder / rf.CONFIG_FILE).write_text(text.replace("device: cpu", "device: cuda"))
    assert "device: cuda" in (folder / rf.CONFIG_FILE).read_text()
    comparison = ev.compare([folder], episodes=1, overrides=SHORT, stream=io.StringIO())
    assert comparison["agents"]["gpu_run"]["summary"]["episodes"] == 1


@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        ({"sensor_noise": {"outlier_magnitude": 1.7e308}}, "outlier_magnitude"),
        ({"sensor_noise": {"position_std": 1e300}}, "position_std"),
        ({"sensor_noise": {"joint_rate_cutoff_hz": 600.0}}, "Nyquist"),
        ({"sensor_noise": {"joint_rate_cutoff_hz": 500.0}}, "Nyquist"),
        ({"joint_friction_range": ["0.01", "0.02"]}, "joint_friction_range: expected numbers"),
        ({"joint_friction_range": [True, True]}, "joint_friction_range: expected numbers"),
        ({"fault_rotor_loss_range": [0.1 + 0j, 0.2]}, "fault_rotor_loss_range: expected numbers"),
    ],
)
def test_values_that_were_coerced_or_overflowed_are_refused(overrides, match):
    with pytest.raises(ValueError, match=match):
        gym.make(HOVER, **overrides)


@pytest.mark.parametrize("action", [np.full(6, 0.1 + 0.5j), [True] * 6, ["0.1"] * 6])
def test_non_real_actions_are_refused(action):
    env = gym.make(HOVER, **SHORT)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action: expected 6 numbers"):
        env.step(action)
    env.close()


@pytest.mark.parametrize("skip", ["0.5", "10", "nan", "inf"])
def test_evaluate_skip_past_the_episode_is_refused(skip, tmp_path, capsys):
    argv = ["--episodes", "1", "--override", "episode_duration=0.5", "--skip", skip, "--out", str(tmp_path)]
    assert cli_exit(evaluate_cli.main, argv) == 2
    assert "skip" in one_line_error(capsys)
    assert not (tmp_path / "comparison.json").exists()


# ------------------------------------------------------------------ 9. symlinks
def test_symlinks_inside_a_run_folder_are_refused(tiny_run, tmp_path):
    folder = copy_run(tiny_run, tmp_path / "run")
    outside = tmp_path / "outside"
    outside.mkdir()
    shutil.rmtree(folder / rf.CHECKPOINT_DIR)
    (folder / rf.CHECKPOINT_DIR).symlink_to(outside)
    with pytest.raises(RunFolderError, match="'checkpoints' is a symbolic link"):
        quiet_train(resume=folder, overrides={"total_timesteps": 4096})
    with pytest.raises(RunFolderError, match="symbolic link"):
        ev.compare([folder], episodes=1, overrides=SHORT, stream=io.StringIO())
    assert list(outside.iterdir()) == []

    linked = copy_run(tiny_run, tmp_path / "linked")
    (linked / rf.LOCK_FILE).unlink()
    (linked / rf.LOCK_FILE).symlink_to(outside / "lock")
    with pytest.raises(RunFolderError, match="symbolic link"):
        quiet_train(resume=linked, overrides={"total_timesteps": 4096})
    assert list(outside.iterdir()) == []
