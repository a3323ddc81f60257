"""Rendering of the MuJoCo scene: ``rgb_array`` (offscreen) and ``human`` (passive viewer).

Offscreen rendering needs an OpenGL backend; on a headless machine that is EGL, so
the env module sets ``MUJOCO_GL=egl`` unless the variable is already set (set it to
``osmesa`` or ``glfw`` yourself to choose another). Both renderers are created lazily,
at the first ``render()``, and never pickled.
"""

from __future__ import annotations

import os
import sys

import numpy as np


class RgbArrayRenderer:
    """``mujoco.Renderer`` on the named camera; ``render()`` returns (height, width, 3) uint8."""

    @staticmethod
    def check_available() -> None:
        """Creating a GL context is deferred to the first render()."""

    def __init__(self, model, data, width: int, height: int, camera: str) -> None:
        import mujoco

        self._data = data
        self._camera = camera
        try:
            self._renderer = mujoco.Renderer(model, height, width)
        except Exception as error:  # GL context creation failed
            raise RuntimeError(
                f"render_mode='rgb_array': could not create a MuJoCo offscreen renderer ({error}). "
                "Set MUJOCO_GL=egl (GPU/headless), osmesa (software) or glfw (desktop) before importing mujoco."
            ) from error

    def render(self) -> np.ndarray:
        self._renderer.update_scene(self._data, camera=self._camera)
        return self._renderer.render()

    def close(self) -> None:
        self._renderer.close()


class HumanRenderer:
    """``mujoco.viewer.launch_passive``, synchronized at every policy step."""

    @staticmethod
    def check_available() -> None:
        """Raise early where a viewer cannot open (GLFW would abort the whole process)."""
        headless = sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
        if headless:
            raise RuntimeError(
                "render_mode='human' needs a display (DISPLAY or WAYLAND_DISPLAY is not set); "
                "use render_mode='rgb_array' on a headless machine"
            )

    def __init__(self, model, data, width: int, height: int, camera: str) -> None:
        self.check_available()
        try:
            import mujoco.viewer

            self._viewer = mujoco.viewer.launch_passive(model, data, show_left_ui=False, show_right_ui=False)
        except Exception as error:
            raise RuntimeError(
                f"render_mode='human' needs mujoco.viewer and a display (on macOS, run under mjpython): {error}. "
                "Use render_mode='rgb_array' on a headless machine."
            ) from error
        self._viewer.cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._viewer.cam.fixedcamid = model.camera(camera).id

    def render(self) -> None:
        if self._viewer.is_running():
            self._viewer.sync()

    def close(self) -> None:
        self._viewer.close()


RENDERERS = {"rgb_array": RgbArrayRenderer, "human": HumanRenderer}
