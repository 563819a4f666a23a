"""Camera-to-robot calibration from a ChArUco board (OpenCV's ``aruco``; ``pip install 'buds[real]'``).

Each *view* pairs an image of the board with the TCP pose of the arm that holds it (``T_base_tcp``, from RTDE).
The board's pose in the camera (``T_cam_board``) comes from its detected corners (``solvePnP``). Two methods:

- ``known_tcp``: the board sits at a known pose on the TCP (``T_tcp_board``, e.g. a printed mount); every view
  gives ``T_base_cam = T_base_tcp @ T_tcp_board @ inv(T_cam_board)``, and the views are averaged.
- ``hand_eye``: the mount is unknown; OpenCV's ``calibrateHandEye`` solves it. For a camera fixed in the cell
  (eye-to-hand) it is fed the inverted robot poses (``T_tcp_base``), and then returns ``T_base_cam``.

The board frame is OpenCV's: origin at the board image's top-left corner, x along its columns, y along its
rows, z into the board.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from buds.errors import BudsError, ConfigError
from buds.real.pose import invert, matrix_to_rotvec, rotation_angle, rotvec_to_matrix

METHODS = ("known_tcp", "hand_eye")
MIN_CORNERS = 8


class CalibrationError(BudsError):
    """The board was not found, too few views, or the views disagree."""


def _cv2():
    try:
        import cv2
    except ImportError as exc:
        raise BudsError("OpenCV is needed for calibration: pip install 'buds[real]'") from exc
    return cv2


@dataclass(frozen=True)
class BoardSpec:
    """A ChArUco board: ``squares`` (columns, rows), square and marker side (m), the ArUco dictionary."""

    squares: tuple[int, int] = (5, 7)
    square_m: float = 0.04
    marker_m: float = 0.03
    dictionary: str = "DICT_4X4_50"

    def __post_init__(self) -> None:
        if not (0 < self.marker_m < self.square_m <= 0.5) or min(self.squares) < 3:
            raise ConfigError(f"board {self}: need 3+ squares each way and 0 < marker_m < square_m <= 0.5")

    @property
    def size_m(self) -> tuple[float, float]:
        """(width, height) of the board (m)."""
        return self.squares[0] * self.square_m, self.squares[1] * self.square_m

    def board(self):
        cv2 = _cv2()
        if not hasattr(cv2.aruco, self.dictionary):
            names = sorted(n for n in dir(cv2.aruco) if n.startswith("DICT_"))
            raise ConfigError(f"unknown ArUco dictionary {self.dictionary!r}; valid: {', '.join(names)}")
        d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        return cv2.aruco.CharucoBoard(self.squares, self.square_m, self.marker_m, d)

    def image(self, px_per_square: int = 100) -> np.ndarray:
        """The board as a grey ``uint8`` image (rows, cols), to print or to texture a simulated board."""
        w, h = self.squares[0] * px_per_square, self.squares[1] * px_per_square
        return self.board().generateImage((w, h), marginSize=0)


@dataclass(frozen=True)
class BoardPose:
    """``T_cam_board`` (4, 4) of one image, with the corners used and the RMS reprojection error (px)."""

    T_cam_board: np.ndarray
    corners: int
    reprojection_px: float


def detect_board(image: np.ndarray, K: np.ndarray, spec: BoardSpec, dist: np.ndarray | None = None) -> BoardPose:
    """The board's pose in the camera from an RGB or grey image and intrinsics ``K`` (this project's pixel
    convention: origin at the top-left pixel's corner; OpenCV's is at its centre, hence the half-pixel shift).

    Raises:
        CalibrationError: fewer than ``MIN_CORNERS`` ChArUco corners found.
    """
    cv2 = _cv2()
    grey = image if image.ndim == 2 else cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2GRAY)
    board = spec.board()
    corners, ids, _, _ = cv2.aruco.CharucoDetector(board).detectBoard(grey)
    n = 0 if ids is None else len(ids)
    if n < MIN_CORNERS:
        raise CalibrationError(f"found {n} ChArUco corners, need {MIN_CORNERS}: is the whole board in view and lit?")
    obj, img = board.matchImagePoints(corners, ids)
    K_cv = np.asarray(K, float).copy()
    K_cv[0, 2] -= 0.5
    K_cv[1, 2] -= 0.5
    dist = np.zeros(5) if dist is None else np.asarray(dist, float)
    ok, rvec, tvec = cv2.solvePnP(obj, img, K_cv, dist, flags=cv2.SOLVEPNP_ITERATIVE)
    if not ok:
        raise CalibrationError("solvePnP failed on the detected corners")
    rvec, tvec = cv2.solvePnPRefineLM(obj, img, K_cv, dist, rvec, tvec)
    proj, _ = cv2.projectPoints(obj, rvec, tvec, K_cv, dist)
    err = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - img.reshape(-1, 2)) ** 2, axis=1))))
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = rotvec_to_matrix(rvec.reshape(3)), tvec.reshape(3)
    return BoardPose(T, n, err)


def mean_pose(poses: list[np.ndarray]) -> np.ndarray:
    """Average of rigid transforms: mean translation, rotation = the orthogonal projection of the mean matrix."""
    R = np.mean([p[:3, :3] for p in poses], axis=0)
    u, _, vt = np.linalg.svd(R)
    R = u @ np.diag([1.0, 1.0, np.linalg.det(u @ vt)]) @ vt
    out = np.eye(4)
    out[:3, :3], out[:3, 3] = R, np.mean([p[:3, 3] for p in poses], axis=0)
    return out


@dataclass(frozen=True)
class CalibrationResult:
    """``T_base_cam`` and how well the views agree (largest deviation of a view's estimate from it)."""

    T_base_cam: np.ndarray
    spread_mm: float
    spread_deg: float
    reprojection_px: float
    views: int


def calibrate(
    T_base_tcp: list[np.ndarray],
    board_poses: list[BoardPose],
    method: str = "hand_eye",
    T_tcp_board: np.ndarray | None = None,
) -> CalibrationResult:
    """``T_base_cam`` of a fixed camera from views of a board carried by the arm.

    Args:
        T_base_tcp: the TCP pose of each view (4, 4).
        board_poses: the board detected in each view's image.
        method: ``known_tcp`` (needs ``T_tcp_board``) or ``hand_eye``.

    Raises:
        CalibrationError: too few views (known_tcp: 1, hand_eye: 3 with rotations about different axes).
        ConfigError: unknown method, or known_tcp without ``T_tcp_board``.
    """
    if method not in METHODS:
        raise ConfigError(f"calibration method {method!r}; valid: {list(METHODS)}")
    if len(T_base_tcp) != len(board_poses):
        raise CalibrationError(f"{len(T_base_tcp)} robot poses but {len(board_poses)} board images")
    cams = [bp.T_cam_board for bp in board_poses]
    if method == "known_tcp":
        if T_tcp_board is None:
            raise ConfigError("method 'known_tcp' needs T_tcp_board (the board's pose on the TCP)")
        if not cams:
            raise CalibrationError("no views")
        estimates = [T @ T_tcp_board @ invert(C) for T, C in zip(T_base_tcp, cams, strict=True)]
        T_base_cam = mean_pose(estimates)
    else:
        if len(cams) < 3:
            raise CalibrationError(f"hand_eye needs at least 3 views (5+ recommended), got {len(cams)}")
        cv2 = _cv2()
        T_tcp_base = [invert(T) for T in T_base_tcp]
        R, t = cv2.calibrateHandEye(
            [T[:3, :3] for T in T_tcp_base],
            [T[:3, 3] for T in T_tcp_base],
            [C[:3, :3] for C in cams],
            [C[:3, 3] for C in cams],
            method=cv2.CALIB_HAND_EYE_PARK,
        )
        T_base_cam = np.eye(4)
        T_base_cam[:3, :3], T_base_cam[:3, 3] = R, t.reshape(3)
        # the board's (unknown) mount implied by each view; their spread says how well the views agree
        mounts = [Tb @ T_base_cam @ C for Tb, C in zip(T_tcp_base, cams, strict=True)]
        T_tcp_board = mean_pose(mounts)
        estimates = [T @ T_tcp_board @ invert(C) for T, C in zip(T_base_tcp, cams, strict=True)]
    spread_mm = max(float(np.linalg.norm(e[:3, 3] - T_base_cam[:3, 3])) for e in estimates) * 1e3
    spread_deg = max(np.degrees(rotation_angle(e[:3, :3], T_base_cam[:3, :3])) for e in estimates)
    rms = float(np.sqrt(np.mean([bp.reprojection_px**2 for bp in board_poses])))
    return CalibrationResult(T_base_cam, spread_mm, float(spread_deg), rms, len(cams))


def pose_error(T_a: np.ndarray, T_b: np.ndarray) -> tuple[float, float]:
    """(translation mm, rotation deg) between two poses."""
    return float(np.linalg.norm(T_a[:3, 3] - T_b[:3, 3]) * 1e3), float(
        np.degrees(np.linalg.norm(matrix_to_rotvec(T_a[:3, :3].T @ T_b[:3, :3])))
    )
