"""odquad_gym: Gymnasium environments and a physics/control stack for the ODQuad omnidirectional quadrotor.

Importing the package registers the environments (nothing else is imported: MuJoCo is
loaded only when an env is made)::

    import gymnasium as gym, odquad_gym
    env = gym.make("ODQuad-Hover-v0", action_mode="residual")
    envs = gym.make_vec("ODQuad-Hover-v0", num_envs=16)   # odquad_gym.vector: one compiled call per step
    env = gym.make("ODQuad-Hover-Full-v0")                # full actions at their default 500 Hz

See ``odquad_gym.envs.odquad_env.ODQuadEnv`` for the action, observation, reward and
episode definitions, and ``configs/env/*.yaml`` for the configuration keys.
"""

from __future__ import annotations

import os
import sys

# Offscreen rendering (render_mode="rgb_array") on a headless Linux machine needs EGL.
# MuJoCo reads MUJOCO_GL once, when it is first imported, and any odquad_gym submodule
# may be the first to import it, so the default is set here: only if the user has not
# set MUJOCO_GL and there is no display (desktops keep MuJoCo's own default, GLFW).
if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
    os.environ.setdefault("MUJOCO_GL", "egl")

from gymnasium.envs.registration import register, registry

ENTRY_POINT = "odquad_gym.envs.odquad_env:ODQuadEnv"
VECTOR_ENTRY_POINT = "odquad_gym.vector:ODQuadVectorEnv"  # gym.make_vec(id, num_envs=N)
# Default policy rate of each action mode (``policy_rate_hz: null`` in configs/env/*.yaml).
# Residual: the controller stabilizes every 1 kHz step, the policy only corrects it.
# Full: the policy is the stabilizing controller; driven through the full-action
# interface, the analytic controller itself completes 10 % of Hover episodes at 50 Hz and
# 100 % of Hover and GraspTransport at 500 Hz (docs/results/full_action_rates.json).
POLICY_RATE_HZ = {"residual": 50, "full": 500}

# id -> (task, default episode duration in s); max_episode_steps = duration * policy rate.
# tests/test_envs.py checks these against the config files.
ENVIRONMENTS = {
    "ODQuad-Hover-v0": ("hover", 10.0),
    "ODQuad-Track-v0": ("track", 20.0),
    "ODQuad-GraspTransport-v0": ("grasp_transport", 43.0),  # the grasp-transport trajectory's length
}


def full_action_id(env_id: str) -> str:
    """The id of a task's full-action env: ``ODQuad-Hover-v0`` -> ``ODQuad-Hover-Full-v0``.

    Its own id, because the time limit is counted in policy steps and the full mode's
    default rate is ten times the residual's."""
    name, version = env_id.rsplit("-", 1)
    return f"{name}-Full-{version}"


# full-action id -> its task's residual id
FULL_ACTION_ENVIRONMENTS = {full_action_id(env_id): env_id for env_id in ENVIRONMENTS}


def env_id_for_mode(env_id: str, action_mode: str) -> str:
    """The registered id of ``env_id``'s task for ``action_mode`` (any other id unchanged).

    ``agents`` makes its envs through it, so a run config names the task
    (``ODQuad-Hover-v0``) and the action mode, and gets the time limit of the mode."""
    if action_mode == "full" and env_id in ENVIRONMENTS:
        return full_action_id(env_id)
    if action_mode == "residual" and env_id in FULL_ACTION_ENVIRONMENTS:
        return FULL_ACTION_ENVIRONMENTS[env_id]
    return env_id


def id_task_and_mode(env_id: str) -> tuple[str, str]:
    """(task, action mode) of a registered ODQuad id; ValueError naming ``env_id`` for any other."""
    if not isinstance(env_id, str):
        raise ValueError(f"env_id: expected a registered ODQuad id, got {type(env_id).__name__}")
    if env_id in ENVIRONMENTS:
        return ENVIRONMENTS[env_id][0], "residual"
    if env_id in FULL_ACTION_ENVIRONMENTS:
        return ENVIRONMENTS[FULL_ACTION_ENVIRONMENTS[env_id]][0], "full"
    raise ValueError(f"env_id: {env_id!r} is not one of {sorted([*ENVIRONMENTS, *FULL_ACTION_ENVIRONMENTS])}")


def check_task_of_id(env_id: str | None, task: str, action_mode: str) -> None:
    """Refuse ``gym.make(env_id, task=...)`` with another task than the id's: it would run under the
    id's time limit (a Hover limit ends a GraspTransport episode at a quarter). ``env_id`` None: an env
    made without the registry, nothing to check."""
    if env_id is None:
        return
    own_task, _ = id_task_and_mode(env_id)
    if task != own_task:
        task_id = next((id_ for id_, (name, _) in ENVIRONMENTS.items() if name == task), None)
        use = "" if task_id is None else f"; for {task!r} make {env_id_for_mode(task_id, action_mode)}"
        raise ValueError(f"task: {env_id} is the {own_task!r} task, with that task's time limit, not {task!r}{use}")


def check_mode_of_id(env_id: str | None, action_mode: str, episode_steps: int, policy_rate_hz: int) -> None:
    """Refuse ``gym.make(env_id, action_mode=...)`` with another mode than the id's when the id's time
    limit would end the episode early: ``gym.make("ODQuad-Hover-v0", action_mode="full")`` counts the
    residual id's 500 steps at the full mode's 500 Hz and ends a 10 s episode after 1 s. The message names
    the mode's own id (``ODQuad-Hover-Full-v0``). Within the id's limit (a shorter ``episode_duration``)
    the override is allowed."""
    if env_id is None:
        return
    _, own_mode = id_task_and_mode(env_id)
    limit = registry[env_id].max_episode_steps
    if action_mode == own_mode or limit is None or limit >= episode_steps:
        return
    mode_id = env_id_for_mode(env_id, action_mode)
    hint = "" if (registry[mode_id].max_episode_steps or episode_steps) >= episode_steps else \
        f" with max_episode_steps={episode_steps}"
    raise ValueError(
        f"action_mode: {action_mode!r} on {env_id} would end every episode after {limit / policy_rate_hz:g} s "
        f"of its {episode_steps / policy_rate_hz:g} s (the id's time limit is {limit} steps, at "
        f"{policy_rate_hz} Hz); make {mode_id}{hint} for {action_mode} actions"
    )


for _env_id, (_task, _duration) in ENVIRONMENTS.items():
    for _mode, _id in (("residual", _env_id), ("full", full_action_id(_env_id))):
        if _id not in registry:
            register(
                id=_id,
                entry_point=ENTRY_POINT,
                vector_entry_point=VECTOR_ENTRY_POINT,
                # env_id: the env refuses a task or action_mode override that the id's time limit does not fit
                kwargs={"task": _task, "action_mode": _mode, "env_id": _id},
                max_episode_steps=round(_duration * POLICY_RATE_HZ[_mode]),
            )

__all__ = [
    "ENVIRONMENTS", "FULL_ACTION_ENVIRONMENTS", "POLICY_RATE_HZ", "check_mode_of_id", "check_task_of_id",
    "env_id_for_mode", "full_action_id", "id_task_and_mode",
]
