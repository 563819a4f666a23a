"""Monolithic control: one policy drives both arms with the full 14-D action, no stabilize/act structure.

Each action is checked (:func:`~buds.runtime.guard.check_bimanual`) before it is sent; a refused action or an
exception ends the episode as FAILED with its :class:`~buds.runtime.loop.EndCause`, as in the loop.
"""

from __future__ import annotations

import logging
import time

from buds.errors import SafetyError
from buds.policy.base import Policy
from buds.runtime.guard import CommandLimits, check_bimanual
from buds.runtime.interface import BimanualRobot
from buds.runtime.loop import EndCause, EpisodeLog, LoopState, StepEvent

log = logging.getLogger(__name__)


def run_direct(robot: BimanualRobot, policy: Policy, limits: CommandLimits | None = None) -> EpisodeLog:
    """Step ``policy`` (14-D actions) until the task is done or the budget runs out; every step is an ACT event."""
    limits = limits or CommandLimits()
    ep = EpisodeLog()
    cause, reason = None, ""
    try:
        policy.reset()
        while not robot.is_done() and robot.steps < robot.budget:
            obs = robot.observe()
            t0 = time.perf_counter()
            action = policy.act(obs)
            latency = (time.perf_counter() - t0) * 1e3
            try:
                action = check_bimanual(action, limits, "bimanual action")
            except SafetyError as exc:
                ep.events.append(StepEvent(step=robot.steps, state=LoopState.ACT.value, refused=True, note=str(exc)))
                raise
            robot.act_bimanual(action.astype("float32"))
            ep.events.append(
                StepEvent(
                    step=robot.steps, state=LoopState.ACT.value, latency_ms=latency, annotations=robot.annotations()
                )
            )
    except SafetyError as exc:
        cause, reason = EndCause.COMMAND_REFUSED, str(exc)
    except Exception as exc:  # any failure inside a trial is that trial's recorded failure, with its reason
        log.warning("episode raised %s: %s", type(exc).__name__, exc, exc_info=log.isEnabledFor(logging.DEBUG))
        cause, reason = EndCause.EXCEPTION, f"{type(exc).__name__}: {exc}"
    done = cause is None and robot.is_done()
    if cause is None:
        cause = EndCause.DONE if done else EndCause.BUDGET
        reason = "task complete" if done else f"step budget of {robot.budget} exhausted"
    ep.final_state = (LoopState.DONE if done else LoopState.FAILED).value
    ep.end_cause, ep.reason = cause.value, reason
    ep.steps, ep.progress = robot.steps, robot.progress()
    return ep
