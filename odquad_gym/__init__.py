"""odquad_gym: Gymnasium environments and a physics/control stack for the ODQuad omnidirectional quadrotor.

Importing the package registers the environments (nothing else is imported: MuJoCo is
loaded only when an env is made)::

    import gymnasium as gym, odquad_gym
    env = gym.make("ODQuad-Hover-v0", action_mode="residual")
    envs = gym.make_vec("ODQuad-Hover-v0", num_envs=16)   # odquad_gym.vector: one compiled call per step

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
POLICY_RATE_HZ = 50  # default policy rate of configs/env/*.yaml

# id -> (task, default episode duration in s); max_episode_steps = duration * policy rate.
# tests/test_envs.py checks these against the config files.
ENVIRONMENTS = {
    "ODQuad-Hover-v0": ("hover", 10.0),
    "ODQuad-Track-v0": ("track", 20.0),
    "ODQuad-GraspTransport-v0": ("grasp_transport", 43.0),  # the grasp-transport trajectory's length
}

for _env_id, (_task, _duration) in ENVIRONMENTS.items():
    if _env_id not in registry:
        register(
            id=_env_id,
            entry_point=ENTRY_POINT,
            vector_entry_point=VECTOR_ENTRY_POINT,
            kwargs={"task": _task},
            max_episode_steps=round(_duration * POLICY_RATE_HZ),
        )

__all__ = ["ENVIRONMENTS"]
