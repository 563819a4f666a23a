"""Scripted episodes: Algorithm 1 (:class:`~buds.runtime.loop.StabilizeActLoop`) with oracle parts and the task's
scripted actor, under a stabilizer *condition*. Data collection and ``buds check-task`` run it, so the models learn
from the same loop they are evaluated in.

- ``oracle``: hold the oracle's point, restabilize when the oracle says;
- ``none``: no stabilizer (it parks);
- ``poor``: hold the oracle's poor point (outside the valid region), re-taken at each restabilize;
- ``no_restab``: hold the first oracle point all episode.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from buds.errors import BudsError, UnknownNameError
from buds.policy.base import Components, Policy
from buds.policy.oracle import ExpertActing, OracleGraspPoint, OraclePoint, OracleRestab
from buds.runtime.loop import EndCause, EpisodeLog, LoopConfig, StabilizeActLoop
from buds.runtime.roles import Observer
from buds.runtime.sim_robot import SimRobot
from buds.sim.env import BudsEnv
from buds.sim.scripted import ActorExpert

CONDITIONS = ("oracle", "none", "poor", "no_restab")


class ScriptedEpisodeError(BudsError, RuntimeError):
    """A scripted episode raised inside the loop: with oracle parts that is a bug in a task or its expert, so it
    stops the collection or check instead of becoming an episode that ``min_progress`` quietly drops."""


# Oracle parts are exact: restabilize on the first positive step, keep the scripted actor's state across a
# restabilize (it tracks the scene), and take world points directly (no image, so no need to clear the view).
SCRIPTED_LOOP = LoopConfig(reset_after_restab=False, clear_view=False, restab_consecutive=1)


@dataclass
class EpisodeResult:
    """Outcome of one scripted episode, with the loop's log."""

    progress: float
    steps: int
    restabilizations: int
    log: EpisodeLog = field(repr=False)


class LateOracleRestab(OracleRestab):
    """f^r from the oracle, except that the ``index``-th restabilize (0-based) fires ``steps`` steps late, so a restab
    dataset holds frames after the moment a new point is needed (labelled 1 from the oracle)."""

    def __init__(self, env: BudsEnv, index: int, steps: int):
        super().__init__(env)
        self.index, self.steps = int(index), int(steps)
        self._fired = self._overdue = 0
        self._last = 0.0

    def probability(self, obs: dict[str, np.ndarray]) -> float:
        p = super().probability(obs)
        if p > 0 and self._fired == self.index and self._overdue < self.steps:
            self._overdue += 1
            p = 0.0
        if p > 0 and self._last == 0:
            self._fired += 1
        self._last = p
        return p


def scripted_components(
    env: BudsEnv,
    condition: str,
    expert: ActorExpert,
    late_restab: tuple[int, int] | None = None,
    acting: Policy | None = None,
) -> tuple[Components, LoopConfig]:
    """The oracle parts and loop settings of a stabilizer condition (see the module docstring); ``acting``, a
    learned π^a, acts instead of ``expert`` (and is reset after each restabilize, as in BUDS)."""
    if condition not in CONDITIONS:
        raise UnknownNameError("stabilizer condition", condition, CONDITIONS)
    restab = OracleRestab(env) if late_restab is None else LateOracleRestab(env, *late_restab)
    key = "stabilize_point"
    components = Components(
        acting=ExpertActing(env, expert) if acting is None else acting,
        keypoint=None if condition == "none" else OraclePoint(env, "poor_point" if condition == "poor" else key),
        grasp=OracleGraspPoint(env),
        restab=None if condition in ("none", "no_restab") else restab,
    )
    config = replace(SCRIPTED_LOOP, stabilize=condition != "none", reset_after_restab=acting is not None)
    return components, config


def run_scripted_episode(
    env: BudsEnv,
    condition: str,
    expert: ActorExpert,
    observers: list[Observer] | None = None,
    max_steps: int | None = None,
    robot: SimRobot | None = None,
    late_restab: tuple[int, int] | None = None,
    acting: Policy | None = None,
) -> EpisodeResult:
    """Play one episode (after ``env.reset``) with the scripted actor under a stabilizer condition.

    Args:
        observers: called after every control step (see :class:`~buds.runtime.roles.Roles`).
        max_steps: step budget (default: the task's ``max_steps``).
        robot: an existing :class:`SimRobot` over ``env`` (so a caller can watch ``robot.roles``).
        late_restab: ``(j, steps)``: when the ``j``-th restabilize (0-based) becomes needed, keep acting ``steps``
            more control steps first (restab datasets need frames after the moment, labelled 1).
        acting: a learned π^a that acts instead of ``expert`` (restab rollouts of the policy f^r will run beside).
    """
    robot = robot or SimRobot(env, {}, budget=max_steps)
    if max_steps is not None:
        robot.budget = int(max_steps)
    robot.roles.observers.extend(observers or [])
    components, config = scripted_components(env, condition, expert, late_restab, acting)
    log = StabilizeActLoop(robot, components, config).run()
    if log.end_cause == EndCause.EXCEPTION.value:  # with oracle parts only a bug raises: never a quiet bad episode
        raise ScriptedEpisodeError(f"scripted {condition} episode of {env.task.name} raised: {log.reason}")
    return EpisodeResult(float(env.task.progress(env)), int(env.steps), log.restabilizations, log)
