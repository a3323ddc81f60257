"""The shipped policies (zoo/) load in a line and fly, with no training."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pytest

from agents import load_policy
from agents.comparison import compare

pytestmark = pytest.mark.integration  # torch and SB3

ZOO = Path(__file__).resolve().parent.parent / "zoo"
SHIPPED = sorted(path.parent for path in ZOO.glob("*/seed_*/run.json"))
SAFE_FILES = {"policy.pt", "vecnormalize.npz", "config.yaml", "run.json", "command.txt"}


def test_the_zoo_ships_five_seeds_per_policy_in_safe_formats_only():
    names = {path.parent.name for path in SHIPPED}
    assert names, "no shipped policy under zoo/"
    for name in names:
        assert len([p for p in SHIPPED if p.parent.name == name]) >= 5, name
    for folder in SHIPPED:
        assert {p.name for p in folder.iterdir()} <= SAFE_FILES, folder
        assert "trial" in (folder / "command.txt").read_text()  # the command that trained it


# the first seed of each shipped set: residual and full actions, each task
@pytest.mark.parametrize("folder", [p for p in SHIPPED if p.name == "seed_0"], ids=lambda p: f"{p.parent.name}/{p.name}")
def test_a_shipped_policy_loads_and_flies_an_episode(folder):
    policy = load_policy(folder)
    env = policy.make_env()
    assert env.spec.id == policy.gym_id  # the run's task in its action mode (a full-mode run: the -Full-v0 id)
    assert policy.gym_id.startswith(json.loads((folder / "run.json").read_text())["env_id"].removesuffix("-v0"))
    obs, _ = env.reset(seed=1000)
    steps, terminated, truncated = 0, False, False
    corrections = []
    while not (terminated or truncated):
        action = policy(obs)
        assert action.shape == env.action_space.shape and env.action_space.contains(action)
        corrections.append(np.abs(action).max())
        obs, _, terminated, truncated, _ = env.step(action)
        steps += 1
    assert truncated and not terminated and steps == env.unwrapped.max_episode_steps
    assert max(corrections) > 1e-3  # a trained policy, not the zero action of an untrained residual
    env.close()


def test_the_controller_rows_fly_the_plant_the_runs_were_trained_on(tmp_path):
    """Paired changes need one plant: a mismatch-trained run's controller rows fly the mismatch too."""
    folder = ZOO / "ppo_residual_hover_mismatch" / "seed_0"
    result = compare([folder], episodes=1, seed=1000, out=tmp_path, plots=False, stream=io.StringIO())
    assert result["plant_overrides"] == {"model_mismatch": {"enabled": True}}
    for name in ("analytic", "analytic_no_comp", "seed_0"):
        assert result["agents"][name]["env_overrides"]["model_mismatch"] == {"enabled": True}, name


def test_the_readme_policy_snippet_runs_as_written(monkeypatch):
    """The README's load-a-policy block, verbatim, from the repo root."""
    import re

    readme = (ZOO.parent / "README.md").read_text()
    section = readme[readme.index("A shipped policy loads in a line"):]
    code = re.search(r"```python\n(.*?)```", section, re.DOTALL).group(1)
    monkeypatch.chdir(ZOO.parent)
    namespace: dict = {}
    exec(compile(code, "README.md policy snippet", "exec"), namespace)  # noqa: S102 - the README's own code
    assert namespace["obs"].shape == (44,) and not namespace["terminated"]


def test_record_flies_a_shipped_policy_on_its_own_env(tmp_path, capsys):
    """``odquad_gym.envs.record --policy`` finds the agents' loader through its entry point and flies the policy."""
    from odquad_gym.envs import record

    folder = ZOO / "ppo_residual_hover_mismatch" / "seed_0"
    policy = record.load_policy(folder)  # the entry point's loader: the same policy as agents.load_policy
    assert policy.gym_id == "ODQuad-Hover-v0" and policy.gym_kwargs["model_mismatch"] == {"enabled": True}
    actions = []

    def flying(obs):
        actions.append(policy(obs))
        return actions[-1]

    frames = record.record(policy.gym_id, tmp_path / "policy.gif", seconds=0.2, every=1, width=32, height=24,
                           progress_bar=False, env_kwargs=policy.gym_kwargs, policy=flying)
    assert frames == len(actions) + 1 == 11  # the reset frame and one per 50 Hz step
    assert max(np.abs(action).max() for action in actions) > 1e-3  # the trained residual, not the zero action
    out = tmp_path / "cli.gif"
    record.main(["--policy", str(folder), "--seconds", "0.1", "--out", str(out), "--width", "32", "--height", "24",
                 "--no-progress-bar"])
    # the GIF keeps one frame in 2 by default: the reset frame and 2 of the 5 steps
    assert out.is_file() and "3 frames" in capsys.readouterr().out
    with pytest.raises(SystemExit) as exit_info:
        record.main(["--policy", str(tmp_path), "--out", str(tmp_path / "x.gif")])  # no run folder: one line
    assert exit_info.value.code == 2
