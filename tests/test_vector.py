"""The batched vector env is N single envs: same states, rewards, termination steps and reasons.

Also the paired scalar/batched definitions (the compiled step kernel against the readable
observation/reward/termination code), Gymnasium's VectorEnv conventions and SB3's VecEnv
contract (against DummyVecEnv of the single envs on the same seeds).
"""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import odquad_gym  # noqa: F401
from odquad_gym.envs.step_kernel import HELD
from odquad_gym.rotations import wrap_angle
from odquad_gym.trajectories import evaluate
from odquad_gym.vector import ODQuadVectorEnv
from tests.readable_step import RewardFunction, TrueErrors, observation_values, termination_reason

TOLERANCE = 1e-12
N = 3
# short episodes (autoreset is exercised), every fault on, sensor faults and noise scaling on
FAULTY = {
    "fault_rotor_probability": 0.5, "fault_rotor_start_range": [0.1, 0.5],
    "fault_servo_probability": 0.5, "fault_servo_start_range": [0.1, 0.5],
    "gust_probability": 1.0, "sensor_noise_scale_range": [0.5, 2.0],
    "sensor_noise": {"dropout_probability": 0.05, "outlier_probability": 0.01, "outlier_magnitude": 0.02},
}
CASES = {
    "hover_residual": ("ODQuad-Hover-v0", "residual", {"episode_duration": 1.5}),
    "hover_full": ("ODQuad-Hover-Full-v0", "full", {"episode_duration": 0.2}),  # 100 steps at 500 Hz
    "hover_history": ("ODQuad-Hover-v0", "residual", {"episode_duration": 1.5, "observation_history": 3}),
    "hover_shield": ("ODQuad-Hover-v0", "residual", {"episode_duration": 1.5, "residual_shield_attitude_deg": 3.0,
                                                     "residual_shield_position": 0.05, "residual_shield_hold": 0.1}),
    "track_faults": ("ODQuad-Track-v0", "residual", {"episode_duration": 2.0, **FAULTY}),
    "grasp_through_the_grasp": ("ODQuad-GraspTransport-v0", "residual", {}),
}


def _actions(mode, rng, steps):
    if mode == "full":  # near the hover command, so that some episodes last
        hover = 2.0 * 3.0 / 12.0 - 1.0
        actions = np.full((steps, N, 6), hover) + rng.uniform(-0.05, 0.05, (steps, N, 6))
        actions[..., 4:] = rng.uniform(-0.02, 0.02, (steps, N, 2))
        return actions
    return rng.uniform(-1.0, 1.0, (steps, N, 6))


def _fly_both(env_id, mode, overrides, steps, seed=11, autoreset=AutoresetMode.NEXT_STEP, start_steps=0):
    vector = gym.make_vec(env_id, num_envs=N, action_mode=mode, autoreset_mode=autoreset, **overrides)
    singles = [gym.make(env_id, action_mode=mode, **overrides) for _ in range(N)]
    observations, _ = vector.reset(seed=seed)
    for e, env in enumerate(singles):
        single_observation, _ = env.reset(seed=seed + e)
        assert np.array_equal(single_observation, observations[e])
    return vector, singles, observations


@pytest.mark.parametrize(
    "case",
    # the grasp case flies a whole transport (7 s on 2 cores): CI runs it, the edit loop the three others
    [pytest.param(c, marks=pytest.mark.integration) if c == "grasp_through_the_grasp" else c for c in sorted(CASES)],
)
def test_the_vector_env_is_n_single_envs_with_the_same_seeds(case):
    env_id, mode, overrides = CASES[case]
    steps = 700 if env_id == "ODQuad-GraspTransport-v0" else 160
    vector, singles, _ = _fly_both(env_id, mode, overrides, steps)
    actions = _actions(mode, np.random.default_rng(3), steps)
    finished = [False] * N
    endings, shielded = [], False
    for t, action in enumerate(actions):
        observations, rewards, terminated, truncated, infos = vector.step(action)
        shielded |= bool(infos["shielded"].any())
        for e, env in enumerate(singles):
            if finished[e]:  # NEXT_STEP autoreset: this step resets env e and ignores its action
                observation, _ = env.reset()
                reward, end_terminated, end_truncated = 0.0, False, False
                finished[e] = False
            else:
                observation, reward, end_terminated, end_truncated, info = env.step(action[e])
                finished[e] = end_terminated or end_truncated
                assert infos["termination_reason"][e] == info["termination_reason"]
                assert infos["grasped"][e] == info["grasped"]
                assert infos["shielded"][e] == info["shielded"]
                assert infos["faults"][e] == info["faults"]
                for key in ("pos_error", "att_error", "wrench_true", "baseline_saturation", "applied_action"):
                    assert np.abs(infos[key][e] - info[key]).max() <= TOLERANCE, key
                for term, value in info["reward_terms"].items():
                    assert abs(infos["reward_terms"][term][e] - value) <= TOLERANCE, term
                if finished[e]:
                    endings.append((t, e, info["termination_reason"]))
            assert np.array_equal(observations[e], observation)
            assert abs(rewards[e] - reward) <= TOLERANCE
            assert (terminated[e], truncated[e]) == (end_terminated, end_truncated), (t, e)
            plant_state = vector.unwrapped.envs[e].plant.data.qpos
            assert np.abs(plant_state - env.unwrapped.plant.data.qpos).max() <= TOLERANCE
    assert endings, "the case must end episodes, so that autoreset is tested"
    assert shielded == ("residual_shield_position" in overrides), "a shield case must trip its shield"
    if env_id == "ODQuad-GraspTransport-v0":
        assert any(env.unwrapped.plant.grasped for env in singles)


def test_same_step_autoreset_returns_the_next_episode_and_keeps_the_last():
    env_id, mode, overrides = CASES["hover_residual"]
    vector, singles, _ = _fly_both(env_id, mode, overrides, 0, autoreset=AutoresetMode.SAME_STEP)
    assert vector.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    for _ in range(75):  # 1.5 s at 50 Hz: every env truncates at the last step
        observations, _, terminated, truncated, infos = vector.step(np.zeros((N, 6)))
        last = [env.step(np.zeros(6)) for env in singles]
    assert truncated.all() and not terminated.any()
    assert infos["_final_obs"].all()
    for e, env in enumerate(singles):
        assert np.array_equal(infos["final_obs"][e], last[e][0])
        assert infos["final_info"]["time"][e] == last[e][4]["time"]
        assert np.array_equal(observations[e], env.reset()[0])


def test_the_observation_history_stacks_the_last_steps_newest_first():
    env = gym.make("ODQuad-Hover-v0", observation_history=3)
    width = env.unwrapped.layout.size
    assert env.observation_space.shape == (3 * width,)
    first, _ = env.reset(seed=4)
    assert np.array_equal(first, np.tile(first[:width], 3))  # at reset the first one fills the history
    steps = [first]
    for _ in range(3):
        steps.append(env.step(np.full(6, 0.3, np.float32))[0])
    _, before, oldest = np.split(steps[-1], 3)
    assert np.array_equal(before, steps[-2][:width]) and np.array_equal(oldest, steps[-3][:width])
    single = gym.make("ODQuad-Hover-v0")  # one step's values are those of the env without history
    assert np.array_equal(single.reset(seed=4)[0], first[:width])


def test_the_step_kernel_is_the_readable_observation_reward_and_termination():
    """The step kernel (compiled, batched, the one definition) against the readable oracle of its spec."""
    # every reward weight non-zero, so that each term is compared with a value
    env = gym.make("ODQuad-Track-v0", sensor_noise_scale_range=[1.0, 3.0], reward_action_size_weight=0.2,
                   reward_termination_penalty=1.0)
    base = env.unwrapped
    env.reset(seed=4)
    reward_function = RewardFunction(base.config, base.params)
    previous = np.zeros(6)
    rng = np.random.default_rng(0)
    for _ in range(60):
        action = rng.uniform(-1, 1, 6)
        observation, reward, terminated, _, info = env.step(action)
        loop = base.loop
        reference = evaluate(loop.trajectory, loop.time)
        ahead = evaluate(loop.trajectory, loop.time + base.config["lookahead"])
        held = base.world.held
        baseline = 2.0 * (info["baseline_action"] - base.loop.actuator_lower) / (
            base.loop.actuator_upper - base.loop.actuator_lower
        ) - 1.0
        values = observation_values(loop.measurement, reference, ahead, loop.joint_reference,
                                    HELD.view(held, "WRENCH"), baseline, np.clip(action, -1, 1))
        assert np.abs(base.layout.pack(values) - observation).max() <= 1e-6  # float32
        q = base.plant.positions()
        errors = TrueErrors(reference.position - q[0:3], wrap_angle(reference.attitude - q[3:6]),
                            loop.joint_reference - q[6:8], float(q[2]), True, base.world.vehicle_in_contact())
        assert termination_reason(errors, base.config) == info["termination_reason"]
        terms = reward_function.terms(errors, loop.period_summary(base.control_steps_per_action).applied_mean, np.clip(action, -1, 1), previous,
                                      terminated)
        assert terms["action_size"] < 0.0
        for name, value in terms.items():
            assert abs(info["reward_terms"][name] - value) <= TOLERANCE, name
        assert abs(reward - sum(terms.values())) <= TOLERANCE
        previous = np.clip(action, -1, 1)
        if terminated:
            break


# every termination reason (reward.TERMINATION_REASONS) forced, from the config where one can be:
# (config overrides, full-mode action, what is done to each env's MjData after the reset)
FALL = np.array([-1.0, -1.0, -1.0, -1.0, 0.0, 0.0])  # no thrust: the vehicle drops to the ground
HOLD = np.array([2.0 * 3.0 / 12.0 - 1.0] * 4 + [0.0, 0.0])  # about the hover thrust
MJ_MAXVAL = 1e10  # MuJoCo's bound on a state value; above it mj_step warns (mjWARN_BADQVEL)
FORCED = {
    "crash": ({"min_height": 5.0}, HOLD, None),  # the platform starts below the "ground" at 5 m
    "position_error": ({"max_position_error": 1e-4}, HOLD, None),  # the initial offset is up to 5 cm
    "attitude_error": ({"max_attitude_error_deg": 1e-3}, HOLD, None),  # ... and up to 3 deg
    "collision": ({"min_height": -10.0, "max_position_error": 100.0, "max_attitude_error_deg": 180.0}, FALL, None),
    "plant_instability": ({}, HOLD, "unbounded velocity"),
    "non_finite_state": ({}, HOLD, "non-finite state"),
}


@pytest.mark.parametrize("reason", sorted(FORCED))
def test_every_termination_reason_is_the_same_in_both_envs(reason, monkeypatch):
    """Each reason ends the single env and the vector env's worlds at the same step, with the same
    reason, reward and observation (2 worlds: the batch's compiled period, and the single env's own)."""
    from odquad_gym.envs.reward import TERMINATION_REASONS
    from odquad_gym.fast.batch import BatchedClosedLoop

    assert set(FORCED) == set(TERMINATION_REASONS)
    overrides, action, damage = FORCED[reason]
    env_id, worlds = "ODQuad-Hover-Full-v0", 2
    if damage == "non-finite state":
        # MuJoCo catches every non-finite value it meets (a warning: plant_instability), so a
        # state that diverges unnoticed is made by hand, after the period, in both envs alike
        run = BatchedClosedLoop.run

        def diverging(self, n_steps, modes, policy_inputs, active):
            period = run(self, n_steps, modes, policy_inputs, active)
            for e in np.flatnonzero(active):
                self.loops[e].plant.data.qvel[0] = np.nan
            return period

        monkeypatch.setattr(BatchedClosedLoop, "run", diverging)
    vector = gym.make_vec(env_id, num_envs=worlds, action_mode="full", **overrides)
    singles = [gym.make(env_id, action_mode="full", **overrides) for _ in range(worlds)]
    vector.reset(seed=3)
    for e, env in enumerate(singles):
        env.reset(seed=3 + e)
    if damage == "unbounded velocity":
        for data in [*vector.unwrapped.datas, *(env.unwrapped.data for env in singles)]:
            data.qvel[0] = 10.0 * MJ_MAXVAL
    endings = {}
    for step in range(1, 400):  # the fall takes about 0.45 s, 225 steps at 500 Hz
        observations, rewards, terminated, truncated, infos = vector.step(np.stack([action] * worlds))
        for e, env in enumerate(singles):
            if e in endings:
                continue
            observation, reward, single_terminated, single_truncated, info = env.step(action)
            assert np.array_equal(observations[e], observation), (step, e)
            assert rewards[e] == reward and (terminated[e], truncated[e]) == (single_terminated, single_truncated)
            assert infos["termination_reason"][e] == info["termination_reason"]
            if single_terminated:
                endings[e] = (step, info["termination_reason"])
        if len(endings) == worlds:
            break
    assert [endings[e][1] for e in range(worlds)] == [reason] * worlds, endings


def test_gymnasium_vector_conventions():
    vector = gym.make_vec("ODQuad-Hover-v0", num_envs=4)
    assert isinstance(vector, ODQuadVectorEnv)  # the registry's vector_entry_point is the default
    assert vector.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    observations, infos = vector.reset(seed=0)
    assert vector.observation_space.contains(observations)
    assert set(infos) >= {"pos_error", "_pos_error", "reward_terms", "faults", "_faults"}
    again, _ = gym.make_vec("ODQuad-Hover-v0", num_envs=4).reset(seed=0)
    assert np.array_equal(again, observations)  # reset(seed) is reproducible
    vector.action_space.seed(0)
    wrapped = gym.wrappers.vector.RecordEpisodeStatistics(gym.wrappers.vector.NormalizeObservation(vector))
    wrapped.reset(seed=1)
    for _ in range(3):
        observations, rewards, terminated, truncated, infos = wrapped.step(vector.action_space.sample())
    assert observations.shape == (4, 44) and rewards.shape == (4,) and rewards.dtype == np.float64
    assert terminated.dtype == bool and truncated.dtype == bool
    assert infos["pos_error"].shape == (4, 3) and infos["_pos_error"].all()
    assert infos["reward_terms"]["position"].shape == (4,)
    wrapped.close()


@pytest.mark.parametrize("bad", [np.zeros((2, 6)), np.full((4, 6), np.nan), np.full((4, 6), "0.1"), "x"])
def test_a_bad_action_batch_is_one_clear_error_and_moves_nothing(bad):
    vector = gym.make_vec("ODQuad-Hover-v0", num_envs=4)
    vector.reset(seed=0)
    before = [env.loop.time for env in vector.unwrapped.envs]
    with pytest.raises(ValueError, match="actions"):
        vector.step(bad)
    assert [env.loop.time for env in vector.unwrapped.envs] == before
    vector.step(np.zeros((4, 6)))  # still steps


@pytest.mark.parametrize("arguments", [{"num_envs": 0}, {"num_envs": True}, {"num_envs": 2, "autoreset_mode": "x"},
                                       {"num_envs": 2, "not_a_key": 1}, {"num_envs": 2, "render_mode": "human"}])
def test_bad_vector_arguments_are_value_errors(arguments):
    with pytest.raises(ValueError):
        gym.make_vec("ODQuad-Hover-v0", vectorization_mode="vector_entry_point", **arguments)


def test_the_sb3_adapter_is_dummy_vec_env_of_the_single_envs():
    from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecNormalize

    from agents.vec_env import BatchedVecEnv

    overrides = {"episode_duration": 0.6}
    batched = VecNormalize(VecMonitor(BatchedVecEnv("ODQuad-Hover-v0", N, "residual", overrides)))
    dummy = VecNormalize(VecMonitor(DummyVecEnv(
        [lambda: gym.make("ODQuad-Hover-v0", action_mode="residual", **overrides) for _ in range(N)]
    )))  # fmt: skip
    for venv in (batched, dummy):
        venv.seed(5)
    observations = [venv.reset() for venv in (batched, dummy)]
    assert np.array_equal(*observations)
    rng = np.random.default_rng(2)
    ended = 0
    for _ in range(70):  # two episodes of 30 steps
        action = rng.uniform(-1, 1, (N, 6)).astype(np.float32)
        (obs_b, rew_b, done_b, info_b), (obs_d, rew_d, done_d, info_d) = (venv.step(action) for venv in (batched, dummy))
        assert np.array_equal(obs_b, obs_d) and np.allclose(rew_b, rew_d, rtol=0, atol=1e-6)
        assert np.array_equal(done_b, done_d)
        for b, d in zip(info_b, info_d):
            assert b.keys() >= d.keys() - {"episode"} and b["TimeLimit.truncated"] == d["TimeLimit.truncated"]
            if "terminal_observation" in d:
                ended += 1
                assert np.array_equal(b["terminal_observation"], d["terminal_observation"])
                assert b["episode"]["l"] == d["episode"]["l"] and abs(b["episode"]["r"] - d["episode"]["r"]) < 1e-5
    assert ended == 2 * N
    assert batched.get_attr("policy_rate_hz") == [50] * N
    batched.close()
    dummy.close()


@pytest.mark.integration  # the comparison of agents/ (a minute of episodes on 2 cores)
def test_the_batched_evaluation_runs_the_same_episodes_as_one_by_one():
    import io

    from agents.comparison import compare

    options = {"env_id": "ODQuad-Hover-v0", "episodes": 5, "seed": 3, "plots": False, "full_baseline": True,
               "overrides": {"episode_duration": 2.0}}
    single, batched = (compare([], stream=io.StringIO(), vec_env=mode, num_envs=2, **options)
                       for mode in ("dummy", "batched"))
    for name, entry in single["agents"].items():
        assert entry["episodes"] == batched["agents"][name]["episodes"], name


@pytest.mark.parametrize(("env_id", "steps"), [("ODQuad-GraspTransport-v0", 120), ("ODQuad-Hover-Full-v0", 1200)])
def test_the_batch_without_the_compiled_mujoco_call_steps_the_same(env_id, steps):
    """Where MuJoCo's C function cannot be reached, the batch steps each loop from Python (each loop's
    own reference_rows and noise_rows): the same results as the compiled batch, which reads the
    rows from the stacked tables by cursor; 2.4 s, so both tables are refilled twice."""
    envs = [gym.make_vec(env_id, num_envs=2) for _ in range(2)]
    envs[1].unwrapped.batch.compiled = False
    for env in envs:
        env.reset(seed=8)
    rng = np.random.default_rng(1)
    for _ in range(steps):
        action = rng.uniform(-0.2, 0.2, (2, 6)) + (0.0 if "Full" not in env_id else HOLD)
        (obs_a, rew_a, *_), (obs_b, rew_b, *_) = (env.step(action) for env in envs)
        assert np.array_equal(obs_a, obs_b) and np.array_equal(rew_a, rew_b)
