"""Gymnasium environments of the ODQuad (registered by ``import odquad_gym``).

``ODQuadEnv`` is imported lazily so that ``import odquad_gym`` does not import MuJoCo.
"""

from __future__ import annotations

__all__ = ["ODQuadEnv"]


def __getattr__(name: str):
    if name == "ODQuadEnv":
        from odquad_gym.envs.odquad_env import ODQuadEnv

        return ODQuadEnv
    raise AttributeError(f"module 'odquad_gym.envs' has no attribute {name!r}")
