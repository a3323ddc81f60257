"""agents.sweep on an embedded local Ray: a 2-config x 2-seed sweep, a failing trial, resume, evaluation.

The trials are ``configs/ppo_residual_hover.yaml`` shrunk (1 s episodes, 512 steps, one
epoch). Every ``run_sweep`` starts its own Ray and shuts it down when it returns.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from agents import run_folder as rf
from agents import sweep as sw
from agents.training import train
from odquad_gym import outputs
from tests.conftest import write_training_config

# the agents stack end to end (training runs, run folders, sweeps): CI runs it, the edit loop skips it
pytestmark = pytest.mark.integration

pytest.importorskip("ray")

ROOT = Path(__file__).resolve().parent.parent
STEPS = 512  # two rollouts of 2 x 128 steps
SMALL = {
    "n_envs": 2,
    "vec_env": "dummy",
    "n_steps": 128,
    "batch_size": 128,
    "n_epochs": 1,
    "checkpoint_freq": 256,
    "eval": {"freq": 256, "episodes": 1, "deterministic": True, "seed": 10000},
    "comparison": {"episodes": 0, "seed": 1000},
}


def write_base(folder: Path) -> Path:
    return write_training_config(folder, "ppo_tiny", SMALL)


def write_sweep(folder: Path, **changes) -> Path:
    raw = {
        "base_config": str(write_base(folder)),
        "output": str(folder / "sweep"),
        "seeds": [0, 1],
        "total_timesteps": STEPS,
        "cpus_per_trial": 1,
        "configs": {"base": {}, "lr1e-3": {"learning_rate": 1.0e-3, "policy_kwargs.log_std_init": -1.5}},
    }
    raw.update(changes)
    path = folder / "sweep.yaml"
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    return path


def manifest(run_dir: Path) -> dict:
    return json.loads((run_dir / rf.MANIFEST_FILE).read_text())


def start_sweep(path: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "agents.sweep", str(path)], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        text=True,
    )


@pytest.fixture
def processes():
    """Sweep processes a test starts; stopped (SIGINT, then SIGKILL) if the test ends before they do."""
    started: list[subprocess.Popen] = []
    yield started
    for process in started:
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
            try:
                process.wait(timeout=60)
            except subprocess.TimeoutExpired:
                process.kill()


# ------------------------------------------------------------------ the sweep file
def test_load_sweep_resolves_configs_and_trials(tmp_path):
    sweep = sw.load_sweep(write_sweep(tmp_path))
    assert [t.name for t in sweep.trials] == ["base/seed_0", "base/seed_1", "lr1e-3/seed_0", "lr1e-3/seed_1"]
    assert sweep.resolved["lr1e-3"]["learning_rate"] == 1.0e-3
    assert sweep.resolved["lr1e-3"]["policy_kwargs"]["net_arch"] == {"pi": [64, 64], "vf": [64, 64]}  # merged
    assert sweep.resolved["lr1e-3"]["policy_kwargs"]["log_std_init"] == -1.5
    assert all(config["total_timesteps"] == STEPS for config in sweep.resolved.values())
    assert sweep.trials[1].run_dir == tmp_path / "sweep" / "runs" / "base" / "seed_1"


def test_grid_is_every_combination(tmp_path):
    path = write_sweep(tmp_path, configs=None)
    raw = yaml.safe_load(path.read_text())
    raw.pop("configs")
    raw["grid"] = {"learning_rate": [3.0e-4, 1.0e-3], "env_overrides.episode_duration": [1.0, 0.5]}
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    sweep = sw.load_sweep(path)
    assert sorted(sweep.configs) == sorted(
        f"learning_rate={lr}_episode_duration={d}" for lr in ("0.0003", "0.001") for d in ("1.0", "0.5")
    )
    assert len(sweep.trials) == 8
    assert sweep.resolved["learning_rate=0.001_episode_duration=0.5"]["env_overrides"]["episode_duration"] == 0.5


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"seedz": [0]}, "unknown key 'seedz'.*did you mean 'seeds'"),
        ({"seeds": []}, "seeds: expected a non-empty list"),
        ({"seeds": [0, 0]}, "seeds: seeds must be distinct"),
        ({"cpus_per_trial": 0}, "cpus_per_trial"),
        ({"configs": {"a": {"learning_rat": 1.0e-3}}}, r"configs\.a\.learning_rat: unknown key.*learning_rate"),
        ({"configs": {"a": {"seed": 3}}}, r"configs\.a\.seed: set by the sweep"),
        ({"configs": {"a": {"gamma": 2.0}}}, r"configs\.a.*gamma"),
        ({"configs": {"a": {"env_overrides.no_such_key": 1}}}, r"configs\.a: env_overrides:.*no_such_key"),
        ({"configs": {"a/b": {}}}, "config name"),
        ({"grid": {"n_epochs": [1]}}, "exactly one of 'configs'"),
    ],
)
def test_bad_sweep_files_name_the_key(tmp_path, changes, message):
    with pytest.raises(ValueError, match=message):
        sw.load_sweep(write_sweep(tmp_path, **changes))


def test_cli_error_is_one_line_exit_2(tmp_path):
    path = write_sweep(tmp_path, seedz=[1])
    process = subprocess.run(
        [sys.executable, "-m", "agents.sweep", str(path)], check=False, cwd=ROOT, capture_output=True, text=True,
        timeout=120,
    )
    assert process.returncode == 2
    lines = process.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("python -m agents.sweep: error:") and "seedz" in lines[0]


def test_an_address_without_a_head_node_is_one_line_exit_2(tmp_path, capsys):
    path = write_sweep(tmp_path)
    assert sw.main([str(path), "--address", "127.0.0.1:1"]) == 2  # port 1: nothing listens
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 1 and "no Ray head node answers at '127.0.0.1:1'" in error[0]
    assert not (tmp_path / "sweep").exists()  # nothing written


# ------------------------------------------------------------------ on Ray
def test_sweep_failure_resume_and_evaluation(tmp_path):
    import ray

    path = write_sweep(tmp_path)
    sweep = sw.load_sweep(path)
    blocked = next(t for t in sweep.trials if t.name == "lr1e-3/seed_1")
    sw.SweepIndex(sweep, None).write()  # a sweep folder (a sweep writes into no other) ...
    blocked.run_dir.parent.mkdir(parents=True)  # ... with a file in one trial's way
    blocked.run_dir.write_text("not a run folder")  # train() refuses: the trial raises

    # 1. 2 configs x 2 seeds on the embedded Ray: one trial raises, the three others finish
    result = sw.run_sweep(path)
    assert not ray.is_initialized()  # the Ray it started is shut down
    index = json.loads((sweep.output / sw.SWEEP_FILE).read_text())
    assert index == result.index
    statuses = {name: entry["status"] for name, entry in index["trials"].items()}
    assert statuses == {"base/seed_0": "finished", "base/seed_1": "finished", "lr1e-3/seed_0": "finished",
                        "lr1e-3/seed_1": "failed"}
    assert "TrainingError" in index["trials"]["lr1e-3/seed_1"]["error"]
    assert "is a file" in index["trials"]["lr1e-3/seed_1"]["error"]
    assert result.exit_code == 1 and not result.interrupted
    for name in ("base/seed_0", "base/seed_1", "lr1e-3/seed_0"):
        entry = index["trials"][name]
        run_dir = sweep.output / entry["run_dir"]
        assert manifest(run_dir)["status"] == "finished" and manifest(run_dir)["num_timesteps"] >= STEPS
        assert manifest(run_dir)["seed"] == entry["seed"]
        assert (run_dir / rf.POLICY_FILE).is_file() and (run_dir / rf.STATS_FILE).is_file()
        assert entry["metrics"]["num_timesteps"] >= STEPS and "eval_mean_return_last" in entry["metrics"]
    assert manifest(sweep.output / "runs/base/seed_0")["seed"] == 0
    assert manifest(sweep.output / "runs/base/seed_1")["seed"] == 1

    # 2. the failed slot becomes an interrupted run: half trained, then "killed" (run.json still running)
    blocked.run_dir.unlink()
    train(
        blocked.config_file,
        overrides={"seed": blocked.seed, "total_timesteps": STEPS // 2},
        run_dir=blocked.run_dir,
        progress_bar=False,
        compare=False,
        command="pytest",
    )
    killed = manifest(blocked.run_dir)
    killed["status"] = "running"
    killed["sessions"][-1]["status"] = "running"
    outputs.write_json(blocked.run_dir / rf.MANIFEST_FILE, killed)
    finished_before = {t.name: (t.run_dir / rf.MANIFEST_FILE).stat().st_mtime_ns for t in sweep.trials if t is not blocked}

    # 3. rerun: finished trials are skipped, the interrupted one resumes from its save
    result = sw.run_sweep(path)
    assert result.exit_code == 0 and set(result.statuses.values()) == {"finished"}
    assert {name for name, e in result.index["trials"].items() if e.get("skipped")} == set(finished_before)
    for trial in sweep.trials:
        if trial is not blocked:
            assert (trial.run_dir / rf.MANIFEST_FILE).stat().st_mtime_ns == finished_before[trial.name]
    resumed = manifest(blocked.run_dir)
    assert resumed["status"] == "finished" and resumed["num_timesteps"] >= STEPS
    assert [s["status"] for s in resumed["sessions"]] == ["killed", "finished"]
    assert resumed["sessions"][1]["start_timesteps"] == STEPS // 2
    assert result.index["trials"][blocked.name]["metrics"]["resumed"] is True

    # 4. a changed sweep file does not continue a run folder of another config
    changed = yaml.safe_load(path.read_text())
    changed["configs"]["base"] = {"n_epochs": 2}
    path.write_text(yaml.safe_dump(changed))
    with pytest.raises(ValueError, match=r"trial base/seed_0.*another config.*n_epochs"):
        sw.run_sweep(path)

    # 5. evaluation: one row per config, seed counts, IQM with CIs, paired differences
    from agents.evaluate import main as evaluate_main

    out = tmp_path / "evaluation"
    code = evaluate_main(["--sweep", str(sweep.output), "--episodes", "2", "--out", str(out), "--no-plots"])
    assert code == 0
    summary = json.loads((out / "sweep_evaluation.json").read_text())
    assert list(summary["configs"]) == ["base", "lr1e-3"]
    for row in summary["configs"].values():
        assert row["seeds"] == 2 and row["episodes"] == 2
        for key in ("pos_rms_mm", "att_rms_deg", "d_pos_rms_pct", "p_improve_pos", "success"):
            assert row[key]["ci_low"] <= row[key]["value"] <= row[key]["ci_high"], key
        assert len(row["per_seed"]["pos_rms_mm"]) == 2
        assert len(row["paired_pct"]["pos_rms_mm"]) == 2 and len(row["paired_pct"]["pos_rms_mm"][0]) == 2
    from agents.sweep_eval import PLOT_FILE, write_sweep_plots

    write_sweep_plots(summary, out)  # bars with the intervals, the paired changes' distributions
    assert (out / PLOT_FILE).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and (out / PLOT_FILE).stat().st_size > 20000
    table = summary["table"].splitlines()
    assert len(table) == 2 + 2 + 1  # title, header, rule, one row per config
    assert table[3].split()[:3] == ["base", "2", "2"] and table[4].split()[:3] == ["lr1e-3", "2", "2"]
    assert evaluate_main(["--sweep", str(tmp_path / "nothing")]) == 2


@pytest.mark.slow
def test_ctrl_c_stops_the_sweep_and_the_rerun_continues(tmp_path, processes):
    # a target far beyond the first saves, so that no trial finishes before the interrupt (the envs got
    # faster); the rerun below sets the real target
    path = write_sweep(tmp_path, total_timesteps=5_000_000, configs={"base": {}})
    output = tmp_path / "sweep"
    process = start_sweep(path)
    processes.append(process)
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and not all(
        (output / f"runs/base/seed_{s}" / rf.POLICY_FILE).is_file() for s in (0, 1)
    ):
        time.sleep(1)
    process.send_signal(signal.SIGINT)
    log, _ = process.communicate(timeout=180)
    assert process.returncode == sw.EXIT_INTERRUPTED, log[-3000:]
    index = json.loads((output / sw.SWEEP_FILE).read_text())
    assert {e["status"] for e in index["trials"].values()} == {"interrupted"}
    steps = {}
    for seed in (0, 1):
        run_dir = output / f"runs/base/seed_{seed}"
        assert not [p for p in run_dir.rglob("*") if p.name.endswith((".tmp", ".creating"))]
        # the newest complete save, where the rerun must continue: the worker stopped by Ray may have
        # saved once more after run.json's last update (files first, then the manifest), and that save counts
        steps[seed] = rf.read_state(run_dir, "", True).num_timesteps
        assert steps[seed] >= manifest(run_dir)["num_timesteps"]
    changed = yaml.safe_load(path.read_text())
    changed["total_timesteps"] = max(steps.values()) + 256
    path.write_text(yaml.safe_dump(changed))
    result = sw.run_sweep(path)
    assert set(result.statuses.values()) == {"finished"}
    for seed in (0, 1):
        sessions = manifest(output / f"runs/base/seed_{seed}")["sessions"]
        assert sessions[-1]["start_timesteps"] == steps[seed] and len(sessions) == 2


@pytest.mark.slow
def test_a_killed_worker_fails_its_trial_only_and_the_rerun_resumes_it(tmp_path, processes):
    path = write_sweep(tmp_path, total_timesteps=6144, configs={"base": {}})
    output = tmp_path / "sweep"
    victim = output / "runs/base/seed_0"
    process = start_sweep(path)
    processes.append(process)
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and not (victim / rf.POLICY_FILE).is_file():
        time.sleep(0.5)
    os.kill(int((victim / rf.LOCK_FILE).read_text()), signal.SIGKILL)  # the trial's Ray worker holds the lock
    log, _ = process.communicate(timeout=240)
    assert process.returncode == 1, log[-3000:]
    index = json.loads((output / sw.SWEEP_FILE).read_text())
    assert index["trials"]["base/seed_0"]["status"] == "failed" and "died" in index["trials"]["base/seed_0"]["error"]
    assert index["trials"]["base/seed_1"]["status"] == "finished"
    steps = manifest(victim)["num_timesteps"]
    result = sw.run_sweep(path)
    assert result.statuses == {"base/seed_0": "finished", "base/seed_1": "finished"}
    sessions = manifest(victim)["sessions"]
    assert [s["status"] for s in sessions] == ["killed", "finished"] and sessions[1]["start_timesteps"] == steps
