import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from odquad_gym.model import ODQuadModel
from odquad_gym.params import ODQuadParams

# a module whose every test is an integration test says so in one line
INTEGRATION_MODULE = "\npytestmark = pytest.mark.integration"


def pytest_ignore_collect(collection_path: Path, config: pytest.Config) -> bool | None:
    """Skip importing an integration module (torch, SB3, Ray: seconds each) that ``-m`` deselects whole.

    ``-m "not slow and not integration"`` is the edit loop: its modules must not cost their imports.
    A mark expression is and/or/not over names, so it evaluates as Python; one naming other marks
    keeps the normal collection."""
    expression = config.getoption("markexpr")
    if not expression or collection_path.suffix != ".py" or not collection_path.name.startswith("test_"):
        return None
    if INTEGRATION_MODULE not in collection_path.read_text():
        return None
    try:  # selected with the integration mark and with or without slow?
        selected = [eval(expression, {"__builtins__": {}}, {"integration": True, "slow": slow})
                    for slow in (False, True)]
    except (NameError, SyntaxError):
        return None
    return True if not any(selected) else None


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
