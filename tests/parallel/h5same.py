"""Compare two HDF5 datasets: the same groups, arrays and attributes (the ``versions`` record aside)."""

from __future__ import annotations

import h5py
import numpy as np


def contents(path) -> dict:
    """``{name: array}`` and ``{name@attrs: {key: str(value)}}`` of every group and dataset in ``path``."""
    out: dict = {}
    with h5py.File(path, "r") as f:
        out["@attrs"] = {k: str(v) for k, v in f.attrs.items() if k != "versions"}

        def visit(name, obj):
            if isinstance(obj, h5py.Dataset):
                out[name] = obj[()]
            out[f"{name}@attrs"] = {k: str(v) for k, v in obj.attrs.items() if k != "versions"}

        f.visititems(visit)
    return out


def assert_same_dataset(a, b) -> None:
    """``a`` and ``b`` hold the same groups, arrays (bit for bit) and attributes."""
    ca, cb = contents(a), contents(b)
    assert ca.keys() == cb.keys(), sorted(set(ca) ^ set(cb))
    for name, value in ca.items():
        if isinstance(value, dict):
            assert value == cb[name], name
        else:
            assert value.dtype == cb[name].dtype and np.array_equal(value, cb[name]), name
