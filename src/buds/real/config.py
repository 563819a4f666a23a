"""The real-robot config file (JSON): arms, cameras, calibration, models and the safety limits, in one place.

``buds run-real --print-config`` writes the defaults; edit the copy for your cell. Unknown keys are errors
(a typo must not silently fall back to a default). Layout::

    {"arms": {"left": {ip, T_world_base, home_q, tcp_offset, gripper_port}, "right": {...}},
     "stabilizer_arm": "left", "cameras": {"overhead": {serial, width, height, fps}}, "keypoint_camera": ...,
     "calibration": "calibration.json", "models": "models/marker_cap", "action_space": "xyz",
     "grasp_rotvec_world": [3.1416, 0, 0], "budget_steps": 600, "actor_holds_tool": false, "actor_aside": [],
     "recorded_frames": "frames/", "limits": {... SafetyLimits fields ...}}
"""

from __future__ import annotations

import dataclasses
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from buds.errors import ConfigError
from buds.real.limits import ARMS, SafetyLimits

ACTION_SPACES = ("xyz", "rpy")
# A cell like the simulated one: bases 0.7 m apart facing +y, home TCPs 0.3 m apart pointing down.
_BASES = {"left": [-0.35, 0.2, 0.0, 0.0, 0.0, -1.5708], "right": [0.35, 0.2, 0.0, 0.0, 0.0, -1.5708]}
_HOMES = {
    "left": [-1.0921, -1.9116, 2.0651, -1.7243, -1.5708, -1.0921],
    "right": [-2.0495, -1.23, -2.0651, -1.4173, 1.5708, 1.0921],
}
_IPS = {"left": "192.168.1.101", "right": "192.168.1.102"}


@dataclass(frozen=True)
class ArmConfig:
    """One UR arm.

    Attributes:
        ip: controller address.
        T_world_base: base pose in the world frame, UR pose ``[x, y, z, rx, ry, rz]`` (m, rad).
        home_q: joint angles (rad) of the home pose (also where ``clear_view`` parks the arm).
        tcp_offset: flange-to-TCP pose (as set on the pendant; a Robotiq 2F-85 on its coupling ≈ 0.16 m).
        gripper_port: the Robotiq URCap's socket port.
    """

    ip: str
    T_world_base: tuple[float, ...]
    home_q: tuple[float, ...]
    tcp_offset: tuple[float, ...] = (0.0, 0.0, 0.16, 0.0, 0.0, 0.0)
    gripper_port: int = 63352

    def __post_init__(self) -> None:
        for name, n in (("T_world_base", 6), ("home_q", 6), ("tcp_offset", 6)):
            value = np.asarray(getattr(self, name), float)
            if value.shape != (n,) or not np.all(np.isfinite(value)):
                raise ConfigError(f"arms.*.{name}={getattr(self, name)!r}; need {n} finite numbers")
            object.__setattr__(self, name, tuple(float(v) for v in value))


@dataclass(frozen=True)
class CameraConfig:
    """One RealSense camera: ``serial`` selects the device (empty: the only one connected)."""

    serial: str = ""
    width: int = 640
    height: int = 480
    fps: int = 30

    def __post_init__(self) -> None:
        if not (16 <= self.width <= 1920 and 16 <= self.height <= 1080 and 1 <= self.fps <= 90):
            raise ConfigError(f"cameras.*: {self.width}x{self.height}@{self.fps} outside 16x16..1920x1080, 1..90 fps")


@dataclass(frozen=True)
class RealConfig:
    """Everything ``buds run-real`` needs (see the module docstring for the file layout).

    Attributes:
        arms: ``"left"`` and ``"right"`` arm configs.
        stabilizer_arm: which physical arm stabilizes; the other acts.
        cameras: camera name -> config; the names are the observation keys' prefixes (``overhead_rgb``).
        keypoint_camera: the camera f^k and f^g look through.
        calibration: calibration file written by ``buds calibrate`` (relative paths: to the config file).
        models: a folder with ``keypoint``, ``restab``, ``acting`` (and optionally ``grasp``) run folders.
        action_space: the acting policy's 3-D action: Δ TCP position (``xyz``, m) or Δ rotation (``rpy``, rad).
        grasp_rotvec_world: fixed grasp orientation of both TCPs (axis-angle, world); default: pointing down.
        budget_steps: control steps per episode.
        actor_holds_tool: the actor starts holding its tool (pre-grasped, as in Cut Vegetable).
        actor_aside: world TCP position ``[x, y, z]`` (m) where the actor waits, orientation kept, while the
            stabilizer restabilizes, out of the keypoint camera's view of the object (Cut Vegetable's knife); empty
            (default): the actor stays where it is.
        recorded_frames: frames folder ``--dry-run`` replays (``buds.real.recorded``).
        limits: the safety limits.
    """

    arms: dict = field(
        default_factory=lambda: {a: ArmConfig(_IPS[a], tuple(_BASES[a]), tuple(_HOMES[a])) for a in ARMS}
    )
    stabilizer_arm: str = "left"
    cameras: dict = field(default_factory=lambda: {"overhead": CameraConfig()})
    keypoint_camera: str = "overhead"
    calibration: str = "calibration.json"
    models: str = ""
    action_space: str = "xyz"
    grasp_rotvec_world: tuple[float, ...] = (np.pi, 0.0, 0.0)
    budget_steps: int = 600
    actor_holds_tool: bool = False
    actor_aside: tuple[float, ...] = ()
    recorded_frames: str = ""
    limits: SafetyLimits = field(default_factory=SafetyLimits)

    def __post_init__(self) -> None:
        if sorted(self.arms) != sorted(ARMS):
            raise ConfigError(f"arms has {sorted(self.arms)}; it needs exactly {list(ARMS)}")
        if self.stabilizer_arm not in ARMS:
            raise ConfigError(f"stabilizer_arm={self.stabilizer_arm!r}; valid arms: {list(ARMS)}")
        if self.keypoint_camera not in self.cameras:
            raise ConfigError(f"keypoint_camera={self.keypoint_camera!r}; valid cameras: {sorted(self.cameras)}")
        if self.action_space not in ACTION_SPACES:
            raise ConfigError(f"action_space={self.action_space!r}; valid: {list(ACTION_SPACES)}")
        aside = np.asarray(self.actor_aside, float)
        if aside.size and (aside.shape != (3,) or not np.all(np.isfinite(aside))):
            raise ConfigError(f"actor_aside={list(self.actor_aside)!r}; need [x, y, z] in m (world), or [] for none")
        object.__setattr__(self, "actor_aside", tuple(float(v) for v in aside))
        if not 1 <= self.budget_steps <= 100_000:
            raise ConfigError(f"budget_steps={self.budget_steps}; allowed: 1 .. 100000")

    @property
    def actor_arm(self) -> str:
        return next(a for a in ARMS if a != self.stabilizer_arm)

    def to_dict(self) -> dict:
        """JSON-ready dict, the format :func:`load_config` reads."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        out["arms"] = {a: dataclasses.asdict(c) for a, c in self.arms.items()}
        out["cameras"] = {n: dataclasses.asdict(c) for n, c in self.cameras.items()}
        out["grasp_rotvec_world"] = list(self.grasp_rotvec_world)
        out["actor_aside"] = list(self.actor_aside)
        out["limits"] = self.limits.to_dict()
        return out


def _build(cls, raw: dict, where: str):
    if not isinstance(raw, dict):
        raise ConfigError(f"{where} must be a JSON object, got {type(raw).__name__}")
    names = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(raw) - set(names))
    if unknown:
        raise ConfigError(f"{where}: unknown keys {unknown}; valid keys: {names}")
    try:
        return cls(**{k: tuple(v) if isinstance(v, list) and k != "workspace_m" else v for k, v in raw.items()})
    except TypeError as exc:
        raise ConfigError(f"{where}: {exc}") from exc


def config_from_dict(raw: dict, base_dir: str | os.PathLike = ".") -> RealConfig:
    """A :class:`RealConfig` from a parsed config file; relative paths are resolved against ``base_dir``."""
    raw = dict(raw)
    if "arms" in raw:
        raw["arms"] = {a: _build(ArmConfig, c, f"arms.{a}") for a, c in raw["arms"].items()}
    if "cameras" in raw:
        raw["cameras"] = {n: _build(CameraConfig, c, f"cameras.{n}") for n, c in raw["cameras"].items()}
    if "limits" in raw:
        raw["limits"] = _build(SafetyLimits, raw["limits"], "limits")
    config = _build(RealConfig, raw, "config")
    paths = {}
    for name in ("calibration", "models", "recorded_frames"):
        value = getattr(config, name)
        if value and not os.path.isabs(value):
            paths[name] = str(Path(base_dir) / value)
    return dataclasses.replace(config, **paths)


def load_config(path: str | os.PathLike) -> RealConfig:
    """Read a config file.

    Raises:
        ConfigError: missing file, not JSON, unknown keys, or values out of range.
    """
    try:
        raw = json.loads(Path(path).read_text())
    except FileNotFoundError as exc:
        raise ConfigError(f"{path}: no such config file; `buds run-real --print-config > {path}` writes one") from exc
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{path}: not valid JSON ({exc})") from exc
    return config_from_dict(raw, Path(path).parent)
