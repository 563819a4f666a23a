"""Crash-safe appending of one finished unit (an episode or a sample) to an HDF5 file.

HDF5 has no journal, so a process killed while the file is open for writing can leave it unreadable. Writers
therefore keep the unit in progress in memory and touch the file only to append a finished unit: open in
append mode, write the group under a temporary name, flush, rename it to its final name (an atomic link change
inside the file), update the counters, flush and close. A kill between steps loses at most the unit being
written; a half-written temporary group is ignored by readers and removed by the next writer.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable

import h5py
import numpy as np

from buds import __version__, keys
from buds.errors import DatasetError
from buds.provenance import versions

INCOMPLETE_PREFIX = "_incomplete_"


def create_file(path: str | os.PathLike, kind: str, data_attrs: dict | None = None) -> None:
    """Create an empty dataset file of ``kind`` (one of ``keys.FILE_KINDS``) by write-then-rename."""
    tmp = f"{os.fspath(path)}.tmp{os.getpid()}"
    with h5py.File(tmp, "w") as f:
        f.attrs[keys.FILE_KIND] = kind
        f.attrs[keys.CODE_VERSION] = __version__
        f.attrs[keys.VERSIONS] = json.dumps(versions())
        data = f.create_group(keys.DATA)
        data.attrs[keys.TOTAL] = 0
        for name, value in (data_attrs or {}).items():
            data.attrs[name] = value
    os.replace(tmp, path)


def open_for_append(path: str | os.PathLike, kind: str, prefix: str) -> int:
    """Check an existing file is of ``kind``, drop incomplete groups, and return how many units it holds."""
    try:
        with h5py.File(path, "a") as f:
            found = f.attrs.get(keys.FILE_KIND, "episodes")
            if found != kind:
                raise DatasetError(f"{path}: is a {found!r} file, not {kind!r}; choose another path")
            data = f.require_group(keys.DATA)
            for name in [n for n in data if n.startswith(INCOMPLETE_PREFIX)]:
                del data[name]
            return len([n for n in data if n.startswith(prefix)])
    except OSError as exc:
        raise DatasetError(f"{path}: cannot be opened for appending ({exc}); run `buds data validate`") from exc


def append_group(
    path: str | os.PathLike,
    name: str,
    write: Callable[[h5py.Group], int],
    after: Callable[[h5py.File], None] | None = None,
) -> None:
    """Append group ``data/<name>`` to ``path``; ``write(group)`` fills it and returns its number of samples.

    ``after(file)`` runs once the group has its final name (e.g. to rewrite the train/valid masks).

    Raises:
        DatasetError: the write failed (a full disk, an unwritable file); the units already there are intact.
    """
    try:
        with h5py.File(path, "a") as f:
            data = f[keys.DATA]
            tmp = INCOMPLETE_PREFIX + name
            if tmp in data:
                del data[tmp]
            if name in data:
                raise DatasetError(f"{path}: group data/{name} already exists")
            n = write(data.create_group(tmp))
            f.flush()
            data.move(tmp, name)
            data.attrs[keys.TOTAL] = int(data.attrs.get(keys.TOTAL, 0)) + int(n)
            if after is not None:
                after(f)
            f.flush()
    except OSError as exc:
        raise DatasetError(
            f"{path}: data/{name}: cannot be written ({exc}); the units written before are intact"
        ) from exc


COMPRESS_MIN_BYTES = 1 << 16


def write_array(group: h5py.Group, name: str, data: np.ndarray, per_step: bool = True) -> None:
    """``group[name] = data``; images and depth maps (arrays of at least 64 KiB with two or more dimensions per
    item) are stored lzf-compressed, one chunk per step where ``per_step`` (a stack over time) or whole.

    Rendered frames shrink about fourfold (Pepper Grinder's 40-demo acting set: 214 → 51 MB) and are decoded once,
    as training reads a set into memory. h5py reads them transparently, as robomimic's readers do.
    """
    data = np.asarray(data)
    item_dims = data.ndim - 1 if per_step else data.ndim
    if item_dims < 2 or data.nbytes < COMPRESS_MIN_BYTES:
        group.create_dataset(name, data=data)
        return
    chunks = (1, *data.shape[1:]) if per_step else data.shape
    group.create_dataset(name, data=data, compression="lzf", chunks=chunks)


def drop_units(path: str | os.PathLike, prefix: str, keep: int) -> int:
    """Delete the units ``<prefix>N`` with ``N >= keep`` (and their names in ``mask/*``); return how many went.

    For a resumed collection that redoes its last, possibly unfinished, seed. ``total`` is corrected.
    """
    with h5py.File(path, "a") as f:
        data = f[keys.DATA]
        gone = [n for n in data if n.startswith(prefix) and int(n[len(prefix) :]) >= keep]
        removed = sum(int(data[n].attrs.get(keys.NUM_SAMPLES, 1)) for n in gone)
        for name in gone:
            del data[name]
        data.attrs[keys.TOTAL] = int(data.attrs.get(keys.TOTAL, 0)) - removed
        if keys.MASK in f:
            for split in list(f[keys.MASK]):
                names = [n for n in f[keys.MASK][split][()] if (n.decode() if isinstance(n, bytes) else n) not in gone]
                del f[keys.MASK][split]
                f[keys.MASK].create_dataset(split, data=np.array(names, dtype="S"))
        f.flush()
    return len(gone)


def read_array(path: str | os.PathLike, group: h5py.Group, name: str):
    """``group[name][()]``, or a :class:`DatasetError` saying ``file: location: problem``."""
    where = f"{group.name.lstrip('/')}/{name}"
    if name not in group:
        raise DatasetError(f"{path}: {where}: missing (incomplete or damaged file?); run `buds data validate {path}`")
    try:
        return group[name][()]
    except (OSError, RuntimeError, KeyError) as exc:
        raise DatasetError(f"{path}: {where}: unreadable (truncated?): {exc}") from exc


def dumps_meta(meta: dict) -> str:
    """JSON text of a metadata dict, with a clear error if it is not JSON-serialisable."""
    try:
        return json.dumps(meta, sort_keys=True)
    except TypeError as exc:
        raise DatasetError(f"metadata must be JSON-serialisable: {exc}") from exc


def open_dataset(path: str | os.PathLike, kind: str | None = None) -> h5py.File:
    """Open a dataset file read-only, checking it is HDF5 with a ``data`` group (and of ``kind``, if given).

    Raises:
        DatasetError: missing, truncated/not HDF5, or of another kind.
    """
    if not os.path.exists(path):
        raise DatasetError(f"{path}: no such file")
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise DatasetError(f"{path}: not a readable HDF5 file ({exc}); run `buds data validate {path}`") from exc
    if keys.DATA not in f:
        f.close()
        raise DatasetError(f"{path}: has no 'data' group; not a buds/robomimic dataset")
    found = f.attrs.get(keys.FILE_KIND, "episodes")
    if kind is not None and found != kind:
        f.close()
        raise DatasetError(f"{path}: is a {found!r} file, but a {kind!r} file is needed")
    return f
