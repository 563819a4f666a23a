"""Windows cut around the stabilizer's TCP (PointCrop): where they land, what they refuse, f^r reading them."""

import numpy as np
import pytest
import torch

from buds.data.synthetic import synthetic_side_camera
from buds.errors import ConfigError
from buds.models.classifier import ClassifierConfig, RestabClassifier, input_views, stabilizer_pixels
from buds.models.image import check_point_crops, crop_around, to_tensor

SIZE = (64, 48)


def _marked(u: int, v: int) -> np.ndarray:
    image = np.zeros((SIZE[1], SIZE[0], 3), np.uint8)
    image[v, u] = 255
    return image


def test_crop_around_centres_the_point_and_stays_inside_the_image():
    images = np.stack([_marked(30, 20), _marked(2, 1), _marked(63, 47)])
    crops = crop_around(images, np.array([[30.5, 20.5], [2.5, 1.5], [63.5, 47.5]]), (0.25, 0.25))
    assert crops.shape == (3, 12, 16, 3)
    assert np.argwhere(crops[0, :, :, 0] == 255).tolist() == [[6, 8]]  # the point at the window's centre
    assert np.argwhere(crops[1, :, :, 0] == 255).tolist() == [[1, 2]]  # a window at the corner is moved inside
    assert np.argwhere(crops[2, :, :, 0] == 255).tolist() == [[11, 15]]


def test_crop_around_a_point_behind_the_camera_takes_the_image_centre():
    crop = crop_around(_marked(32, 24)[None], np.array([[np.nan, np.nan]]), (0.25, 0.25))
    assert np.argwhere(crop[0, :, :, 0] == 255).tolist() == [[6, 8]]


@pytest.mark.parametrize("bad", [[("side", 0.0, 0.3)], [("side", 0.3)], [("", 0.3, 0.3)], [("side", 0.3, 0.3)] * 2])
def test_point_crops_refuse_bad_entries(bad):
    with pytest.raises(ConfigError, match="point crop"):
        check_point_crops(bad, "test")


def _config(**kw) -> ClassifierConfig:
    calibration = (("side", synthetic_side_camera(SIZE)),)
    return ClassifierConfig(
        depth=18, cameras=("side",), image_size=SIZE, point_crops=(("side", 0.5, 0.5),), calibration=calibration, **kw
    )


def test_stabilizer_pixels_project_the_stabilizer_tcp_not_the_actors():
    pose = np.zeros((2, 14))
    pose[:, 2] = 1.0  # left TCP 1 m in front of the camera
    pose[1, 0] = 0.25  # and 0.25 m to the right: a quarter of the focal length (64 px) -> 16 px
    pose[:, 7:10] = [-0.4, 0.1, 1.0]  # the right arm somewhere else
    np.testing.assert_allclose(stabilizer_pixels(_config(), "side", pose), [[32, 24], [48, 24]])
    np.testing.assert_allclose(stabilizer_pixels(_config(stabilizer_arm="right"), "side", pose), [[6.4, 30.4]] * 2)


def test_a_point_crop_needs_its_cameras_calibration_and_the_pose():
    with pytest.raises(ConfigError, match="no calibration of \\['side'\\]"):
        ClassifierConfig(depth=18, cameras=("side",), image_size=SIZE, point_crops=(("side", 0.5, 0.5),))
    images = {"side": np.zeros((1, SIZE[1], SIZE[0], 3), np.uint8)}
    with pytest.raises(ConfigError, match="ee_pose"):
        input_views(_config(), images, None)
    with pytest.raises(ConfigError, match="calibration 64x48"):
        input_views(_config(), {"side": np.zeros((1, 24, 32, 3), np.uint8)}, np.zeros((1, 14)))


def test_classifier_reads_the_cameras_then_the_crops():
    config = _config()
    assert config.inputs == ("side", "side_at_stabilizer")
    net = RestabClassifier(config).eval()
    assert net.fc.in_features == 2 * net.backbone.out_channels
    pose = np.zeros(14)
    pose[2] = 1.0
    image = _marked(32, 24)
    views = input_views(config, {"side": image[None]}, pose[None])
    assert views[1].shape == (1, 24, 32, 3) and views[1][0, 12, 16, 0] == 255  # the TCP's pixel, centred
    p = net.predict({"side": image}, pose)
    x = torch.cat([to_tensor(v, SIZE) for v in views])  # each input at the model's size
    with torch.no_grad():
        assert p == pytest.approx(float(torch.sigmoid(net(x[None]))[0]), abs=1e-6)
