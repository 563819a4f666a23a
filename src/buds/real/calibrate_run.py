"""``buds calibrate``: capture views of a ChArUco board carried by an arm, solve the camera's pose, write the
calibration file. Views are saved to a folder first, so ``--from DIR`` can solve again without hardware.

Views folder::

    DIR/views.json      {"camera": name, "arm": "left", "K": 3x3, "T_base_tcp": [4x4, ...]}
    DIR/view_000.png    the camera's RGB image of view 0, ...
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import imageio.v3 as iio
import numpy as np

from buds.errors import ConfigError
from buds.real.calibration import METHODS, BoardSpec, CalibrationError, calibrate, detect_board
from buds.real.calibration_file import CameraCalibration, now_iso, write_calibration
from buds.real.config import load_config
from buds.real.limits import ARMS
from buds.real.pose import pose_to_matrix


@dataclass(frozen=True)
class CalibrateConfig:
    """Arguments of :func:`run`.

    Attributes:
        config: the cell's config file (arms' base poses, cameras, the calibration file's path).
        camera: the camera to calibrate.
        arm: the arm carrying the board.
        views_dir: where views are saved (and, with ``from_views``, read from).
        from_views: solve from ``views_dir`` without capturing.
        views: views to capture.
        method: ``hand_eye`` or ``known_tcp``.
        T_tcp_board: the board's pose on the TCP (UR pose, for ``known_tcp``).
        board: the board.
    """

    config: Path
    camera: str
    arm: str
    views_dir: Path
    from_views: bool = False
    views: int = 12
    method: str = "hand_eye"
    T_tcp_board: tuple[float, ...] | None = None
    board: BoardSpec = BoardSpec()

    def __post_init__(self) -> None:
        if self.arm not in ARMS:
            raise ConfigError(f"--arm {self.arm!r}; valid arms: {list(ARMS)}")
        if self.method not in METHODS:
            raise ConfigError(f"--method {self.method!r}; valid: {list(METHODS)}")
        if self.method == "known_tcp" and (self.T_tcp_board is None or len(self.T_tcp_board) != 6):
            raise ConfigError("--method known_tcp needs --tcp-board 'x y z rx ry rz' (the board's pose on the TCP)")
        if not 3 <= self.views <= 100:
            raise ConfigError(f"--views {self.views}; allowed: 3 .. 100")


def save_views(
    folder: Path, camera: str, arm: str, K: np.ndarray, images: list[np.ndarray], T_base_tcp: list[np.ndarray]
) -> None:
    """Write a views folder (see the module docstring)."""
    folder.mkdir(parents=True, exist_ok=True)
    for i, image in enumerate(images):
        iio.imwrite(folder / f"view_{i:03d}.png", np.asarray(image, np.uint8))
    meta = {
        "camera": camera,
        "arm": arm,
        "K": np.asarray(K).tolist(),
        "T_base_tcp": [np.asarray(T).tolist() for T in T_base_tcp],
    }
    (folder / "views.json").write_text(json.dumps(meta))


def load_views(folder: Path) -> tuple[dict, list[np.ndarray]]:
    path = Path(folder) / "views.json"
    if not path.is_file():
        raise ConfigError(f"{path}: missing; capture views first (buds calibrate without --from)")
    meta = json.loads(path.read_text())
    images = [iio.imread(Path(folder) / f"view_{i:03d}.png")[..., :3] for i in range(len(meta["T_base_tcp"]))]
    return meta, images


def capture_views(args: CalibrateConfig, prompt: Callable[[str], str] = input) -> None:
    """Operator-guided capture on the real cell: the arm in freedrive, the board on its TCP, one view per Enter."""
    from buds.real.clock import SystemClock
    from buds.real.realsense import RealSenseCamera
    from buds.real.ur_arm import URRTDEFactory

    config = load_config(args.config)
    camera = RealSenseCamera(args.camera, config.cameras[args.camera], SystemClock())
    camera.start()
    receive = URRTDEFactory().receive(config.arms[args.arm].ip)
    images, poses = [], []
    try:
        for i in range(args.views):
            prompt(
                f"view {i + 1}/{args.views}: move the {args.arm} arm (freedrive) so the whole board is in view, "
                f"tilted differently from the last view, then press Enter"
            )
            frame = camera.latest()
            if frame is None:
                raise CalibrationError(f"camera {args.camera!r} delivered no frame")
            images.append(frame.rgb)
            poses.append(pose_to_matrix(receive.getActualTCPPose()))
        K, _, _ = camera.intrinsics()
    finally:
        camera.stop()
    save_views(args.views_dir, args.camera, args.arm, K, images, poses)


def run(args: CalibrateConfig, prompt: Callable[[str], str] = input) -> CameraCalibration:
    """Capture (unless ``from_views``), solve, and write the camera into the config's calibration file.

    Raises:
        CalibrationError: the board was not found in enough views, or the views disagree by > 5 mm / 1°.
    """
    config = load_config(args.config)
    if args.camera not in config.cameras:
        raise ConfigError(f"--camera {args.camera!r}; the config's cameras: {sorted(config.cameras)}")
    if not args.from_views:
        capture_views(args, prompt)
    meta, images = load_views(args.views_dir)
    K = np.asarray(meta["K"], float)
    tcps, boards = [], []
    for i, (image, T) in enumerate(zip(images, meta["T_base_tcp"], strict=True)):
        try:
            boards.append(detect_board(image, K, args.board))
            tcps.append(np.asarray(T, float))
        except CalibrationError as exc:
            print(f"view {i}: skipped ({exc})")
    T_tcp_board = None if args.T_tcp_board is None else pose_to_matrix(args.T_tcp_board)
    result = calibrate(tcps, boards, args.method, T_tcp_board)
    if result.spread_mm > 5.0 or result.spread_deg > 1.0:
        raise CalibrationError(
            f"the views disagree by up to {result.spread_mm:.1f} mm / {result.spread_deg:.2f} deg; check the board "
            f"is rigid on the TCP, flat, and that --board matches it, then capture again"
        )
    T_world_base = pose_to_matrix(config.arms[args.arm].T_world_base)
    calibration = CameraCalibration(
        T_world_cam=T_world_base @ result.T_base_cam,
        T_base_cam=result.T_base_cam,
        arm=args.arm,
        method=args.method,
        calibrated_at=now_iso(),
        reprojection_px=result.reprojection_px,
        spread_mm=result.spread_mm,
        spread_deg=result.spread_deg,
        views=result.views,
    )
    write_calibration(config.calibration, args.camera, calibration)
    return calibration
