"""Issue 24: nothing lost on resume, nothing written outside the sweep, no hang.

One test (or a parametrized family) per item of the issue; each names the item it checks.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from agents import run_folder as rf
from agents.training import main as train_main
from tests.test_safety import cli_exit, manifest, one_line_error, quiet_train, write_config

ROOT = Path(__file__).resolve().parent.parent
EVAL_EVERY_ROLLOUT = {"freq": 128, "episodes": 1, "deterministic": True, "seed": 0}


def best_steps(run_dir: Path) -> int:
    return int(torch.load(run_dir / rf.BEST_POLICY_FILE, weights_only=True)["num_timesteps"])


@pytest.fixture(scope="module")
def evaluated_run(tmp_path_factory):
    """A 256-step run evaluated at 128 and 256 steps (best_* files saved)."""
    folder = tmp_path_factory.mktemp("evaluated")
    config = write_config(folder, total_timesteps=256, eval=EVAL_EVERY_ROLLOUT)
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
                                     "[" * 100_000 + "]" * 100_000])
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
