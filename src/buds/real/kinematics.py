"""UR forward kinematics from the published DH parameters, the arm's link skeleton, and segment distances.

The skeleton is the chain of DH frame origins (base, shoulder, elbow, wrists, flange) plus the TCP: 7 points,
6 segments per arm. The minimum-distance check between the two arms uses it; a link's radius is part of the
configured minimum distance (see :class:`~buds.real.limits.SafetyLimits`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class DH:
    """Standard DH parameters of a 6-joint UR arm (m, rad). Defaults: UR16e, as UR publishes them."""

    d: tuple[float, ...] = (0.1807, 0.0, 0.0, 0.17415, 0.11985, 0.11655)
    a: tuple[float, ...] = (0.0, -0.4784, -0.36, 0.0, 0.0, 0.0)
    alpha: tuple[float, ...] = (np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0)


UR16E = DH()


def _dh(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d], [0, 0, 0, 1.0]])


def frames(q: np.ndarray, dh: DH = UR16E) -> list[np.ndarray]:
    """``T_base_i`` (4, 4) for i = 0 (base) .. 6 (flange) at joint angles ``q`` (6,) rad."""
    out = [np.eye(4)]
    for i in range(6):
        out.append(out[-1] @ _dh(float(q[i]), dh.d[i], dh.a[i], dh.alpha[i]))
    return out


def flange(q: np.ndarray, dh: DH = UR16E) -> np.ndarray:
    """``T_base_flange`` (4, 4)."""
    return frames(q, dh)[-1]


def tcp(q: np.ndarray, T_flange_tcp: np.ndarray, dh: DH = UR16E) -> np.ndarray:
    """``T_base_tcp`` (4, 4) for the tool offset ``T_flange_tcp``."""
    return flange(q, dh) @ T_flange_tcp


def skeleton(q: np.ndarray, T_world_base: np.ndarray, T_flange_tcp: np.ndarray, dh: DH = UR16E) -> np.ndarray:
    """World points (7, 3) of the arm's skeleton: the DH frame origins, then the TCP."""
    fs = frames(q, dh)
    pts = [f[:3, 3] for f in fs] + [(fs[-1] @ T_flange_tcp)[:3, 3]]
    pts = np.array(pts)
    return pts @ T_world_base[:3, :3].T + T_world_base[:3, 3]


def segment_distance(p0: np.ndarray, p1: np.ndarray, q0: np.ndarray, q1: np.ndarray) -> float:
    """Shortest distance (m) between segments ``p0 p1`` and ``q0 q1`` (3,) each (closed form, clamped)."""
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a, e, f = float(d1 @ d1), float(d2 @ d2), float(d2 @ r)
    eps = 1e-12
    if a <= eps and e <= eps:
        return float(np.linalg.norm(r))
    if a <= eps:
        s, t = 0.0, np.clip(f / e, 0.0, 1.0)
    else:
        c = float(d1 @ r)
        if e <= eps:
            s, t = np.clip(-c / a, 0.0, 1.0), 0.0
        else:
            b = float(d1 @ d2)
            denom = a * e - b * b
            s = np.clip((b * f - c * e) / denom, 0.0, 1.0) if denom > eps else 0.0
            t = (b * s + f) / e
            if t < 0.0:
                s, t = np.clip(-c / a, 0.0, 1.0), 0.0
            elif t > 1.0:
                s, t = np.clip((b - c) / a, 0.0, 1.0), 1.0
    return float(np.linalg.norm((p0 + s * d1) - (q0 + t * d2)))


def skeleton_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Shortest distance (m) between two skeletons (N, 3) and (M, 3), segment against segment."""
    return min(segment_distance(a[i], a[i + 1], b[j], b[j + 1]) for i in range(len(a) - 1) for j in range(len(b) - 1))


def inverse(
    T_base_tcp: np.ndarray, q_near: np.ndarray, T_flange_tcp: np.ndarray, dh: DH = UR16E, iters: int = 100
) -> np.ndarray | None:
    """Joint angles (6,) reaching ``T_base_tcp``, found by damped least squares from ``q_near``; ``None`` when
    it does not converge to 0.1 mm / 1 mrad (out of reach). Used by the fake controller, where a real UR
    answers ``getInverseKinematics`` itself."""
    from buds.real.pose import matrix_to_rotvec

    q = np.asarray(q_near, float).copy()
    for _ in range(iters):
        T = tcp(q, T_flange_tcp, dh)
        err = np.concatenate([T_base_tcp[:3, 3] - T[:3, 3], matrix_to_rotvec(T_base_tcp[:3, :3] @ T[:3, :3].T)])
        if np.linalg.norm(err[:3]) < 1e-4 and np.linalg.norm(err[3:]) < 1e-3:
            return q
        J = np.zeros((6, 6))
        h = 1e-6
        for j in range(6):
            dq = q.copy()
            dq[j] += h
            Tj = tcp(dq, T_flange_tcp, dh)
            J[:3, j] = (Tj[:3, 3] - T[:3, 3]) / h
            J[3:, j] = matrix_to_rotvec(Tj[:3, :3] @ T[:3, :3].T) / h
        lam = 1e-3
        q = q + J.T @ np.linalg.solve(J @ J.T + lam * np.eye(6), err)
    return None
