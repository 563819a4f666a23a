"""Two UR arms and RealSense (or recorded) cameras as a :class:`~buds.runtime.interface.BimanualRobot`.

Every motion is a sequence of 10 Hz control steps through :meth:`URBimanualRobot._step`, the one place a
command reaches an arm (its checks are :class:`~buds.real.gate.CommandGate`'s). Each step, in order:

1. both arms' safety modes (a protective or emergency stop raises :class:`ProtectiveStopError`; never unlocked)
   and control scripts (stopped: the RTDE watchdog tripped, the loop had stalled);
2. freshness: the robot state (controller timestamp advancing) and every camera's newest frame (and, for a
   policy action, the observation it came from) must be younger than the limits; otherwise the arms hold still
   (no new target, watchdog kicked) and, past ``limits.max_hold_s``, both stop and :class:`StaleDataError` ends
   the run;
3. each target: finite (before anything clamps), step size, commanded speed, workspace box, then the distance
   between the arms' links at the controller's IK solution of the targets;
4. send (a target computed before a reconnect is dropped), kick both watchdogs, wait for the period.

A lost connection reconnects (the watchdog is set again) and the step holds; the next target is computed from
the pose measured after the reconnect. Whoever runs the loop stops both arms in a ``finally``
(:func:`buds.real.session.run_episode`).
"""

from __future__ import annotations

import functools
import logging

import numpy as np

from buds.errors import SafetyError, UnknownNameError
from buds.keys import EE_POSE, PROPRIO, TCP_OFFSET, depth_key, image_key, tcp_offset
from buds.real import kinematics
from buds.real.calibration_file import CameraCalibration
from buds.real.cameras import CameraSource, Frame
from buds.real.clock import Clock
from buds.real.config import RealConfig
from buds.real.gate import CommandGate
from buds.real.limits import ARMS
from buds.real.operator import NoOperator, Operator, OperatorMonitor
from buds.real.pose import matrix_to_quat, rotation_angle, rotvec_to_matrix, step_towards
from buds.real.safety import StaleDataError, check_finite, check_step, check_workspace
from buds.real.ur_arm import ArmReading, LinkDown, RTDEFactory, URArm
from buds.runtime.interface import CameraInfo, MotionResult
from buds.runtime.monitor import AnsweredByMonitor

log = logging.getLogger(__name__)


def _records_safety(method):
    """Remember the :class:`SafetyError` a command raised in ``robot.safety_error`` (the loop may catch it)."""

    @functools.wraps(method)
    def wrapper(self, *args, **kwargs):
        try:
            return method(self, *args, **kwargs)
        except SafetyError as exc:
            self.safety_error = exc
            raise

    return wrapper


FIRST_FRAME_TIMEOUT_S = 5.0
HOME_REACH_M = 0.3  # connect() moves an arm home only from this close
GRIPPER_STEPS = 8  # control steps a Robotiq 2F-85 needs to close or open fully
ARRIVED_M, ARRIVED_RAD = 1e-3, 1e-2
_QUAT_DOWN = np.array([0.0, 1.0, 0.0, 0.0])


class URBimanualRobot(AnsweredByMonitor):
    """The real cell behind the runtime's robot interface.

    Args:
        config: the run's config (arms, roles, limits).
        cameras: camera name -> started source.
        calibration: camera name -> extrinsics (from the calibration file).
        factory: makes RTDE interfaces (ur-rtde's, or :class:`~buds.real.fake_rtde.FakeCell`).
        clock: the loop's clock.
        operator: says when the task is done and when the actor must let go (keyboard on a real run).

    Attributes:
        steps: control steps taken (held steps count too).
        budget: steps allowed (``config.budget_steps``).
        held_steps: steps held still because data was stale or a link was down.
        reconnects: reconnects so far.
        safety_error: the safety refusal or stop that ended the run (``None`` while none).
    """

    def __init__(
        self,
        config: RealConfig,
        cameras: dict[str, CameraSource],
        calibration: dict[str, CameraCalibration],
        factory: RTDEFactory,
        clock: Clock,
        operator: Operator | None = None,
    ):
        missing = [c for c in cameras if c not in calibration]
        if missing:
            raise SafetyError(f"cameras {missing} have no calibration; calibrated: {sorted(calibration)}")
        self.config, self.L, self.cameras, self.calibration, self.clock = (
            config,
            config.limits,
            cameras,
            calibration,
            clock,
        )
        self.operator = operator or NoOperator()
        self.monitor = OperatorMonitor(self.operator, self._actor_holds)
        self.arms = {a: URArm(a, config.arms[a], self.L, factory, clock) for a in ARMS}
        self.stab, self.actor = config.stabilizer_arm, config.actor_arm
        self.R_grasp = rotvec_to_matrix(config.grasp_rotvec_world)
        self.steps, self.budget = 0, int(config.budget_steps)
        self.held_steps = self.reconnects = 0
        self.gate = CommandGate(self.L, clock)
        self._obs_stamp: float | None = None
        self._readings: dict[str, ArmReading] = {}
        self._holding_tool = bool(config.actor_holds_tool)
        self._infos: dict[str, CameraInfo] = {}
        self.safety_error: SafetyError | None = None
        self.recorder = None  # an EpisodeWriter: every acting step's observation and action (restab labelling)
        self._last_obs: dict[str, np.ndarray] | None = None
        self._aside_from: np.ndarray | None = None  # actor TCP pose before actor_aside

    @property
    def actor_space(self) -> str:
        """The actor's 3-D action space, ``"xyz"`` (m) or ``"rpy"`` (rad), for the loop's own per-step check."""
        return self.config.action_space

    # --- lifecycle --------------------------------------------------------------------------------------
    def connect(self, go_home: bool = True) -> None:
        """Connect both arms (watchdog set right after each connects), check them, start the cameras, go home."""
        for arm in self.arms.values():
            arm.connect()
        for arm in self.arms.values():
            arm.check_safety()
        for name, cam in self.cameras.items():
            cam.start()
            K, w, h = cam.intrinsics()
            self._infos[name] = CameraInfo(name, K, self.calibration[name].T_world_cam.copy(), w, h)
        t0 = self.clock.now()
        while any(f is None for f in self._frames().values()):  # a RealSense takes a moment to deliver
            if self.clock.now() - t0 > FIRST_FRAME_TIMEOUT_S:
                silent = [n for n, f in self._frames().items() if f is None]
                raise StaleDataError(f"cameras {silent} delivered no frame within {FIRST_FRAME_TIMEOUT_S} s")
            self.clock.sleep(0.01)
        self._read_all()
        if go_home:
            self._go_home()

    def _home(self, arm: str) -> np.ndarray:
        a = self.arms[arm]
        return a.T_world_base @ kinematics.tcp(np.asarray(a.config.home_q), a.T_flange_tcp)

    @_records_safety
    def _go_home(self) -> None:
        """Both arms to their home TCP poses in checked, bounded steps (no unchecked joint move); an arm far
        from home is refused: the operator jogs it closer first."""
        for arm in ARMS:
            d = float(np.linalg.norm(self._readings[arm].T_world_tcp[:3, 3] - self._home(arm)[:3, 3]))
            if d > HOME_REACH_M:
                raise SafetyError(
                    f"{arm} arm is {d:.2f} m from its home pose; jog it within {HOME_REACH_M} m of home_q on the "
                    f"pendant (or fix arms.{arm}.home_q) and start again"
                )
        if not self._move_to({arm: self._home(arm) for arm in ARMS}):
            raise SafetyError("the arms did not reach their home poses")

    def stop(self) -> None:
        """Both arms: ``servoStop`` and ``stopScript`` (never raises)."""
        for arm in self.arms.values():
            arm.stop()

    # --- sensing ----------------------------------------------------------------------------------------
    def _read_all(self) -> dict[str, ArmReading]:
        self._readings = {a: arm.read() for a, arm in self.arms.items()}
        return self._readings

    def _frames(self) -> dict[str, Frame | None]:
        return {n: c.latest() for n, c in self.cameras.items()}

    @_records_safety
    def observe(self) -> dict[str, np.ndarray]:
        obs: dict[str, np.ndarray] = {}
        stamps = []
        for name, frame in self._frames().items():
            if frame is None:
                raise StaleDataError(f"camera {name!r} has delivered no frame; check its cable and serial")
            obs[image_key(name)], obs[depth_key(name)] = frame.rgb, frame.depth_m
            stamps.append(frame.stamp_s)
        self._obs_stamp = min(stamps) if stamps else self.clock.now()
        readings = self._readings or self._read_all()
        proprio, pose = [], []
        for a in ARMS:
            r = readings[a]
            proprio.extend(r.q)
            proprio.append(self.arms[a].gripper_opening_m())
            pose.extend(r.T_world_tcp[:3, 3])
            quat = matrix_to_quat(r.T_world_tcp[:3, :3])
            pose.extend(quat if quat @ _QUAT_DOWN >= 0 else -quat)
        obs[PROPRIO] = np.array(proprio, np.float32)
        obs[EE_POSE] = np.array(pose, np.float32)
        obs[TCP_OFFSET] = tcp_offset(obs[EE_POSE])
        self._last_obs = obs
        return obs

    def camera(self, name: str) -> CameraInfo:
        if name not in self._infos:
            raise UnknownNameError("camera", name, self._infos)
        return self._infos[name]

    def workspace(self) -> tuple[np.ndarray, np.ndarray]:
        """The box both arms may reach (the intersection of their boxes): any point the loop commands."""
        (l1, h1), (l2, h2) = self.L.box("left"), self.L.box("right")
        return np.maximum(l1, l2), np.minimum(h1, h2)

    def stabilizer_tcp(self) -> np.ndarray:
        return self._read_all()[self.stab].T_world_tcp[:3, 3].copy()

    # --- the one control step ---------------------------------------------------------------------------
    @_records_safety
    def _step(self, plan, grippers: dict[str, bool] | None = None, obs_stamp: float | None = None) -> bool:
        """One control step. ``plan(readings) -> {arm: T_world_tcp}`` computes the targets from this step's
        measured state; ``grippers`` closes (True) or opens arms' grippers. Returns False when the step held.

        Raises:
            ProtectiveStopError, StaleDataError, ConnectionLostError, SafetyError: the run must end.
        """
        t0 = self.clock.now()
        self.steps += 1
        try:
            for arm in self.arms.values():
                arm.check_safety()
            readings = self._read_all()
            stale = self.gate.stale(readings, self._frames(), obs_stamp)
            if stale:
                self.held_steps += 1
                try:
                    self.gate.hold(stale)
                except StaleDataError:
                    self.stop()
                    raise
                self._kick()
                return self._wait(t0, False)
            self.gate.fresh_again()
            generations = {a: arm.generation for a, arm in self.arms.items()}
            targets = {a: np.asarray(T, float) for a, T in plan(readings).items()}
            for a, T in targets.items():
                self.gate.check_target(a, T, readings[a], self.arms[a].last_target)
            if targets:
                self.gate.check_distance(self.arms, targets, readings)
            for a, T in targets.items():
                self.arms[a].servo(T, generations[a])
            for a, closed in (grippers or {}).items():
                self.arms[a].set_gripper(closed)
            self._kick()
        except LinkDown as exc:
            log.warning("RTDE link down (%s): reconnecting; the step's commands are dropped", exc)
            for arm in self.arms.values():
                if not (arm.control.isConnected() and arm.receive.isConnected()):
                    arm.reconnect()
                    self.reconnects += 1
            self.held_steps += 1
            return self._wait(t0, False)
        return self._wait(t0, True)

    def _kick(self) -> None:
        for arm in self.arms.values():
            arm.kick()

    def _wait(self, t0: float, moved: bool) -> bool:
        self.clock.sleep(t0 + self.L.control_period_s - self.clock.now())
        return moved

    # --- motions ----------------------------------------------------------------------------------------
    def _goal(self, point: np.ndarray) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = self.R_grasp, point
        return T

    def _move_to(self, goals: dict[str, np.ndarray], max_steps: int | None = None) -> bool:
        """Step every arm in ``goals`` along a straight line to its goal pose (bounded steps); True on arrival."""
        if max_steps is None:
            dist = max(np.linalg.norm(g[:3, 3] - self._readings[a].T_world_tcp[:3, 3]) for a, g in goals.items())
            max_steps = int(np.ceil(dist / self.L.max_step_m)) + 20

        def plan(readings):
            out = {}
            for a, goal in goals.items():
                ref = self.arms[a].last_target if self.arms[a].last_target is not None else readings[a].T_world_tcp
                out[a] = step_towards(ref, goal, self.L.max_step_m, self.L.max_step_rad)
            return out

        for _ in range(max_steps):
            if self.steps >= self.budget:
                return False
            if all(self._arrived(self._readings[a].T_world_tcp, g) for a, g in goals.items()):
                return True
            self._step(plan)
        return all(self._arrived(self._read_all()[a].T_world_tcp, g) for a, g in goals.items())

    @staticmethod
    def _arrived(T: np.ndarray, goal: np.ndarray) -> bool:
        return (
            np.linalg.norm(T[:3, 3] - goal[:3, 3]) < ARRIVED_M and rotation_angle(T[:3, :3], goal[:3, :3]) < ARRIVED_RAD
        )

    def _gripper(self, arm: str, closed: bool) -> None:
        """Open or close, then wait for the fingers; a step that held (stale data) sends the command again."""
        tries = int(np.ceil(self.L.max_hold_s / self.L.control_period_s)) + self.L.reconnect_tries + 2
        for _ in range(tries):  # stale data alone ends the run within max_hold_s; this bounds link flapping too
            if self._step(lambda r: {}, grippers={arm: closed}):
                break
        else:
            raise SafetyError(f"{arm} gripper command could not be sent in {tries} steps")
        for _ in range(GRIPPER_STEPS - 1):
            self._step(lambda r: {})

    def _refuse(self, arm: str, point: np.ndarray) -> str:
        """Why ``point`` (and its pre-grasp) must not be commanded to ``arm`` (empty: it may)."""
        try:
            check_finite(f"{arm} arm grasp point", point)
            for p in (point, point + [0.0, 0.0, self.L.approach_height_m]):
                check_workspace(f"{arm} arm grasp point", p, *self.L.box(arm))
        except SafetyError as exc:
            return str(exc)
        return ""

    def _grasp(self, arm: str, point_world: np.ndarray) -> MotionResult:
        start, point = self.steps, np.asarray(point_world, float).reshape(-1)
        reason = (
            self._refuse(arm, point) if point.shape == (3,) else f"{arm} arm grasp point {point.tolist()} is not 3-D"
        )
        if reason:
            log.warning("refused: %s", reason)
            return MotionResult(False, 0, reason)
        above = point + [0.0, 0.0, self.L.approach_height_m]
        self._gripper(arm, False)
        for target in (above, point):
            if not self._move_to({arm: self._goal(target)}):
                return MotionResult(
                    False, self.steps - start, f"{arm} arm did not reach {np.round(target, 3).tolist()}"
                )
        self._gripper(arm, True)
        ok = self.arms[arm].object_detected()
        return MotionResult(ok, self.steps - start, "" if ok else "the gripper closed on nothing")

    def _open_and_lift(self, arm: str) -> MotionResult:
        start = self.steps
        self._gripper(arm, False)
        up = self._readings[arm].T_world_tcp.copy()
        up[2, 3] = min(up[2, 3] + self.L.approach_height_m, self.L.box(arm)[1][2])
        self._move_to({arm: up})
        return MotionResult(True, self.steps - start)

    # --- BimanualRobot ----------------------------------------------------------------------------------
    def grasp_point(self, surface_world: np.ndarray, role: str) -> np.ndarray:
        """The seen surface point itself: this backend closes the gripper where the camera saw the object (no
        per-task grasp height yet; the simulator applies the task's, :meth:`buds.sim.task.Task.grasp_point_from_surface`)."""
        return np.asarray(surface_world, dtype=float)

    def hold(self, point_world: np.ndarray) -> MotionResult:
        return self._grasp(self.stab, point_world)

    def release(self) -> MotionResult:
        return self._open_and_lift(self.stab)

    def move_stabilizer(self, dxyz: np.ndarray) -> None:
        self._delta(self.stab, np.asarray(dxyz, float).reshape(-1)[:3], np.zeros(3))

    def actor_grasp(self, point_world: np.ndarray) -> MotionResult:
        result = self._grasp(self.actor, point_world)
        self._holding_tool = result.success
        return result

    def clear_view(self, role: str) -> MotionResult:
        arm = {"actor": self.actor, "stabilizer": self.stab}[role]
        if self.arms[arm].gripper_closed:
            return MotionResult(True, 0, f"{role} holds something; not moved")
        return self._motion({arm: self._home(arm)}, "did not reach the home pose")

    def actor_aside(self) -> MotionResult:
        """Actor: to ``config.actor_aside`` (orientation kept) in checked steps; nothing without one."""
        if not self.config.actor_aside or self._aside_from is not None:
            return MotionResult(True, 0, "" if self.config.actor_aside else "no actor_aside in the config; not moved")
        self._aside_from = self._readings[self.actor].T_world_tcp.copy()
        goal = self._aside_from.copy()
        goal[:3, 3] = self.config.actor_aside
        return self._motion({self.actor: goal}, "did not reach actor_aside")

    def actor_back(self) -> MotionResult:
        """Actor: back to the pose :meth:`actor_aside` took it from (nothing if it did not step aside)."""
        if self._aside_from is None:
            return MotionResult(True, 0)
        goal, self._aside_from = self._aside_from, None
        return self._motion({self.actor: goal}, "did not get back from actor_aside")

    def _motion(self, goals: dict[str, np.ndarray], failure: str) -> MotionResult:
        start = self.steps
        ok = self._move_to(goals)
        return MotionResult(ok, self.steps - start, "" if ok else failure)

    def park(self, role: str) -> MotionResult:
        """Let go, lift, and move the ``"actor"`` or ``"stabilizer"`` to its home pose."""
        arm = {"actor": self.actor, "stabilizer": self.stab}[role]
        start = self.steps
        self._open_and_lift(arm)
        if role == "actor":
            self._holding_tool = False
        result = self.clear_view(role)
        return MotionResult(result.success, self.steps - start, result.reason)

    @_records_safety
    def _delta(self, arm: str, dpos: np.ndarray, drot: np.ndarray, obs_stamp: float | None = None) -> None:
        """One step of Δ position (m, world) and Δ rotation (axis-angle rad, world) for ``arm``, checked: a
        non-finite or oversized delta raises before anything moves."""
        name = f"{arm} arm action"
        d = check_finite(name, np.concatenate([dpos, drot]))
        check_step(name, d[:3], float(np.linalg.norm(d[3:])), self.L.max_step_m, self.L.max_step_rad)

        def plan(readings):
            ref = self.arms[arm].last_target if self.arms[arm].last_target is not None else readings[arm].T_world_tcp
            T = ref.copy()
            T[:3, 3] += d[:3]
            T[:3, :3] = rotvec_to_matrix(d[3:]) @ ref[:3, :3]
            return {arm: T}

        self._step(plan, obs_stamp=obs_stamp)

    @_records_safety
    def act(self, action3: np.ndarray) -> None:
        """The actor's policy action: Δxyz (m) or Δ(roll, pitch, yaw) (rad, world axes), per ``action_space``."""
        a = np.asarray(action3, float).reshape(-1)
        if a.shape != (3,):
            raise SafetyError(f"actor action has shape {a.shape}; the policy must output 3 values")
        zero = np.zeros(3)
        dpos, drot = (a, zero) if self.config.action_space == "xyz" else (zero, a)
        self._delta(self.actor, dpos, drot, obs_stamp=self._obs_stamp)
        if self.recorder is not None and self._last_obs is not None:
            self.recorder.add_step(self._last_obs, a.astype(np.float32))

    @_records_safety
    def act_bimanual(self, action14: np.ndarray) -> None:
        """Both arms, one step of the 14-D action (per arm Δxyz, Δrotvec, gripper > 0 closes), checked as one."""
        a = check_finite("bimanual action", np.asarray(action14, float).reshape(-1))
        if a.shape != (14,):
            raise SafetyError(f"bimanual action has shape {a.shape}; expected (14,)")
        for i, arm in enumerate(ARMS):
            d = a[7 * i : 7 * i + 6]
            check_step(f"{arm} arm action", d[:3], float(np.linalg.norm(d[3:])), self.L.max_step_m, self.L.max_step_rad)

        def plan(readings):
            out = {}
            for i, arm in enumerate(ARMS):
                ref = (
                    self.arms[arm].last_target if self.arms[arm].last_target is not None else readings[arm].T_world_tcp
                )
                T = ref.copy()
                T[:3, 3] += a[7 * i : 7 * i + 3]
                T[:3, :3] = rotvec_to_matrix(a[7 * i + 3 : 7 * i + 6]) @ ref[:3, :3]
                out[arm] = T
            return out

        self._step(
            plan, grippers={arm: bool(a[7 * i + 6] > 0) for i, arm in enumerate(ARMS)}, obs_stamp=self._obs_stamp
        )

    def wait(self) -> None:
        self._step(lambda r: {})

    def _actor_holds(self) -> bool:
        if self.config.actor_holds_tool:
            return self._holding_tool
        return self.arms[self.actor].gripper_closed and self.arms[self.actor].object_detected()

    def release_actor(self) -> MotionResult:
        self._holding_tool = False
        return self._open_and_lift(self.actor)
