"""f^k / f^g validation metrics where an arm covers the labelled point (Jacket Zip's mid-zip holds)."""

import numpy as np

from buds.data.keypoints import KeypointSet
from buds.geometry.camera import OCCLUDED_ABOVE_M, onto_surface
from buds.training.keypoint import keypoint_metrics, seen_surface_z

W, H, F = 40, 30, 30.0


def _two_samples() -> KeypointSet:
    """A camera 1 m above the table looking down; sample 0 sees its point on the table (z = 0), sample 1's point
    is covered by an arm 0.4 m above it (depth 0.6 there, no visible region)."""
    T = np.diag([1.0, -1.0, -1.0, 1.0])
    T[2, 3] = 1.0
    K = np.array([[F, 0, W / 2], [0, F, H / 2], [0, 0, 1]])
    uv = np.array([[20.5, 15.5], [10.5, 5.5]], np.float32)
    depth = np.ones((2, H, W), np.float32)
    depth[1, 3:8, 8:13] = 0.6
    region = np.zeros((2, H, W), bool)
    region[0, 14:17, 19:22] = True
    point_world = np.array([[(u - W / 2) / F, -(v - H / 2) / F, 0.0] for u, v in uv])
    return KeypointSet(
        images=np.zeros((2, H, W, 3), np.uint8),
        keypoints=uv,
        cameras=["overhead"] * 2,
        tasks=["jacket_zip"] * 2,
        episodes=np.array([0, 1]),
        seeds=np.array([0, 1]),
        depth=depth,
        region=region,
        point_world=point_world,
        K=np.stack([K, K]),
        T_world_cam=np.stack([T, T]),
    )


def test_a_covered_point_is_measured_on_the_surface_and_left_out_of_the_region_rate():
    ks = _two_samples()
    idx = np.arange(2)
    plain = keypoint_metrics(ks.keypoints, ks, idx)
    on_arm = np.linalg.norm(ks.point_world[1] * [0.6, 0.6, 0] + [0, 0, 0.4] - ks.point_world[1])
    assert np.isclose(plain["median_world_error_m"], on_arm / 2)  # 0, and the arm 0.4 m up the ray
    moved = keypoint_metrics(ks.keypoints, ks, idx, surface_z=0.0)
    assert moved["median_world_error_m"] < 1e-6 and moved["in_region_rate"] == 1.0  # sample 1 has no region to hit
    off = keypoint_metrics(ks.keypoints + [3.0, 0.0], ks, idx, surface_z=0.0)
    assert off["in_region_rate"] == 0.0 and np.isclose(off["median_world_error_m"], 3 / F, atol=1e-6)


def test_onto_surface_moves_only_points_far_above_it_along_the_camera_ray():
    origin = np.array([0.0, 0.0, 1.0])
    on_arm = np.array([0.2, 0.1, 0.4])  # seen on an arm: the ray through it meets z = 0 at 1 / 0.6 times as far
    near = np.array([0.1, 0.1, OCCLUDED_ABOVE_M / 2])
    out = onto_surface(np.stack([on_arm, near]), origin, 0.0)
    np.testing.assert_allclose(out[0], [0.2 / 0.6, 0.1 / 0.6, 0.0])
    np.testing.assert_array_equal(out[1], near)
    np.testing.assert_array_equal(onto_surface(on_arm, origin, None), on_arm)
    assert seen_surface_z(_two_samples(), "keypoint") == 0.006  # Jacket Zip's cloth top
