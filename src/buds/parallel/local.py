"""The engine's local backends: this process, and a pool of spawned processes that reruns a dead worker's job.

Unlike :class:`concurrent.futures.ProcessPoolExecutor`, which fails every pending job once any worker dies (it
cannot tell whose job it was), each worker here has its own pipe and runs one job at a time, so the parent knows
which job a dead worker held and gives just that one to a fresh process.
"""

from __future__ import annotations

import multiprocessing as mp
import pickle
import signal
import traceback
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from multiprocessing.connection import Connection, wait
from typing import Any

from buds.parallel.engine import died
from buds.parallel.state import clear_process_state

_STOP_TIMEOUT_S = 5.0


def imap_in_process(fn: Callable[[Any], Any], jobs: Iterable[Any]) -> Iterator[tuple[int, Any]]:
    """Every job in this process, in order; what the jobs built (:func:`process_state`) is closed at the end."""
    try:
        for index, job in enumerate(jobs):
            yield index, fn(job)
    finally:
        clear_process_state()


class RemoteTraceback(Exception):
    """The traceback of an exception raised in a worker process (set as the re-raised exception's cause)."""

    def __str__(self) -> str:
        return "\n" + self.args[0]


def _serve(conn: Connection, fn: Callable[[Any], Any]) -> None:
    """A worker's loop: receive ``(job,)``, send back ``("ok", result)`` or ``("error", (exc, traceback))``."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle: it stops the workers
    while True:
        try:
            message = conn.recv()
        except (EOFError, OSError):  # the parent is gone
            return
        if message is None:
            return
        (job,) = message
        try:
            reply = ("ok", fn(job))
        except BaseException as exc:  # sent to the parent, which raises it at the job's turn
            reply = ("error", (exc, traceback.format_exc()))
        try:
            conn.send(reply)
        except (pickle.PicklingError, TypeError, AttributeError) as exc:  # an unpicklable result or exception
            conn.send(("error", (RuntimeError(f"the job's outcome cannot be sent back: {exc}"), "")))
        except (BrokenPipeError, OSError):
            return


class _Worker:
    """One spawned process with its pipe; runs one job at a time."""

    def __init__(self, ctx, fn: Callable[[Any], Any]):
        self.conn, child = ctx.Pipe()
        self.process = ctx.Process(target=_serve, args=(child, fn), daemon=True, name="buds-worker")
        self.process.start()
        child.close()
        self.job: tuple[int, Any] | None = None

    def give(self, index: int, job: Any) -> None:
        self.job = (index, job)
        try:
            self.conn.send((job,))  # a tuple, so that a job of None is not the stop message
        except (BrokenPipeError, OSError):  # died before it got the job: poll() reports the death
            pass

    def poll(self) -> tuple[str, Any] | None:
        """``("ok", result)``, ``("error", (exc, tb))``, ``("died", None)`` or ``None`` while still running."""
        if self.conn.poll():
            try:
                return self.conn.recv()
            except (EOFError, OSError):
                return ("died", None)
        if not self.process.is_alive():
            return ("died", None)
        return None

    def stop(self, kill: bool) -> None:
        if not kill:
            try:
                self.conn.send(None)
            except (BrokenPipeError, OSError):
                pass
            self.process.join(_STOP_TIMEOUT_S)
        if self.process.is_alive():
            self.process.kill()
            self.process.join(_STOP_TIMEOUT_S)
        self.conn.close()


def imap_pool(
    fn: Callable[[Any], Any], jobs: Iterable[Any], workers: int, *, retries: int, lookahead: int
) -> Iterator[tuple[int, Any]]:
    """The jobs in up to ``workers`` spawned processes; ``(index, result)`` in job order (see ``imap_jobs``)."""
    ctx = mp.get_context("spawn")  # fork would copy the parent's GL contexts and torch threads
    source = enumerate(jobs)
    todo: deque[tuple[int, Any]] = deque()  # jobs to hand out; a dead worker's job goes first
    deaths: dict[int, int] = {}
    outcomes: dict[int, tuple[str, Any]] = {}
    idle: list[_Worker] = []
    busy: list[_Worker] = []
    next_index, drawn, exhausted = 0, 0, False
    try:
        while True:
            while True:  # hand out jobs while a worker is free and the lookahead allows
                if not todo and not exhausted and drawn < next_index + lookahead:
                    try:
                        todo.append(next(source))
                        drawn += 1
                    except StopIteration:
                        exhausted = True
                if not todo:
                    break
                if not idle and len(idle) + len(busy) < workers:
                    idle.append(_Worker(ctx, fn))
                if not idle:
                    break
                worker = idle.pop()
                worker.give(*todo.popleft())
                busy.append(worker)
            if not busy and next_index not in outcomes:
                return
            if busy and next_index not in outcomes:
                wait([w.conn for w in busy] + [w.process.sentinel for w in busy])
            for worker in list(busy):
                outcome = worker.poll()
                if outcome is None:
                    continue
                busy.remove(worker)
                index, job = worker.job
                if outcome[0] == "died":
                    worker.stop(kill=True)
                    deaths[index] = deaths.get(index, 0) + 1
                    if deaths[index] > retries:
                        outcomes[index] = ("died", died(index, deaths[index], retries))
                    else:
                        todo.appendleft((index, job))
                else:
                    idle.append(worker)
                    outcomes[index] = outcome
            while next_index in outcomes:
                kind, value = outcomes.pop(next_index)
                if kind == "died":
                    raise value
                if kind == "error":
                    exc, tb = value
                    raise exc from (RemoteTraceback(tb) if tb else None)
                yield next_index, value
                next_index += 1
    finally:
        for worker in idle:
            worker.stop(kill=False)
        for worker in busy:  # jobs past the point the caller stopped at, or after an error
            worker.stop(kill=True)
