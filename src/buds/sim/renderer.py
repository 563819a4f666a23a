"""Renders the workcell's cameras: RGB uint8 (H, W, 3) and metric depth float32 (H, W) from one pass.

Rendering dominates a control step on a CPU (software EGL), so RGB and depth come from a single ``mjr_render``
(colour and depth buffers read together), instead of the two passes ``mujoco.Renderer`` needs.
"""

from __future__ import annotations

import mujoco
import numpy as np

from buds.errors import UnknownNameError
from buds.geometry.camera import CameraInfo

MAX_DEPTH_M = 5.0  # beyond this nothing in the workcell is visible: depth there is invalid (0)


class CameraRenderer:
    """One offscreen renderer at a fixed size serving the named cameras of a model (ids resolved once)."""

    def __init__(self, model: mujoco.MjModel, width: int, height: int, cameras: tuple[str, ...]):
        valid = [model.camera(i).name for i in range(model.ncam)]
        for name in cameras:
            if name not in valid:
                raise UnknownNameError("camera", name, valid)
        self.model, self.width, self.height, self.cameras = model, int(width), int(height), tuple(cameras)
        self._ids = {name: model.camera(name).id for name in cameras}
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, self.width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, self.height)
        self._gl = mujoco.GLContext(self.width, self.height)
        self._gl.make_current()
        self._scene = mujoco.MjvScene(model, maxgeom=4000)
        self._ctx = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150.value)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self._ctx)
        self._ctx.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR
        self._rect = mujoco.MjrRect(0, 0, self.width, self.height)
        self._option = mujoco.MjvOption()
        self._option.sitegroup[:] = 0  # sites are debugging aids, not part of the scene
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._perturb = mujoco.MjvPerturb()
        extent = model.stat.extent
        near, far = np.float32(model.vis.map.znear * extent), np.float32(model.vis.map.zfar * extent)
        # Reversed-Z perspective: metric depth = d / (buffer + c).
        c = -(far + near) / (far - near)
        d = -(np.float32(2) * far * near) / (far - near)
        self._c, self._d = np.float32(-0.5) * c - np.float32(0.5), np.float32(-0.5) * d
        self._closed = False

    def info(self, data: mujoco.MjData, name: str) -> CameraInfo:
        """Calibration of camera ``name`` at the current state (the wrist camera moves with the arm)."""
        cid = self._ids[name]
        return CameraInfo.from_mujoco(
            name,
            float(self.model.cam_fovy[cid]),
            data.cam_xpos[cid],
            data.cam_xmat[cid],
            self.width,
            self.height,
        )

    def render(self, data: mujoco.MjData, name: str, depth: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
        """RGB (H, W, 3) uint8 and, if ``depth``, metric depth (H, W) float32 (0 = invalid) of one camera."""
        self._gl.make_current()
        self._camera.fixedcamid = self._ids[name]
        mujoco.mjv_updateScene(
            self.model,
            data,
            self._option,
            self._perturb,
            self._camera,
            mujoco.mjtCatBit.mjCAT_ALL.value,
            self._scene,
        )
        mujoco.mjr_render(self._rect, self._scene, self._ctx)
        rgb = np.empty((self.height, self.width, 3), dtype=np.uint8)
        buf = np.empty((self.height, self.width), dtype=np.float32) if depth else None
        mujoco.mjr_readPixels(rgb, buf, self._rect, self._ctx)
        rgb = rgb[::-1].copy()  # OpenGL rows start at the bottom
        if buf is None:
            return rgb, None
        metric = (self._d / (buf[::-1].astype(np.float64) + self._c)).astype(np.float32)
        metric[~np.isfinite(metric) | (metric >= MAX_DEPTH_M) | (metric <= 0)] = 0.0
        return rgb, metric

    def rgb(self, data: mujoco.MjData, name: str) -> np.ndarray:
        return self.render(data, name, depth=False)[0]

    def close(self) -> None:
        if not self._closed:
            self._ctx.free()
            self._gl.free()
            self._closed = True
