"""Cameras: projection round trips with rendered depth, MuJoCo ray casts, and two cameras agreeing."""

import mujoco
import numpy as np
import pytest

from buds.errors import UnknownNameError
from buds.geometry.camera import DeprojectionError
from buds.sim.env import BudsEnv


@pytest.fixture(scope="module")
def env():
    env = BudsEnv("test_box", cameras=("overhead", "side", "wrist"), width=320, height=240)
    env.reset(seed=3)
    yield env
    env.close()


def _bilinear(img: np.ndarray, uv: np.ndarray) -> np.ndarray:
    x, y = uv[:, 0] - 0.5, uv[:, 1] - 0.5  # pixel centres at +0.5
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = x - x0, y - y0
    h, w = img.shape
    x0, y0 = np.clip(x0, 0, w - 2), np.clip(y0, 0, h - 2)
    a, b = img[y0, x0], img[y0, x0 + 1]
    c, d = img[y0 + 1, x0], img[y0 + 1, x0 + 1]
    return (a * (1 - fx) + b * fx) * (1 - fy) + (c * (1 - fx) + d * fx) * fy


def test_intrinsics_and_extrinsics_shapes(env):
    cam = env.camera("overhead")
    assert cam.K.shape == (3, 3) and cam.T_world_cam.shape == (4, 4)
    assert (cam.width, cam.height) == (320, 240)
    np.testing.assert_allclose(cam.T_world_cam[:3, :3] @ cam.T_world_cam[:3, :3].T, np.eye(3), atol=1e-9)
    # Overhead looks straight down (OpenCV z forward = world -z).
    np.testing.assert_allclose(cam.T_world_cam[:3, 2], [0, 0, -1], atol=1e-9)


def test_world_pixel_world_round_trip_with_rendered_depth(env):
    rng = np.random.default_rng(0)
    for name in ("overhead", "side"):
        cam = env.camera(name)
        _, depth = env.render_camera(name)
        # Points on the table top (z = 0) in front of the arms.
        pts = np.stack([rng.uniform(-0.3, 0.3, 200), rng.uniform(0.55, 0.9, 200), np.zeros(200)], axis=1)
        uv, z = cam.project(pts)
        inside = (uv[:, 0] > 1) & (uv[:, 0] < cam.width - 1) & (uv[:, 1] > 1) & (uv[:, 1] < cam.height - 1)
        d = _bilinear(depth, uv[inside])
        visible = np.abs(d - z[inside]) < 0.01  # not occluded by an arm
        assert visible.sum() > 100, name
        back = cam.deproject(uv[inside][visible], d[visible])
        err = np.linalg.norm(back - pts[inside][visible], axis=1)
        assert np.median(err) < 0.001 and np.percentile(err, 95) < 0.002, (name, np.percentile(err, [50, 95]))


def test_deprojected_pixel_matches_mujoco_ray_cast(env):
    rng = np.random.default_rng(1)
    for name in ("overhead", "side", "wrist"):
        cam = env.camera(name)
        _, depth = env.render_camera(name)
        checked = 0
        for _ in range(200):
            u, v = rng.integers(0, cam.width), rng.integers(0, cam.height)
            uv = (u + 0.5, v + 0.5)  # pixel centre: where the renderer samples depth
            patch = depth[max(v - 1, 0) : v + 2, max(u - 1, 0) : u + 2]
            if depth[v, u] <= 0 or np.ptp(patch) > 0.01:  # surfaces only, not silhouette edges
                continue
            point = cam.deproject_pixel(uv, depth)
            origin, direction = cam.ray(uv)
            geomid = np.zeros(1, dtype=np.int32)
            dist = mujoco.mj_ray(env.model, env.data, origin, direction, None, 1, -1, geomid)
            if dist < 0:
                continue
            np.testing.assert_allclose(point, origin + dist * direction, atol=0.002)
            checked += 1
        assert checked > 30, name


def test_overhead_and_side_depth_agree(env):
    over, side = env.camera("overhead"), env.camera("side")
    _, d_over = env.render_camera("overhead")
    _, d_side = env.render_camera("side")
    vs, us = np.mgrid[0 : over.height : 2, 0 : over.width : 2]
    uv = np.stack([us.ravel() + 0.5, vs.ravel() + 0.5], axis=1)
    z = d_over[vs.ravel(), us.ravel()]
    ok = z > 0
    pts = over.deproject(uv[ok], z[ok])
    uv_s, z_s = side.project(pts)
    inside = (uv_s[:, 0] > 1) & (uv_s[:, 0] < side.width - 1) & (uv_s[:, 1] > 1) & (uv_s[:, 1] < side.height - 1)
    measured = _bilinear(d_side, uv_s[inside])
    expected = z_s[inside]
    seen_by_both = measured > expected - 0.01  # nearer surface in the side view = occluded there
    assert seen_by_both.sum() > 2000
    err = np.abs(measured[seen_by_both] - expected[seen_by_both])
    assert np.median(err) < 0.002 and np.mean(err < 0.005) > 0.95, np.percentile(err, [50, 95, 99])


def test_deprojection_refuses_invalid_pixels(env):
    cam = env.camera("overhead")
    depth = np.zeros((cam.height, cam.width), np.float32)
    with pytest.raises(DeprojectionError, match="no valid depth"):
        cam.deproject_pixel((10.0, 10.0), depth)
    with pytest.raises(DeprojectionError, match="outside"):
        cam.deproject_pixel((-1.0, 10.0), depth)


def test_unknown_camera_lists_valid_names(env):
    with pytest.raises(UnknownNameError, match="overhead, side, wrist"):
        env.camera("ceiling")


def test_any_requested_size_including_the_papers():
    env = BudsEnv("workcell", cameras=("overhead",), width=640, height=480)
    obs, _ = env.reset(seed=0)
    assert obs["overhead_rgb"].shape == (480, 640, 3) and obs["overhead_depth"].dtype == np.float32
    assert env.camera("overhead").K[0, 2] == 320
    env.close()


def test_the_keypoint_camera_renders_at_the_tasks_minimum_width_and_its_calibration_follows():
    """Marker Cap's keypoint camera is at least 640 px wide (the paper's): at a 160×120 policy size it renders at 4×,
    every other camera at 1×, and a world point projects to four times the pixel coordinates of the 1× calibration."""
    from buds.sim.tasks.marker_cap import MarkerCap

    assert MarkerCap.keypoint_image_scale(160) == 4 and MarkerCap.keypoint_image_scale(320) == 2
    assert MarkerCap.keypoint_image_scale(640) == 1
    env = BudsEnv("marker_cap", width=160, height=120)
    try:
        obs, _ = env.reset(seed=0)
        cam = env.task.keypoint_camera
        assert obs[f"{cam}_rgb"].shape == (480, 640, 3) and obs[f"{cam}_depth"].shape == (480, 640)
        assert env.observation_space[f"{cam}_rgb"].shape == (480, 640, 3)
        assert obs["wrist_rgb"].shape == (120, 160, 3)
        info = env.camera(cam)
        assert (info.width, info.height) == (640, 480)
        point = np.array([[0.05, 0.55, 0.01]])
        uv4 = info.project(point)[0][0]
        uv1 = env.renderer.info(env.data, cam).project(point)[0][0]
        assert np.allclose(uv4, 4 * uv1, atol=1e-6)
        # The same scene at both sizes: the 4x depth image averaged over 4x4 blocks is the 1x one (table, objects).
        _, depth1 = env.renderer.render(env.data, cam)
        depth4 = obs[f"{cam}_depth"].reshape(120, 4, 160, 4).mean(axis=(1, 3))
        assert np.median(np.abs(depth4 - depth1)) < 1e-3
    finally:
        env.close()


def test_a_task_can_aim_the_side_camera_and_a_bad_distance_is_refused():
    """``TaskXml.side_view`` moves the side camera along its viewing direction to look at a point from a distance."""
    from buds.errors import ConfigError
    from buds.sim.workcell import SIDE_POS, SIDE_TARGET, TaskXml, _cameras_xml

    forward = (SIDE_TARGET - SIDE_POS) / np.linalg.norm(SIDE_TARGET - SIDE_POS)
    xml = _cameras_xml(((0.0, 0.5, 0.0), 0.4))
    side = xml[xml.index('name="side"') :]
    pos = np.array([float(v) for v in side.split('pos="')[1].split('"')[0].split()])
    np.testing.assert_allclose(pos, np.array([0.0, 0.5, 0.0]) - 0.4 * forward, atol=1e-5)
    with pytest.raises(ConfigError, match="side_view"):
        TaskXml(side_view=((0.0, 0.5, 0.0), 0.01))
