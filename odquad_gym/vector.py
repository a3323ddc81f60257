"""N ODQuad envs of one id stepped together: a Gymnasium 1.x ``VectorEnv`` over one compiled call.

Registered as every id's ``vector_entry_point``::

    envs = gym.make_vec("ODQuad-GraspTransport-v0", num_envs=16, vectorization_mode="vector_entry_point",
                        action_mode="residual", **config_overrides)

(``gym.make_vec`` picks it by default for these ids.) A thin ``VectorEnv`` over the core
the single env also runs on: one :class:`~odquad_gym.envs.core.ODQuadCore` of N worlds
(each with its own MuJoCo plant, task, faults and generators; ``envs``/``worlds``, their
MuJoCo models and data ``models`` / ``datas``), which steps them as one batch:

* the plant-side changes of the period (faults, wind), in Python only in the worlds where
  one is due (:meth:`~odquad_gym.envs.core.World.apply_plant_events`), and the action
  mapping of all N worlds at once;
* the control period of all N worlds: one call of
  :class:`~odquad_gym.fast.batch.BatchedClosedLoop` (sensors, observer, controller,
  allocation, saturation and ``mj_step`` of each world's data, spread over the cores);
* observation, reward terms, true errors and termination of all N worlds: one call of
  :func:`~odquad_gym.envs.step_kernel.finish_steps`;
* the info of all N worlds: the core's one builder (the true contact wrench, one
  ``mj_forward``, only for the worlds holding the object).

This module adds what only a vector env has: the seeds of N envs, the reset mask, the
registry's time limit and the autoreset modes.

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
from gymnasium import logger, spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from odquad_gym.config import quote
from odquad_gym.envs.action_modes import action_space, validate_action
from odquad_gym.envs.core import ODQuadCore, blank_infos, copy_info_rows, row_info
from odquad_gym.envs.odquad_env import SEED, short_time_limit

MAX_VECTOR_ENVS = 4096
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
        self.core = ODQuadCore(self.num_envs, task, action_mode, trajectory, name="ODQuadVectorEnv", **overrides)
        self.metadata["render_fps"] = self.core.policy_rate_hz
        self.time_limit = None if max_episode_steps is None else int(max_episode_steps)
        if short := short_time_limit(self.time_limit, self.core.max_episode_steps):
            logger.warn(short)
        self.control_steps_per_action = self.core.control_steps_per_action
        clip = self.core.layout.clip
        self.single_observation_space = spaces.Box(-clip, clip, (self.core.observations.shape[1],), np.float32)
        self.single_action_space = action_space()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = None
        self._generators: list[np.random.Generator | None] = [None] * self.num_envs  # each env's np_random
        self._needs_reset = np.zeros(self.num_envs, dtype=bool)

    @property
    def worlds(self) -> list:
        """The N :class:`~odquad_gym.envs.core.World` (plant, loop, episode, configuration of each env)."""
        return self.core.worlds

    envs = worlds  # SB3's VecEnv get_attr / env_method read the sub-envs (agents.vec_env)

    @property
    def models(self) -> list:
        """Each env's ``mujoco.MjModel``."""
        return [world.model for world in self.core.worlds]

    @property
    def datas(self) -> list:
        """Each env's ``mujoco.MjData``."""
        return [world.data for world in self.core.worlds]

    @property
    def batch(self):
        """The :class:`~odquad_gym.fast.batch.BatchedClosedLoop` of the envs' loops."""
        return self.core.batch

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
        rows = np.flatnonzero(mask)
        for e in rows:  # as gymnasium.Env.reset: a seed makes a fresh generator, else the env's own goes on
            if seeds[e] is not None or self._generators[e] is None:
                self._generators[e], _ = seeding.np_random(seeds[e])
        infos = self.core.reset(rows, self._generators)
        self._needs_reset[rows] = False
        if seed is not None:
            self._np_random_seed = seeds[0] if isinstance(seed, (int, np.integer)) else None
        return self.core.observations.copy(), infos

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
        reset_now = self._needs_reset & (self.autoreset_mode == AutoresetMode.NEXT_STEP)
        # DISABLED: a finished env waits for reset(options={"reset_mask": ...}) and is not stepped
        active = ~self._needs_reset
        if (blocked := np.flatnonzero(active & ~self.core.ready)).size:
            e = blocked[0]
            raise RuntimeError(f"ODQuadVectorEnv: env {e} cannot step ({self.core.worlds[e].failure or 'not reset'}); "
                               "call reset()")
        result = self.core.step(actions, active)
        terminated = result.terminated
        truncated = result.truncated | (active & (self.core.episode_steps >= (self.time_limit or np.iinfo(np.int64).max)))
        infos = result.infos
        done = active & (terminated | truncated)
        observations = result.observations.copy()
        if reset_now.any():
            self._reset_rows(np.flatnonzero(reset_now), observations, infos)
        if self.autoreset_mode == AutoresetMode.DISABLED:
            self._needs_reset |= done
        else:
            self._needs_reset = done.copy()
        if self.autoreset_mode == AutoresetMode.SAME_STEP and done.any():
            rows = np.flatnonzero(done)
            final_observations = np.zeros_like(observations)
            final_observations[rows] = observations[rows]
            final_infos = blank_infos(self.num_envs)
            copy_info_rows(final_infos, infos, rows)
            self._reset_rows(rows, observations, infos)
            infos["final_obs"], infos["_final_obs"] = final_observations, done.copy()
            infos["final_info"], infos["_final_info"] = final_infos, done.copy()
            self._needs_reset[:] = False
        return observations, result.rewards, terminated, truncated, infos

    def _reset_rows(self, rows: np.ndarray, observations: np.ndarray, infos: dict[str, Any]) -> None:
        """Autoreset: the envs of ``rows`` start their next episode (their own generators go on);
        their first observations and infos replace theirs in ``observations`` / ``infos``."""
        copy_info_rows(infos, self.core.reset(rows, self._generators), rows)
        observations[rows] = self.core.observations[rows]

    @staticmethod
    def env_info(infos: dict[str, Any], e: int) -> dict[str, Any]:
        """Env e's info as the single env returns it, out of a batched info."""
        return row_info(infos, e)

    def __repr__(self) -> str:
        return f"ODQuadVectorEnv({self.core.worlds[0].task_name}, num_envs={self.num_envs})"
