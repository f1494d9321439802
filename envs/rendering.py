"""Offscreen (rgb_array) and interactive (human) rendering of one env slot."""

from __future__ import annotations

import mujoco
import numpy as np


class SlotRenderer:
    """Renders a slot's model/data from the robot's tracking camera; rebuilt when the model changes."""

    def __init__(self, mode: str, width: int = 640, height: int = 480, camera: str = "track"):
        self.mode, self.width, self.height, self.camera = mode, width, height, camera
        self._model: mujoco.MjModel | None = None
        self._renderer: mujoco.Renderer | None = None
        self._viewer = None

    def render(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray | None:
        if self.mode == "rgb_array":
            if self._renderer is None or self._model is not model:
                self.close()
                self._renderer = _offscreen(model, self.width, self.height)
                self._model = model
            cam = self.camera if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, self.camera) >= 0 else -1
            self._renderer.update_scene(data, camera=cam)
            return self._renderer.render()
        if self._viewer is None or self._model is not model:
            self.close()
            from mujoco import viewer  # imported lazily: needs a display

            self._viewer = viewer.launch_passive(model, data)
            self._model = model
        self._viewer.sync()
        return None

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
        self._model = None


def _offscreen(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, height)
    try:
        return mujoco.Renderer(model, height, width)
    except Exception as exc:  # no GL context: say how to get one
        raise RuntimeError(
            f"offscreen rendering failed ({exc}); on a headless Linux machine set MUJOCO_GL=egl before "
            "importing mujoco (locobench does so when DISPLAY is unset) and install Mesa's EGL (libegl1)"
        ) from exc
