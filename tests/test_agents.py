"""agents/: the baseline agent, the comparison (agents.evaluate), run-folder errors, atomic writes, configs.

Episodes are short (``episode_duration`` overrides); nothing here trains a policy
(tests/test_training.py does).
"""

from __future__ import annotations

import copy
import io
import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml

import odquad_gym  # noqa: F401 - registers the envs
from agents import BaselineAgent, IncompatibleRunError, RunFolderError
from agents import comparison as ev
from agents import evaluate as evaluate_cli
from agents import run_folder as rf
from agents.config import CONFIG_DIR, DEFAULT_CONFIG, SCHEMA, load_config, validate_config
from odquad_gym import outputs

# the agents stack end to end (training runs, run folders, sweeps): CI runs it, the edit loop skips it
pytestmark = pytest.mark.integration

HOVER = "ODQuad-Hover-v0"
SHORT = {"episode_duration": 0.5}  # 25 policy steps
SHIPPED = sorted(CONFIG_DIR.glob("ppo_*.yaml"))


def make(mode: str = "residual", env_id: str = HOVER, **overrides) -> gym.Env:
    return gym.make(env_id, action_mode=mode, **{**SHORT, **overrides})


def zero_action_episode(env: gym.Env, seed: int) -> dict:
    """The scenario's metrics computed by hand from a zero-action episode on a single env (the analytic controller)."""
    env.reset(seed=seed)
    total, pos, att, joint, thrust, done = 0.0, [], [], [], 0.0, False
    while not done:
        _, reward, terminated, truncated, info = env.step(np.zeros(6, np.float32))
        total += float(reward)
        pos.append(np.linalg.norm(info["pos_error"]))
        att.append(np.linalg.norm(info["att_error"]))
        joint.append(np.linalg.norm(info["joint_error"]))
        thrust += float(np.sum(info["applied_action"][:4]))
        done = terminated or truncated
    rms = lambda x: float(np.sqrt(np.mean(np.square(x))))
    return {"steps": len(pos), "success": not terminated, "return": total, "pos_rms_mm": 1e3 * rms(pos),
            "pos_max_mm": 1e3 * max(pos), "att_rms_deg": np.degrees(rms(att)), "att_max_deg": np.degrees(max(att)),
            "joint_rms_deg": np.degrees(rms(joint)), "energy_Ns": thrust * env.unwrapped.dt}


def matches(episode: dict, by_hand: dict) -> bool:
    return all(episode[key] == pytest.approx(value, rel=1e-9, abs=1e-12) for key, value in by_hand.items())


def episodes_of(agent, mode: str = "residual", episodes: int = 1, seed: int = 7, num_envs: int = 1, **overrides):
    """``agents.comparison.evaluate_agent`` on a vector env of ``num_envs`` (1: one episode at a time)."""
    from gymnasium.vector import AutoresetMode

    from agents.vec_env import make_vector

    vector = make_vector(HOVER, mode, {**SHORT, **overrides}, None, num_envs, AutoresetMode.DISABLED)
    try:
        return ev.evaluate_agent(vector, agent, episodes, seed)
    finally:
        vector.close()


# ------------------------------------------------------------------ baseline agent
def test_baseline_agent_residual_is_zero_for_single_and_batched_obs():
    agent = BaselineAgent("residual")
    single, state = agent.predict(np.ones(44, np.float32))
    batch, _ = agent.predict(np.ones((5, 44), np.float32), state=None, episode_start=np.ones(5, bool))
    assert state is None
    assert single.shape == (6,) and single.dtype == np.float32 and not single.any()
    assert batch.shape == (5, 6) and not batch.any()
    with pytest.raises(ValueError, match="observation"):
        agent.predict(np.ones((2, 3, 44)))
    with pytest.raises(ValueError, match="action_mode"):
        BaselineAgent("hybrid")


def test_baseline_agent_full_replays_the_observed_baseline_command():
    env = make("full")
    agent = BaselineAgent.from_env(env)
    assert agent.action_mode == "full" and agent.baseline_slice == env.unwrapped.layout.slices["baseline_command"]
    observation, _ = env.reset(seed=3)
    for _ in range(3):
        action, _ = agent.predict(observation)
        observation, _, _, _, info = env.step(action)
        # obs baseline_command = the controller's last command of the period, mapped affinely onto [-1, 1]
        u = info["baseline_action"]
        expected = np.concatenate([2.0 * u[:4] / 12.0 - 1.0, u[4:] / 7.0])
        replay, _ = agent.predict(observation)
        np.testing.assert_allclose(replay, np.clip(expected, -1, 1), atol=1e-6)
    batch, _ = agent.predict(np.stack([observation, observation]))
    np.testing.assert_array_equal(batch[0], replay)
    env.close()


def test_baseline_agent_episode_equals_zero_action_episode_bit_for_bit():
    class Zero:
        def predict(self, observation, deterministic=True):
            return np.zeros((len(observation), 6), np.float32), None

    env = make()
    by_agent = episodes_of(BaselineAgent.from_env(env), episodes=3, num_envs=2)
    assert [e.to_json() for e in by_agent] == [e.to_json() for e in episodes_of(Zero(), episodes=3, num_envs=2)]
    assert [e.to_json() for e in by_agent] == [e.to_json() for e in episodes_of(Zero(), episodes=3)]  # 2 at a time or 1
    assert by_agent[0].steps == 25 and by_agent[0].success
    assert matches(by_agent[0].to_json(), zero_action_episode(env, seed=7))
    env.close()


def test_comparison_rows_reproduce_the_controller_with_and_without_compensation(tmp_path):
    comparison = ev.compare([], env_id=HOVER, episodes=2, seed=50, overrides=SHORT, out=tmp_path, stream=io.StringIO())
    agents = comparison["agents"]
    assert list(agents) == [ev.ANALYTIC, ev.ANALYTIC_NO_COMP]
    for name, compensation in ((ev.ANALYTIC, True), (ev.ANALYTIC_NO_COMP, False)):
        env = make(wrench_compensation=compensation)
        expected = [zero_action_episode(env, 50 + i) for i in range(2)]
        env.close()
        assert all(matches(episode, hand) for episode, hand in zip(agents[name]["episodes"], expected, strict=True))
    assert comparison["seeds"] == [50, 51]
    assert agents[ev.ANALYTIC]["delta_vs_analytic_pct"]["pos_rms_mm"] == 0.0
    saved = json.loads((tmp_path / "comparison.json").read_text())
    assert saved["agents"][ev.ANALYTIC]["summary"]["episodes"] == 2
    for png in ("comparison.png", "errors_first_episode.png"):
        assert (tmp_path / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(tmp_path.glob(".*.tmp"))


def test_wrench_compensation_removes_the_payload_error_in_the_loaded_hover():
    # grasp at 10 s, lift 12-15 s, loaded hover from 15 s: the README's case-study effect
    comparison = ev.compare(
        [],
        env_id="ODQuad-GraspTransport-v0",
        episodes=1,
        seed=0,
        overrides={"episode_duration": 17.0},
        skip_seconds=15.5,
        plots=False,
        stream=io.StringIO(),
    )
    with_comp = comparison["agents"][ev.ANALYTIC]["summary"]
    without = comparison["agents"][ev.ANALYTIC_NO_COMP]["summary"]
    assert with_comp["success"] == 100.0
    assert with_comp["pos_max_mm"] < 20.0
    assert without["pos_rms_mm"] > 2.0 * with_comp["pos_rms_mm"]
    assert comparison["agents"][ev.ANALYTIC_NO_COMP]["delta_vs_analytic_pct"]["pos_rms_mm"] > 100.0


def test_full_interface_baseline_row_is_measured_on_request():
    comparison = ev.compare(
        [], env_id=HOVER, episodes=1, seed=1, overrides=SHORT, full_baseline=True, plots=False, stream=io.StringIO()
    )
    row = comparison["agents"][ev.ANALYTIC_FULL]
    assert row["action_mode"] == "full" and row["summary"]["episodes"] == 1
    table = ev.format_table(comparison)
    assert ev.ANALYTIC_FULL in table and "pos RMS" in table


def test_comparison_table_fits_the_terminal_with_a_long_run_name():
    comparison = ev.compare([], env_id=HOVER, episodes=1, seed=1, overrides=SHORT, plots=False, stream=io.StringIO())
    long_name = "ppo_residual_grasp_fine_with_a_long_suffix-20250101-120000"
    comparison["agents"][long_name] = comparison["agents"][ev.ANALYTIC_NO_COMP]
    table = ev.format_table(comparison)
    assert max(len(line) for line in table.splitlines()) <= ev.TABLE_WIDTH
    assert "reward for every row: the env's defaults" in table
    assert long_name[:10] in table and long_name[-6:] in table


# ------------------------------------------------------------------ run folder errors
def fake_run(folder: Path, mode: str = "residual", **changes) -> Path:
    """A run folder with a correct manifest for ``mode`` (and ``changes``) but no trained files."""
    env = make(mode)
    manifest = {
        "format": rf.MANIFEST_FORMAT,
        "env_id": HOVER,
        "env_version": "v0",
        "action_mode": mode,
        "env_overrides": dict(SHORT),
        "max_episode_steps": None,
        "normalize_obs": True,
        "signature": outputs.to_jsonable(rf.env_signature(env)),
        "num_timesteps": 0,
        "versions": {},
    }
    env.close()
    for key, value in changes.items():
        manifest[key] = value
    outputs.write_json(folder / rf.MANIFEST_FILE, manifest)
    return folder


def expect_cli_error(argv, capsys, match: str) -> None:
    assert evaluate_cli.main(argv) == 2
    captured = capsys.readouterr()
    assert match in captured.err
    assert "Traceback" not in captured.err + captured.out


def test_missing_run_folder_is_a_clear_error(tmp_path, capsys):
    with pytest.raises(RunFolderError, match="does not exist"):
        ev.compare([tmp_path / "nope"], episodes=1)
    (tmp_path / "empty").mkdir()
    with pytest.raises(RunFolderError, match="no run.json"):
        ev.compare([tmp_path / "empty"], episodes=1)
    expect_cli_error(
        ["--runs", str(tmp_path / "nope"), "--episodes", "1", "--out", str(tmp_path / "o")], capsys, "does not exist"
    )


def test_corrupt_run_folder_is_a_clear_error(tmp_path, capsys):
    bad_json = tmp_path / "bad_json"
    bad_json.mkdir()
    (bad_json / rf.MANIFEST_FILE).write_text('{"format": 1, "env_id": ')
    with pytest.raises(RunFolderError, match="run.json is corrupt"):
        ev.compare([bad_json], episodes=1)

    no_model = fake_run(tmp_path / "no_model")
    with pytest.raises(RunFolderError, match="has no policy.pt"):
        ev.compare([no_model], episodes=1)

    bad_policy = fake_run(tmp_path / "bad_policy")
    (bad_policy / rf.POLICY_FILE).write_bytes(b"PK\x03\x04 this is not a zip")
    with pytest.raises(RunFolderError, match="policy.pt is not a readable weights file"):
        ev.compare([bad_policy], episodes=1)
    expect_cli_error(
        ["--runs", str(bad_policy), "--episodes", "1", "--out", str(tmp_path / "o")],
        capsys,
        "not a readable weights file",
    )

    bad_model = fake_run(tmp_path / "bad_model")  # a folder of an older version: SB3's zip only
    (bad_model / rf.MODEL_FILE).write_bytes(b"PK\x03\x04 this is not a zip")
    with pytest.raises(RunFolderError, match="pass --trust-pickle"):
        ev.compare([bad_model], episodes=1)
    with pytest.raises(RunFolderError, match="model.zip is not a readable SB3 PPO model"):
        ev.compare([bad_model], episodes=1, trust_pickle=True)


def test_incompatible_run_is_refused(tmp_path, capsys):
    env = make()
    signature = outputs.to_jsonable(rf.env_signature(env))
    env.close()
    changed = copy.deepcopy(signature)
    changed["observation"]["blocks"][0] = ["pos_error_world", 3, 0.2]
    changed["observation"]["size"] = 47
    layout = fake_run(tmp_path / "layout", signature=changed)
    with pytest.raises(IncompatibleRunError, match="observation layout differs"):
        ev.compare([layout], episodes=1)
    expect_cli_error(
        ["--runs", str(layout), "--episodes", "1", "--out", str(tmp_path / "o")],
        capsys,
        "incompatible with the installed environment",
    )

    version = fake_run(tmp_path / "version", env_id="ODQuad-Hover-v9", env_version="v9")
    with pytest.raises(IncompatibleRunError, match="env version v9"):
        ev.compare([version], env_id=HOVER, episodes=1)
    assert issubclass(IncompatibleRunError, RunFolderError) and issubclass(RunFolderError, ValueError)


# ------------------------------------------------------------------ atomic writes
def test_atomic_write_replaces_whole_files_and_leaves_no_temporaries(tmp_path, monkeypatch):
    target = tmp_path / "sub" / "file.json"
    outputs.write_json(target, {"a": np.float32(1.5), "b": np.arange(3)})
    assert json.loads(target.read_text()) == {"a": 1.5, "b": [0, 1, 2]}

    def crash(*args):
        raise OSError("disk full")

    monkeypatch.setattr(rf.os, "replace", crash)
    with pytest.raises(OSError, match="disk full"):
        outputs.atomic_write(target, "half")
    monkeypatch.undo()
    assert json.loads(target.read_text()) == {"a": 1.5, "b": [0, 1, 2]}  # untouched
    assert sorted(p.name for p in target.parent.iterdir()) == ["file.json"]  # no temporary left

    class Exploding:
        def save(self, buffer):
            buffer.write(b"PK partial")
            raise RuntimeError("serialization failed")

    (tmp_path / rf.MODEL_FILE).write_bytes(b"old model")
    with pytest.raises(RuntimeError):  # how save_artifacts writes SB3's zip: model.save into the atomic write
        outputs.atomic_write(tmp_path / rf.MODEL_FILE, Exploding().save)
    assert (tmp_path / rf.MODEL_FILE).read_bytes() == b"old model"
    assert oct(target.stat().st_mode & 0o777) != oct(0o600)  # umask permissions, not mkstemp's 0600


# ------------------------------------------------------------------ configs
def test_shipped_configs_validate_and_are_fully_explicit():
    names = {p.name for p in SHIPPED}
    assert {
        "ppo_residual_grasp.yaml",
        "ppo_residual_track.yaml",
        "ppo_full_grasp.yaml",
        "ppo_residual_hover.yaml",
        "ppo_residual_hover_mismatch.yaml",
    } <= names
    for path in SHIPPED:
        raw = yaml.safe_load(path.read_text())
        assert set(raw) == set(SCHEMA), path.name
        config = load_config(path)
        assert config["env_id"] in gym.registry
    # the main job (python train.py): the residual on a plant the controller does not know
    default = load_config(DEFAULT_CONFIG)
    assert default["env_id"] == "ODQuad-Hover-v0" and default["action_mode"] == "residual"
    assert default["env_overrides"]["model_mismatch"]["enabled"] is True


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"learning_rat": 3e-4}, "learning_rat: unknown key"),
        ({"learning_rate": -1.0}, "learning_rate"),
        ({"learning_rate": "3e-4"}, "learning_rate: '3e-4' is a string"),
        ({"learning_rate": {"type": "cosine", "initial": 1e-3}}, "learning_rate.type"),
        ({"learning_rate": {"type": "linear", "initial": 1e-3}}, "learning_rate.final: missing key"),
        ({"clip_range": {"type": "constant", "value": 0.2, "extra": 1}}, "clip_range.extra: unknown key"),
        (
            {
                "policy_kwargs": {
                    "net_arch": [64, "x"],
                    "activation_fn": "tanh",
                    "log_std_init": 0.0,
                    "ortho_init": True,
                }
            },
            r"policy_kwargs.net_arch\[1\]",
        ),
        (
            {"policy_kwargs": {"net_arch": [64], "activation_fn": "sigmoid", "log_std_init": 0.0, "ortho_init": True}},
            "policy_kwargs.activation_fn",
        ),
        ({"normalize": {"obs": True, "reward": "yes", "clip_obs": 10.0, "clip_reward": 10.0}}, "normalize.reward"),
        ({"eval": {"freq": 10, "episodes": 1, "deterministic": True}}, "eval.seed: missing key"),
        ({"vec_env": "ray"}, "vec_env"),
        ({"action_mode": "hybrid"}, "action_mode"),
        ({"env_id": "ODQuad-Fly-v0"}, "env_id"),
        ({"n_envs": 0}, "n_envs"),
        ({"n_steps": True}, "n_steps"),
        ({"batch_size": 100000}, "batch_size"),
        ({"policy_init": {"action_net_gain": 0.01, "action_net_bias": [0.0] * 5}}, "policy_init.action_net_bias"),
    ],
)
def test_config_errors_name_the_key(change, match):
    raw = yaml.safe_load((CONFIG_DIR / "ppo_residual_hover.yaml").read_text())
    raw.update(change)
    with pytest.raises(ValueError, match=match):
        validate_config(raw)


def test_missing_config_key_is_named():
    raw = yaml.safe_load((CONFIG_DIR / "ppo_residual_hover.yaml").read_text())
    del raw["gae_lambda"]
    with pytest.raises(ValueError, match="gae_lambda: missing key"):
        validate_config(raw)


def test_training_curves_of_a_folder_without_events_is_refused(tmp_path):
    from agents import curves

    assert curves.main(["--runs", str(tmp_path), "--out", str(tmp_path / "c.png")]) == 2


def test_curves_step_axis_labels_do_not_overlap():
    """A 1M-step run: tick labels 0..1M, no "1e6" offset text drawn over the axis label, labels apart."""
    import itertools

    import matplotlib.pyplot as plt

    from agents.curves import draw

    steps = list(range(0, 1_000_001, 50_000))
    curve = {"steps": steps, "wall_s": [s / 1000 for s in steps], "value": [float(s) for s in steps]}
    figure = draw({"run": {"train": curve, "eval": curve}})
    figure.canvas.draw()
    axis = figure.axes[0].xaxis
    assert axis.get_offset_text().get_text() == ""
    assert {"200k", "1M"} <= {t.get_text() for t in axis.get_ticklabels()}
    renderer = figure.canvas.get_renderer()
    boxes = [t.get_window_extent(renderer) for t in axis.get_ticklabels() if t.get_text()]
    assert all(a.x1 < b.x0 for a, b in itertools.pairwise(boxes))  # tick labels side by side, none overlapping
    assert not any(box.overlaps(axis.label.get_window_extent(renderer)) for box in boxes)
    plt.close(figure)


def test_agents_bench_adds_the_ppo_row_to_the_simulator_table():
    """The PPO row lives with the agents (odquad_gym.bench imports nothing above the envs) and still prints."""
    from agents import bench as agents_bench
    from odquad_gym import bench

    ppo = agents_bench.ppo_steps_per_s(CONFIG_DIR / "ppo_residual_hover.yaml", rollouts=1)
    assert ppo["ppo_steps_per_s"] > 0 and 0 < ppo["ppo_rollout_fraction"] <= 1
    table = bench.format_table({**ppo, "env_steps_per_s": 1000.0}, agents_bench.PPO_ROWS)
    assert "ppo_steps_per_s" in table and "ppo_rollout_fraction" in table
    assert "ppo" not in bench.build_parser().format_help()  # the simulator benchmark knows no PPO
    assert "ppo" in bench.build_parser((*bench.SKIPPABLE, "ppo")).format_help()


def test_the_controller_flies_the_full_action_interface_at_its_default_rate():
    """Through the interface (its own command held over the period) the controller holds
    these hovers at the full mode's 500 Hz. (The former baseline lost them at 50 Hz, which
    chose that rate; the baseline with the rotor-lag lead holds them at 50 Hz too.)"""
    import gymnasium as gym

    def lost(rate_hz: int) -> int:
        env = gym.make("ODQuad-Hover-Full-v0", policy_rate_hz=rate_hz, episode_duration=4.0)
        agent = BaselineAgent.from_env(env)
        losses = 0
        for seed in range(3):
            observation, _ = env.reset(seed=seed)
            done = False
            while not done:
                observation, _, terminated, truncated, _ = env.step(agent.predict(observation)[0])
                done = terminated or truncated
            losses += bool(terminated)
        return losses

    assert gym.make("ODQuad-Hover-Full-v0").unwrapped.policy_rate_hz == 500
    assert lost(500) == 0
