"""One progress display for the whole of ``buds reproduce``: a line per stage item as it starts,

    [reproduce 7/31 · train marker_cap/acting · 12:03 elapsed · ~41 min left]

with the time left from the items' estimates (:mod:`buds.pipeline.estimate`), scaled by how the finished items
compared with theirs. The inner stages' tqdm bars run beneath it unchanged.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

from buds.pipeline.estimate import Estimate
from buds.pipeline.items import StageItem

# The finished items' actual / expected time scales the time left only once they were expected to take this long:
# a few-second item (a demo subset, 0.05 s expected per demo) that took 20 times its estimate said nothing about
# the hour of training after it, and multiplied the time left by 5 (the cap).
SCALE_AFTER_S = 60.0


def clock_text(seconds: float) -> str:
    """``12:03`` (minutes:seconds), or ``1:02:03`` from an hour on."""
    s = int(max(0.0, seconds))
    h, m, s = s // 3600, s // 60 % 60, s % 60
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


def left_text(seconds: float | None) -> str:
    """``~41 min left``, ``<1 min left``; ``time left unknown`` for None."""
    if seconds is None:
        return "time left unknown"
    return "<1 min left" if seconds < 60 else f"~{round(seconds / 60)} min left"


def progress_line(n: int, total: int, label: str, elapsed_s: float, left_s: float | None) -> str:
    """``[reproduce n/total · label · elapsed · left]``."""
    return f"[reproduce {n}/{total} · {label} · {clock_text(elapsed_s)} elapsed · {left_text(left_s)}]"


class PipelineProgress:
    """Counts the items of a run and prints a :func:`progress_line` when one starts (nothing when disabled).

    Args:
        items: every item of the run, in order.
        estimates: item key -> :class:`Estimate`.
        enabled: print the lines.
        parallel: stage -> items that run side by side (``{"train": 2}``), so their remaining time is divided.
    """

    def __init__(
        self,
        items: list[StageItem],
        estimates: dict[str, Estimate],
        enabled: bool = True,
        parallel: dict[str, int] | None = None,
        stream: TextIO | None = None,
    ):
        self.items, self.estimates, self.enabled = items, estimates, enabled
        self.parallel = parallel or {}
        self.stream = stream
        self.t0 = time.perf_counter()
        self.started: dict[str, float] = {}  # key -> perf_counter at start, while running
        self.finished: dict[str, float] = {}  # key -> wall seconds (0 for reused)
        self.made: set[str] = set()  # keys made by this run (not reused)
        self.actual_s = 0.0  # wall of the items made so far
        self.expected_s = 0.0  # what their estimates said

    def _out(self) -> TextIO:
        return self.stream or sys.stdout

    def left_s(self) -> float | None:
        """Estimated seconds until the last item finishes."""
        now = time.perf_counter()
        left: dict[str, float] = {}
        for item in self.items:
            if item.key in self.finished:
                continue
            est = self.estimates.get(item.key)
            if est is None:
                return None
            seconds = 0.0 if est.reused else est.seconds
            if item.key in self.started:
                seconds = max(0.0, seconds - (now - self.started[item.key]))
            left[item.stage] = left.get(item.stage, 0.0) + seconds / self.parallel.get(item.stage, 1)
        measured = self.expected_s >= SCALE_AFTER_S and self.actual_s > 0
        ratio = self.actual_s / self.expected_s if measured else 1.0
        return sum(left.values()) * min(5.0, max(0.2, ratio))

    def start(self, item: StageItem) -> None:
        """``item`` starts: print its line (n counts it, and every item before it)."""
        self.started[item.key] = time.perf_counter()
        if self.enabled:
            n = len(self.finished) + len(self.started)
            line = progress_line(n, len(self.items), item.label, time.perf_counter() - self.t0, self.left_s())
            print(line, file=self._out(), flush=True)

    def finish(self, item: StageItem, wall_s: float | None = None) -> None:
        """``item`` finished; ``wall_s`` its measured wall time (default: since :meth:`start`)."""
        t_start = self.started.pop(item.key, None)
        if wall_s is None:
            wall_s = 0.0 if t_start is None else time.perf_counter() - t_start
        self.finished[item.key] = wall_s
        self.made.add(item.key)
        est = self.estimates.get(item.key)
        if est is not None and not est.reused:
            self.actual_s += wall_s
            self.expected_s += est.seconds

    def reuse(self, item: StageItem) -> None:
        """``item`` was finished by an earlier run: counted, not printed."""
        self.finished[item.key] = 0.0

    def done(self) -> None:
        """The last line: every item, the elapsed time."""
        if self.enabled:
            elapsed = clock_text(time.perf_counter() - self.t0)
            reused = len(self.finished) - len(self.made)
            extra = f" ({reused} reused)" if reused else ""
            print(
                f"[reproduce {len(self.items)}/{len(self.items)}{extra} · done · {elapsed} elapsed]",
                file=self._out(),
                flush=True,
            )
