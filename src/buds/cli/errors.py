"""The CLI's one error path: every error a command can meet becomes one line on stderr.

:class:`~buds.errors.BudsError` and the known library errors (a damaged HDF5 or safetensors file, a disk that is
full or read-only, MuJoCo refusing a model or a render buffer) exit with 2; anything else is a bug in buds and exits
with 1. ``--debug`` shows the raw traceback instead.
"""

from __future__ import annotations

import errno

from buds.errors import BudsError

EXIT_ERROR = 2
EXIT_BUG = 1


def _library_errors() -> tuple[type[BaseException], ...]:
    """Exception classes of the libraries buds reads files and renders with (imported only if installed)."""
    found: list[type[BaseException]] = []
    try:
        from safetensors import SafetensorError

        found.append(SafetensorError)
    except ImportError:
        pass
    try:
        import mujoco

        found.append(mujoco.FatalError)
    except (ImportError, AttributeError):
        pass
    return tuple(found)


def describe(exc: BaseException) -> tuple[str, int]:
    """The one-line message and exit status for ``exc``."""
    if isinstance(exc, BudsError):
        return str(exc), EXIT_ERROR
    if isinstance(exc, OSError):  # h5py raises OSError subclasses for damaged files, too
        where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        hint = {
            errno.ENOSPC: " (the disk is full: free space and rerun; finished files were left intact)",
            errno.EACCES: " (no permission: choose another path)",
            errno.EROFS: " (read-only file system: choose another path)",
        }.get(exc.errno, "")
        text = exc.strerror or str(exc)
        return f"{where}{text}{hint}", EXIT_ERROR
    if isinstance(exc, _library_errors()):
        return f"{type(exc).__name__}: {exc}", EXIT_ERROR
    return f"internal error {type(exc).__name__}: {exc} (a bug in buds: rerun with --debug and report it)", EXIT_BUG
