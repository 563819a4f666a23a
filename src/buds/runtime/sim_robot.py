"""The simulator adapter of :class:`~buds.runtime.interface.BimanualRobot`, over :class:`~buds.runtime.roles.Roles`.

The task-monitoring questions (actor grasped, release needed, done, progress, annotations) go to a
:class:`~buds.runtime.monitor.TaskMonitor`: by default the task's oracle (:class:`~buds.runtime.monitor.OracleMonitor`),
what a real robot gets from an operator. ``annotations`` exposes oracle facts (progress, restabilize needed, held
point valid) that the evaluation uses to attribute failures.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import Any

import numpy as np

from buds import keys
from buds.geometry.camera import CameraInfo, onto_surface
from buds.runtime.guard import check_point
from buds.runtime.interface import MotionResult
from buds.runtime.monitor import AnsweredByMonitor, OracleMonitor, TaskMonitor
from buds.runtime.roles import MoveResult, Observer, Roles
from buds.sim.arms import SimArms
from buds.sim.controller import MAX_DPOS_M
from buds.sim.env import BudsEnv
from buds.sim.workcell import WORKSPACE_HIGH, WORKSPACE_LOW

CLEAR_TOL_M = 0.03  # an arm this close to its parking or start pose leaves the overhead view clear


class OnDemandObservation(Mapping):
    """One step's observation with some cameras rendered only when read: the scene as it is now.

    The keypoint camera is read only when f^k or f^g looks, a few times an episode, yet it is the largest image
    (``Task.keypoint_min_width``): rendering it every step was most of a step's time. Read it in the step it was
    observed (the loop does); each camera renders at most once per observation."""

    def __init__(self, obs: Mapping[str, np.ndarray], env: BudsEnv, cameras: tuple[str, ...]):
        self._obs, self._env = obs, env
        self._camera_of = {keys.image_key(c): c for c in cameras}
        if env.use_depth:
            self._camera_of.update({keys.depth_key(c): c for c in cameras})
        self._rendered: dict[str, tuple[np.ndarray, np.ndarray | None]] = {}

    def __getitem__(self, key: str) -> np.ndarray:
        if key in self._obs:
            return self._obs[key]
        camera = self._camera_of[key]  # KeyError for a key this observation does not have
        if camera not in self._rendered:
            self._rendered[camera] = self._env.render_camera(camera, depth=self._env.use_depth)
        rgb, depth = self._rendered[camera]
        return rgb if key == keys.image_key(camera) else depth

    def __iter__(self) -> Iterator[str]:
        yield from self._obs
        yield from (k for k in self._camera_of if k not in self._obs)

    def __len__(self) -> int:
        return len(self._obs) + sum(k not in self._obs for k in self._camera_of)


def _result(r: MoveResult, **info: Any) -> MotionResult:
    return MotionResult(bool(r.success), int(r.steps), r.reason, dict(info))


class SimRobot(AnsweredByMonitor):
    """A :class:`BimanualRobot` over a reset :class:`BudsEnv`.

    Args:
        env: the environment, just reset.
        obs: the observation ``env.reset`` returned.
        budget: control steps allowed (default: the task's ``max_steps``).
        observers: called after every control step with ``(obs, action14, info)`` (recorders, video).
        monitor: who answers the task-monitoring questions (default: the task's oracle).

    The task's keypoint camera is always in :meth:`observe`'s observation: rendered with every step when ``env``
    observes it, else when it is read (:class:`OnDemandObservation`).
    """

    def __init__(
        self,
        env: BudsEnv,
        obs: dict,
        budget: int | None = None,
        observers: list[Observer] | None = None,
        monitor: TaskMonitor | None = None,
    ):
        self.env = env
        self.monitor = monitor or OracleMonitor(env)
        self.roles = Roles(SimArms(env), observers)
        self.roles.obs = obs
        self.budget = int(budget or env.task.max_steps)
        self._on_demand = tuple(c for c in (env.task.keypoint_camera,) if c not in env.cameras)
        self._start_pose = {arm: env.tcp_pose(arm) for arm in (self.roles.actor, self.roles.stabilizer)}

    @property
    def steps(self) -> int:
        return int(self.env.steps)

    @property
    def actor_space(self) -> str:
        """The actor's 3-D action space: ``"xyz"`` (m) or ``"rpy"`` (rad), for the loop's per-step bound."""
        return self.env.task.actor_space

    # --- sensing ------------------------------------------------------------------------------------
    def observe(self) -> Mapping[str, np.ndarray]:
        if not self._on_demand:
            return self.roles.obs
        return OnDemandObservation(self.roles.obs or {}, self.env, self._on_demand)

    def camera(self, name: str) -> CameraInfo:
        return self.env.camera(name)

    def workspace(self) -> tuple[np.ndarray, np.ndarray]:
        return WORKSPACE_LOW.copy(), WORKSPACE_HIGH.copy()

    def stabilizer_tcp(self) -> np.ndarray:
        return self.env.tcp_pose(self.roles.stabilizer)[0]

    # --- stabilizer -----------------------------------------------------------------------------------
    def _seen_point(self, point: np.ndarray, role: str) -> np.ndarray:
        """A keypoint deprojected onto an arm in front of a flat object (more than ``OCCLUDED_ABOVE_M`` above the
        task's :meth:`~buds.sim.task.Task.seen_surface_z`) is moved along the keypoint camera's ray down to the
        object's surface. Points on the surface (oracle points included) are returned unchanged."""
        origin = self.env.camera(self.env.task.keypoint_camera).T_world_cam[:3, 3]
        return onto_surface(point, origin, self.env.task.seen_surface_z(role))

    def grasp_point(self, surface_world: np.ndarray, role: str) -> np.ndarray:
        point = self._seen_point(np.asarray(surface_world, float), role)
        if role == "stabilizer" and self.env.task.stabilizer_carries:
            return point  # the carried object goes to the point (Task.carry_pose); no grasp there
        return self.env.task.grasp_point_from_surface(point, role)

    def hold(self, point_world: np.ndarray) -> MotionResult:
        point = check_point(point_world, *self.workspace(), what="stabilizer hold point")
        in_region = bool(self.env.task.in_stabilize_region(self.env, point[None])[0])
        return _result(self.roles.hold(point), point_in_region=in_region, hold_point=point.tolist())

    def release(self) -> MotionResult:
        return _result(self.roles.release())

    def move_stabilizer(self, dxyz: np.ndarray) -> None:
        roles = self.roles
        if not self.env.task.stabilizer_carries and roles._grip[roles.stabilizer]:
            roles.set_gripper(roles.stabilizer, False)
        roles.phase = "stabilize"
        d = np.clip(np.asarray(dxyz, float).reshape(3), -MAX_DPOS_M, MAX_DPOS_M)
        # Roles builds the 14-D action with the grippers as they are; it has no public Δ step for one arm.
        roles.step(roles._action({roles.stabilizer: (d, np.zeros(3))}))

    # --- actor ----------------------------------------------------------------------------------------
    def actor_grasp(self, point_world: np.ndarray) -> MotionResult:
        point = check_point(point_world, *self.workspace(), what="actor grasp point")
        result = _result(self.roles.actor_grasp(point), grasp_point=point.tolist())
        if result.success and not self.actor_grasped():
            # The pads closed on something, but not on what the task needs (cloth instead of the slider).
            result.success, result.reason = False, "grasped something other than the task's grasp target"
        return result

    def clear_view(self, role: str) -> MotionResult:
        """Park an empty-handed actor out of the overhead camera's view unless it is parked or at its start pose
        already (``release`` parks the stabilizer, ``release_actor`` the actor)."""
        arm = {"actor": self.roles.actor, "stabilizer": self.roles.stabilizer}[role]
        if self.env.grasp.held[arm]:
            return MotionResult(True, 0, f"{role} holds something; not moved")
        tcp, _ = self.env.tcp_pose(arm)
        clear = (self.env.task.park_position(arm), self._start_pose[arm][0])
        if min(np.linalg.norm(tcp - p) for p in clear) < CLEAR_TOL_M:
            return MotionResult(True, 0, "already out of view")
        return _result(self.roles.park(arm))

    def actor_aside(self) -> MotionResult:
        return _result(self.roles.step_aside())

    def actor_back(self) -> MotionResult:
        return _result(self.roles.step_back())

    def park(self, role: str) -> MotionResult:
        arm = {"actor": self.roles.actor, "stabilizer": self.roles.stabilizer}[role]
        return _result(self.roles.park(arm))

    def act(self, action3: np.ndarray) -> None:
        self.roles.act(np.asarray(action3, float))

    def act_bimanual(self, action14: np.ndarray) -> None:
        self.roles.phase = "act"
        self.roles.step(np.asarray(action14, np.float32))

    def wait(self) -> None:
        self.roles.wait(1)

    def release_actor(self) -> MotionResult:
        """Open, lift and park, as :func:`~buds.runtime.scripted.run_scripted_episode` does (a clear view next)."""
        roles = self.roles
        roles.set_gripper(roles.actor, False)
        roles.lift(roles.actor)
        return _result(roles.park(roles.actor))
