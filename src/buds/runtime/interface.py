"""The robot interface the stabilize-and-act loop drives; the simulator and the real robot implement it.

Role-level commands only: the stabilizer holds points, the actor grasps and acts. Every command that moves an
arm takes one or more 10 Hz control steps and counts against the step budget. Implementations:
:class:`~buds.runtime.sim_robot.SimRobot` (over :class:`~buds.runtime.roles.Roles`); a real-robot adapter implements the
same protocol (``actor_release_needed`` then comes from an operator or a model, ``annotations`` is empty).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from buds.geometry.camera import CameraInfo


@dataclass
class MotionResult:
    """Outcome of a multi-step role command.

    Attributes:
        success: the motion (and grasp, where there is one) succeeded.
        steps: control steps it took.
        reason: why it failed (empty on success).
        info: adapter-specific facts for logs (the simulator adds oracle facts, e.g. ``point_in_region``).
    """

    success: bool
    steps: int = 0
    reason: str = ""
    info: dict[str, Any] = field(default_factory=dict)


@runtime_checkable
class BimanualRobot(Protocol):
    """Two arms in the stabilizer / actor roles, with calibrated cameras.

    Attributes:
        steps: control steps taken since the episode started.
        budget: control steps allowed in this episode.
    """

    steps: int
    budget: int

    def observe(self) -> dict[str, np.ndarray]:
        """The latest observation (``<camera>_rgb``, ``<camera>_depth``, ``proprio``, ``ee_pose``)."""

    def camera(self, name: str) -> CameraInfo:
        """Calibration of a camera now (``K``, ``T_world_cam``)."""

    def workspace(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper corners (3,) (m, world) of the box every commanded point must lie in."""

    def grasp_point(self, surface_world: np.ndarray, role: str) -> np.ndarray:
        """Where the ``role``'s TCP grasps for a surface point a camera saw (deprojected keypoint): the task's grasp
        height, a point seen through an arm in front of the object moved down to it. Exact points skip this."""

    def hold(self, point_world: np.ndarray) -> MotionResult:
        """Stabilizer: move to ``point_world``, grasp and hold it still (non-compliant)."""

    def release(self) -> MotionResult:
        """Stabilizer: let go of the held point and back off."""

    def stabilizer_tcp(self) -> np.ndarray:
        """Measured stabilizer TCP position (3,) (m, world)."""

    def move_stabilizer(self, dxyz: np.ndarray) -> None:
        """Stabilizer: one control step of Δ TCP position (3,) (m), gripper open (BC-Stabilizer)."""

    def actor_grasp(self, point_world: np.ndarray) -> MotionResult:
        """Actor: reach the pre-grasp above ``point_world`` and grasp."""

    def clear_view(self, role: str) -> MotionResult:
        """Move the ``"actor"`` or ``"stabilizer"`` out of the keypoint camera's view (e.g. to its start pose)
        if it holds nothing; an arm that holds something stays."""

    def actor_aside(self) -> MotionResult:
        """Actor: move what it holds out of the keypoint camera's view while the stabilizer restabilizes, where the
        task names a place for it (:meth:`~buds.taskspec.TaskSpec.actor_aside_position`); elsewhere nothing moves."""

    def actor_back(self) -> MotionResult:
        """Actor: back to where :meth:`actor_aside` took it from (nothing moves if it did not step aside)."""

    def park(self, role: str) -> MotionResult:
        """Move the ``"actor"`` or ``"stabilizer"`` to its parking pose, letting go of what it holds (an episode
        without that role, e.g. ``buds check-task``'s ``none`` stabilizer)."""

    def act(self, action3: np.ndarray) -> None:
        """Actor: one control step in the task's 3-D action space."""

    def act_bimanual(self, action14: np.ndarray) -> None:
        """Both arms: one control step of the full 14-D action (Monolithic)."""

    def wait(self) -> None:
        """One control step with both arms still."""

    def actor_grasped(self) -> bool:
        """Whether the actor holds what it must act with."""

    def actor_release_needed(self) -> bool:
        """Whether the actor must let go now (a sub-goal is complete)."""

    def release_actor(self) -> MotionResult:
        """Actor: open and lift clear."""

    def is_done(self) -> bool:
        """Whether the task is complete."""

    def progress(self) -> float | None:
        """Fraction of the task completed, where the robot can tell (``None`` otherwise)."""

    def annotations(self) -> dict[str, Any]:
        """Privileged facts for failure attribution, logged with each event (empty on a real robot)."""
