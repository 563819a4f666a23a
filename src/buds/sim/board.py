"""A ChArUco calibration board in the simulated workcell, for testing camera calibration (``buds calibrate``).

The board is a thin textured mesh on a mocap body, so a test can put it at any pose. Its texture is an image
file the caller makes (OpenCV draws ChArUco boards; ``buds.sim`` does not import OpenCV). The mesh's printed face
is the body's z = 0 plane seen from -z, with image column ↔ +x and image row ↔ +y: the body frame *is* OpenCV's
board frame (origin at the image's top-left corner, z into the board).
"""

from __future__ import annotations

import mujoco
import numpy as np

from buds.geometry.camera import CameraInfo
from buds.sim.workcell import TaskXml, build_xml

TEXTURE_FILE = "charuco_board.png"


def board_xml(width_m: float, height_m: float, thickness_m: float = 0.004) -> TaskXml:
    """Assets and a mocap body ``board`` for a ``width_m`` × ``height_m`` board textured with ``TEXTURE_FILE``."""
    w, h, t = width_m, height_m, thickness_m
    # front face (z = 0) and back face (z = t); texcoords put image (col, row) at (x, y)
    vertex = f"0 0 0  {w} 0 0  {w} {h} 0  0 {h} 0  0 0 {t}  {w} 0 {t}  {w} {h} {t}  0 {h} {t}"
    texcoord = "0 0  1 0  1 1  0 1  0 0  1 0  1 1  0 1"
    face = "0 2 1  0 3 2  4 5 6  4 6 7  0 1 5  0 5 4  1 2 6  1 6 5  2 3 7  2 7 6  3 0 4  3 4 7"
    assets = (
        f'<texture name="charuco" type="2d" file="{TEXTURE_FILE}"/>'
        '<material name="charuco" texture="charuco" specular="0" shininess="0" emission="0.25"/>'
        f'<mesh name="charuco" vertex="{vertex}" texcoord="{texcoord}" face="{face}"/>'
    )
    worldbody = (
        '<body name="board" mocap="true" pos="0 0.5 0.3">'
        '<geom type="mesh" mesh="charuco" material="charuco" contype="0" conaffinity="0" group="1"/></body>'
    )
    return TaskXml(assets=assets, worldbody=worldbody)


class BoardScene:
    """The workcell with a board on a mocap body, and an offscreen renderer.

    Args:
        texture_png: PNG bytes of the board image (rows × cols = height × width).
        width_m, height_m: the board's size.
        width, height: rendered image size.
    """

    def __init__(self, texture_png: bytes, width_m: float, height_m: float, width: int = 640, height: int = 480):
        xml = build_xml(board_xml(width_m, height_m))
        self.model = mujoco.MjModel.from_xml_string(xml, {TEXTURE_FILE: texture_png})
        self.data = mujoco.MjData(self.model)
        self.width, self.height = width, height
        self.renderer = mujoco.Renderer(self.model, height, width)
        self._mocap = self.model.body("board").mocapid[0]
        mujoco.mj_forward(self.model, self.data)

    def set_board(self, T_world_board: np.ndarray) -> None:
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, np.ascontiguousarray(T_world_board[:3, :3]).reshape(-1))
        self.data.mocap_pos[self._mocap] = T_world_board[:3, 3]
        self.data.mocap_quat[self._mocap] = quat
        mujoco.mj_forward(self.model, self.data)

    def render(self, camera: str) -> np.ndarray:
        """RGB (H, W, 3) uint8 of ``camera``."""
        self.renderer.update_scene(self.data, camera=camera)
        return self.renderer.render().copy()

    def camera(self, name: str) -> CameraInfo:
        cid = self.model.camera(name).id
        return CameraInfo.from_mujoco(
            name,
            float(self.model.cam_fovy[cid]),
            self.data.cam_xpos[cid],
            self.data.cam_xmat[cid],
            self.width,
            self.height,
        )

    def T_world_body(self, name: str) -> np.ndarray:
        """World pose (4, 4) of a body (e.g. ``left/base``)."""
        b = self.model.body(name).id
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = self.data.xmat[b].reshape(3, 3), self.data.xpos[b]
        return T

    def close(self) -> None:
        self.renderer.close()
