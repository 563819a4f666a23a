"""A 3Dconnexion SpaceMouse through ``pyspacemouse`` (``pip install 'buds[real]'``, imported on open).

Left button: finish the episode; right button: discard it; both: re-record. Axes are scaled to [-1, 1] with a
small dead zone, so a resting hand sends nothing.
"""

from __future__ import annotations

import numpy as np

from buds.collection.teleop_input import TeleopInput
from buds.errors import BudsError

DEAD_ZONE = 0.08


class SpaceMouseInput:
    name = "spacemouse"

    def __init__(self):
        try:
            import pyspacemouse
        except ImportError as exc:
            raise BudsError("pyspacemouse is not installed: pip install 'buds[real]'") from exc
        if not pyspacemouse.open():
            raise BudsError("no SpaceMouse found (is it plugged in, and may this user read its hidraw device?)")
        self._sm = pyspacemouse
        self._last_buttons = (0, 0)

    def read(self) -> TeleopInput:
        s = self._sm.read()
        twist = np.array([s.x, s.y, s.z, s.roll, s.pitch, s.yaw], float)
        twist[np.abs(twist) < DEAD_ZONE] = 0.0
        buttons = tuple(int(b) for b in (list(s.buttons) + [0, 0])[:2])
        pressed = tuple(b and not last for b, last in zip(buttons, self._last_buttons, strict=True))
        self._last_buttons = buttons
        events = set()
        if buttons == (1, 1) and any(pressed):
            events.add("rerecord")
        elif pressed[0]:
            events.add("finish")
        elif pressed[1]:
            events.add("discard")
        return TeleopInput(np.clip(twist, -1.0, 1.0), frozenset(events))
