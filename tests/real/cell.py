"""A fake cell for the real-robot tests: two fake UR controllers (ur-rtde's API), recorded frames of a flat
table seen from 0.95 m above, a calibration, and scripted components."""

from __future__ import annotations

import numpy as np

from buds.policy.base import Components, KeypointPrediction
from buds.real.calibration_file import CameraCalibration, now_iso
from buds.real.clock import SimulatedClock
from buds.real.config import RealConfig
from buds.real.fake_rtde import FakeCell
from buds.real.recorded import RecordedCamera, write_camera_json, write_frame
from buds.real.robot import URBimanualRobot

W, H = 64, 48
TABLE_DEPTH_M = 0.95  # camera 1 m above z = 0; the table top is at z = 0.05
K = np.array([[50.0, 0, W / 2], [0, 50.0, H / 2], [0, 0, 1]])


def overhead_T() -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = [0.0, 0.5, 1.0]
    return T


def pixel_of(point_world) -> np.ndarray:
    """Pixel (u, v) of a world point on the table, for the overhead camera above."""
    p = np.linalg.inv(overhead_T()) @ np.append(point_world, 1.0)
    return K[:2, :2] @ (p[:2] / p[2]) + K[:2, 2]


def write_frames(folder, n: int = 20, fps: float = 10.0, depth: np.ndarray | None = None) -> None:
    write_camera_json(folder, "overhead", K, W, H, fps)
    rng = np.random.default_rng(0)
    for i in range(n):
        rgb = rng.integers(0, 255, (H, W, 3), dtype=np.uint8)
        write_frame(folder, "overhead", i, rgb, np.full((H, W), TABLE_DEPTH_M, np.float32) if depth is None else depth)


class Point:
    """f^k / f^g stand-in: always the same pixel of the overhead camera."""

    camera = "overhead"

    def __init__(self, px):
        self.px = np.asarray(px, float)

    def predict(self, obs):
        return KeypointPrediction(self.px, self.camera)


class Never:
    def probability(self, obs):
        return 0.0


class Scripted:
    """π^a stand-in: ``actions[i]`` on call i (the last repeats); ``hook(i)`` runs first (a test's fault)."""

    def __init__(self, actions, hook=None):
        self.actions, self.hook, self.calls, self.resets = [np.asarray(a, float) for a in actions], hook, 0, 0

    def reset(self):
        self.resets += 1

    def act(self, obs):
        if self.hook is not None:
            self.hook(self.calls)
        a = self.actions[min(self.calls, len(self.actions) - 1)]
        self.calls += 1
        return a


STAB_POINT = np.array([-0.1, 0.5, 0.05])


def components(acting, point=STAB_POINT, restab=None) -> Components:
    return Components(acting=acting, keypoint=Point(pixel_of(point)), restab=restab or Never())


class Cell:
    """The pieces of one fake run, connected."""

    def __init__(
        self, tmp_path, config: RealConfig | None = None, loop_frames: bool = True, n_frames: int = 20, wrap_camera=None
    ):
        self.config = config or RealConfig(actor_holds_tool=True, budget_steps=200)
        self.clock = SimulatedClock()
        homes = {c.ip: c.home_q for c in self.config.arms.values()}
        offsets = {c.ip: c.tcp_offset for c in self.config.arms.values()}
        self.fake = FakeCell(homes, offsets, self.clock)
        frames = tmp_path / "frames"
        if not (frames / "overhead").exists():
            write_frames(frames, n_frames)
        self.camera = RecordedCamera(frames, "overhead", self.clock, loop=loop_frames)
        if wrap_camera is not None:  # a test's faulty camera around the recorded one
            self.camera = wrap_camera(self.camera)
        calib = {"overhead": CameraCalibration(overhead_T(), overhead_T(), "left", "test", now_iso())}
        self.robot = URBimanualRobot(self.config, {"overhead": self.camera}, calib, self.fake, self.clock)
        self.robot.connect()

    def arm(self, role: str):
        arm = self.config.stabilizer_arm if role == "stabilizer" else self.config.actor_arm
        return self.fake.arms[self.config.arms[arm].ip]

    def ip(self, role: str) -> str:
        arm = self.config.stabilizer_arm if role == "stabilizer" else self.config.actor_arm
        return self.config.arms[arm].ip

    def sent(self, role: str, method: str = "servoL"):
        return [s for s in self.arm(role).sent if s[1] == method]
