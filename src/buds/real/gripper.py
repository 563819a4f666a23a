"""The Robotiq 2F-85 gripper through the Robotiq URCap's ASCII socket on the UR controller (port 63352).

The protocol (as in ur-rtde's ``robotiq_gripper.py`` example): ``SET <VAR> <value> ...`` answered by ``ack``,
``GET <VAR>`` answered by ``<VAR> <value>``. Variables: ``ACT`` activate, ``GTO`` go to, ``POS`` position
0 (open) .. 255 (closed), ``SPE`` speed, ``FOR`` force, ``OBJ`` object status (1 or 2: stopped on an object).
"""

from __future__ import annotations

import socket
import time

from buds.errors import BudsError

CLOSED, OPEN = 255, 0


class GripperError(BudsError):
    """The gripper did not answer as the URCap protocol says (not activated, socket closed)."""


class RobotiqGripper:
    """A Robotiq gripper on a UR controller's URCap socket.

    Args:
        host: the UR controller's address.
        port: the URCap's socket port.
        timeout_s: socket timeout.
    """

    def __init__(self, host: str, port: int = 63352, timeout_s: float = 2.0):
        self.host, self.port, self.timeout_s = host, int(port), float(timeout_s)
        self._sock: socket.socket | None = None

    def connect(self) -> None:
        try:
            self._sock = socket.create_connection((self.host, self.port), timeout=self.timeout_s)
        except OSError as exc:
            raise GripperError(f"no Robotiq URCap at {self.host}:{self.port} ({exc}); is the URCap installed?") from exc

    def _ask(self, line: str) -> str:
        if self._sock is None:
            raise GripperError("gripper not connected; call connect() first")
        self._sock.sendall((line + "\n").encode())
        return self._sock.recv(1024).decode().strip()

    def _set(self, **values: int) -> None:
        reply = self._ask("SET " + " ".join(f"{k} {int(v)}" for k, v in values.items()))
        if reply != "ack":
            raise GripperError(f"gripper answered {reply!r} to SET {values}")

    def _get(self, name: str) -> int:
        reply = self._ask(f"GET {name}").split()
        if len(reply) != 2 or reply[0] != name:
            raise GripperError(f"gripper answered {reply!r} to GET {name}")
        return int(reply[1])

    def activate(self, timeout_s: float = 5.0) -> None:
        """Activate (the gripper opens and closes once to calibrate) unless it is active already."""
        if self._get("ACT") == 1 and self._get("STA") == 3:
            return
        self._set(ACT=1)
        t0 = time.monotonic()
        while self._get("STA") != 3:
            if time.monotonic() - t0 > timeout_s:
                raise GripperError(f"gripper did not finish activating within {timeout_s} s")
            time.sleep(0.05)

    def move(self, position: int, speed: int = 255, force: int = 100) -> bool:
        """Start moving to ``position`` (0 open .. 255 closed); returns at once."""
        self._set(POS=max(0, min(255, position)), SPE=speed, FOR=force, GTO=1)
        return True

    def position(self) -> int:
        return self._get("POS")

    def object_detected(self) -> bool:
        """Whether the fingers stopped on an object (OBJ 1 while opening, 2 while closing)."""
        return self._get("OBJ") in (1, 2)

    def disconnect(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None
