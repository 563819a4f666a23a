"""Wall and CPU seconds of a piece of work, child processes included (what ``results.json``'s ``stages`` hold)."""

from __future__ import annotations

import os
import time
from dataclasses import dataclass


def cpu_seconds() -> float:
    """User + system CPU seconds of this process and of its finished, waited-for children (worker pools that shut
    down, training processes that ended), so a stage that runs in worker processes is counted."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


@dataclass
class Clock:
    """Started on creation; :meth:`record` gives ``{"wall_s", "cpu_s"}`` since then.

    ``cpu_s / wall_s`` is how many cores the work kept busy (2.0: both cores of this machine).
    """

    wall0: float = 0.0
    cpu0: float = 0.0

    def __post_init__(self) -> None:
        self.wall0, self.cpu0 = time.perf_counter(), cpu_seconds()

    def record(self) -> dict[str, float]:
        return {"wall_s": time.perf_counter() - self.wall0, "cpu_s": cpu_seconds() - self.cpu0}
