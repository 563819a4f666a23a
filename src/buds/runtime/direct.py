"""Monolithic control: one policy drives both arms with the full 14-D action, no stabilize/act structure."""

from __future__ import annotations

import time

import numpy as np

from buds.policy.base import Policy
from buds.runtime.interface import BimanualRobot
from buds.runtime.loop import EpisodeLog, LoopState, StepEvent


def run_direct(robot: BimanualRobot, policy: Policy) -> EpisodeLog:
    """Step ``policy`` (14-D actions) until the task is done or the budget runs out; every step is an ACT event."""
    ep = EpisodeLog()
    policy.reset()
    while not robot.is_done() and robot.steps < robot.budget:
        obs = robot.observe()
        t0 = time.perf_counter()
        action = np.asarray(policy.act(obs), np.float32)
        latency = (time.perf_counter() - t0) * 1e3
        robot.act_bimanual(action)
        ep.events.append(
            StepEvent(step=robot.steps, state=LoopState.ACT.value, latency_ms=latency, annotations=robot.annotations())
        )
    done = robot.is_done()
    ep.final_state = (LoopState.DONE if done else LoopState.FAILED).value
    ep.reason = "task complete" if done else f"step budget of {robot.budget} exhausted"
    ep.steps, ep.progress = robot.steps, robot.progress()
    return ep
