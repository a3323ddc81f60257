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
