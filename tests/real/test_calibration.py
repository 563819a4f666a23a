"""Camera calibration in simulation: a ChArUco board carried on a (mocap) TCP in the MuJoCo workcell, seen by
the overhead camera; ``buds calibrate --from`` recovers T_world_cam within 2 mm and 0.5 degrees."""

from __future__ import annotations

import json

import imageio.v3 as iio
import numpy as np
import pytest

from buds.cli.main import main
from buds.real.calibrate_run import save_views
from buds.real.calibration import BoardSpec, CalibrationError, calibrate, detect_board, pose_error
from buds.real.calibration_file import read_calibration
from buds.real.config import RealConfig
from buds.real.pose import invert, matrix_to_pose, rotvec_to_matrix

SPEC = BoardSpec(squares=(6, 8), square_m=0.035, marker_m=0.026)
MOUNT = np.eye(4)  # the board on the TCP: unknown to hand_eye, given to known_tcp
MOUNT[:3, :3], MOUNT[:3, 3] = rotvec_to_matrix([0.0, 0.0, 0.3]), [-0.1, -0.14, 0.02]


@pytest.fixture(scope="module")
def sim_views(tmp_path_factory):
    """14 views of the board at random tilts (±0.55 rad) over the table, rendered at 960x720."""
    from buds.sim.board import BoardScene

    png = iio.imwrite("<bytes>", np.stack([SPEC.image(100)] * 3, -1), extension=".png")
    scene = BoardScene(png, *SPEC.size_m, width=960, height=720)
    try:
        cam, base = scene.camera("overhead"), scene.T_world_body("left/base")
        rng = np.random.default_rng(0)
        images, tcps = [], []
        for _ in range(14):
            T_world_tcp = np.eye(4)
            T_world_tcp[:3, :3] = rotvec_to_matrix(rng.uniform(-0.55, 0.55, 3)) @ rotvec_to_matrix([np.pi, 0, 0])
            T_world_tcp[:3, 3] = [rng.uniform(-0.08, 0.08), 0.5 + rng.uniform(-0.06, 0.06), rng.uniform(0.2, 0.35)]
            scene.set_board(T_world_tcp @ MOUNT)
            images.append(scene.render("overhead"))
            tcps.append(invert(base) @ T_world_tcp)
    finally:
        scene.close()
    folder = tmp_path_factory.mktemp("views")
    save_views(folder, "overhead", "left", cam.K, images, tcps)
    return folder, cam, base, images, tcps


def _config(tmp_path, base):
    raw = RealConfig().to_dict()
    raw["arms"]["left"]["T_world_base"] = matrix_to_pose(base).tolist()
    path = tmp_path / "real.json"
    path.write_text(json.dumps(raw))
    return path


@pytest.mark.parametrize("method", ["hand_eye", "known_tcp"])
def test_calibrate_recovers_the_overhead_camera(sim_views, tmp_path, method, capsys):
    folder, cam, base, _, _ = sim_views
    config = _config(tmp_path, base)
    argv = ["calibrate", "--config", str(config), "--camera", "overhead", "--arm", "left", "--views-dir", str(folder)]
    argv += ["--from", "--method", method, "--board", "6x8:0.035:0.026:DICT_4X4_50"]
    if method == "known_tcp":
        argv += ["--tcp-board", " ".join(f"{v:.12g}" for v in matrix_to_pose(MOUNT))]
    assert main(argv) == 0, capsys.readouterr().err
    c = read_calibration(tmp_path / "calibration.json")["overhead"]
    mm, deg = pose_error(c.T_world_cam, cam.T_world_cam)
    assert mm < 2.0 and deg < 0.5, (mm, deg)
    assert c.method == method and c.views == 14 and c.age_days() < 0.01


def test_one_view_is_accurate_too_and_the_board_frame_is_opencvs(sim_views):
    _, cam, base, images, tcps = sim_views
    bp = detect_board(images[0], cam.K, SPEC)
    assert bp.corners == 35 and bp.reprojection_px < 0.5
    mm, deg = pose_error(cam.T_world_cam @ bp.T_cam_board, base @ tcps[0] @ MOUNT)
    assert mm < 3.0 and deg < 0.5


def test_a_view_without_the_board_and_too_few_views_are_refused(sim_views):
    _, cam, _, images, tcps = sim_views
    with pytest.raises(CalibrationError, match="ChArUco corners"):
        detect_board(np.zeros_like(images[0]), cam.K, SPEC)
    poses = [detect_board(im, cam.K, SPEC) for im in images[:2]]
    with pytest.raises(CalibrationError, match="at least 3 views"):
        calibrate(tcps[:2], poses, "hand_eye")


def test_views_that_disagree_are_refused(sim_views, tmp_path, capsys):
    folder, cam, base, images, tcps = sim_views
    bad = [t.copy() for t in tcps]
    bad[3][:3, 3] += [0.03, 0.0, 0.0]  # a robot pose 3 cm off (the board slipped on the TCP)
    save_views(tmp_path / "views", "overhead", "left", cam.K, images, bad)
    argv = [
        "calibrate",
        "--config",
        str(_config(tmp_path, base)),
        "--camera",
        "overhead",
        "--views-dir",
        str(tmp_path / "views"),
    ]
    argv += ["--from", "--board", "6x8:0.035:0.026:DICT_4X4_50"]
    assert main(argv) == 2
    assert "views disagree" in capsys.readouterr().err
    assert not (tmp_path / "calibration.json").exists()
