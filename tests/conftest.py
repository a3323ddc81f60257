import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from odquad_gym.model import ODQuadModel
from odquad_gym.params import ODQuadParams


@pytest.fixture(scope="session")
def params() -> ODQuadParams:
    return ODQuadParams.default()


@pytest.fixture(scope="session")
def model(params) -> ODQuadModel:
    return ODQuadModel(params)


def random_state(rng: np.random.Generator, joint_limit: float = 0.43) -> tuple[np.ndarray, np.ndarray]:
    """A state away from the RPY singularity (|theta| < 1.2 rad), joints inside their limits."""
    q = np.concatenate([rng.uniform(-2, 2, 3), rng.uniform(-1.2, 1.2, 3), rng.uniform(-joint_limit, joint_limit, 2)])
    qd = rng.normal(size=8) * 2.0
    return q, qd


def write_training_config(folder: Path, name: str, settings: dict, **changes) -> Path:
    """ppo_residual_hover.yaml with ``settings`` then ``changes`` applied, written to folder/name.yaml."""
    from agents.config import CONFIG_DIR

    raw = yaml.safe_load((CONFIG_DIR / "ppo_residual_hover.yaml").read_text())
    raw.update(settings)
    raw.update(changes)
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    return path


ROOT = Path(__file__).resolve().parent.parent


def start_train_process(args: list[str]) -> subprocess.Popen:
    """``python train.py ARGS --no-progress-bar --no-compare`` in its own session (for signals),
    output captured, one torch thread."""
    return subprocess.Popen(
        [sys.executable, str(ROOT / "train.py"), *args, "--no-progress-bar", "--no-compare"],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
    )
