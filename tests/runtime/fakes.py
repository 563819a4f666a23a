"""A fake robot implementing the BimanualRobot protocol and fake models, for the loop's tests."""

from __future__ import annotations

import numpy as np

from buds.geometry.camera import CameraInfo
from buds.policy.base import KeypointPrediction
from buds.runtime.interface import MotionResult

W, H = 64, 48
CAMERA_HEIGHT_M = 1.0


def overhead() -> CameraInfo:
    """A camera 1 m above the table looking straight down (image right = +x, image down = -y)."""
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = [0.0, 0.5, CAMERA_HEIGHT_M]
    K = np.array([[50.0, 0, W / 2], [0, 50.0, H / 2], [0, 0, 1]])
    return CameraInfo("overhead", K, T, W, H)


class FakeRobot:
    """Counts steps; the task is done after ``act_steps_to_done`` acting steps.

    ``depth`` is the overhead depth image (1 m everywhere: the table); zero it somewhere to make pixels invalid.
    """

    def __init__(self, budget: int = 100, act_steps_to_done: int = 10, actor_grasped: bool = False):
        self.steps, self.budget = 0, budget
        self.act_steps_to_done = act_steps_to_done
        self.acted = 0
        self.depth = np.full((H, W), CAMERA_HEIGHT_M, np.float32)
        self.holds: list[np.ndarray] = []
        self.grasps: list[np.ndarray] = []
        self.actions: list[np.ndarray] = []
        self.stabilizer_moves: list[np.ndarray] = []
        self.releases = 0
        self.actor_releases = 0
        self.parked: list[str] = []
        self.views_cleared: list[str] = []
        self.asides: list[str] = []  # "aside" / "back", in call order
        self.holding_actor = actor_grasped
        self.release_at: set[int] = set()  # acted-step counts at which the actor must let go
        self.hold_succeeds = True
        self.tcp = np.array([0.0, 0.5, 0.3])

    def observe(self):
        return {"overhead_rgb": np.zeros((H, W, 3), np.uint8), "overhead_depth": self.depth.copy()}

    def camera(self, name):
        return overhead()

    def workspace(self):
        return np.array([-0.5, 0.12, -0.01]), np.array([0.5, 0.9, 0.75])

    def grasp_point(self, surface_world, role):
        return np.asarray(surface_world, float)

    def hold(self, point_world):
        self.holds.append(np.asarray(point_world))
        self.steps += 5
        return MotionResult(self.hold_succeeds, 5, "" if self.hold_succeeds else "nothing between the pads")

    def release(self):
        self.releases += 1
        self.steps += 2
        return MotionResult(True, 2)

    def stabilizer_tcp(self):
        return self.tcp.copy()

    def move_stabilizer(self, dxyz):
        self.stabilizer_moves.append(np.asarray(dxyz))
        self.tcp = self.tcp + np.asarray(dxyz)
        self.steps += 1

    def actor_grasp(self, point_world):
        self.grasps.append(np.asarray(point_world))
        self.steps += 4
        self.holding_actor = True
        return MotionResult(True, 4)

    def clear_view(self, role):
        self.views_cleared.append(role)
        self.steps += 3
        return MotionResult(True, 3)

    def actor_aside(self):
        self.asides.append("aside")
        return MotionResult(True, 0)

    def actor_back(self):
        self.asides.append("back")
        return MotionResult(True, 0)

    def park(self, role):
        self.parked.append(role)
        self.steps += 3
        return MotionResult(True, 3)

    def act(self, action3):
        self.actions.append(np.asarray(action3))
        self.acted += 1
        self.steps += 1

    def act_bimanual(self, action14):
        self.actions.append(np.asarray(action14))
        self.acted += 1
        self.steps += 1

    def wait(self):
        self.steps += 1

    def actor_grasped(self):
        return self.holding_actor

    def actor_release_needed(self):
        return self.holding_actor and self.acted in self.release_at

    def release_actor(self):
        self.release_at.discard(self.acted)
        self.holding_actor = False
        self.actor_releases += 1
        self.steps += 1
        return MotionResult(True, 1)

    def is_done(self):
        return self.acted >= self.act_steps_to_done

    def progress(self):
        return min(1.0, self.acted / self.act_steps_to_done)

    def annotations(self):
        return {"progress": self.progress()}


class FakePoint:
    """Returns the pixels of ``pixels`` in turn (the last one repeats)."""

    def __init__(self, *pixels, camera: str = "overhead"):
        self.pixels, self.camera, self.calls = [np.asarray(p, float) for p in pixels], camera, 0

    def predict(self, obs):
        px = self.pixels[min(self.calls, len(self.pixels) - 1)]
        self.calls += 1
        return KeypointPrediction(px, self.camera)


class FakeRestab:
    """Fires (probability 1) on the calls listed in ``fire_on`` (0-based)."""

    def __init__(self, fire_on=()):
        self.fire_on, self.calls = set(fire_on), 0

    def probability(self, obs):
        p = 1.0 if self.calls in self.fire_on else 0.0
        self.calls += 1
        return p


class FakePolicy:
    def __init__(self, action=(0.0, 0.0, -0.01)):
        self.action, self.resets, self.calls = np.asarray(action, float), 0, 0

    def reset(self):
        self.resets += 1

    def act(self, obs):
        self.calls += 1
        return self.action.copy()


class FakeArrival:
    def __init__(self, after: int):
        self.after, self.calls = after, 0

    def arrived(self, tcp, speed):
        self.calls += 1
        return self.calls >= self.after
