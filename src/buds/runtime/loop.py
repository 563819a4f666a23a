"""Algorithm 1 of the paper as an explicit state machine over a :class:`~buds.runtime.interface.BimanualRobot`.

::

    PREDICT_KEYPOINT --f^k, deproject, check--> STABILIZE --hold ok--> ACT <------------------+
         ^   | refused (no depth / outside workspace): wait, retry        | f^r = 1           |
         |   +--> FAILED after max_keypoint_tries                         v                   |
         |                                  PREGRASP <-- actor holds nothing   RESTABILIZE ---+
         |                                     (f^g, actor_grasp)             (f^k, release, hold)
    DONE when the task is complete; FAILED when the step budget runs out or a part gives up.

In ACT, each iteration first asks f^r (the actor pauses and the stabilizer restabilizes when it fires), then
lets the actor go when the robot says a sub-goal is complete, pre-grasps when the actor holds nothing, and
otherwise runs one step of π^a. Each acting segment starts with ``π^a.reset()``. With a ``stabilizer_policy``
(BC-Stabilizer) STABILIZE drives the stabilizer step by step until the arrival oracle (or a step cap) says
stop, then holds there. Every decision is logged as a :class:`StepEvent`; model latency is measured with
``time.perf_counter`` around the model calls only.

Every command is checked before it is sent (:mod:`buds.runtime.guard`: finite, shaped, within a per-step bound,
points inside the workspace). A refused command, or any exception raised inside the episode, ends it as FAILED
with its :class:`EndCause` and reason, so one bad trial never stops an evaluation.
"""

from __future__ import annotations

import enum
import logging
import time
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from buds.errors import ConfigError, SafetyError
from buds.geometry.camera import DeprojectionError
from buds.keys import depth_key
from buds.policy.base import Components, KeypointPrediction
from buds.runtime.guard import CommandLimits, check_delta, check_point
from buds.runtime.interface import BimanualRobot

log = logging.getLogger(__name__)


class LoopState(enum.Enum):
    PREDICT_KEYPOINT = "predict_keypoint"
    STABILIZE = "stabilize"
    PREGRASP = "pregrasp"
    ACT = "act"
    RESTABILIZE = "restabilize"
    DONE = "done"
    FAILED = "failed"


class EndCause(enum.Enum):
    """Why an episode ended (``EpisodeLog.end_cause`` holds the value); failure attribution reads it."""

    DONE = "done"  # the task is complete
    BUDGET = "budget"  # the step budget ran out
    KEYPOINT_REFUSED = "keypoint_refused"  # stabilizing keypoints refused max_keypoint_tries times in a row
    HOLD_FAILED = "hold_failed"  # the stabilizer's hold failed max_stabilize_tries times in a row
    GRASP_FAILED = "grasp_failed"  # the actor's grasp failed max_grasp_tries times in a row
    NO_GRASP_MODEL = "no_grasp_model"  # the actor holds nothing and the method cannot grasp
    COMMAND_REFUSED = "command_refused"  # a command failed its check (non-finite, too large, outside the workspace)
    EXCEPTION = "exception"  # something raised inside the episode (the reason names it)


TERMINAL = (LoopState.DONE, LoopState.FAILED)
MAX_IDLE_ITERATIONS = 20


class KeypointRefused(Exception):
    """A predicted point the arms must not go to; ``reason`` says why."""


@dataclass
class StepEvent:
    """One decision of the loop (one control step in ACT; a whole motion for STABILIZE / PREGRASP).

    Attributes:
        step: the robot's step count when the decision was taken.
        state: the state (``LoopState.value``).
        keypoint_px: predicted pixel (u, v) when a point model ran.
        point_world: the world point (m) commanded or refused.
        restab: f^r's decision (``None`` where f^r did not run).
        restab_prob: f^r's probability.
        latency_ms: model inference time of this decision (``None`` where no model ran).
        success: outcome of a motion (hold, grasp, release).
        refused: a predicted point or a command was refused by its check (``note`` says why).
        note: free text for people: the refusal reason, the failure reason.
        annotations: the robot's privileged facts right after the decision (simulator oracles).
    """

    step: int
    state: str
    keypoint_px: list[float] | None = None
    point_world: list[float] | None = None
    restab: bool | None = None
    restab_prob: float | None = None
    latency_ms: float | None = None
    success: bool | None = None
    refused: bool = False
    note: str = ""
    annotations: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class EpisodeLog:
    """Everything one episode of the loop did: events in order, the final state and why it ended (``end_cause``,
    an :class:`EndCause` value, for programs; ``reason`` for people)."""

    events: list[StepEvent] = field(default_factory=list)
    final_state: str = ""
    end_cause: str = ""
    reason: str = ""
    steps: int = 0
    progress: float | None = None
    restabilizations: int = 0

    def latencies_ms(self, states: tuple[str, ...] = ("act", "restabilize")) -> list[float]:
        """Decision latencies: f^r + π^a per ACT step, plus f^k when restabilizing (the paper's figure)."""
        return [e.latency_ms for e in self.events if e.latency_ms is not None and e.state in states]

    def to_dict(self) -> dict[str, Any]:
        return {
            "events": [e.to_dict() for e in self.events],
            "final_state": self.final_state,
            "end_cause": self.end_cause,
            "reason": self.reason,
            "steps": self.steps,
            "progress": self.progress,
            "restabilizations": self.restabilizations,
        }


@dataclass(frozen=True)
class LoopConfig:
    """Limits of :class:`StabilizeActLoop`.

    Attributes:
        max_keypoint_tries: refused keypoints in a row before giving up (the robot waits a step between).
        max_stabilize_tries: failed holds in a row before giving up.
        max_grasp_tries: failed actor grasps in a row before giving up (reset when the actor lets go).
        stabilizer_policy_max_steps: step cap of a BC-Stabilizer approach.
        reset_after_restab: reset π^a after each restabilize (a fresh acting segment, as the demos are). The
            scripted expert of the ``oracle`` method tracks sim state across a restabilize and keeps its state.
        clear_view: before f^g looks, move the empty-handed actor out of the keypoint camera's view; when
            restabilizing, release first, move the stabilizer out of view, then let f^k look; after a failed hold,
            move the empty stabilizer out of view before f^k looks again. An arm that has just
            let go hovers over the scene and occludes the next point, whose depth would then be the arm's (a
            restabilizing stabilizer sees its own gripper). Without it, f^k looks while the old hold is kept.
            Oracle points need no image.
        restab_consecutive: f^r must be at or above its threshold on this many control steps in a row before
            the loop restabilizes (1 = the paper: fire on the first positive frame). While a run is pending, an
            actor holding something keeps acting and an empty-handed actor waits instead of pre-grasping.
        limits: per-step bounds every command is checked against (:class:`~buds.runtime.guard.CommandLimits`).
        stabilize: ``False`` runs the episode without a stabilizer (``buds check-task``'s ``none`` condition):
            it parks, letting go of anything it carries, and the actor acts alone; f^r is not asked.
    """

    max_keypoint_tries: int = 3
    max_stabilize_tries: int = 2
    max_grasp_tries: int = 2
    stabilizer_policy_max_steps: int = 80
    reset_after_restab: bool = True
    clear_view: bool = True
    restab_consecutive: int = 3
    limits: CommandLimits = field(default_factory=CommandLimits)
    stabilize: bool = True

    def __post_init__(self):
        for name in (
            "max_keypoint_tries",
            "max_stabilize_tries",
            "max_grasp_tries",
            "stabilizer_policy_max_steps",
            "restab_consecutive",
        ):
            if getattr(self, name) < 1:
                raise ConfigError(f"LoopConfig.{name}={getattr(self, name)}; allowed: >= 1")


def resolve_point(
    robot: BimanualRobot, pred: KeypointPrediction, obs: dict[str, np.ndarray], role: str = "stabilizer"
) -> np.ndarray:
    """The world point a prediction commands the ``role``'s arm to (``"stabilizer"`` or ``"actor"``).

    An exact world point (an oracle's) is used as given. A pixel is deprojected with the camera's depth onto the
    surface it sees, and the robot turns that surface point into its grasp point
    (:meth:`~buds.runtime.interface.BimanualRobot.grasp_point`: the task's grasp height, a point seen through an
    arm moved down to the object). The workspace check comes last, on the point the arm will go to.

    Raises:
        KeypointRefused: no valid depth at the pixel, outside the image, non-finite, or outside the workspace.
    """
    if pred.point_world is not None:
        point = np.asarray(pred.point_world, dtype=float)
    else:
        depth = obs.get(depth_key(pred.camera))
        if depth is None:
            raise KeypointRefused(f"no depth image from camera {pred.camera!r}")
        try:
            surface = robot.camera(pred.camera).deproject_pixel(pred.px, depth)
        except DeprojectionError as exc:
            raise KeypointRefused(str(exc)) from exc
        point = robot.grasp_point(surface, role)
    try:
        return check_point(point, *robot.workspace(), what=f"{role} point from camera {pred.camera!r}")
    except SafetyError as exc:
        raise KeypointRefused(str(exc)) from exc


def _ms(t0: float) -> float:
    return (time.perf_counter() - t0) * 1e3


def _list(x) -> list[float] | None:
    return None if x is None else [float(v) for v in np.asarray(x).reshape(-1)]


class StabilizeActLoop:
    """Runs one episode of stabilize-then-act on a robot with a method's components.

    Args:
        robot: the robot (simulator adapter or real).
        components: the method's models and policies.
        config: limits.

    Attributes:
        state: the current :class:`LoopState` (observers such as the video writer read it).
        hold_point: the world point the stabilizer holds (or is about to), ``None`` when none.
        hold_px: its pixel in the keypoint camera, when a point model produced it.
        log: the :class:`EpisodeLog` being written.
    """

    def __init__(self, robot: BimanualRobot, components: Components, config: LoopConfig | None = None):
        config = config or LoopConfig()
        if config.stabilize and components.keypoint is None and components.stabilizer_policy is None:
            raise ConfigError("Components need a keypoint model or a stabilizer_policy to stabilize")
        if components.stabilizer_policy is not None and components.arrival is None:
            raise ConfigError("Components.stabilizer_policy needs an arrival oracle")
        self.robot, self.c, self.config = robot, components, config
        self.state = LoopState.PREDICT_KEYPOINT if config.stabilize else LoopState.ACT
        self.hold_point: np.ndarray | None = None
        self.hold_px: np.ndarray | None = None
        self.last_restab: bool | None = None
        self._restab_run = 0  # consecutive steps with f^r at or above its threshold
        self.log = EpisodeLog()
        self._target: np.ndarray | None = None
        self._kp_tries = self._stab_tries = self._grasp_tries = 0
        self._restabilizing = False
        self._approach_steps = 0

    # --- driver ---------------------------------------------------------------------------------------
    def run(self) -> EpisodeLog:
        """Run until DONE or FAILED; returns the episode log. Never raises for what happens inside the episode:
        a refused command or an exception ends it as FAILED with its :class:`EndCause` (``KeyboardInterrupt``
        still stops the program)."""
        try:
            self._run()
        except SafetyError as exc:  # logged in the state that sent the command, then the end
            self._event(refused=True, note=str(exc))
            self._end(LoopState.FAILED, str(exc), EndCause.COMMAND_REFUSED)
        except Exception as exc:  # any failure inside a trial is that trial's recorded failure, with its reason
            log.warning("episode raised %s: %s", type(exc).__name__, exc, exc_info=log.isEnabledFor(logging.DEBUG))
            self._end(LoopState.FAILED, f"{type(exc).__name__}: {exc}", EndCause.EXCEPTION)
        self.log.steps = self.robot.steps
        self.log.progress = self.robot.progress()
        return self.log

    def _run(self) -> None:
        if not self.config.stabilize:
            result = self.robot.park("stabilizer")
            self._event(state="stabilize", success=result.success, note="no stabilizer: parked")
            self.c.acting.reset()
        idle = 0  # iterations in a row that took no control step
        while self.state not in TERMINAL:
            if self.robot.is_done():
                self._end(LoopState.DONE, "task complete", EndCause.DONE)
                break
            if self.robot.steps >= self.robot.budget:
                self._end(LoopState.FAILED, f"step budget of {self.robot.budget} exhausted", EndCause.BUDGET)
                break
            before = self.robot.steps
            {
                LoopState.PREDICT_KEYPOINT: self._predict_keypoint,
                LoopState.STABILIZE: self._stabilize,
                LoopState.PREGRASP: self._pregrasp,
                LoopState.ACT: self._act,
                LoopState.RESTABILIZE: self._restabilize,
            }[self.state]()
            idle = idle + 1 if self.robot.steps == before else 0
            if idle >= MAX_IDLE_ITERATIONS and self.state not in TERMINAL:
                # A robot that keeps answering without moving (e.g. a release that is already done) must not
                # spin the loop forever: spend a step so the budget still bounds the episode.
                self.robot.wait()
                idle = 0

    def _event(self, **kw) -> StepEvent:
        e = StepEvent(step=self.robot.steps, state=kw.pop("state", self.state.value), **kw)
        e.annotations = self.robot.annotations()
        self.log.events.append(e)
        return e

    def _end(self, state: LoopState, reason: str, cause: EndCause) -> None:
        self.state = state
        self.log.final_state, self.log.end_cause, self.log.reason = state.value, cause.value, reason
        try:
            self._event(note=reason)
        except Exception as exc:  # after an exception the robot may not annotate any more: log the end without it
            self.log.events.append(StepEvent(step=-1, state=state.value, note=f"{reason} (no annotations: {exc})"))
        (log.info if state is LoopState.DONE else log.warning)("episode ended %s: %s", state.value, reason)

    # --- states ---------------------------------------------------------------------------------------
    def _predict(self) -> tuple[np.ndarray | None, StepEvent]:
        """Run f^k, deproject and check; on refusal log the reason, wait a step, and count the try."""
        obs = self.robot.observe()
        t0 = time.perf_counter()
        pred = self.c.keypoint.predict(obs)
        latency = _ms(t0)
        try:
            point = resolve_point(self.robot, pred, obs, "stabilizer")
        except KeypointRefused as exc:
            ev = self._event(
                keypoint_px=_list(pred.px), latency_ms=latency, success=False, refused=True, note=f"refused: {exc}"
            )
            log.warning("stabilizing keypoint refused: %s", exc)
            self._kp_tries += 1
            if self._kp_tries >= self.config.max_keypoint_tries:
                reason = f"{self._kp_tries} stabilizing keypoints refused; last: {exc}"
                self._end(LoopState.FAILED, reason, EndCause.KEYPOINT_REFUSED)
            else:
                self.robot.wait()
            return None, ev
        self._kp_tries = 0
        self.hold_px = np.asarray(pred.px, float)
        ev = self._event(keypoint_px=_list(pred.px), point_world=_list(point), latency_ms=latency, success=True)
        return point, ev

    def _predict_keypoint(self) -> None:
        if self.c.stabilizer_policy is not None:
            self.c.stabilizer_policy.reset()
            self.state = LoopState.STABILIZE
            return
        point, _ = self._predict()
        if point is not None:
            self._target = point
            self.state = LoopState.STABILIZE

    def _stabilize(self) -> None:
        if self.c.stabilizer_policy is not None and self._target is None:
            self._drive_stabilizer()
            if self._target is None:
                return
        point, self._target = self._target, None
        point = check_point(point, *self.robot.workspace(), what="stabilizer hold point")
        self.hold_point = point
        result = self.robot.hold(point)
        ev = self._event(point_world=_list(point), success=result.success, note=result.reason)
        ev.annotations.update(result.info)
        if result.success:
            self._stab_tries = 0
            self._grasp_tries = 0  # a new stabilizing point starts a new acting segment
            if self._restabilizing:
                self.robot.actor_back()  # from where it waited (if it stepped aside)
                self.log.restabilizations += 1
            if not self._restabilizing or self.config.reset_after_restab:
                self.c.acting.reset()
            self._restabilizing = False
            self.state = LoopState.ACT
            return
        self.hold_point = None
        self._stab_tries += 1
        if self._stab_tries >= self.config.max_stabilize_tries:
            reason = f"stabilizer hold failed {self._stab_tries} times: {result.reason}"
            self._end(LoopState.FAILED, reason, EndCause.HOLD_FAILED)
        else:
            if self.config.clear_view:  # f^k looks again at the scene, not at the empty gripper hovering over it
                self.robot.clear_view("stabilizer")
            self.state = LoopState.PREDICT_KEYPOINT

    def _drive_stabilizer(self) -> None:
        """BC-Stabilizer: one Δxyz step; sets ``_target`` to the TCP once arrived (or at the step cap)."""
        obs = self.robot.observe()
        before = self.robot.stabilizer_tcp()
        t0 = time.perf_counter()
        a = np.asarray(self.c.stabilizer_policy.act(obs), float).reshape(-1)[:3]
        latency = _ms(t0)
        a = check_delta(a, "xyz", self.config.limits, "stabilizer step")
        self.robot.move_stabilizer(a)
        self._approach_steps += 1
        tcp = self.robot.stabilizer_tcp()
        speed = float(np.linalg.norm(tcp - before))
        arrived = self.c.arrival.arrived(tcp, speed)
        capped = self._approach_steps >= self.config.stabilizer_policy_max_steps
        note = "arrived" if arrived else ("step cap" if capped else "")
        self._event(point_world=_list(tcp), latency_ms=latency, note=note)
        if arrived or capped:
            self._approach_steps = 0
            self._target = tcp

    def _pregrasp(self) -> None:
        if self.c.grasp is None:
            reason = "the actor holds nothing and the method has no grasp model"
            self._end(LoopState.FAILED, reason, EndCause.NO_GRASP_MODEL)
            return
        if self._grasp_tries >= self.config.max_grasp_tries:
            self._end(LoopState.FAILED, f"actor grasp failed {self._grasp_tries} times", EndCause.GRASP_FAILED)
            return
        if self.config.clear_view:
            self.robot.clear_view("actor")
        obs = self.robot.observe()
        t0 = time.perf_counter()
        pred = self.c.grasp.predict(obs)
        latency = _ms(t0)
        try:
            point = resolve_point(self.robot, pred, obs, "actor")
        except KeypointRefused as exc:
            self._grasp_tries += 1
            self._event(
                keypoint_px=_list(pred.px), latency_ms=latency, success=False, refused=True, note=f"refused: {exc}"
            )
            log.warning("grasp keypoint refused: %s", exc)
            self.robot.wait()
            self.state = LoopState.ACT
            return
        self._grasp_tries += 1
        result = self.robot.actor_grasp(point)
        self._event(
            keypoint_px=_list(pred.px),
            point_world=_list(point),
            latency_ms=latency,
            success=result.success,
            note=result.reason,
        )
        if result.success:
            self._grasp_tries = 0
            self.c.acting.reset()
        # Back to ACT either way: it re-checks f^r, a pending release and the grasp (which may have caught late).
        self.state = LoopState.ACT

    def _act(self) -> None:
        obs = self.robot.observe()
        latency = 0.0
        fire, prob = None, None
        if self.c.restab is not None and self.config.stabilize:
            t0 = time.perf_counter()
            prob = float(self.c.restab.probability(obs))
            latency += _ms(t0)
            self._restab_run = self._restab_run + 1 if prob >= self.c.restab_threshold else 0
            fire = self._restab_run >= self.config.restab_consecutive
        self.last_restab = fire
        if fire:
            self._restab_run = 0
            self._event(restab=True, restab_prob=prob, latency_ms=latency)
            self.state = LoopState.RESTABILIZE
            return
        if self.robot.actor_release_needed():
            result = self.robot.release_actor()
            self._grasp_tries = 0
            self._event(restab=fire, restab_prob=prob, success=result.success, note="actor release")
            return
        if not self.robot.actor_grasped():
            if self._restab_run:  # f^r is about to fire: do not pre-grasp under the old hold
                self.robot.wait()
                self._event(restab=fire, restab_prob=prob, latency_ms=latency, note="restab pending")
                return
            self.state = LoopState.PREGRASP
            return
        t0 = time.perf_counter()
        action = self.c.acting.act(obs)
        latency += _ms(t0)
        # A robot that says nothing about its actor's action space is held to the stricter (metres) bound.
        space = getattr(self.robot, "actor_space", "xyz")
        self.robot.act(check_delta(action, space, self.config.limits, "actor action"))
        self._event(restab=fire, restab_prob=prob, latency_ms=latency)

    def _restabilize(self) -> None:
        """The actor pauses (out of the keypoint camera's view where the task says where: ``actor_aside``); the
        stabilizer takes a fresh point (see ``LoopConfig.clear_view`` for the order)."""
        self._restabilizing = True
        self.robot.actor_aside()
        if self.c.stabilizer_policy is not None:
            self._release()
            self.c.stabilizer_policy.reset()
            self.state = LoopState.STABILIZE
            return
        if self.config.clear_view and self.hold_point is not None:
            self._release()
            self.robot.clear_view("stabilizer")
        point, _ = self._predict()
        if point is None:
            return
        if self.hold_point is not None:
            self._release()
        self._target = point
        self.state = LoopState.STABILIZE

    def _release(self) -> None:
        self.robot.release()
        self.hold_point = None
