"""Small rotation helpers (numpy only): axis-angle, quaternions (w, x, y, z), matrices."""

from __future__ import annotations

import numpy as np


def axis_angle_to_matrix(rotvec: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) of an axis-angle vector (3,) (Rodrigues)."""
    angle = float(np.linalg.norm(rotvec))
    if angle < 1e-12:
        return np.eye(3)
    k = rotvec / angle
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * (K @ K)


def matrix_to_axis_angle(R: np.ndarray) -> np.ndarray:
    """Axis-angle vector (3,) of a rotation matrix (3, 3), angle in [0, π]."""
    cos = np.clip((np.trace(R) - 1) / 2, -1.0, 1.0)
    angle = np.arccos(cos)
    if angle < 1e-9:
        return np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / 2
    if np.pi - angle < 1e-6:
        # Near π: axis from the symmetric part.
        axis = np.sqrt(np.clip((np.diag(R) + 1) / 2, 0, None))
        i = int(np.argmax(axis))
        axis[(i + 1) % 3] = np.copysign(axis[(i + 1) % 3], R[i, (i + 1) % 3] + R[(i + 1) % 3, i])
        axis[(i + 2) % 3] = np.copysign(axis[(i + 2) % 3], R[i, (i + 2) % 3] + R[(i + 2) % 3, i])
        return axis / np.linalg.norm(axis) * angle
    return angle / (2 * np.sin(angle)) * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) with w ≥ 0 of a rotation matrix (3, 3)."""
    tr = np.trace(R)
    if tr > 0:
        s = np.sqrt(tr + 1.0) * 2
        q = np.array([s / 4, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s])
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = np.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k]) * 2
        q = np.empty(4)
        q[0] = (R[k, j] - R[j, k]) / s
        q[1 + i] = s / 4
        q[1 + j] = (R[j, i] + R[i, j]) / s
        q[1 + k] = (R[k, i] + R[i, k]) / s
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def quat_near(q: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """``q`` or ``-q`` (the same rotation), whichever lies in ``ref``'s hemisphere.

    Observations use it so a quaternion does not flip sign between steps: ``matrix_to_quat``'s ``w >= 0`` rule
    flips whenever ``w`` crosses 0, which for a downward-pointing gripper (``w`` ≈ 0) happens at every step.
    """
    q = np.asarray(q, dtype=float)
    return q if float(q @ np.asarray(ref, dtype=float)) >= 0 else -q


def rotation_angle(R_a: np.ndarray, R_b: np.ndarray) -> float:
    """Angle (rad) of the rotation taking ``R_a`` to ``R_b``."""
    return float(np.arccos(np.clip((np.trace(R_a.T @ R_b) - 1) / 2, -1.0, 1.0)))


def slerp_matrix(R_a: np.ndarray, R_b: np.ndarray, t: float) -> np.ndarray:
    """Rotation a fraction ``t`` of the way from ``R_a`` to ``R_b`` (geodesic)."""
    return axis_angle_to_matrix(t * matrix_to_axis_angle(R_b @ R_a.T)) @ R_a
