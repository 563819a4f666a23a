"""Inverse kinematics of one UR16e arm: damped least squares on the analytic DH kinematics.

The kinematics are the DH product of :mod:`buds.sim.ur16e` composed with the arm's base pose and the gripper's
TCP offset, so no MuJoCo model state is touched (and the solver is cheap: ~20 µs per iteration). Steps are
limited and joints clamped to their limits, so an unreachable target gives a bounded best effort and a residual
the caller reports, never a divergence or NaN.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from buds.geometry.rotations import matrix_to_axis_angle
from buds.sim import ur16e
from buds.sim.gripper import TCP_OFFSET_M

_LIMITS = np.array(ur16e.JOINT_LIMITS)
# Constant part of each DH link transform, Tz(d) Tx(a) Rx(alpha); the joint contributes Rz(theta) before it.
_LINK_CONST = [ur16e.dh_transform(0.0, ur16e.D[i], ur16e.A[i], ur16e.ALPHA[i]) for i in range(6)]


@dataclass(frozen=True)
class IKResult:
    """Joint solution (6,) and its residual: position error (m) and rotation error (rad)."""

    q: np.ndarray
    pos_err_m: float
    rot_err_rad: float

    def converged(self, pos_tol_m: float = 1e-3, rot_tol_rad: float = np.deg2rad(0.5)) -> bool:
        return self.pos_err_m <= pos_tol_m and self.rot_err_rad <= rot_tol_rad


def _jacobian(frames: list[np.ndarray]) -> np.ndarray:
    """Geometric Jacobian (6, 6) from the joint frames and the TCP frame (last)."""
    stacked = np.stack(frames[:6])
    z, o = stacked[:, :3, 2], stacked[:, :3, 3]
    p = frames[-1][:3, 3]
    J = np.empty((6, 6))
    J[:3] = np.cross(z, p - o).T
    J[3:] = z.T
    return J


def branch_limits(q_home: np.ndarray) -> np.ndarray:
    """Joint limits (6, 2) that keep the IK on the home configuration's branch.

    The elbow and wrist 2 keep their sign (they pass through singularities at 0, where damped least squares
    would otherwise flip the arm into another branch over a long sequence of targets); the other joints stay
    within ±π of home, inside the hardware limits.
    """
    limits = np.stack([q_home - np.pi, q_home + np.pi], axis=1)
    for i in (2, 4):  # elbow, wrist_2
        sign = np.sign(q_home[i]) or 1.0
        lo, hi = sorted((sign * 0.05, sign * (np.pi - 0.05)))
        limits[i] = (lo, hi)
    return np.clip(limits, _LIMITS[:, :1], _LIMITS[:, 1:])


class ArmKinematics:
    """Forward kinematics, Jacobian and IK of the TCP of one arm in the world frame.

    Args:
        base_pos: world position (3,) of the arm's base frame.
        base_rot: world rotation (3, 3) of the arm's base frame.
        tcp_offset_m: distance from the flange to the TCP along the flange's z axis.
        q_home: if given, IK stays on this configuration's branch (:func:`branch_limits`).
    """

    def __init__(
        self,
        base_pos: np.ndarray,
        base_rot: np.ndarray,
        tcp_offset_m: float = TCP_OFFSET_M,
        q_home: np.ndarray | None = None,
    ):
        self.limits = _LIMITS.copy() if q_home is None else branch_limits(np.asarray(q_home, float))
        self.base = np.eye(4)
        self.base[:3, :3], self.base[:3, 3] = base_rot, base_pos
        self.tcp = np.eye(4)
        self.tcp[2, 3] = tcp_offset_m

    def frames(self, q: np.ndarray) -> list[np.ndarray]:
        """World transforms of the joint frames 0..5 (each joint turns about its frame's z) and the TCP."""
        T = self.base
        out = [T]
        rz = np.eye(4)
        c, s = np.cos(q), np.sin(q)
        for i in range(6):
            rz[0, 0], rz[0, 1], rz[1, 0], rz[1, 1] = c[i], -s[i], s[i], c[i]
            T = T @ rz @ _LINK_CONST[i]
            out.append(T)
        out[-1] = out[-1] @ self.tcp
        return out

    def forward(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """TCP world position (3,) and rotation (3, 3) at joint angles ``q`` (6,)."""
        T = self.frames(q)[-1]
        return T[:3, 3].copy(), T[:3, :3].copy()

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Geometric Jacobian (6, 6) of the TCP: rows 0–2 linear velocity, rows 3–5 angular velocity (world)."""
        return _jacobian(self.frames(q))

    def solve(
        self,
        q0: np.ndarray,
        pos: np.ndarray,
        rot: np.ndarray,
        max_iters: int = 30,
        pos_tol_m: float = 5e-5,
        rot_tol_rad: float = 5e-4,
        damping: float = 0.02,
        max_step_rad: float = 0.25,
    ) -> IKResult:
        """Joint angles reaching TCP pose (``pos``, ``rot``) starting from ``q0``.

        Damped least squares with a per-iteration step limit and joint-limit clamping; stops when both residuals
        are under tolerance or after ``max_iters``. Never returns non-finite values.
        """
        q = np.clip(np.array(q0, dtype=float), self.limits[:, 0], self.limits[:, 1])
        for _ in range(max_iters):
            frames = self.frames(q)
            T = frames[-1]
            e_pos = pos - T[:3, 3]
            e_rot = matrix_to_axis_angle(rot @ T[:3, :3].T)
            if np.linalg.norm(e_pos) < pos_tol_m and np.linalg.norm(e_rot) < rot_tol_rad:
                break
            J = _jacobian(frames)
            err = np.concatenate([e_pos, 0.3 * e_rot])  # weight rotation: 0.3 m per rad
            Jw = J.copy()
            Jw[3:] *= 0.3
            dq = Jw.T @ np.linalg.solve(Jw @ Jw.T + damping**2 * np.eye(6), err)
            step = np.abs(dq).max()
            if step > max_step_rad:
                dq *= max_step_rad / step
            q = np.clip(q + dq, self.limits[:, 0], self.limits[:, 1])
        p, R = self.forward(q)
        return IKResult(
            q=q,
            pos_err_m=float(np.linalg.norm(pos - p)),
            rot_err_rad=float(np.linalg.norm(matrix_to_axis_angle(rot @ R.T))),
        )
