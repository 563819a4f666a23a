"""The calibration file ``buds calibrate`` writes and the runtime reads: each camera's pose in the world.

Layout (JSON)::

    {"cameras": {"overhead": {"T_world_cam": 4x4, "T_base_cam": 4x4, "arm": "left", "method": "known_tcp",
                              "calibrated_at": "2026-01-01T12:00:00+00:00", "reprojection_px": 0.3,
                              "spread_mm": 0.4, "spread_deg": 0.05, "views": 8}}}

``T_world_cam`` maps OpenCV camera axes (x right, y down, z forward) to the world frame; ``T_base_cam`` is the
same pose in the base frame of ``arm``, the arm whose TCP poses the calibration used.
"""

from __future__ import annotations

import datetime as dt
import json
import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from buds.errors import ConfigError


@dataclass(frozen=True)
class CameraCalibration:
    """One camera's extrinsics and how they were found (see the module docstring)."""

    T_world_cam: np.ndarray
    T_base_cam: np.ndarray
    arm: str
    method: str
    calibrated_at: str
    reprojection_px: float = float("nan")
    spread_mm: float = float("nan")
    spread_deg: float = float("nan")
    views: int = 0

    def age_days(self, now: dt.datetime | None = None) -> float:
        now = now or dt.datetime.now(dt.timezone.utc)
        return (now - dt.datetime.fromisoformat(self.calibrated_at)).total_seconds() / 86400.0

    def to_dict(self) -> dict:
        d = asdict(self)
        d["T_world_cam"], d["T_base_cam"] = self.T_world_cam.tolist(), self.T_base_cam.tolist()
        return d


def now_iso() -> str:
    return dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds")


def read_calibration(path: str | os.PathLike) -> dict[str, CameraCalibration]:
    """All cameras of a calibration file.

    Raises:
        ConfigError: missing or malformed file (with the command that makes one).
    """
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"{p}: no calibration file; run `buds calibrate --config CONFIG --camera NAME` first")
    try:
        raw = json.loads(p.read_text())["cameras"]
        out = {}
        for name, c in raw.items():
            c = dict(c)
            c["T_world_cam"], c["T_base_cam"] = np.asarray(c["T_world_cam"], float), np.asarray(c["T_base_cam"], float)
            if c["T_world_cam"].shape != (4, 4) or not np.all(np.isfinite(c["T_world_cam"])):
                raise ValueError(f"camera {name!r}: T_world_cam is not a finite 4x4 matrix")
            dt.datetime.fromisoformat(c["calibrated_at"])
            out[name] = CameraCalibration(**c)
    except (KeyError, TypeError, ValueError, json.JSONDecodeError) as exc:
        raise ConfigError(f"{p}: not a buds calibration file ({exc}); rerun `buds calibrate`") from exc
    return out


def write_calibration(path: str | os.PathLike, name: str, calibration: CameraCalibration) -> Path:
    """Add or replace camera ``name`` in the calibration file (write-then-rename; other cameras are kept)."""
    p = Path(path)
    cameras = {n: c.to_dict() for n, c in read_calibration(p).items()} if p.is_file() else {}
    cameras[name] = calibration.to_dict()
    tmp = p.with_name(p.name + f".tmp{os.getpid()}")
    tmp.write_text(json.dumps({"cameras": cameras}, indent=1))
    os.replace(tmp, p)
    return p
