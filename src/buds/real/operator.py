"""The operator of a real run: says when the task is done and when the actor must let go (no oracle on a real
robot). :class:`KeyboardOperator` reads lines from a terminal; tests and dry runs script it."""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any, Protocol, TextIO


class Operator(Protocol):
    def done_requested(self) -> bool: ...

    def release_requested(self) -> bool:
        """True once per request (the request is consumed)."""


class NoOperator:
    """Never done, never releases: the episode ends at the step budget."""

    def done_requested(self) -> bool:
        return False

    def release_requested(self) -> bool:
        return False


class ScriptedOperator:
    """Done after ``done_after_steps`` of the robot; releases at the listed steps."""

    def __init__(self, robot_steps, done_after_steps: int | None = None, release_at: tuple[int, ...] = ()):
        self._steps, self.done_after, self.release_at = robot_steps, done_after_steps, set(release_at)

    def done_requested(self) -> bool:
        return self.done_after is not None and self._steps() >= self.done_after

    def release_requested(self) -> bool:
        hit = {s for s in self.release_at if self._steps() >= s}
        self.release_at -= hit
        return bool(hit)


class KeyboardOperator:
    """Lines typed into ``stream``: ``d`` = task done, ``r`` = the actor lets go (read in a daemon thread that
    starts at the first poll, so that the start-up checklist can read the terminal before it)."""

    def __init__(self, stream: TextIO):
        self._done, self._release = threading.Event(), threading.Event()
        self._stream, self._thread = stream, None

    def _start(self) -> None:
        if self._thread is None:
            self._thread = threading.Thread(target=self._read, args=(self._stream,), daemon=True)
            self._thread.start()

    def _read(self, stream: TextIO) -> None:
        for line in stream:
            key = line.strip().lower()
            if key == "d":
                self._done.set()
            elif key == "r":
                self._release.set()

    def done_requested(self) -> bool:
        self._start()
        return self._done.is_set()

    def release_requested(self) -> bool:
        self._start()
        if self._release.is_set():
            self._release.clear()
            return True
        return False


class OperatorMonitor:
    """The real robot's :class:`~buds.runtime.monitor.TaskMonitor`: the operator says when the task is done and when
    the actor must let go; the gripper says whether the actor holds its tool. No progress, no annotations."""

    def __init__(self, operator: Operator, actor_grasped: Callable[[], bool]):
        self.operator, self._actor_grasped = operator, actor_grasped

    def actor_grasped(self) -> bool:
        return bool(self._actor_grasped())

    def actor_release_needed(self) -> bool:
        return self.operator.release_requested()

    def is_done(self) -> bool:
        return self.operator.done_requested()

    def progress(self) -> float | None:
        return None

    def annotations(self) -> dict[str, Any]:
        return {}
