"""Scripted experts and the scripted episode runner behind ``buds check-task`` and data collection.

An :class:`ActorExpert` acts from privileged simulator state (closed loop, seeded noise) in the task's 3-D
action space, starting from its pre-grasp. :func:`run_scripted_episode` plays one episode under a stabilizer
*condition*:

- ``oracle``: hold the oracle's point, restabilize when the oracle says;
- ``none``: the stabilizer is parked away;
- ``poor``: hold the oracle's poor point (outside the valid region), re-taken at each restabilize;
- ``no_restab``: hold the first oracle point all episode.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass, field

import numpy as np

from buds.errors import UnknownNameError
from buds.sim.env import BudsEnv
from buds.sim.oracle import Oracle
from buds.sim.roles import Observer, Roles

CONDITIONS = ("oracle", "none", "poor", "no_restab")
MAX_GRASP_TRIES = 2


class ActorExpert(abc.ABC):
    """Scripted actor for one task.

    Args:
        rng: generator for the expert's noise (and any random choice).
        noise: standard deviation of Gaussian noise added to each action, as a fraction of the action's
            maximum magnitude (0 = a clean expert).

    Attributes:
        clean_action: the last action before its noise (DART-style labels: data collection executes the noisy
            action, so the demos visit off-course states, and records this one, the expert's correction).
    """

    def __init__(self, rng: np.random.Generator, noise: float = 0.0):
        self.rng, self.noise = rng, float(noise)
        self.clean_action = np.zeros(3)

    def reset(self, env: BudsEnv) -> None:
        """Called when the actor has just grasped (start of an acting segment)."""

    @abc.abstractmethod
    def action(self, env: BudsEnv) -> np.ndarray:
        """Next actor action (3,) in the task's action space, from simulator state."""

    def _noisy(self, a: np.ndarray, scale: float) -> np.ndarray:
        self.clean_action = np.clip(a, -scale, scale)
        if self.noise > 0:
            a = a + self.rng.normal(0.0, self.noise * scale, size=3)
        return np.clip(a, -scale, scale)


@dataclass
class EpisodeResult:
    """Outcome of one scripted episode."""

    progress: float
    steps: int
    restabilizations: int = 0
    grasp_failures: int = 0
    events: list[str] = field(default_factory=list)


def stabilize_point_for(condition: str, oracle: Oracle) -> np.ndarray | None:
    if condition == "poor":
        return oracle.poor_point_world
    if condition in ("oracle", "no_restab"):
        return oracle.stabilize_point_world
    return None


def run_scripted_episode(
    env: BudsEnv,
    condition: str,
    expert: ActorExpert,
    observers: list[Observer] | None = None,
    max_steps: int | None = None,
    roles: Roles | None = None,
    late_restab: tuple[int, int] | None = None,
) -> EpisodeResult:
    """Play one episode (after ``env.reset``) with the scripted actor under a stabilizer condition.

    Args:
        observers: called after every control step (see :class:`~buds.sim.roles.Roles`).
        max_steps: step budget (default: the task's ``max_steps``).
        roles: an existing :class:`Roles` over ``env`` (so a caller can read ``roles.phase``).
        late_restab: ``(j, steps)``: when the ``j``-th restabilize (0-based) becomes needed, keep acting ``steps``
            more control steps first (restab datasets need frames after the moment, labelled 1).
    """
    if condition not in CONDITIONS:
        raise UnknownNameError("stabilizer condition", condition, CONDITIONS)
    max_steps = max_steps or env.task.max_steps
    roles = roles or Roles(env, observers)
    result = EpisodeResult(progress=0.0, steps=0)
    oracle = env.task.oracle(env)
    point = stabilize_point_for(condition, oracle)
    if point is None:
        roles.park(roles.stabilizer)
    else:
        held = roles.hold(point)
        result.events.append(f"hold {'ok' if held.success else 'failed: ' + held.reason}")
    grasp_tries = 0
    overdue = 0
    while env.steps < max_steps and env.task.progress(env) < 1.0:
        oracle = env.task.oracle(env)
        needed = oracle.restabilize_needed
        if (
            needed
            and late_restab is not None
            and result.restabilizations == late_restab[0]
            and overdue < late_restab[1]
        ):
            overdue += 1
            needed = False
        if needed and condition in ("oracle", "poor"):
            roles.release()
            held = roles.hold(stabilize_point_for(condition, oracle))
            result.restabilizations += 1
            grasp_tries = 0  # a new stabilizing point starts a new acting segment
            result.events.append(f"restabilize {'ok' if held.success else 'failed: ' + held.reason}")
            if not held.success:
                break
            continue
        if oracle.actor_release:
            roles.set_gripper(roles.actor, False)
            roles.lift(roles.actor)
            roles.park(roles.actor)  # a clear view for the next keypoint and pre-grasp
            grasp_tries = 0
            continue
        if not oracle.actor_grasped:
            if grasp_tries >= MAX_GRASP_TRIES:
                result.events.append("actor grasp failed")
                break
            grasp_tries += 1
            grasped = roles.actor_grasp(oracle.actor_grasp_world)
            if not grasped.success:
                result.grasp_failures += 1
                continue
            expert.reset(env)
            continue
        roles.act(expert.action(env))
    result.progress = float(env.task.progress(env))
    result.steps = env.steps
    return result
