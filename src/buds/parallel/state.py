"""What a worker process builds once and reuses for every job it runs (environments, loaded models).

A job function is sent to the worker with every job, so it cannot carry an open environment; it asks for one with
:func:`process_state` instead. A worker (a spawned process or a Ray worker, which Ray keeps for later tasks) holds
one such object: asking with another key closes the old one first, so a long-lived worker never piles them up.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable
from typing import Any

_STATE: tuple[Hashable, Any] | None = None


def process_state(key: Hashable, build: Callable[[], Any]) -> Any:
    """The object this process built for ``key``; built by ``build()`` on first use (or after another key)."""
    global _STATE
    if _STATE is not None and _STATE[0] == key:
        return _STATE[1]
    clear_process_state()
    value = build()
    _STATE = (key, value)
    return value


def clear_process_state() -> None:
    """Close (``close()``, where it has one) and forget the object of :func:`process_state`."""
    global _STATE
    state, _STATE = _STATE, None
    if state is not None and hasattr(state[1], "close"):
        state[1].close()
