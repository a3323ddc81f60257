"""N ODQuad envs of one id stepped together: a Gymnasium 1.x ``VectorEnv`` over one compiled call.

Registered as every id's ``vector_entry_point``::

    envs = gym.make_vec("ODQuad-GraspTransport-v0", num_envs=16, vectorization_mode="vector_entry_point",
                        action_mode="residual", **config_overrides)

(``gym.make_vec`` picks it by default for these ids.) Composition, not a new env: the
vector env holds N :class:`~odquad_gym.envs.odquad_env.ODQuadEnv` (each with its own
MuJoCo plant, task, faults and generators) and steps them as the single env does, with
the hot part batched:

* the plant-side changes of the period (faults, wind) and the action mapping, per env
  (:meth:`ODQuadEnv.begin_period`);
* the control period of all N envs: one call of
  :class:`~odquad_gym.fast.batch.BatchedClosedLoop` (sensors, observer, controller,
  allocation, saturation and ``mj_step`` of each env's data, spread over the cores);
* observation, reward terms, true errors and termination of all N envs: one call of
  :func:`~odquad_gym.envs.step_kernel.finish_steps`, the kernel the single env uses;
* the true contact wrench (one ``mj_forward``) only for the envs holding the object.

So env e with seed s gives exactly what ``gym.make(id, ...)`` gives with seed s:
the same states, rewards, termination steps and reasons (``tests/test_vector.py``).

**Seeds.** ``reset(seed=s)`` seeds env e with ``s + e`` (a list gives one seed per env),
as Gymnasium's ``SyncVectorEnv`` does; an autoreset continues each env's own generator.
A seed is None or a non-negative integer (numpy integers too): a float, a bool or a string
is a ``ValueError`` naming ``seed``. ``options["reset_mask"]`` is a numpy bool array of
shape (N,) (Gymnasium's rule), anything else (ints, strings, NaN) a ``ValueError``.

**Time limit.** Each env truncates after ``max_episode_steps`` steps (the registry's,
passed by ``gym.make_vec``, as ``TimeLimit`` does: also on a terminating last step) and
after its own ``episode_duration * policy_rate_hz`` steps, as the single env does.

**Autoreset** (``metadata["autoreset_mode"]``): ``NEXT_STEP`` (Gymnasium's default): the
step after an episode ended resets that env, ignores its action and returns its first
observation, reward 0, not terminated or truncated. ``SAME_STEP`` (``autoreset_mode=``):
the ending step returns the next episode's first observation; the last observation and
info are in ``info["final_obs"]`` / ``info["final_info"]`` (masks ``"_final_obs"``,
``"_final_info"``). ``DISABLED``: a finished env is not stepped again (its action is
ignored; it returns its last observation, reward 0, not terminated or truncated, and
False in every info mask) until ``reset(options={"reset_mask": mask})`` resets it; the
batched evaluation (``agents.evaluate``) runs one episode per env this way.

**info** has every key of the single env, batched: arrays with the env axis first
(``info["pos_error"]`` is (N, 3)), ``reward_terms`` a dict of (N,) arrays,
``termination_reason`` and ``faults`` object arrays; each key ``k`` has Gymnasium's mask
``info["_k"]`` (True for every env that reported it).

A bad action batch (wrong shape, a non-real or non-finite value) raises ``ValueError``
before any env moves. ``render_mode`` is not supported (render a single env).
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium import logger
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from odquad_gym.config import quote
from odquad_gym.envs import step_kernel
from odquad_gym.envs.action_modes import ACTION_SIZE, validate_action
from odquad_gym.envs.odquad_env import SEED, ODQuadEnv, short_time_limit
from odquad_gym.envs.reward import REWARD_TERMS, TERMINATION_REASONS
from odquad_gym.envs.step_kernel import ERRORS, H
from odquad_gym.fast import loop_kernels as kernels
from odquad_gym.fast.batch import BatchedClosedLoop

MAX_VECTOR_ENVS = 4096
# the single env's info keys: (per-env shape, dtype); reward_terms is a dict of (N,) arrays
INFO_FIELDS: dict[str, tuple[tuple[int, ...], Any]] = {
    "pos_error": ((3,), np.float64), "att_error": ((3,), np.float64), "joint_error": ((2,), np.float64),
    "wrench_true": ((6,), np.float64), "wrench_estimate": ((6,), np.float64), "baseline_action": ((6,), np.float64),
    "applied_action": ((6,), np.float64), "baseline_saturation": ((6,), np.float64), "time": ((), np.float64),
    "termination_reason": ((), object), "grasped": ((), bool), "faults": ((), object), "mismatch": ((), object),
}
_ARRAY_KEYS = tuple(key for key, (shape, _) in INFO_FIELDS.items() if shape)
_SCALAR_KEYS = tuple(key for key, (shape, dtype) in INFO_FIELDS.items() if not shape and dtype is not object)
_OBJECT_KEYS = tuple(key for key, (shape, dtype) in INFO_FIELDS.items() if dtype is object)
_REASON_NAMES = np.array(["", *TERMINATION_REASONS], dtype=object)  # by termination code
AUTORESET_MODES = {mode.value: mode for mode in AutoresetMode}


def _num_envs(value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 1 <= value <= MAX_VECTOR_ENVS:
        raise ValueError(f"num_envs: expected an integer in [1, {MAX_VECTOR_ENVS}], got {quote(value)}")
    return int(value)


def _autoreset_mode(value: Any) -> AutoresetMode:
    if isinstance(value, AutoresetMode):
        return value
    if isinstance(value, str) and value in AUTORESET_MODES:
        return AUTORESET_MODES[value]
    raise ValueError(f"autoreset_mode: expected one of {sorted(AUTORESET_MODES)}, got {quote(value)}")


class ODQuadVectorEnv(VectorEnv):
    """``num_envs`` ODQuad envs of one task, stepped by one compiled call (see the module docstring)."""

    metadata: ClassVar[dict] = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int = 1,
        task: str = "hover",
        action_mode: str = "residual",
        trajectory=None,
        max_episode_steps: int | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
        **overrides: Any,
    ) -> None:
        self.num_envs = _num_envs(num_envs)
        if render_mode is not None:
            raise ValueError(f"render_mode: the vector env does not render, got {quote(render_mode)}; "
                             "render a single env (gym.make)")
        if max_episode_steps is not None and (
            isinstance(max_episode_steps, bool) or not isinstance(max_episode_steps, (int, np.integer))
            or max_episode_steps < 1
        ):
            raise ValueError(f"max_episode_steps: expected a positive integer or None, got {quote(max_episode_steps)}")
        self.autoreset_mode = _autoreset_mode(autoreset_mode)
        self.metadata = {**type(self).metadata, "autoreset_mode": self.autoreset_mode}
        self.envs = [ODQuadEnv(task, action_mode, trajectory, **overrides) for _ in range(self.num_envs)]
        first = self.envs[0]
        self.metadata["render_fps"] = first.policy_rate_hz
        self.time_limit = None if max_episode_steps is None else int(max_episode_steps)
        if short := short_time_limit(self.time_limit, first.max_episode_steps):
            logger.warn(short)
        self.batch = BatchedClosedLoop([env.loop for env in self.envs])
        self.held = np.stack([env.held for env in self.envs])
        for row, env in zip(self.held, self.envs):
            env.held = row  # each env's observation and info read its row
        self.step_constants = first.step_constants
        self.control_steps_per_action = first.control_steps_per_action
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = None
        self._needs_reset = np.zeros(self.num_envs, dtype=bool)
        self._observations = np.zeros((self.num_envs, first.layout.size), dtype=np.float32)
        self._episode_steps = np.zeros(self.num_envs, dtype=np.int64)  # policy steps of each env's episode
        self._own_limits = np.array([env.max_episode_steps for env in self.envs], dtype=np.int64)

    # --------------------------------------------------------------- gym API
    def reset(self, *, seed: int | list[int | None] | None = None, options: dict | None = None):
        """Reset every env (or those of ``options["reset_mask"]``); ``seed`` int s seeds env e with s + e."""
        mask = np.ones(self.num_envs, dtype=bool)
        if options and "reset_mask" in options:
            mask = options["reset_mask"]
            # as Gymnasium's vector envs: a numpy bool array, one entry per env (never ints, strings or NaN cast to bool)
            if not (isinstance(mask, np.ndarray) and mask.dtype == np.bool_ and mask.shape == (self.num_envs,)):
                raise ValueError(f"options.reset_mask: expected a numpy bool array of shape ({self.num_envs},), got "
                                 f"{quote(mask)}" + (f" (dtype {mask.dtype}, shape {mask.shape})"
                                                     if isinstance(mask, np.ndarray) else ""))
        seeds = self._seeds(seed)
        infos = self._blank_infos()
        for e in np.flatnonzero(mask):
            observation, info = self._reset_env(int(e), seeds[e])
            self._observations[e] = observation
            self._put_info(infos, info, int(e))
            self._needs_reset[e] = False
        if seed is not None:
            self._np_random_seed = seeds[0] if isinstance(seed, (int, np.integer)) else None
        return self._observations.copy(), infos

    def _seeds(self, seed) -> list[int | None]:
        """One seed per env (:data:`~odquad_gym.envs.odquad_env.SEED` each): s + e for an integer s, or a list's."""
        if not (isinstance(seed, (list, tuple)) or (isinstance(seed, np.ndarray) and seed.ndim == 1)):
            seed = SEED("seed", seed)
            return [None if seed is None else seed + e for e in range(self.num_envs)]
        if len(seed) != self.num_envs:
            raise ValueError(f"seed: expected an integer or a list of {self.num_envs} seeds, got {len(seed)} seeds")
        return [SEED(f"seed[{e}]", value) for e, value in enumerate(seed)]

    def step(self, actions):
        actions = validate_action(actions, batch=self.num_envs)
        n = self.num_envs
        rewards = np.zeros(n)
        reset_now = self._needs_reset & (self.autoreset_mode == AutoresetMode.NEXT_STEP)
        # DISABLED: a finished env waits for reset(options={"reset_mask": ...}) and is not stepped
        active = ~self._needs_reset
        modes = np.zeros(n, dtype=np.int64)
        inputs = np.zeros((n, ACTION_SIZE))
        for e in np.flatnonzero(active):
            env = self.envs[e]
            if env.episode is None or env.failure:
                raise RuntimeError(f"ODQuadVectorEnv: env {e} cannot step ({env.failure or 'not reset'}); call reset()")
            modes[e], inputs[e] = env.begin_period(actions[e])
        period = self.batch.run(self.control_steps_per_action, modes, inputs, active)
        references = np.zeros((n, kernels.REFERENCE_WIDTH))
        ahead = np.zeros((n, kernels.REFERENCE_WIDTH))
        collision = np.zeros(n, dtype=bool)
        for e in np.flatnonzero(active):
            env = self.envs[e]
            if period.failed[e]:
                env.mark_failed(f"plant instability: {period.warnings[e]}")
            references[e], ahead[e] = env.references()
            collision[e] = env.vehicle_in_contact()
        terms = np.zeros((n, len(REWARD_TERMS)))
        errors = np.zeros((n, ERRORS.size))
        codes = np.zeros(n, dtype=np.int64)
        qpos = np.stack([env.plant.data.qpos for env in self.envs])
        qvel = np.stack([env.plant.data.qvel for env in self.envs])
        step_kernel.finish_steps(
            qpos, qvel, self.batch.state, self.held, period.steps, period.failed, active, references, ahead, actions,
            collision, self.step_constants, self._observations, terms, errors, codes,
        )  # fmt: skip
        reasons = np.where(active, _REASON_NAMES[codes], "")
        terminated = active & (codes != 0)
        for i in range(len(REWARD_TERMS)):  # the single env's sum: term by term, in order
            rewards += terms[:, i]
        rewards[~active] = 0.0
        self._episode_steps += active
        truncated = active & (
            (~terminated & (self._episode_steps >= self._own_limits))
            | (self._episode_steps >= (self.time_limit or np.iinfo(np.int64).max))
        )
        infos = self._step_infos(active, errors, terms, reasons)
        done = active & (terminated | truncated)
        observations = self._observations.copy()
        if reset_now.any():
            for e in np.flatnonzero(reset_now):
                observation, info = self._reset_env(int(e))
                observations[e] = self._observations[e] = observation
                self._put_info(infos, info, int(e))
        if self.autoreset_mode == AutoresetMode.DISABLED:
            self._needs_reset |= done
        else:
            self._needs_reset = done.copy()
        if self.autoreset_mode == AutoresetMode.SAME_STEP and done.any():
            final_observations = np.zeros_like(observations)
            final_infos = self._blank_infos()
            for e in np.flatnonzero(done):
                final_observations[e] = observations[e]
                self._put_info(final_infos, self.env_info(infos, int(e)), int(e))
                observation, info = self._reset_env(int(e))
                observations[e] = self._observations[e] = observation
                self._put_info(infos, info, int(e))
            infos["final_obs"], infos["_final_obs"] = final_observations, done.copy()
            infos["final_info"], infos["_final_info"] = final_infos, done.copy()
            self._needs_reset[:] = False
        return observations, rewards, terminated, truncated, infos

    def _reset_env(self, e: int, seed: int | None = None):
        self._episode_steps[e] = 0
        return self.envs[e].reset(seed=seed)

    def close_extras(self, **kwargs: Any) -> None:
        for env in self.envs:
            env.close()

    # -------------------------------------------------------------- helpers
    def _blank_infos(self) -> dict[str, Any]:
        """Every key of the single env's info with room for N envs, every mask False."""
        n = self.num_envs
        infos: dict[str, Any] = {}
        for key, (shape, dtype) in INFO_FIELDS.items():
            infos[key] = np.full((n, *shape), "" if key == "termination_reason" else None, dtype=object) if dtype is object \
                else np.zeros((n, *shape), dtype=dtype)
            infos[f"_{key}"] = np.zeros(n, dtype=bool)
        terms: dict[str, Any] = {}
        for name in REWARD_TERMS:
            terms[name], terms[f"_{name}"] = np.zeros(n), np.zeros(n, dtype=bool)
        infos["reward_terms"], infos["_reward_terms"] = terms, np.zeros(n, dtype=bool)
        return infos

    @staticmethod
    def _put_info(infos: dict[str, Any], info: dict[str, Any], e: int) -> None:
        """Write one env's info (the single env's dict) into row e of a batched info."""
        for key in INFO_FIELDS:
            infos[key][e] = info[key]
            infos[f"_{key}"][e] = True
        for name, value in info["reward_terms"].items():
            infos["reward_terms"][name][e] = value
            infos["reward_terms"][f"_{name}"][e] = True
        infos["_reward_terms"][e] = True

    def _step_infos(self, active: np.ndarray, errors: np.ndarray, terms: np.ndarray, reasons: np.ndarray) -> dict:
        """The batched info of the envs that stepped (every key of the single env)."""
        infos = self._blank_infos()
        state = self.batch.state
        rows = np.flatnonzero(active)
        infos["pos_error"][rows] = ERRORS.view(errors, "POSITION")[rows]
        infos["att_error"][rows] = ERRORS.view(errors, "ATTITUDE")[rows]
        infos["joint_error"][rows] = ERRORS.view(errors, "JOINT")[rows]
        infos["wrench_estimate"][rows] = kernels.STATE.view(state, "WRENCH")[rows]
        infos["baseline_action"][rows] = self.held[rows, H.BASELINE : H.BASELINE + 6]
        infos["applied_action"][rows] = self.held[rows, H.APPLIED : H.APPLIED + 6]
        infos["baseline_saturation"][rows] = self.held[rows, H.SATURATION : H.SATURATION + 6]
        infos["time"][rows] = state[rows, kernels.S.TIME]
        infos["termination_reason"][rows] = reasons[rows]
        for e in rows:
            env = self.envs[e]
            infos["grasped"][e] = grasped = env.plant.grasped
            if grasped:
                infos["wrench_true"][e] = env.plant.contact_wrench()
            infos["faults"][e] = env.active_faults()
            infos["mismatch"][e] = env.mismatch_info()
        for i, name in enumerate(REWARD_TERMS):
            infos["reward_terms"][name][rows] = terms[rows, i]
            infos["reward_terms"][f"_{name}"][rows] = True
        for key in (*INFO_FIELDS, "reward_terms"):
            infos[f"_{key}"][rows] = True
        return infos

    def env_info(self, infos: dict[str, Any], e: int) -> dict[str, Any]:
        """Env e's info as the single env returns it, out of a batched info."""
        # every batched info is built afresh per step, so row views need no copy
        info: dict[str, Any] = {key: infos[key][e] for key in _ARRAY_KEYS}
        for key in _SCALAR_KEYS:
            info[key] = infos[key][e].item()
        for key in _OBJECT_KEYS:
            info[key] = infos[key][e]
        terms = infos["reward_terms"]
        info["reward_terms"] = {name: float(terms[name][e]) for name in REWARD_TERMS}
        return info

    def __repr__(self) -> str:
        return f"ODQuadVectorEnv({self.envs[0].task_name}, num_envs={self.num_envs})"
