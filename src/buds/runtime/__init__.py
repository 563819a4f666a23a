"""The stabilize-and-act runtime: the robot interface, its simulator adapter and the Algorithm 1 state machine."""

from buds.runtime.direct import run_direct
from buds.runtime.interface import BimanualRobot, MotionResult
from buds.runtime.loop import EpisodeLog, LoopConfig, LoopState, StabilizeActLoop, StepEvent, resolve_point

__all__ = [
    "BimanualRobot",
    "EpisodeLog",
    "LoopConfig",
    "LoopState",
    "MotionResult",
    "StabilizeActLoop",
    "StepEvent",
    "resolve_point",
    "run_direct",
]
