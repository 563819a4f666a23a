"""One episode of Algorithm 1 on the real cell: the runtime's :class:`StabilizeActLoop`, with both arms stopped
in a ``finally`` whatever happens inside it."""

from __future__ import annotations

import logging
from dataclasses import dataclass

from buds.errors import SafetyError
from buds.policy.base import Components
from buds.real.robot import URBimanualRobot
from buds.runtime.loop import EpisodeLog, LoopConfig, LoopState, StabilizeActLoop

log = logging.getLogger(__name__)


@dataclass
class RealEpisode:
    """What a real episode did: the loop's log, and the safety stop that ended it (empty if none)."""

    log: EpisodeLog
    safety_stop: str = ""
    held_steps: int = 0
    reconnects: int = 0

    @property
    def ok(self) -> bool:
        return not self.safety_stop


def run_episode(robot: URBimanualRobot, components: Components, loop_config: LoopConfig | None = None) -> RealEpisode:
    """Run the loop on ``robot`` until it ends; both arms get ``servoStop`` and ``stopScript`` afterwards.

    A :class:`~buds.errors.SafetyError` (a refused command, a protective stop, a tripped watchdog, stale data)
    ends the episode as FAILED with the reason in ``safety_stop``. Any other exception (a policy bug) ends it
    as FAILED too (the runtime's loop records it in the log's reason); both arms are stopped either way, and an
    exception that escapes the loop is raised again after the stop.
    """
    loop = StabilizeActLoop(robot, components, loop_config)
    try:
        try:
            episode_log = loop.run()  # the runtime's loop ends an episode on a refused command by itself
        except SafetyError as exc:  # (and a loop that lets it through ends here)
            loop.log.final_state, loop.log.reason, loop.log.steps = LoopState.FAILED.value, str(exc), robot.steps
            robot.safety_error = robot.safety_error or exc
            episode_log = loop.log
    finally:
        robot.stop()
    stop = ""
    if robot.safety_error is not None:
        stop = str(robot.safety_error)
    elif getattr(episode_log, "end_cause", "") == "command_refused":  # refused by the loop's own guard
        stop = episode_log.reason
    if stop:
        log.error("safety stop: %s", stop)
    return RealEpisode(episode_log, stop, robot.held_steps, robot.reconnects)
