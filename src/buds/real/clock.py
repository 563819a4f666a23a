"""Clocks the real-robot loop reads: the system's monotonic clock, and a simulated one for tests and dry runs."""

from __future__ import annotations

import time
from typing import Protocol


class Clock(Protocol):
    """``now()`` in seconds (monotonic) and ``sleep(dt_s)``."""

    def now(self) -> float: ...

    def sleep(self, dt_s: float) -> None: ...


class SystemClock:
    """``time.monotonic`` and ``time.sleep``."""

    def now(self) -> float:
        return time.monotonic()

    def sleep(self, dt_s: float) -> None:
        if dt_s > 0:
            time.sleep(dt_s)


class SimulatedClock:
    """Time that only moves when someone sleeps or calls :meth:`advance` (deterministic tests)."""

    def __init__(self, start_s: float = 1000.0):
        self.t = float(start_s)

    def now(self) -> float:
        return self.t

    def sleep(self, dt_s: float) -> None:
        self.advance(max(0.0, dt_s))

    def advance(self, dt_s: float) -> None:
        self.t += float(dt_s)
