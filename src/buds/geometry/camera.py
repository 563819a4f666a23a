"""Pinhole cameras: intrinsics, extrinsics (OpenCV convention) and pixel ↔ world mapping.

Conventions (docs/architecture.md): a pixel ``(u, v)`` has its origin at the top-left pixel's *corner*, u to the right, so
the centre of pixel ``(i, j)`` (row i, column j) is ``(j + 0.5, i + 0.5)``. ``T_world_cam`` maps camera
coordinates (x right, y down, z forward) to world coordinates. Depth is the z coordinate in the camera frame
(metres), 0 where invalid.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from buds.errors import BudsError

# MuJoCo cameras look along -z with y up; OpenCV cameras look along +z with y down.
_MJ_TO_CV = np.diag([1.0, -1.0, -1.0])


class DeprojectionError(BudsError):
    """A pixel that cannot be turned into a 3-D point (outside the image or without valid depth)."""


@dataclass(frozen=True)
class CameraInfo:
    """A calibrated camera.

    Attributes:
        name: camera name.
        K: intrinsics (3, 3).
        T_world_cam: camera-to-world transform (4, 4), OpenCV camera axes.
        width: image width in pixels.
        height: image height in pixels.
    """

    name: str
    K: np.ndarray
    T_world_cam: np.ndarray
    width: int
    height: int

    @classmethod
    def from_mujoco(cls, name: str, fovy_deg: float, pos: np.ndarray, xmat: np.ndarray, width: int, height: int):
        """Build from a MuJoCo camera's vertical field of view and world pose (``data.cam_xpos/xmat``)."""
        f = 0.5 * height / np.tan(np.deg2rad(fovy_deg) / 2)
        K = np.array([[f, 0.0, width / 2], [0.0, f, height / 2], [0.0, 0.0, 1.0]])
        T = np.eye(4)
        T[:3, :3] = np.asarray(xmat).reshape(3, 3) @ _MJ_TO_CV
        T[:3, 3] = pos
        return cls(name=name, K=K, T_world_cam=T, width=width, height=height)

    def to_dict(self) -> dict:
        """JSON-ready ``{"K", "T_world_cam", "width", "height"}``."""
        return {
            "K": self.K.tolist(),
            "T_world_cam": self.T_world_cam.tolist(),
            "width": self.width,
            "height": self.height,
        }

    @classmethod
    def from_dict(cls, name: str, d: dict) -> CameraInfo:
        """The camera of :meth:`to_dict`'s output."""
        return cls(
            name=name,
            K=np.asarray(d["K"], float).reshape(3, 3),
            T_world_cam=np.asarray(d["T_world_cam"], float).reshape(4, 4),
            width=int(d["width"]),
            height=int(d["height"]),
        )

    def project(self, points_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixels (N, 2) and camera-frame depths (N,) of world points (N, 3)."""
        pts = np.atleast_2d(points_world)
        T_cam_world = np.linalg.inv(self.T_world_cam)
        cam = pts @ T_cam_world[:3, :3].T + T_cam_world[:3, 3]
        z = cam[:, 2]
        uv = (cam[:, :2] / z[:, None]) * np.diag(self.K)[:2] + self.K[:2, 2]
        return uv, z

    def deproject(self, uv: np.ndarray, depth_m: np.ndarray) -> np.ndarray:
        """World points (N, 3) of pixels (N, 2) at camera-frame depths (N,)."""
        uv = np.atleast_2d(uv).astype(float)
        z = np.atleast_1d(depth_m).astype(float)
        x = (uv[:, 0] - self.K[0, 2]) / self.K[0, 0] * z
        y = (uv[:, 1] - self.K[1, 2]) / self.K[1, 1] * z
        cam = np.stack([x, y, z], axis=1)
        return cam @ self.T_world_cam[:3, :3].T + self.T_world_cam[:3, 3]

    def deproject_pixel(self, uv: tuple[float, float], depth_image: np.ndarray) -> np.ndarray:
        """World point (3,) under pixel ``uv`` using the depth image (H, W) at the pixel it falls in.

        Raises:
            DeprojectionError: the pixel is outside the image or its depth is invalid (0 or non-finite).
        """
        u, v = float(uv[0]), float(uv[1])
        if not (np.isfinite(u) and np.isfinite(v) and 0 <= u < self.width and 0 <= v < self.height):
            raise DeprojectionError(f"pixel ({u:.1f}, {v:.1f}) is outside the {self.width}x{self.height} image")
        z = float(depth_image[int(v), int(u)])
        if not np.isfinite(z) or z <= 0:
            raise DeprojectionError(f"pixel ({u:.1f}, {v:.1f}) of camera {self.name!r} has no valid depth ({z})")
        return self.deproject(np.array([[u, v]]), np.array([z]))[0]

    def ray(self, uv: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
        """World origin (3,) and unit direction (3,) of the viewing ray through pixel ``uv``."""
        d_cam = np.array([(uv[0] - self.K[0, 2]) / self.K[0, 0], (uv[1] - self.K[1, 2]) / self.K[1, 1], 1.0])
        d = self.T_world_cam[:3, :3] @ d_cam
        return self.T_world_cam[:3, 3].copy(), d / np.linalg.norm(d)


OCCLUDED_ABOVE_M = 0.05  # a deprojected keypoint this far above its flat object's surface saw an arm in front of it


def onto_surface(points_world: np.ndarray, camera_origin: np.ndarray, surface_z: float | None) -> np.ndarray:
    """Points (N, 3) or (3,) deprojected onto an arm in front of a flat object (more than
    :data:`OCCLUDED_ABOVE_M` above ``surface_z``), moved along the ray from ``camera_origin`` (3,) or (N, 3) down
    to the object's surface at ``surface_z``; the others, and all where ``surface_z`` is ``None``, unchanged.

    The runtime does this to f^k's and f^g's points (:meth:`buds.taskspec.TaskSpec.seen_surface_z`), and
    training's validation measures the points so moved.
    """
    points = np.asarray(points_world, dtype=float)
    if surface_z is None:
        return points
    origin = np.broadcast_to(np.asarray(camera_origin, dtype=float), points.shape)
    above = points[..., 2] - surface_z > OCCLUDED_ABOVE_M
    scale = (surface_z - origin[..., 2]) / (points[..., 2] - origin[..., 2])
    moved = origin + scale[..., None] * (points - origin)
    return np.where(above[..., None], moved, points)
