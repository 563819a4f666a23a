"""Rigid transforms as UR's controller writes them: a pose is ``[x, y, z, rx, ry, rz]`` (m, axis-angle rad).

``T_a_b`` (4, 4) maps coordinates in frame ``b`` to frame ``a``. No simulator code: the real-robot path has its
own small copy of these formulas (``buds.sim`` must not be a dependency of ``buds.real``).
"""

from __future__ import annotations

import numpy as np


def rotvec_to_matrix(rotvec: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) of an axis-angle vector (3,) (Rodrigues)."""
    r = np.asarray(rotvec, float).reshape(3)
    theta = float(np.linalg.norm(r))
    if theta < 1e-12:
        return np.eye(3)
    k = r / theta
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(theta) * kx + (1.0 - np.cos(theta)) * (kx @ kx)


def matrix_to_rotvec(R: np.ndarray) -> np.ndarray:
    """Axis-angle vector (3,) of a rotation matrix (3, 3); the angle is in [0, π]."""
    R = np.asarray(R, float)
    cos = np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)
    theta = float(np.arccos(cos))
    if theta < 1e-9:
        return np.zeros(3)
    if np.pi - theta < 1e-6:  # near π the antisymmetric part vanishes: take the axis from R + I
        M = (R + np.eye(3)) / 2.0
        axis = M[int(np.argmax(np.diag(M)))]
        return axis / np.linalg.norm(axis) * theta
    axis = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / (2.0 * np.sin(theta))
    return axis * theta


def pose_to_matrix(pose: np.ndarray) -> np.ndarray:
    """``T`` (4, 4) of a UR pose ``[x, y, z, rx, ry, rz]``."""
    p = np.asarray(pose, float).reshape(6)
    T = np.eye(4)
    T[:3, :3] = rotvec_to_matrix(p[3:])
    T[:3, 3] = p[:3]
    return T


def matrix_to_pose(T: np.ndarray) -> np.ndarray:
    """UR pose ``[x, y, z, rx, ry, rz]`` (6,) of ``T`` (4, 4)."""
    T = np.asarray(T, float)
    return np.concatenate([T[:3, 3], matrix_to_rotvec(T[:3, :3])])


def rotation_angle(R_a: np.ndarray, R_b: np.ndarray) -> float:
    """Angle (rad) of the rotation taking ``R_a`` to ``R_b``."""
    return float(np.linalg.norm(matrix_to_rotvec(np.asarray(R_a).T @ np.asarray(R_b))))


def invert(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid transform (4, 4)."""
    out = np.eye(4)
    out[:3, :3] = T[:3, :3].T
    out[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return out


def step_towards(T_from: np.ndarray, T_to: np.ndarray, max_step_m: float, max_rot_rad: float) -> np.ndarray:
    """The pose one bounded step from ``T_from`` towards ``T_to``: at most ``max_step_m`` of translation and
    ``max_rot_rad`` of rotation (both scaled by the same fraction, so the path stays a straight line)."""
    dp = T_to[:3, 3] - T_from[:3, 3]
    dr = matrix_to_rotvec(T_from[:3, :3].T @ T_to[:3, :3])
    frac = 1.0
    dist, angle = float(np.linalg.norm(dp)), float(np.linalg.norm(dr))
    if dist > max_step_m:
        frac = min(frac, max_step_m / dist)
    if angle > max_rot_rad:
        frac = min(frac, max_rot_rad / angle)
    out = np.eye(4)
    out[:3, 3] = T_from[:3, 3] + frac * dp
    out[:3, :3] = T_from[:3, :3] @ rotvec_to_matrix(frac * dr)
    return out


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternion ``(w, x, y, z)`` (4,) of a rotation matrix (3, 3)."""
    r = matrix_to_rotvec(R)
    theta = float(np.linalg.norm(r))
    if theta < 1e-12:
        return np.array([1.0, 0.0, 0.0, 0.0])
    return np.concatenate([[np.cos(theta / 2)], np.sin(theta / 2) * r / theta])
