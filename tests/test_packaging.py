"""The package as users get it: a wheel installed outside the checkout, and the ecosystem's tools unmodified.

* the wheel (built with ``python -m build`` from the tracked files alone) installed in a fresh
  virtual environment: every id makes and steps, and the console entry points train,
  evaluate and record, from a folder that is no checkout, writing only under its ``runs/``;
  (about 50 s on a 2-core machine, most of it the cold Numba compile in the new venv, so it
  runs with the rest of CI rather than under ``-m slow``);
* rl-zoo3's own ``train`` with ``configs/rl_zoo3/ppo.yml``, and that file against our configs.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
import venv
import zipfile
from pathlib import Path

import pytest
import yaml

import odquad_gym
from agents.config import CONFIG_DIR, load_config

ROOT = Path(__file__).resolve().parent.parent
ZOO_FILE = CONFIG_DIR / "rl_zoo3" / "ppo.yml"
# rl-zoo3 entry -> the training config it spells in rl-zoo3's format (the comment on each entry says the same)
ZOO_SOURCES = {
    "ODQuad-GraspTransport-v0": "ppo_residual_grasp.yaml",
    "ODQuad-Track-v0": "ppo_residual_track.yaml",
    "ODQuad-Hover-v0": "ppo_residual_hover.yaml",
}
PPO_KEYS = (
    "policy", "n_steps", "batch_size", "n_epochs", "gamma", "gae_lambda", "clip_range", "normalize_advantage",
    "ent_coef", "vf_coef", "max_grad_norm", "use_sde", "n_envs",
)
ZOO_STEPS = 2048  # one PPO rollout of the GraspTransport entry (n_steps 128 x 16 envs)


def _environment(**changes: str) -> dict[str, str]:
    """The caller's environment without anything that would point Python at this checkout."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "ODQUAD_OUTPUT_DIR")}
    env.setdefault("MUJOCO_GL", "egl")
    env.update(changes)
    return env


def _run(command: list[str], cwd: Path, env: dict[str, str], timeout: float = 600) -> subprocess.CompletedProcess:
    # check=False: on failure the assertion shows the command's output, not just its status
    result = subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout, check=False)
    tail = f"{result.stdout[-3000:]}\n{result.stderr[-3000:]}"
    assert result.returncode == 0, f"{command} failed ({result.returncode}):\n{tail}"
    return result


# ------------------------------------------------------------------ rl-zoo3
def test_rl_zoo3_file_spells_our_training_configs():
    zoo = yaml.safe_load(ZOO_FILE.read_text())
    assert set(zoo) == set(ZOO_SOURCES) == set(odquad_gym.ENVIRONMENTS)
    for env_id, name in ZOO_SOURCES.items():
        ours, theirs = load_config(CONFIG_DIR / name), zoo[env_id]
        assert ours["env_id"] == env_id
        assert theirs["env_kwargs"] == {"action_mode": ours["action_mode"], **ours["env_overrides"]}, env_id
        assert int(theirs["n_timesteps"]) == ours["total_timesteps"], env_id
        for key in PPO_KEYS:
            assert theirs[key] == ours[key], (env_id, key)
        normalize = ours["normalize"]
        assert theirs["normalize"] == {
            "norm_obs": normalize["obs"], "norm_reward": normalize["reward"],
            "clip_obs": normalize["clip_obs"], "clip_reward": normalize["clip_reward"],
        }, env_id
        rate = ours["learning_rate"]
        if isinstance(rate, dict):  # our linear schedule to 0 is rl-zoo3's lin_<initial>
            assert rate["type"] == "linear" and rate["final"] == 0.0
            schedule, initial = theirs["learning_rate"].split("_")
            assert schedule == "lin" and float(initial) == rate["initial"], env_id
        else:
            assert float(theirs["learning_rate"]) == rate, env_id
        kwargs = ours["policy_kwargs"]
        assert f"log_std_init={kwargs['log_std_init']}" in theirs["policy_kwargs"], env_id
        assert f"activation_fn=nn.{kwargs['activation_fn'].capitalize()}" in theirs["policy_kwargs"], env_id
        arch = kwargs["net_arch"]
        assert f"net_arch=dict(pi={arch['pi']}, vf={arch['vf']})" in theirs["policy_kwargs"], env_id


@pytest.mark.integration
def test_rl_zoo3_trains_with_the_shipped_hyperparameters(tmp_path):
    pytest.importorskip("rl_zoo3")
    env_id = "ODQuad-GraspTransport-v0"
    command = [
        sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", env_id, "--gym-packages", "odquad_gym",
        "-conf", str(ZOO_FILE.relative_to(ROOT)), "-n", str(ZOO_STEPS), "-f", str(tmp_path), "--seed", "0",
    ]
    result = _run(command, cwd=ROOT, env=_environment(PYTHONPATH=str(ROOT)))
    assert f"total_timesteps | {ZOO_STEPS}" in result.stdout
    folder = tmp_path / "ppo" / f"{env_id}_1"
    assert (folder / f"{env_id}.zip").is_file()
    assert (folder / env_id / "vecnormalize.pkl").is_file()  # our `normalize` entry reached VecNormalize
    # rl-zoo3's own record of what it ran (a Python-tagged OrderedDict dump: read as text, not loaded)
    assert "reward_position_scale: 0.01" in (folder / env_id / "config.yml").read_text()


# ------------------------------------------------------------------ the wheel
INSTALLED_CHECK = """
import json, sys
import gymnasium as gym
import numpy as np
import odquad_gym, odquad_gym.agents as agents
from odquad_gym.config import CONFIG_DIR
ids = {}
for env_id in odquad_gym.ENVIRONMENTS:
    env = gym.make(env_id, action_mode="residual")
    env.reset(seed=0)
    _, reward, terminated, truncated, _ = env.step(np.zeros(env.action_space.shape, np.float32))
    ids[env_id] = bool(np.isfinite(reward) and not terminated)
    env.close()
print(json.dumps({"odquad_gym": odquad_gym.__file__, "agents": agents.__file__, "configs": str(CONFIG_DIR),
                  "ids": ids, "site": [p for p in sys.path if p.endswith("site-packages")][0]}))
"""


@pytest.mark.integration
def test_wheel_installs_and_runs_outside_the_checkout(tmp_path):
    pytest.importorskip("build")
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("needs a git checkout to list the tracked files")
    start = time.perf_counter()
    # 1. the tracked files alone (no build outputs, no runs), built as a release would be: sdist, then the wheel from it
    source = tmp_path / "source"
    tracked = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True).stdout
    for name in filter(None, tracked.decode().split("\0")):
        if (ROOT / name).is_file():
            (source / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / name, source / name)
    dist = tmp_path / "dist"
    build = _run([sys.executable, "-m", "build", "--no-isolation", "--outdir", str(dist), str(source)], tmp_path,
                 _environment())
    assert "Deprecat" not in build.stdout + build.stderr  # e.g. project.license as a table (PEP 639: an SPDX string)
    (wheel,) = dist.glob("odquad_gym-*.whl")
    with zipfile.ZipFile(wheel) as archive:
        names = archive.namelist()
    # one top-level package, the project's own: agents/ is installed as odquad_gym.agents (setup.py)
    assert {name.split("/")[0] for name in names if not name.split("/")[0].endswith(".dist-info")} == {"odquad_gym"}
    assert "odquad_gym/agents/training.py" in names and any(name.endswith("licenses/LICENSE") for name in names)
    # 2. a fresh venv; it sees this interpreter's packages (the dependencies: torch, mujoco, ..., no downloads),
    # the wheel alone goes inside it
    prefix = tmp_path / "venv"
    venv.EnvBuilder(system_site_packages=True, with_pip=True).create(prefix)
    python, scripts = prefix / "bin" / "python", prefix / "bin"
    _run([str(python), "-m", "pip", "install", "--no-index", "--no-deps", "--quiet", str(wheel)], tmp_path,
         _environment())
    # 3. a folder that is no checkout
    work = tmp_path / "user"
    work.mkdir()
    env = _environment(PATH=f"{scripts}{os.pathsep}{os.environ.get('PATH', '')}")
    found = json.loads(_run([str(python), "-c", INSTALLED_CHECK], work, env).stdout.splitlines()[-1])
    for key in ("odquad_gym", "agents", "configs"):
        assert Path(found[key]).is_relative_to(prefix), (key, found[key])  # the wheel's copy, not this checkout
    assert found["ids"] == dict.fromkeys(odquad_gym.ENVIRONMENTS, True)
    assert not (Path(found["site"]) / "agents").exists()  # no top-level agents (e.g. openai-agents' name)
    config = Path(found["configs"]) / "ppo_residual_hover.yaml"
    train = _run(["odquad-train", "--config", str(config), "--total-timesteps", "256", "--no-progress-bar"], work, env)
    (run,) = (work / "runs").iterdir()
    assert (run / "model.zip").is_file() and (run / "comparison" / "comparison.json").is_file()
    assert str(run) in train.stdout  # printed as an absolute path
    evaluate = _run(["odquad-evaluate", "--runs", str(run), "--episodes", "1", "--override", "episode_duration=1.0",
                     "--no-plots"], work, env)
    assert "reward for every row: the training config of run 'ppo_residual_hover'" in evaluate.stdout
    _run(["odquad-record", "--env", "ODQuad-Hover-v0", "--seconds", "0.2", "--width", "64", "--height", "48",
          "--no-progress-bar"], work, env)
    outputs = sorted(p.name for p in (work / "runs").iterdir())
    assert len(outputs) == 3 and outputs[0].startswith("comparison-") and outputs[1].startswith("episode-")
    assert [p.name for p in work.iterdir()] == ["runs"]  # every output under the one output root
    print(f"wheel test: {time.perf_counter() - start:.0f} s")


# ------------------------------------------------------------------ self-contained docs
OUTSIDE_CITATIONS = ("../" + "shared", "SPEC" + ".md", "SPEC" + " §", "the " + "SPEC")  # split: this file is scanned
TEXT_SUFFIXES = {".py", ".md", ".yaml", ".yml", ".toml", ".txt", ".cfg", ""}


def test_no_file_cites_a_document_outside_the_repository():
    """The model's conventions and equations are docs/model.md (with the paper's equation numbers)."""
    paths = [p for p in ROOT.rglob("*") if p.is_file() and p.suffix in TEXT_SUFFIXES]
    skip = ("/.git/", "/build/", ".egg-info/", "/runs/", "/.venv/", "__pycache__")
    found = []
    for path in paths:
        if any(part in f"/{path.relative_to(ROOT).as_posix()}" for part in skip):
            continue
        text = path.read_text(errors="replace")
        found += [f"{path.relative_to(ROOT)}: {c!r}" for c in OUTSIDE_CITATIONS if c in text]
    assert not found, "\n".join(found)
    assert "(52)" in (ROOT / "docs" / "model.md").read_text()


def test_output_root_is_runs_or_the_environment_variable(tmp_path, monkeypatch):
    from odquad_gym import outputs

    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv(outputs.OUTPUT_DIR_ENV, raising=False)
    assert outputs.output_root() == tmp_path / "runs"
    monkeypatch.setenv(outputs.OUTPUT_DIR_ENV, "elsewhere")
    assert outputs.output_root() == tmp_path / "elsewhere"  # absolute, whatever was given
    path = outputs.timestamped("comparison", ".json")
    assert path.parent == tmp_path / "elsewhere" and path.name.startswith("comparison-") and path.suffix == ".json"
    assert not path.parent.exists()  # naming a path creates nothing
