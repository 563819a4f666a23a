"""One UR arm over ur-rtde: connect (watchdog first), read state, send a checked servo target, stop, reconnect.

The vendor SDK is imported only when :class:`URRTDEFactory` connects, so ``import buds`` works without it.
Every RTDE call that fails with ``RuntimeError`` (ur-rtde's error for a lost connection) becomes
:class:`LinkDown`, which :class:`~buds.real.robot.URBimanualRobot` turns into a reconnect or the end of the run.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from buds.errors import BudsError, SafetyError
from buds.real.clock import Clock
from buds.real.config import ArmConfig
from buds.real.gripper import CLOSED, OPEN, RobotiqGripper
from buds.real.kinematics import skeleton
from buds.real.limits import SafetyLimits
from buds.real.pose import invert, matrix_to_pose, pose_to_matrix
from buds.real.safety import ConnectionLostError, check_safety_mode

log = logging.getLogger(__name__)
GRIPPER_STROKE_M = 0.085


class LinkDown(Exception):
    """An RTDE call failed because the connection is gone (internal: the robot reconnects or ends the run)."""


class RTDEFactory(Protocol):
    """Makes the three interfaces of one arm (ur-rtde's, or the fakes of :mod:`buds.real.fake_rtde`)."""

    def control(self, ip: str) -> Any: ...

    def receive(self, ip: str) -> Any: ...

    def gripper(self, ip: str, port: int) -> Any: ...


class URRTDEFactory:
    """ur-rtde 1.6 (``pip install 'buds[real]'``) and the Robotiq URCap socket."""

    def control(self, ip: str):
        try:
            from rtde_control import RTDEControlInterface
        except ImportError as exc:
            raise BudsError("ur-rtde is not installed; install the real-robot extra: pip install 'buds[real]'") from exc
        return RTDEControlInterface(ip)

    def receive(self, ip: str):
        from rtde_receive import RTDEReceiveInterface

        return RTDEReceiveInterface(ip)

    def gripper(self, ip: str, port: int):
        return RobotiqGripper(ip, port)


@dataclass(frozen=True)
class ArmReading:
    """One read of an arm's state: ``T_world_tcp`` (4, 4), joints ``q`` (6,), TCP speed (m/s), the controller's
    timestamp and when (our clock) it last advanced."""

    T_world_tcp: np.ndarray
    q: np.ndarray
    speed_m_s: float
    controller_stamp_s: float
    fresh_at_s: float


class URArm:
    """One arm; world-frame commands, base-frame RTDE.

    Attributes:
        name: ``"left"`` or ``"right"``.
        generation: increases at every (re)connect; a command computed under an older generation is never sent.
        last_target: the last servo target sent (``T_world_tcp``), ``None`` after a (re)connect.
    """

    def __init__(self, name: str, config: ArmConfig, limits: SafetyLimits, factory: RTDEFactory, clock: Clock):
        self.name, self.config, self.limits, self.factory, self.clock = name, config, limits, factory, clock
        self.T_world_base = pose_to_matrix(config.T_world_base)
        self.T_base_world = invert(self.T_world_base)
        self.T_flange_tcp = pose_to_matrix(config.tcp_offset)
        self.generation = 0
        self.last_target: np.ndarray | None = None
        self.control = self.receive = self.gripper = None
        self._last_stamp: float | None = None
        self._fresh_at = -np.inf
        self.gripper_closed = False

    # --- connection -----------------------------------------------------------------------------------
    def connect(self) -> None:
        """Open RTDE control (and set the watchdog right away), RTDE receive, and the gripper."""
        try:
            self.control = self.factory.control(self.config.ip)
            self.control.setWatchdog(self.limits.watchdog_min_hz)
            self.receive = self.factory.receive(self.config.ip)
        except RuntimeError as exc:
            raise ConnectionLostError(f"{self.name} arm at {self.config.ip}: cannot connect over RTDE ({exc})") from exc
        self.gripper = self.factory.gripper(self.config.ip, self.config.gripper_port)
        self.gripper.connect()
        self.gripper.activate()
        self._new_generation()

    def reconnect(self) -> None:
        """Reconnect both interfaces and set the watchdog again; forgets the last target (it predates the outage).

        Raises:
            ConnectionLostError: after ``limits.reconnect_tries`` failed attempts.
        """
        for attempt in range(1, self.limits.reconnect_tries + 1):
            try:
                self.control.reconnect()
                self.receive.reconnect()
                self.control.setWatchdog(self.limits.watchdog_min_hz)
                self._new_generation()
                log.warning("%s arm reconnected (attempt %d)", self.name, attempt)
                return
            except RuntimeError as exc:
                log.warning("%s arm: reconnect attempt %d failed: %s", self.name, attempt, exc)
                self.clock.sleep(self.limits.control_period_s)
        raise ConnectionLostError(
            f"{self.name} arm at {self.config.ip}: RTDE connection lost and {self.limits.reconnect_tries} "
            f"reconnects failed (limits.reconnect_tries); check the network and the controller"
        )

    def _new_generation(self) -> None:
        self.generation += 1
        self.last_target = None
        self._last_stamp, self._fresh_at = None, -np.inf

    def _call(self, fn, *args):
        try:
            return fn(*args)
        except RuntimeError as exc:
            raise LinkDown(f"{self.name}: {exc}") from exc

    # --- state ----------------------------------------------------------------------------------------
    def read(self) -> ArmReading:
        """Measured state; ``fresh_at_s`` is when the controller's timestamp last advanced."""
        r = self.receive
        stamp = float(self._call(r.getTimestamp))
        if self._last_stamp is None or stamp != self._last_stamp:
            self._last_stamp, self._fresh_at = stamp, self.clock.now()
        T_base_tcp = pose_to_matrix(self._call(r.getActualTCPPose))
        speed = float(np.linalg.norm(np.asarray(self._call(r.getActualTCPSpeed), float)[:3]))
        q = np.asarray(self._call(r.getActualQ), float)
        return ArmReading(self.T_world_base @ T_base_tcp, q, speed, stamp, self._fresh_at)

    def check_safety(self) -> None:
        """Raise unless the controller runs normally: a stop ends the run; a stopped script means the watchdog
        (or someone) stopped it.

        Raises:
            ProtectiveStopError: protective / emergency / safeguard stop or fault.
            SafetyError: the control script is not running (a tripped RTDE watchdog: the loop stalled).
        """
        r = self.receive
        check_safety_mode(
            self.name, self._call(r.getSafetyMode), self._call(r.isEmergencyStopped), self._call(r.isProtectiveStopped)
        )
        if not self._call(self.control.isProgramRunning):
            raise SafetyError(
                f"{self.name} arm: the RTDE control script stopped. The watchdog stops it when the loop does not "
                f"kick it for {1.0 / self.limits.watchdog_min_hz:.2f} s (limits.watchdog_min_hz): the loop stalled"
            )

    def skeleton_at(self, q: np.ndarray) -> np.ndarray:
        """World link skeleton (7, 3) at joints ``q``."""
        return skeleton(q, self.T_world_base, self.T_flange_tcp)

    def ik(self, T_world_tcp: np.ndarray, q_near: np.ndarray) -> np.ndarray | None:
        """The controller's IK of a world TCP target (``None``: no solution)."""
        try:
            q = self.control.getInverseKinematics(
                matrix_to_pose(self.T_base_world @ T_world_tcp).tolist(), list(q_near)
            )
        except RuntimeError:
            if not self.control.isConnected():
                raise LinkDown(f"{self.name}: connection lost") from None
            return None
        return np.asarray(q, float) if q is not None and len(q) == 6 else None

    # --- commands -------------------------------------------------------------------------------------
    def servo(self, T_world_tcp: np.ndarray, generation: int) -> None:
        """Send one checked servo target, unless it was computed before the latest (re)connect.

        Raises:
            SafetyError: the controller refused it (stopped script or a stop).
        """
        if generation != self.generation:
            log.warning("%s arm: dropped a target computed before a reconnect", self.name)
            return
        L = self.limits
        pose = matrix_to_pose(self.T_base_world @ T_world_tcp).tolist()
        speed = L.max_speed_m_s
        ok = self._call(self.control.servoL, pose, speed, 0.5, L.control_period_s, L.servo_lookahead_s, L.servo_gain)
        if not ok:
            self.check_safety()
            raise SafetyError(f"{self.name} arm: the controller refused servoL to {np.round(pose, 3).tolist()}")
        self.last_target = T_world_tcp.copy()

    def set_gripper(self, closed: bool) -> None:
        self.gripper.move(CLOSED if closed else OPEN)
        self.gripper_closed = bool(closed)

    def gripper_opening_m(self) -> float:
        return GRIPPER_STROKE_M * (1.0 - self.gripper.position() / CLOSED)

    def object_detected(self) -> bool:
        return bool(self.gripper.object_detected())

    def kick(self) -> None:
        self._call(self.control.kickWatchdog)

    def stop(self) -> None:
        """``servoStop`` then ``stopScript``; never raises (it runs in ``finally`` blocks)."""
        if self.control is None:  # never connected
            return
        for what in ("servoStop", "stopScript"):
            try:
                getattr(self.control, what)()
            except Exception as exc:  # noqa: BLE001 - a stop must try every step, whatever failed before
                log.error("%s arm: %s failed: %s", self.name, what, exc)
