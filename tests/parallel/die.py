"""A process that kills itself once: the first to create a marker file is SIGKILLed (the rerun tests' worker
death, shared by the engine test and the dying task)."""

from __future__ import annotations

import os
import signal


def die_if_first(marker: str) -> None:
    """SIGKILL this process if it is the first to create the file ``marker``; otherwise return."""
    try:
        os.close(os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
    except FileExistsError:
        return
    os.kill(os.getpid(), signal.SIGKILL)
