"""Simulator oracles in place of every learned component (the ``oracle`` method, the upper bound).

They read privileged state from a :class:`~buds.sim.env.BudsEnv`, so only the simulator offers them. The oracle
keypoints carry the oracle's world point, which the loop uses directly (no deprojection), exactly as
:func:`~buds.runtime.scripted.run_scripted_episode` does.
"""

from __future__ import annotations

import numpy as np

from buds.policy.base import KeypointPrediction
from buds.sim.env import BudsEnv
from buds.sim.scripted import ActorExpert


class OraclePoint:
    """A point model from the task oracle's ``<key>_px`` / ``<key>_world``.

    Args:
        env: the environment.
        key: ``"stabilize_point"`` (f^k) or ``"actor_grasp"`` (f^g).
        pixels_only: give only the pixel, so the loop deprojects it with depth like a learned model's output
            (the upper bound of the learned pipeline's geometry: occlusion, depth, grasp height).
    """

    def __init__(self, env: BudsEnv, key: str, pixels_only: bool = False):
        self.env, self.key, self.pixels_only = env, key, bool(pixels_only)
        self.camera = env.task.keypoint_camera

    def predict(self, obs: dict[str, np.ndarray]) -> KeypointPrediction:
        world, px = self.env.task.oracle(self.env).point(self.key)
        return KeypointPrediction(px, self.camera, None if self.pixels_only else world)


class OracleStabilizePoint(OraclePoint):
    """f^k from the task oracle: ``stabilize_point_px`` / ``stabilize_point_world``."""

    def __init__(self, env: BudsEnv, pixels_only: bool = False):
        super().__init__(env, "stabilize_point", pixels_only)


class OracleGraspPoint(OraclePoint):
    """f^g from the task oracle: ``actor_grasp_px`` / ``actor_grasp_world``."""

    def __init__(self, env: BudsEnv, pixels_only: bool = False):
        super().__init__(env, "actor_grasp", pixels_only)


class OracleRestab:
    """f^r from the task oracle: probability 1 when ``restabilize_needed``, else 0."""

    def __init__(self, env: BudsEnv):
        self.env = env

    def probability(self, obs: dict[str, np.ndarray]) -> float:
        return 1.0 if self.env.task.oracle(self.env).restabilize_needed else 0.0


class ExpertActing:
    """π^a replaced by the task's scripted actor (closed loop on simulator state)."""

    def __init__(self, env: BudsEnv, expert: ActorExpert):
        self.env, self.expert = env, expert

    def reset(self) -> None:
        self.expert.reset(self.env)

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        return np.asarray(self.expert.action(self.env), dtype=np.float64)


class OracleArrival:
    """BC-Stabilizer's stop signal: the TCP lies in the task's valid stabilizing region and has slowed down.

    Args:
        env: the environment.
        max_speed_m: TCP speed (m per control step) under which the stabilizer counts as settled.
    """

    def __init__(self, env: BudsEnv, max_speed_m: float = 0.004):
        self.env, self.max_speed_m = env, float(max_speed_m)

    def arrived(self, tcp_world: np.ndarray, speed_m_per_step: float) -> bool:
        inside = bool(self.env.task.in_stabilize_region(self.env, np.asarray(tcp_world, float)[None])[0])
        return inside and speed_m_per_step <= self.max_speed_m
