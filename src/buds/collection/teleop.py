"""Teleoperated acting demonstrations, as the paper collected them: the stabilizer holds a labelled point while a
person drives the actor (SpaceMouse or keyboard); episodes go to the crash-safe episode writer.

The session drives any :class:`~buds.runtime.interface.BimanualRobot`, the simulator's or the real cell's, with
the runtime's own point resolution (:func:`~buds.runtime.loop.resolve_point`: deprojection, workspace check).
Each step records the observation, the command the device *requested* (``obs["teleop_requested"]``, twist ×
``speed``) and the command *sent* (``actions``: non-finite requests refused, then each component clipped to
``max_step``). Keys: finish keeps the episode, discard drops it, re-record drops it and starts the same episode
again, quit stops (the episode in progress is dropped).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from buds.collection.teleop_input import InputDevice
from buds.data.episodes import EpisodeWriter
from buds.errors import ConfigError, SafetyError
from buds.policy.base import PointModel
from buds.runtime.interface import BimanualRobot
from buds.runtime.loop import KeypointRefused, resolve_point

log = logging.getLogger(__name__)
REQUESTED_KEY = "teleop_requested"


@dataclass(frozen=True)
class TeleopConfig:
    """Attributes:
    out: episode file (appended to).
    episodes: demonstrations to keep.
    speed: command per step at full deflection (m, or rad for ``rpy``).
    max_step: largest sent component per step (the robot's own limits apply on top).
    action_space: ``xyz`` or ``rpy`` (the actor's 3-D action, as the acting policy will output).
    max_steps: steps per episode before it is finished automatically.
    """

    out: Path
    episodes: int = 20
    speed: float = 0.01
    max_step: float = 0.01
    action_space: str = "xyz"
    max_steps: int = 300
    env_meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.action_space not in ("xyz", "rpy"):
            raise ConfigError(f"action_space={self.action_space!r}; valid: ['xyz', 'rpy']")
        if not (0 < self.speed <= 0.1 and 0 < self.max_step <= 0.1):
            raise ConfigError(f"speed={self.speed}, max_step={self.max_step}; allowed: (0, 0.1]")
        if not 1 <= self.episodes <= 10_000 or not 1 <= self.max_steps <= 100_000:
            raise ConfigError(f"episodes={self.episodes}, max_steps={self.max_steps}: need >= 1")


@dataclass
class TeleopSummary:
    kept: int = 0
    discarded: int = 0
    rerecorded: int = 0
    refused_steps: int = 0
    lengths: list[int] = field(default_factory=list)


def sent_command(requested: np.ndarray, max_step: float) -> np.ndarray:
    """The command sent for a request: refused if non-finite (before the clip could hide it), else clipped.

    Raises:
        SafetyError: a non-finite request.
    """
    r = np.asarray(requested, float)
    if not np.all(np.isfinite(r)):
        raise SafetyError(f"teleop request {r.tolist()} is not finite; refused")
    return np.clip(r, -max_step, max_step)


class TeleopSession:
    """Collects demonstrations.

    Args:
        start_episode: ``(rerecord) -> (robot, hold_model)``: a robot at the start of an episode (the simulator
            resets, the same seed when ``rerecord``; the real cell waits for the operator) and the point model
            of the point to hold (an oracle, a trained f^k, or one labelled pixel).
        device: the input device.
        config: the session's settings.
    """

    def __init__(
        self,
        start_episode: Callable[[bool], tuple[BimanualRobot, PointModel]],
        device: InputDevice,
        config: TeleopConfig,
    ):
        self.start_episode, self.device, self.config = start_episode, device, config

    def _hold(self, robot: BimanualRobot, model: PointModel) -> np.ndarray:
        obs = robot.observe()
        try:
            point = resolve_point(robot, model.predict(obs), obs)
        except KeypointRefused as exc:
            raise SafetyError(f"the point to hold is refused: {exc}") from exc
        result = robot.hold(point)
        if not result.success:
            raise SafetyError(f"the stabilizer could not hold {np.round(point, 3).tolist()}: {result.reason}")
        return point

    def run(self) -> TeleopSummary:
        """Collect until ``config.episodes`` are kept or the device says quit."""
        c, summary = self.config, TeleopSummary()
        meta = {"source": "teleop", "device": self.device.name, "action_space": c.action_space, **c.env_meta}
        with EpisodeWriter(c.out, env_meta=meta) as writer:
            rerecord = False
            while summary.kept < c.episodes:
                robot, model = self.start_episode(rerecord)
                rerecord = False
                point = self._hold(robot, model)
                outcome = self._record(robot, writer, summary)
                if outcome == "finish":
                    n = writer.pending_steps
                    writer.end_episode(
                        {"hold_point": point.tolist(), "device": self.device.name, "requested_key": REQUESTED_KEY}
                    )
                    summary.kept += 1
                    summary.lengths.append(n)
                    continue
                writer.discard_episode()
                if outcome == "quit":
                    break
                if outcome == "rerecord":
                    summary.rerecorded += 1
                    rerecord = True
                else:
                    summary.discarded += 1
        return summary

    def _record(self, robot: BimanualRobot, writer: EpisodeWriter, summary: TeleopSummary) -> str:
        c = self.config
        axes = slice(0, 3) if c.action_space == "xyz" else slice(3, 6)
        while True:
            obs = robot.observe()
            inp = self.device.read()
            for event in ("quit", "rerecord", "discard"):
                if event in inp.events:
                    return event
            if "finish" in inp.events and writer.pending_steps:
                return "finish"
            requested = np.asarray(inp.twist, float).reshape(6)[axes] * c.speed
            try:
                sent = sent_command(requested, c.max_step)
            except SafetyError as exc:
                log.warning("%s", exc)
                summary.refused_steps += 1
                robot.wait()
                continue
            robot.act(sent)
            writer.add_step({**obs, REQUESTED_KEY: requested.astype(np.float32)}, sent.astype(np.float32))
            if writer.pending_steps >= c.max_steps:
                return "finish"


class LabelledPoint:
    """The point to hold, labelled once: a pixel of ``camera`` (deprojected with its depth each episode) or a
    world point (m)."""

    def __init__(self, camera: str, px: np.ndarray | None = None, point_world: np.ndarray | None = None):
        from buds.policy.base import KeypointPrediction

        if (px is None) == (point_world is None):
            raise ConfigError("give the point to hold as a pixel or as a world point, not both")
        self.camera = camera
        self._pred = KeypointPrediction(
            np.zeros(2) if px is None else np.asarray(px, float),
            camera,
            None if point_world is None else np.asarray(point_world, float),
        )

    def predict(self, obs: dict[str, np.ndarray]):
        return self._pred
