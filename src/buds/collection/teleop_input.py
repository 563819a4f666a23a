"""Input devices for teleoperating the actor: a twist in [-1, 1] per axis plus episode keys.

:class:`KeyboardInput` reads a terminal; :class:`~buds.real.spacemouse.SpaceMouseInput` a 3Dconnexion
SpaceMouse (``pyspacemouse``); :class:`ScriptedInput` replays a list (tests, and rehearsing a session).
"""

from __future__ import annotations

import os
import select
import sys
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

EVENTS = ("finish", "discard", "rerecord", "quit")


@dataclass(frozen=True)
class TeleopInput:
    """One read of a device.

    Attributes:
        twist: (6,) in [-1, 1]: x, y, z, roll, pitch, yaw of the actor's TCP, world axes.
        events: any of ``finish`` (keep the episode), ``discard`` (drop it, go on), ``rerecord`` (drop it, same
            start again), ``quit`` (drop the one in progress and stop).
    """

    twist: np.ndarray = field(default_factory=lambda: np.zeros(6))
    events: frozenset = frozenset()


class InputDevice(Protocol):
    name: str

    def read(self) -> TeleopInput: ...


class ScriptedInput:
    """Replays ``inputs`` one per read; after the last, reads ``quit``."""

    name = "scripted"

    def __init__(self, inputs: list[TeleopInput]):
        self.inputs, self.i = list(inputs), 0

    def read(self) -> TeleopInput:
        if self.i >= len(self.inputs):
            return TeleopInput(events=frozenset({"quit"}))
        self.i += 1
        return self.inputs[self.i - 1]


KEYMAP = {
    "d": (0, 1.0),
    "a": (0, -1.0),
    "w": (1, 1.0),
    "s": (1, -1.0),
    "r": (2, 1.0),
    "f": (2, -1.0),
    "l": (3, 1.0),
    "j": (3, -1.0),
    "i": (4, 1.0),
    "k": (4, -1.0),
    "o": (5, 1.0),
    "u": (5, -1.0),
}
KEY_EVENTS = {"\n": "finish", "\r": "finish", "x": "discard", "z": "rerecord", "q": "quit"}


def parse_keys(text: str) -> TeleopInput:
    """The input of the keys pressed since the last read: a/d -x/+x, s/w -y/+y, f/r -z/+z, j/l roll, k/i pitch,
    u/o yaw; Enter finish, x discard, z re-record, q quit. A key held down repeats, which moves the arm on."""
    twist = np.zeros(6)
    events = set()
    for ch in text.lower():
        if ch in KEYMAP:
            axis, sign = KEYMAP[ch]
            twist[axis] = sign
        elif ch in KEY_EVENTS:
            events.add(KEY_EVENTS[ch])
    return TeleopInput(twist, frozenset(events))


class KeyboardInput:
    """A terminal in raw mode, read without blocking (POSIX; restored by :meth:`close`)."""

    name = "keyboard"

    def __init__(self, stream=None):
        import termios
        import tty

        self.fd = (stream or sys.stdin).fileno()
        self._saved = termios.tcgetattr(self.fd)
        tty.setcbreak(self.fd)

    def read(self) -> TeleopInput:
        text = ""
        while select.select([self.fd], [], [], 0)[0]:
            text += os.read(self.fd, 64).decode(errors="ignore")
        return parse_keys(text)

    def close(self) -> None:
        import termios

        termios.tcsetattr(self.fd, termios.TCSADRAIN, self._saved)
