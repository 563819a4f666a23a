"""``buds calibrate --config FILE --camera NAME --arm ARM``: a camera's pose from a ChArUco board on an arm."""

from __future__ import annotations

import argparse
from pathlib import Path

from buds.errors import ConfigError

NAME = "calibrate"
HELP = "camera pose in the robot base frame from a ChArUco board on the TCP; writes the calibration file"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", type=Path, required=True, help="the cell's config file (buds run-real --print-config)")
    p.add_argument("--camera", required=True, help="camera to calibrate")
    p.add_argument("--arm", default="left", help="arm carrying the board: left | right")
    p.add_argument("--views-dir", type=Path, default=Path("runs/calibration"), help="where views are saved")
    p.add_argument("--from", dest="from_views", action="store_true", help="solve from --views-dir, capture nothing")
    p.add_argument("--views", type=int, default=12, help="views to capture (12+ with varied tilts)")
    p.add_argument("--method", default="hand_eye", help="hand_eye | known_tcp")
    p.add_argument("--tcp-board", default=None, help="known_tcp: the board's pose on the TCP, 'x y z rx ry rz'")
    p.add_argument("--board", default="5x7:0.04:0.03:DICT_4X4_50", help="COLSxROWS:SQUARE_M:MARKER_M:DICTIONARY")


def parse_board(text: str):
    from buds.real.calibration import BoardSpec

    try:
        squares, square, marker, dictionary = text.split(":")
        cols, rows = (int(v) for v in squares.lower().split("x"))
        return BoardSpec((cols, rows), float(square), float(marker), dictionary)
    except ValueError as exc:
        raise ConfigError(
            f"--board {text!r}: expected COLSxROWS:SQUARE_M:MARKER_M:DICTIONARY, e.g. 5x7:0.04:0.03:DICT_4X4_50"
        ) from exc


def main(args: argparse.Namespace) -> int:
    from buds.real.calibrate_run import CalibrateConfig, run

    tcp_board = None
    if args.tcp_board is not None:
        try:
            tcp_board = tuple(float(v) for v in args.tcp_board.split())
        except ValueError as exc:
            raise ConfigError(f"--tcp-board {args.tcp_board!r}: six numbers, 'x y z rx ry rz'") from exc
    config = CalibrateConfig(
        args.config,
        args.camera,
        args.arm,
        args.views_dir,
        args.from_views,
        args.views,
        args.method,
        tcp_board,
        parse_board(args.board),
    )
    c = run(config)
    print(
        f"camera {args.camera!r}: {c.views} views, reprojection {c.reprojection_px:.2f} px, views agree within "
        f"{c.spread_mm:.1f} mm / {c.spread_deg:.2f} deg; T_world_cam written"
    )
    return 0
