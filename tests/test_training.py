"""Training: smoke runs in both action modes, resume, signals, run-folder safety, train.py errors.

Runs use ``configs/ppo_residual_hover.yaml`` shrunk further (1 s episodes, 2 in-process
envs, 2048 steps per smoke run, a few hundred elsewhere) and go through ``agents.training.train``,
the function ``train.py`` calls. The signal tests start ``train.py`` itself.
"""

from __future__ import annotations

import io
import json
import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from agents import IncompatibleRunError, RunFolderError
from agents import comparison as ev
from agents import run_folder as rf
from agents.config import CONFIG_DIR, load_config
from agents.training import TrainingError, main, train
from odquad_gym import outputs
from tests.conftest import start_train_process, write_training_config

# the agents stack end to end (training runs, run folders, sweeps): CI runs it, the edit loop skips it
pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parent.parent
torch.set_num_threads(1)

SMALL = {
    "total_timesteps": 2048,
    "n_envs": 2,
    "vec_env": "batched",
    "n_steps": 128,  # rollout 256 steps
    "batch_size": 64,
    "n_epochs": 2,
    "checkpoint_freq": 1024,
    "eval": {"freq": 1024, "episodes": 1, "deterministic": True, "seed": 10000},
    "comparison": {"episodes": 1, "seed": 1000},
}


def write_config(folder: Path, name: str = "ppo_test", **changes) -> Path:
    return write_training_config(folder, name, SMALL, **changes)


def manifest(run_dir: Path) -> dict:
    return json.loads((run_dir / rf.MANIFEST_FILE).read_text())


def quiet_train(*args, **kwargs):
    kwargs.setdefault("progress_bar", False)
    kwargs.setdefault("command", "pytest")
    return train(*args, **kwargs)


@pytest.fixture(scope="module")
def residual_run(tmp_path_factory):
    """One finished 2048-step residual run (trained once for the tests below that only read it)."""
    folder = tmp_path_factory.mktemp("residual")
    result = quiet_train(write_config(folder), run_dir=folder / "run", compare=True)
    return result


# ------------------------------------------------------------------ smoke
def test_smoke_residual_trains_and_compares(residual_run):
    run_dir = residual_run.run_dir
    assert residual_run.status == "finished" and residual_run.exit_code == 0
    assert residual_run.num_timesteps >= 2048
    for name in (
        rf.MODEL_FILE,
        rf.VECNORMALIZE_FILE,
        rf.CONFIG_FILE,
        rf.COMMAND_FILE,
        rf.MANIFEST_FILE,
        rf.BEST_MODEL_FILE,
        rf.EVAL_FILE,
    ):
        assert (run_dir / name).is_file(), name
    assert (run_dir / "checkpoints" / "ckpt_1024_policy.pt").is_file()  # the safe pair
    assert (run_dir / "checkpoints" / "ckpt_1024_vecnormalize.npz").is_file()
    assert (run_dir / "checkpoints" / "ckpt_1024_steps.zip").is_file()  # SB3's CheckpointCallback
    assert (run_dir / "checkpoints" / "ckpt_vecnormalize_1024_steps.pkl").is_file()
    assert list((run_dir / rf.TENSORBOARD_DIR).glob("PPO_1/events.out.tfevents.*"))
    info = manifest(run_dir)
    assert info["status"] == "finished" and info["num_timesteps"] == residual_run.num_timesteps
    assert info["env_id"] == "ODQuad-Hover-v0" and info["action_mode"] == "residual"
    assert [b[0] for b in info["signature"]["observation"]["blocks"]][-2:] == ["baseline_command", "previous_action"]
    assert info["versions"]["stable_baselines3"]
    assert (run_dir / rf.COMMAND_FILE).read_text() == "pytest\n"
    assert load_config(run_dir / rf.CONFIG_FILE)["total_timesteps"] == 2048
    history = json.loads((run_dir / rf.EVAL_FILE).read_text())
    assert [e["timesteps"] for e in history] == [1024, 2048]
    for entry in history:  # the task metrics of each evaluation (1 episode)
        assert entry["episodes"] == 1 and entry["success_rate"] in (0.0, 1.0)
        assert entry["pos_rms_mm"] > 0 and entry["att_rms_deg"] > 0
        assert sum(entry["terminations"].values()) == 1 - entry["success_rate"]
    # ... and in TensorBoard, per evaluation and per rollout
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    (events,) = (run_dir / rf.TENSORBOARD_DIR).glob("PPO_1/events.out.tfevents.*")
    tags = set(EventAccumulator(str(events)).Reload().Tags()["scalars"])
    for prefix in ("eval", "rollout"):
        assert {f"{prefix}/success_rate", f"{prefix}/pos_rms_mm", f"{prefix}/att_rms_deg"} <= tags, tags
    # the final comparison of train.py: policy vs the analytic controller with and without compensation
    agents = residual_run.comparison["agents"]
    assert list(agents) == [ev.ANALYTIC, ev.ANALYTIC_NO_COMP, "run"]
    assert (run_dir / "comparison" / "comparison.json").is_file()
    assert not list(run_dir.rglob(".*.tmp"))


def test_trained_residual_policy_evaluates_through_agents_evaluate(residual_run, tmp_path):
    comparison = ev.compare(
        [residual_run.run_dir],
        episodes=2,
        seed=5,
        overrides={"episode_duration": 1.0},
        out=tmp_path,
        stream=io.StringIO(),
    )
    assert comparison["env_id"] == "ODQuad-Hover-v0"  # from the run
    policy = comparison["agents"]["run"]
    assert policy["kind"] == "policy" and policy["num_timesteps"] == residual_run.num_timesteps
    assert policy["summary"]["episodes"] == 2
    # 2048 steps from a near-zero residual: still flies like the controller
    assert policy["summary"]["success"] == 100.0
    analytic = comparison["agents"][ev.ANALYTIC]["summary"]
    assert policy["summary"]["pos_rms_mm"] < 3.0 * analytic["pos_rms_mm"]
    assert (tmp_path / "comparison.png").is_file()
    best = ev.compare(
        [residual_run.run_dir],
        episodes=1,
        overrides={"episode_duration": 1.0},
        best=True,
        plots=False,
        stream=io.StringIO(),
    )
    assert "run[best]" in best["agents"]


SHARP_REWARD = {"reward_position_scale": 0.01, "reward_attitude_scale_deg": 1.0}


def test_evaluate_scores_every_row_with_the_runs_reward_as_train_py_does(tmp_path):
    """The analytic row's return is the same in train.py's final table and in agents.evaluate's."""
    raw_overrides = {"episode_duration": 1.0, **SHARP_REWARD}
    config = write_config(tmp_path, total_timesteps=256, env_overrides=raw_overrides)
    trained = quiet_train(config, run_dir=tmp_path / "run", compare=True)
    episodes, seed = 1, 1000  # SMALL["comparison"], what train.py ran
    # the documented evaluate command: the run only, the scenario's episode length, no reward override
    evaluated = ev.compare(
        [trained.run_dir], episodes=episodes, seed=seed, overrides={"episode_duration": 1.0}, stream=io.StringIO()
    )
    for comparison in (trained.comparison, evaluated):
        assert comparison["reward"]["overrides"] == SHARP_REWARD
        assert "training config of run 'ppo_test'" in format_reward(comparison)
    for name in (ev.ANALYTIC, ev.ANALYTIC_NO_COMP, "run"):
        train_return = trained.comparison["agents"][name]["summary"]["return"]
        assert evaluated["agents"][name]["summary"]["return"] == pytest.approx(train_return, rel=1e-12)
    # the env's default reward is a different number for the same episodes
    default = ev.compare(
        [trained.run_dir], episodes=episodes, seed=seed, overrides={"episode_duration": 1.0}, plots=False,
        stream=io.StringIO(), reward="env",
    )
    assert default["reward"]["overrides"] == {}
    assert default["agents"][ev.ANALYTIC]["summary"]["return"] != pytest.approx(
        evaluated["agents"][ev.ANALYTIC]["summary"]["return"], rel=1e-3
    )


def format_reward(comparison: dict) -> str:
    """The table's reward line (under the title, which may wrap)."""
    return next(line for line in ev.format_table(comparison).splitlines() if line.startswith("reward for every row"))


def test_loaded_run_applies_the_saved_statistics(residual_run):
    from agents.ppo import make_env

    env = make_env("ODQuad-Hover-v0", "residual", {"episode_duration": 1.0})
    loaded, warnings = rf.load_run(residual_run.run_dir, env, "ODQuad-Hover-v0")
    assert warnings == []
    stats = loaded.vec_normalize
    assert stats.training is False and stats.norm_reward is False
    observation, _ = env.reset(seed=0)
    normalized = stats.normalize_obs(observation)
    expected = np.clip(
        (observation - stats.obs_rms.mean) / np.sqrt(stats.obs_rms.var + stats.epsilon), -stats.clip_obs, stats.clip_obs
    )
    np.testing.assert_allclose(normalized, expected, rtol=1e-5, atol=1e-5)
    action, _ = loaded.predict(observation)
    direct, _ = loaded.model.predict(normalized, deterministic=True)
    np.testing.assert_array_equal(action, direct)
    env.close()


def test_smoke_full_mode_trains_and_compares(tmp_path):
    config = write_config(
        tmp_path, action_mode="full", policy_init={"action_net_gain": 0.01, "action_net_bias": "hover"}
    )
    result = quiet_train(config, run_dir=tmp_path / "full", compare=True)
    assert result.status == "finished" and result.num_timesteps >= 2048
    assert manifest(result.run_dir)["action_mode"] == "full"
    agents = result.comparison["agents"]
    # a full-mode run is compared with the controller through the full-action interface too
    assert list(agents) == [ev.ANALYTIC, ev.ANALYTIC_NO_COMP, ev.ANALYTIC_FULL, "full"]
    assert agents["full"]["action_mode"] == "full"


def test_untrained_policies_start_at_the_controller_or_at_hover():
    from agents.ppo import build_model, hover_action, make_env, make_training_env

    for mode, bias in (("residual", "zero"), ("full", "hover")):
        raw = yaml.safe_load((CONFIG_DIR / "ppo_residual_hover.yaml").read_text())
        raw.update(SMALL, action_mode=mode, n_envs=1)
        raw["policy_init"]["action_net_bias"] = bias
        from agents.config import validate_config

        config = validate_config(raw)
        venv = make_training_env(config, seed=0)
        probe = make_env("ODQuad-Hover-v0", mode, {"episode_duration": 1.0})
        model = build_model(config, venv, seed=0, hover=hover_action(probe))
        observations = np.stack([venv.reset()[0] for _ in range(4)])
        action, _ = model.predict(observations, deterministic=True)
        target = np.zeros(6) if mode == "residual" else hover_action(probe)
        assert np.max(np.abs(action - target)) < 0.01, mode
        assert np.exp(model.policy.log_std.detach().numpy()) == pytest.approx(np.exp(-1.0))
        venv.close()
        probe.close()


SAC = {"algorithm": "sac", "sac": {"buffer_size": 4096, "learning_starts": 0, "tau": 0.005, "train_freq": 1,
                                   "gradient_steps": 2, "ent_coef": "auto_0.01", "target_entropy": "auto"}}


def test_sac_trains_resumes_with_its_counters_and_loads_as_a_policy(tmp_path):
    from agents import load_policy

    config = write_config(tmp_path, total_timesteps=256, checkpoint_freq=0, **SAC,
                          eval={"freq": 128, "episodes": 1, "deterministic": True, "seed": 0})
    first = quiet_train(config, run_dir=tmp_path / "sac", compare=False)
    saved = torch.load(first.run_dir / rf.POLICY_FILE, weights_only=True)
    assert saved["n_updates"] == 2 * 256 // SMALL["n_envs"]  # gradient_steps per step of the envs
    assert set(saved["optimizers"]) == {"critic", "ent_coef"} and saved["log_ent_coef"].shape == (1,)
    second = quiet_train(resume=first.run_dir, overrides={"total_timesteps": 512}, compare=False)
    assert second.num_timesteps == 512
    assert torch.load(first.run_dir / rf.POLICY_FILE, weights_only=True)["n_updates"] == 2 * 512 // SMALL["n_envs"]
    assert "replay buffer is not saved" in manifest(first.run_dir)["sessions"][1]["notes"][-1]
    assert [p.name for p in (first.run_dir / rf.TENSORBOARD_DIR).iterdir()] == ["SAC_1"]
    policy = load_policy(first.run_dir)
    env = policy.make_env()
    observation, _ = env.reset(seed=1000)
    action = policy(observation)
    assert action.shape == (6,) and np.all(np.abs(action) <= 1.0)
    # a crafted optimizer state in the safe file is refused with one line
    saved["optimizers"]["critic"] = {"state": {0: {"exp_avg": torch.tensor([float("nan")])}}, "param_groups": []}
    torch.save(saved, first.run_dir / rf.BEST_POLICY_FILE)
    with pytest.raises(RunFolderError, match="optimizer's state is corrupt"):
        rf.read_policy_state(first.run_dir / rf.BEST_POLICY_FILE, "run")


@pytest.mark.parametrize(("changes", "message"), [
    ({"algorithm": "sac"}, "give the sac section exactly when algorithm is sac"),
    ({"sac": SAC["sac"]}, "give the sac section exactly when algorithm is sac"),
    ({**SAC, "sac": {**SAC["sac"], "ent_coef": "auto_x"}}, "sac.ent_coef"),
    ({**SAC, "sac": {**SAC["sac"], "buffer_size": 10**9}}, "sac.buffer_size"),
    ({**SAC, "sac": {**SAC["sac"], "gamma": 0.9}}, "sac.gamma: unknown key"),
])
def test_bad_sac_configs_are_refused_naming_the_key(tmp_path, changes, message):
    with pytest.raises(ValueError, match=message):
        load_config(write_config(tmp_path, **changes))


# ------------------------------------------------------------------ resume
def test_resume_continues_the_step_counter(tmp_path):
    first = quiet_train(
        write_config(
            tmp_path,
            total_timesteps=256,
            checkpoint_freq=0,
            eval={"freq": 0, "episodes": 1, "deterministic": True, "seed": 0},
        ),
        run_dir=tmp_path / "run",
        compare=False,
    )
    assert first.num_timesteps == 256
    second = quiet_train(
        resume=first.run_dir, overrides={"total_timesteps": 512}, compare=False, command="pytest --resume"
    )
    assert second.status == "finished" and second.num_timesteps == 512
    info = manifest(first.run_dir)
    assert info["num_timesteps"] == 512 and info["total_timesteps"] == 512
    assert [(s["start_timesteps"], s["end_timesteps"]) for s in info["sessions"]] == [(0, 256), (256, 512)]
    assert (first.run_dir / rf.COMMAND_FILE).read_text().splitlines() == ["pytest", "pytest --resume"]
    from stable_baselines3 import PPO

    assert PPO.load(first.run_dir / rf.MODEL_FILE, device="cpu").num_timesteps == 512
    assert [p.name for p in (first.run_dir / rf.TENSORBOARD_DIR).iterdir()] == ["PPO_1"]  # one curve, continued
    # nothing left to do: no training, same counter
    third = quiet_train(resume=first.run_dir, compare=False)
    assert third.num_timesteps == 512


def test_run_folder_misuse_is_refused(tmp_path, residual_run, capsys):
    config = write_config(tmp_path)
    with pytest.raises(TrainingError, match="already holds a run"):
        quiet_train(config, run_dir=residual_run.run_dir)
    with pytest.raises(RunFolderError, match="does not exist"):
        quiet_train(resume=tmp_path / "missing")
    assert main(["--resume", str(tmp_path / "missing"), "--no-progress-bar"]) == 2
    assert "does not exist" in capsys.readouterr().err
    bad = write_config(tmp_path, name="bad", gamma=1.5)
    assert main(["--config", str(bad), "--run-dir", str(tmp_path / "x"), "--no-progress-bar"]) == 2
    err = capsys.readouterr().err
    assert "gamma" in err and "Traceback" not in err
    assert not (tmp_path / "x").exists()


def test_corrupt_or_incompatible_trained_run_is_refused(tmp_path, residual_run):
    corrupt = tmp_path / "corrupt"
    shutil.copytree(residual_run.run_dir, corrupt)
    (corrupt / rf.STATS_FILE).write_bytes(b"PK\x03\x04 truncated npz")
    with pytest.raises(RunFolderError, match="vecnormalize.npz is not readable statistics"):
        ev.compare([corrupt], episodes=1, overrides={"episode_duration": 1.0})
    with pytest.raises(RunFolderError, match="vecnormalize.npz is not readable statistics"):
        quiet_train(resume=corrupt, overrides={"total_timesteps": 4096})
    assert manifest(corrupt)["num_timesteps"] == residual_run.num_timesteps  # untouched

    incompatible = tmp_path / "incompatible"
    shutil.copytree(residual_run.run_dir, incompatible)
    info = manifest(incompatible)
    info["signature"]["observation"]["blocks"] = info["signature"]["observation"]["blocks"][:-1]
    info["signature"]["observation"]["size"] = 38
    outputs.write_json(incompatible / rf.MANIFEST_FILE, info)
    with pytest.raises(IncompatibleRunError, match="observation layout differs"):
        ev.compare([incompatible], episodes=1, overrides={"episode_duration": 1.0})
    with pytest.raises(IncompatibleRunError, match="observation layout differs"):
        quiet_train(resume=incompatible, overrides={"total_timesteps": 4096})
    assert manifest(incompatible)["num_timesteps"] == residual_run.num_timesteps  # untouched


# ------------------------------------------------------------------ signals
def start_train(config: Path, run_dir: Path) -> subprocess.Popen:
    return start_train_process(["--config", str(config), "--run-dir", str(run_dir)])


def wait_for_first_checkpoint(process: subprocess.Popen, run_dir: Path, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if (run_dir / rf.MANIFEST_FILE).is_file() and manifest(run_dir)["num_timesteps"] > 0:
            return
        if process.poll() is not None:
            pytest.fail(f"train.py ended early ({process.returncode}): {process.stdout.read()}")
        time.sleep(0.1)
    process.kill()
    pytest.fail("no checkpoint within the timeout")


@pytest.mark.parametrize(
    ("signum", "vec_env"),
    [
        (signal.SIGINT, "batched"),
        pytest.param(signal.SIGTERM, "dummy", marks=pytest.mark.slow),
        pytest.param(signal.SIGINT, "subproc", marks=pytest.mark.slow),
    ],
)
def test_signal_saves_model_and_statistics(tmp_path, signum, vec_env):
    config = write_config(
        tmp_path,
        total_timesteps=10_000_000,
        vec_env=vec_env,
        checkpoint_freq=128,
        eval={"freq": 0, "episodes": 1, "deterministic": True, "seed": 0},
    )
    run_dir = tmp_path / "run"
    process = start_train(config, run_dir)
    wait_for_first_checkpoint(process, run_dir)
    time.sleep(0.5)
    # subproc: signal the whole process group, as Ctrl-C in a terminal does (workers ignore it)
    os.killpg(process.pid, signum) if vec_env == "subproc" else process.send_signal(signum)
    output, _ = process.communicate(timeout=60)
    assert process.returncode == 128 + signum, output
    assert "interrupted at" in output and "--resume" in output
    info = manifest(run_dir)
    assert info["status"] == "interrupted" and info["num_timesteps"] > 128
    state = rf.read_state(run_dir)
    assert state.num_timesteps == info["num_timesteps"]
    assert state.stats["obs_count"] > 128
    assert not list(run_dir.rglob(".*.tmp"))
    resumed = quiet_train(resume=run_dir, overrides={"total_timesteps": info["num_timesteps"] + 128}, compare=False)
    assert resumed.num_timesteps >= info["num_timesteps"] + 128


@pytest.mark.slow
def test_smoke_both_modes_with_subprocess_envs(tmp_path):
    for mode, bias in (("residual", "zero"), ("full", "hover")):
        config = write_config(
            tmp_path,
            name=f"ppo_{mode}",
            action_mode=mode,
            total_timesteps=4096,
            vec_env="subproc",
            n_steps=256,
            policy_init={"action_net_gain": 0.01, "action_net_bias": bias},
            checkpoint_freq=2048,
            eval={"freq": 2048, "episodes": 2, "deterministic": True, "seed": 1},
        )
        result = quiet_train(config, run_dir=tmp_path / mode, compare=True)
        assert result.status == "finished" and result.num_timesteps >= 4096
        assert result.comparison["agents"][mode]["summary"]["episodes"] == 1
