"""A fake UR controller behind the ur-rtde 1.6 API: ``RTDEControlInterface``, ``RTDEReceiveInterface`` and the
Robotiq URCap gripper, for tests and ``buds run-real --dry-run``.

Same method names and failure behaviour as ur-rtde (what a backend has to handle):

- a lost connection: every call of either interface raises ``RuntimeError``; ``isConnected()`` is False until
  ``reconnect()``, which uploads the control script again (the watchdog must be set again);
- a stopped control script (``stopScript()``, or a tripped watchdog): motion commands return ``False`` and
  nothing moves; ``isProgramRunning()`` is False;
- the watchdog (``setWatchdog(min_frequency)``): if ``kickWatchdog()`` is not called for ``1 / min_frequency``
  s, the controller stops the arm and the script. A real controller checks in its own thread; the fake checks
  on every call and records when the trip happened (``watchdog_tripped_at``);
- a protective or emergency stop: motion commands return ``False`` and ``isProtectiveStopped()`` /
  ``isEmergencyStopped()`` say so until the operator clears it (ur-rtde can unlock a protective stop only
  through its ``DashboardClient``, which buds never opens).

Motion is ideal: a ``servoL``/``moveL`` target is reached at once; joints follow by IK (UR16e DH).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from buds.real import kinematics
from buds.real.clock import Clock, SimulatedClock
from buds.real.pose import matrix_to_pose, pose_to_matrix

SAFETY_NORMAL, SAFETY_PROTECTIVE, SAFETY_EMERGENCY = 1, 3, 7
ROBOT_MODE_RUNNING = 7


@dataclass
class FakeArmState:
    """The physical state of one fake arm, shared by its control, receive and gripper interfaces."""

    clock: Clock
    q: np.ndarray
    T_flange_tcp: np.ndarray
    connected: bool = True
    script_running: bool = True
    safety_mode: int = SAFETY_NORMAL
    watchdog_period_s: float | None = None
    last_kick_s: float = 0.0
    watchdog_tripped_at: float | None = None
    frozen_state: bool = False  # RTDE timestamp stops advancing (a stale robot state)
    frozen_at: float = 0.0
    sent: list = field(default_factory=list)  # (time, method, pose or None), every command that moved or stopped
    calls: list = field(default_factory=list)  # method names, in order
    gripper_pos: int = 0
    object_on_close: bool = True
    t0: float = 0.0

    def tick(self) -> None:
        """Apply the watchdog: the controller would have stopped the arm ``1 / min_frequency`` s after the last
        kick."""
        if self.watchdog_period_s is not None and self.script_running and self.connected:
            due = self.last_kick_s + self.watchdog_period_s
            if self.clock.now() > due:
                self.watchdog_tripped_at = due
                self.script_running = False
                self.sent.append((due, "watchdog_stop", None))

    def tcp_pose(self) -> np.ndarray:
        return matrix_to_pose(kinematics.tcp(self.q, self.T_flange_tcp))


class _Base:
    def __init__(self, state: FakeArmState):
        self._s = state

    def _enter(self, name: str) -> FakeArmState:
        s = self._s
        s.calls.append(name)
        if not s.connected:
            raise RuntimeError(f"{name}: the RTDE interface is not connected to the robot")
        s.tick()
        return s

    def isConnected(self) -> bool:
        return self._s.connected

    def disconnect(self) -> None:
        self._s.connected = False


class FakeRTDEControl(_Base):
    """``rtde_control.RTDEControlInterface`` over a :class:`FakeArmState`."""

    def reconnect(self) -> bool:
        s = self._s
        s.calls.append("reconnect")
        s.connected, s.script_running, s.watchdog_period_s = True, True, None
        return True

    def isProgramRunning(self) -> bool:
        return self._enter("isProgramRunning").script_running

    def setWatchdog(self, min_frequency: float = 10.0) -> bool:
        s = self._enter("setWatchdog")
        s.watchdog_period_s, s.last_kick_s = 1.0 / float(min_frequency), s.clock.now()
        return True

    def kickWatchdog(self) -> bool:
        s = self._enter("kickWatchdog")
        if s.script_running:
            s.last_kick_s = s.clock.now()
        return s.script_running

    def _move(self, name: str, pose) -> bool:
        s = self._enter(name)
        if not s.script_running or s.safety_mode != SAFETY_NORMAL:
            return False
        target = pose_to_matrix(np.asarray(pose, float))
        q = kinematics.inverse(target, s.q, s.T_flange_tcp)
        if q is None:  # the controller refuses an unreachable target with a protective stop
            s.safety_mode = SAFETY_PROTECTIVE
            return False
        s.q = q
        s.sent.append((s.clock.now(), name, np.asarray(pose, float).copy()))
        return True

    def servoL(self, pose, speed: float, acceleration: float, time: float, lookahead_time: float, gain: float) -> bool:
        return self._move("servoL", pose)

    def moveL(self, pose, speed: float = 0.25, acceleration: float = 1.2, asynchronous: bool = False) -> bool:
        return self._move("moveL", pose)

    def moveJ(self, q, speed: float = 1.05, acceleration: float = 1.4, asynchronous: bool = False) -> bool:
        s = self._enter("moveJ")
        if not s.script_running or s.safety_mode != SAFETY_NORMAL:
            return False
        s.q = np.asarray(q, float).copy()
        s.sent.append((s.clock.now(), "moveJ", s.tcp_pose()))
        return True

    def servoStop(self, a: float = 10.0) -> bool:
        s = self._enter("servoStop")
        s.sent.append((s.clock.now(), "servoStop", None))
        return True

    def stopL(self, a: float = 10.0, asynchronous: bool = False) -> None:
        s = self._enter("stopL")
        s.sent.append((s.clock.now(), "stopL", None))

    def stopScript(self) -> None:
        s = self._enter("stopScript")
        s.script_running = False
        s.sent.append((s.clock.now(), "stopScript", None))

    def getInverseKinematics(
        self, x, qnear=(), max_position_error: float = 1e-10, max_orientation_error: float = 1e-10
    ):
        s = self._enter("getInverseKinematics")
        q0 = np.asarray(qnear, float) if len(qnear) else s.q
        q = kinematics.inverse(pose_to_matrix(np.asarray(x, float)), q0, s.T_flange_tcp)
        if q is None:
            raise RuntimeError("getInverseKinematics: no solution for the target pose")
        return q.tolist()


class FakeRTDEReceive(_Base):
    """``rtde_receive.RTDEReceiveInterface`` over a :class:`FakeArmState`."""

    def reconnect(self) -> bool:
        self._s.calls.append("receive.reconnect")
        self._s.connected = True
        return True

    def getTimestamp(self) -> float:
        s = self._enter("getTimestamp")
        now = s.frozen_at if s.frozen_state else s.clock.now()
        return now - s.t0

    def getActualTCPPose(self) -> list[float]:
        return self._enter("getActualTCPPose").tcp_pose().tolist()

    def getActualQ(self) -> list[float]:
        return self._enter("getActualQ").q.tolist()

    def getActualTCPSpeed(self) -> list[float]:
        self._enter("getActualTCPSpeed")
        return [0.0] * 6  # ideal motion: the fake is at rest between commands

    def getSafetyMode(self) -> int:
        return self._enter("getSafetyMode").safety_mode

    def getRobotMode(self) -> int:
        self._enter("getRobotMode")
        return ROBOT_MODE_RUNNING

    def isProtectiveStopped(self) -> bool:
        return self._enter("isProtectiveStopped").safety_mode == SAFETY_PROTECTIVE

    def isEmergencyStopped(self) -> bool:
        return self._enter("isEmergencyStopped").safety_mode == SAFETY_EMERGENCY


class FakeGripper:
    """The Robotiq URCap gripper client of :mod:`buds.real.gripper`, over a :class:`FakeArmState`."""

    def __init__(self, state: FakeArmState):
        self._s = state

    def connect(self) -> None:
        pass

    def activate(self) -> None:
        pass

    def move(self, position: int, speed: int = 255, force: int = 100) -> bool:
        s = self._s
        if not s.connected:
            raise OSError("gripper socket closed")
        s.gripper_pos = int(position)
        s.sent.append((s.clock.now(), "gripper", float(position)))
        return True

    def position(self) -> int:
        return self._s.gripper_pos

    def object_detected(self) -> bool:
        return self._s.object_on_close and self._s.gripper_pos > 200

    def disconnect(self) -> None:
        pass


class FakeCell:
    """Fake controllers of a cell, one per arm, on one clock; an :class:`~buds.real.ur_arm.RTDEFactory`.

    Args:
        homes: ip -> home joint angles (6,) the arm starts at.
        tcp_offsets: ip -> flange-to-TCP pose (6,).
        clock: shared clock (a :class:`SimulatedClock` by default).
    """

    def __init__(self, homes: dict[str, np.ndarray], tcp_offsets: dict[str, np.ndarray], clock: Clock | None = None):
        self.clock = clock or SimulatedClock()
        self.arms = {
            ip: FakeArmState(
                self.clock, np.asarray(q, float).copy(), pose_to_matrix(tcp_offsets[ip]), t0=self.clock.now()
            )
            for ip, q in homes.items()
        }
        self.unreachable: set[str] = set()

    def _state(self, ip: str) -> FakeArmState:
        if ip in self.unreachable or ip not in self.arms:
            raise RuntimeError(f"RTDE: could not connect to the robot at {ip}")
        return self.arms[ip]

    def control(self, ip: str) -> FakeRTDEControl:
        s = self._state(ip)
        s.connected, s.script_running = True, True
        return FakeRTDEControl(s)

    def receive(self, ip: str) -> FakeRTDEReceive:
        return FakeRTDEReceive(self._state(ip))

    def gripper(self, ip: str, port: int) -> FakeGripper:
        return FakeGripper(self._state(ip))

    # --- faults a test injects ------------------------------------------------------------------------
    def drop_connection(self, ip: str) -> None:
        self.arms[ip].connected = False

    def protective_stop(self, ip: str) -> None:
        self.arms[ip].safety_mode = SAFETY_PROTECTIVE

    def freeze_state(self, ip: str, frozen: bool = True) -> None:
        s = self.arms[ip]
        s.frozen_state, s.frozen_at = frozen, self.clock.now()
