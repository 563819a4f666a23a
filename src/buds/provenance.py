"""What made an output: the versions recorded in datasets, evaluation results and ``results.json``.

The simulator and torch change results between releases, so every output that a table is built from says
which code and libraries produced it.
"""

from __future__ import annotations

import functools
import importlib.metadata
import platform
import subprocess
from pathlib import Path

LIBRARIES = ("mujoco", "torch", "numpy", "gymnasium", "h5py")


@functools.cache
def versions() -> dict[str, str]:
    """``{"buds", "buds_commit", "python", <library>...}``: the buds version, the git commit of the checkout it
    runs from (``-dirty`` with uncommitted changes; ``"unknown"`` outside a git checkout) and each library's
    installed version (``"not installed"``). Read once per process, without importing the libraries."""
    from buds import __version__

    out = {"buds": __version__, "buds_commit": _commit(), "python": platform.python_version()}
    for name in LIBRARIES:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def _commit() -> str:
    root = Path(__file__).resolve().parent
    try:
        described = subprocess.run(
            ["git", "-C", str(root), "describe", "--always", "--dirty", "--abbrev=12"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        )
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return described.stdout.strip() or "unknown"
