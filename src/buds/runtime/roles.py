"""The role-level interface over two arms: a stabilizer that holds points, an actor that acts.

:class:`Roles` runs the role motions (approach, descend, close, lift, park, carry) on any
:class:`~buds.runtime.arms.Arms` (the simulated workcell: :class:`buds.sim.arms.SimArms`), with the task's
:class:`~buds.taskspec.TaskSpec` for the geometry. Every control step is one 14-D command, so observers (recorders,
video writers) see every step, and the 14-D actions of scripted role motions are real bimanual demonstrations.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from buds.errors import InvalidActionError
from buds.geometry.rotations import matrix_to_axis_angle
from buds.runtime.arms import ARMS, Arms

APPROACH_HEIGHT_M = 0.08  # pre-grasp height above a grasp point
GRASP_SETTLE_STEPS = 4  # control steps with the gripper closing before a grasp is judged
CARRY_MAX_STEPS = 60  # control steps a carrying stabilizer may take to reach its carry pose

Observer = Callable[[dict, np.ndarray, dict], None]


@dataclass
class MoveResult:
    """Outcome of a scripted multi-step motion."""

    success: bool
    steps: int
    reason: str = ""


class Roles:
    """Stabilizer and actor roles over two arms (which physical arm plays which: the task spec).

    Args:
        arms: the arms (e.g. ``SimArms(env)`` after ``env.reset``).
        observers: called after every control step with ``(obs, action14, info)``.
    """

    def __init__(self, arms: Arms, observers: list[Observer] | None = None):
        self.arms, self.spec = arms, arms.spec
        self.stabilizer = self.spec.stabilizer_arm
        self.actor = self.spec.actor_arm
        self.observers: list[Observer] = list(observers or [])
        self.obs: dict | None = None
        self.info: dict = {}
        # An arm that already holds something (a task's pre-grasp) keeps its gripper closed.
        self._grip = {arm: arms.holding(arm) for arm in ARMS}
        self.hold_point: np.ndarray | None = None
        # Where a carrying stabilizer took its object: it carries it back there to clear the view (``release``).
        self._start_pos = arms.tcp_pose(self.stabilizer)[0].copy()
        self.done = False
        self._aside_from: tuple[np.ndarray, np.ndarray] | None = None  # actor target pose before step_aside
        # What the arms are doing, for observers (recorders label steps by it): "idle", "stabilize" (the
        # stabilizer moving to a point and grasping), "release", "park", "aside" (the actor stepping out of view and
        # back, :meth:`step_aside`), "actor_grasp", "act".
        self._phase = "idle"
        self.phase_listeners: list[Callable[[str], None]] = []

    @property
    def phase(self) -> str:
        return self._phase

    @phase.setter
    def phase(self, value: str) -> None:
        """Set the phase; listeners hear of a change before the phase's first step (the scene as it was)."""
        if value != self._phase:
            self._phase = value
            for listener in self.phase_listeners:
                listener(value)

    # --- primitives -------------------------------------------------------------------------------------
    def step(self, action14: np.ndarray) -> tuple[dict, dict]:
        """One control step with a 14-D action; notifies observers."""
        obs, info, done = self.arms.command(action14)
        self.obs, self.info, self.done = obs, info, done
        for observer in self.observers:
            observer(obs, action14, info)
        return obs, info

    def _action(self, deltas: dict[str, tuple[np.ndarray, np.ndarray]] | None = None) -> np.ndarray:
        a = np.zeros(14, dtype=np.float32)
        for k, arm in enumerate(ARMS):
            dpos, drot = (deltas or {}).get(arm, (np.zeros(3), np.zeros(3)))
            a[7 * k : 7 * k + 3] = dpos
            a[7 * k + 3 : 7 * k + 6] = drot
            a[7 * k + 6] = 1.0 if self._grip[arm] else -1.0
        return a

    def move(
        self,
        arm: str,
        pos: np.ndarray,
        rot: np.ndarray | None = None,
        max_steps: int = 60,
        tol_m: float = 0.002,
    ) -> MoveResult:
        """Move ``arm``'s TCP target to ``pos`` (and ``rot``) in straight steps; the other arm keeps still."""
        rot = self.arms.target_pose(arm)[1] if rot is None else rot
        max_dpos, max_drot = self.arms.max_dpos_m, self.arms.max_drot_rad
        for n in range(1, max_steps + 1):
            target_pos, target_rot = self.arms.target_pose(arm)
            dpos = np.asarray(pos, float) - target_pos
            drot = matrix_to_axis_angle(rot @ target_rot.T)
            if np.linalg.norm(dpos) < 1e-6 and np.linalg.norm(drot) < 1e-6:
                tcp, _ = self.arms.tcp_pose(arm)
                if np.linalg.norm(tcp - pos) < tol_m:
                    return MoveResult(True, n - 1)
            dpos = dpos * min(1.0, 0.999 * max_dpos / max(np.linalg.norm(dpos), 1e-12))
            drot = drot * min(1.0, 0.999 * max_drot / max(np.linalg.norm(drot), 1e-12))
            self.step(self._action({arm: (dpos, drot)}))
            if self.arms.unreachable(arm):
                return MoveResult(False, n, "target unreachable")
        tcp, _ = self.arms.tcp_pose(arm)
        ok = np.linalg.norm(tcp - pos) < 5 * tol_m
        return MoveResult(ok, max_steps, "" if ok else "did not settle")

    def wait(self, steps: int = 1) -> None:
        """Keep both arms still for ``steps`` control steps."""
        for _ in range(steps):
            self.step(self._action())

    def grasp(self, arm: str, point: np.ndarray, rot: np.ndarray, max_steps: int = 80) -> MoveResult:
        """Open, approach from above, descend to ``point``, close; success when something is held."""
        self.set_gripper(arm, False)
        above = np.asarray(point, float) + np.array([0.0, 0.0, APPROACH_HEIGHT_M])
        first = self.move(arm, above, rot, max_steps=max_steps)
        if not first.success:
            return first
        second = self.move(arm, point, rot, max_steps=max_steps)
        self.set_gripper(arm, True)
        self.wait(GRASP_SETTLE_STEPS)
        steps = first.steps + second.steps + GRASP_SETTLE_STEPS
        if not self.arms.holding(arm):
            return MoveResult(False, steps, "nothing between the pads")
        return MoveResult(True, steps)

    def set_gripper(self, arm: str, closed: bool) -> None:
        self._grip[arm] = closed
        if not closed:
            self.arms.let_go(arm)

    # --- roles ------------------------------------------------------------------------------------------
    def hold(self, point_world: np.ndarray) -> MoveResult:
        """Stabilizer: grasp the scene at ``point_world`` in the task's fixed orientation and hold it still."""
        point = np.asarray(point_world, dtype=float)
        if point.shape != (3,) or not np.all(np.isfinite(point)):
            raise InvalidActionError(f"hold point must be a finite (3,) world point, got {point_world!r}")
        self.arms.hold(self.stabilizer, False)
        self.phase = "stabilize"
        if self.spec.stabilizer_carries:
            result = self._carry_to(point)
        else:
            result = self.grasp(self.stabilizer, point, self.spec.stabilizer_grasp_rot())
        if result.success:
            self.arms.hold(self.stabilizer, True)
            self.hold_point = point
        return result

    def _carry_to(self, point: np.ndarray) -> MoveResult:
        """Stabilizer of a ``stabilizer_carries`` task: bring the object it holds to the point's carry pose."""
        if not self.arms.holding(self.stabilizer):
            return MoveResult(False, 0, "stabilizer holds nothing to carry")
        self._actor_lets_go()
        pos, rot = self.spec.carry_pose(point)
        return self._carry(pos, rot, tol_m=0.002)

    def _actor_lets_go(self) -> None:
        """Before a carry: carrying what the actor holds would close a chain through both arms."""
        if self.arms.holding(self.actor):
            self.set_gripper(self.actor, False)
            tcp, _ = self.arms.tcp_pose(self.actor)
            self.move(self.actor, tcp + np.array([0.0, 0.0, APPROACH_HEIGHT_M]), max_steps=6, tol_m=0.02)

    def _carry(self, pos: np.ndarray, rot: np.ndarray, tol_m: float) -> MoveResult:
        """Carrying stabilizer: move its TCP, and the object it holds, to ``pos``, ``rot``."""
        result = self.move(self.stabilizer, pos, rot, max_steps=CARRY_MAX_STEPS, tol_m=tol_m)
        if result.success and not self.arms.holding(self.stabilizer):
            return MoveResult(False, result.steps, "dropped the carried object")
        return result

    def release(self) -> MoveResult:
        """Stabilizer: open, leave hold mode, lift clear and park, out of the keypoint camera's view.

        A carrying stabilizer (``Task.stabilizer_carries``) keeps its object: it leaves hold mode, the actor lets go
        and parks, and the stabilizer carries the object back to where it took it, at carry height. Held over the
        last point, the two arms would cover the scene (Pepper Grinder: the next plate) from the overhead camera
        when f^k looks for the next point."""
        self.phase = "release"
        self.arms.hold(self.stabilizer, False)
        self.hold_point = None
        if self.spec.stabilizer_carries:
            if not self.arms.holding(self.stabilizer):
                return MoveResult(True, 0)
            self._actor_lets_go()
            self.park(self.actor)  # hovering over the old point, it too would cover the scene
            self.phase = "release"
            return self._carry(*self.spec.carry_pose(self._start_pos), tol_m=0.01)
        self.set_gripper(self.stabilizer, False)
        self.lift(self.stabilizer)
        # Out of the keypoint camera's view, so the next stabilizing point is predicted from a clear image.
        return self.park(self.stabilizer)

    def lift(self, arm: str) -> MoveResult:
        """Raise ``arm``'s TCP by the approach height (clear of what it just let go)."""
        self.phase = "release"
        return self.move(arm, self.arms.target_pose(arm)[0] + [0, 0, APPROACH_HEIGHT_M], max_steps=6, tol_m=0.01)

    def park(self, arm: str) -> MoveResult:
        """Move an arm to its parking pose, well away from the objects.

        A carrying stabilizer (``Task.stabilizer_carries``) that parks plays no role: it lets go of what it
        holds and backs off along its approach axis before parking.
        """
        self.phase = "park"
        if arm == self.stabilizer and self.spec.stabilizer_carries and self.arms.holding(arm):
            self.arms.hold(arm, False)
            self.set_gripper(arm, False)
            self.wait(GRASP_SETTLE_STEPS)
            target_pos, target_rot = self.arms.target_pose(arm)
            self.move(arm, target_pos - APPROACH_HEIGHT_M * target_rot[:, 2], max_steps=10, tol_m=0.01)
        return self.move(arm, self.spec.park_position(arm), max_steps=40, tol_m=0.01)

    def step_aside(self) -> MoveResult:
        """Actor: carry what it holds to the task's :meth:`~buds.taskspec.TaskSpec.actor_aside_position`, out of
        the keypoint camera's view, while the stabilizer restabilizes; :meth:`step_back` returns it. Nothing moves
        where the task names no such place or the actor is aside already."""
        pos = self.spec.actor_aside_position()
        if pos is None or self._aside_from is not None:
            return MoveResult(True, 0)
        self._aside_from = tuple(x.copy() for x in self.arms.target_pose(self.actor))
        self.phase = "aside"
        return self.move(self.actor, pos, max_steps=40, tol_m=0.01)

    def step_back(self) -> MoveResult:
        """Actor: back to the pose :meth:`step_aside` took it from (nothing if it did not step aside)."""
        if self._aside_from is None:
            return MoveResult(True, 0)
        (pos, rot), self._aside_from = self._aside_from, None
        self.phase = "aside"
        return self.move(self.actor, pos, rot, max_steps=40, tol_m=0.003)

    def actor_grasp(self, point_world: np.ndarray) -> MoveResult:
        """Actor: reach the pre-grasp above ``point_world`` and grasp (the acting policy starts from here)."""
        self.phase = "actor_grasp"
        return self.grasp(self.actor, np.asarray(point_world, float), self.spec.actor_grasp_rot())

    def act(self, action3: np.ndarray) -> tuple[dict, dict]:
        """Actor: one control step in the task's 3-D action space (Δxyz in m, or Δroll/pitch/yaw in rad)."""
        a = np.asarray(action3, dtype=np.float64)
        if a.shape != (3,) or not np.all(np.isfinite(a)):
            raise InvalidActionError(f"actor action must be a finite (3,) array, got shape {a.shape}: {a!r}")
        self.phase = "act"
        if self.spec.actor_space == "rpy":
            delta = (np.zeros(3), np.clip(a, -self.arms.max_drot_rad, self.arms.max_drot_rad))
        else:
            delta = (np.clip(a, -self.arms.max_dpos_m, self.arms.max_dpos_m), np.zeros(3))
        return self.step(self._action({self.actor: delta}))
