"""File helpers of the fault-injection suite."""

from __future__ import annotations

import hashlib
from pathlib import Path


def digest(path: Path) -> str:
    """SHA-256 of a file (to show a file was left exactly as it was)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()
