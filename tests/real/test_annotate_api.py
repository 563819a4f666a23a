"""The annotation tool's server and store without a browser: labels, resume, refusals, the written sets."""

from __future__ import annotations

import json
import urllib.error
import urllib.request

import numpy as np
import pytest

from buds.data.keypoints import read_keypoint_set
from buds.data.restab import read_restab_set
from buds.data.validate import validate
from buds.real.annotation_server import AnnotationServer
from buds.real.annotation_store import AnnotateConfig

from .annotate_data import episodes_file, images_folder


def _get(url):
    with urllib.request.urlopen(url) as r:
        return r.status, r.read()


def _post(url, body):
    req = urllib.request.Request(url, json.dumps(body).encode(), {"Content-Type": "application/json"})
    with urllib.request.urlopen(req) as r:
        return json.loads(r.read())


@pytest.fixture
def image_server(tmp_path):
    folder = images_folder(tmp_path / "frames")
    server = AnnotationServer(AnnotateConfig(folder, tmp_path / "kp.hdf5", "images")).start()
    yield server
    server.stop()


def test_binds_localhost_by_default(image_server):
    assert image_server.url.startswith("http://127.0.0.1:")


def test_refuses_paths_outside_its_folder(image_server, tmp_path):
    (tmp_path / "secret.png").write_bytes(b"not for the browser")
    for path in (
        "image/..%2Fsecret.png",
        "image/../secret.png",
        "image/%2Fetc%2Fpasswd",
        "etc/passwd",
        "image/000000_depth.npy",
    ):
        with pytest.raises(urllib.error.HTTPError) as info:
            _get(image_server.url + path)
        assert info.value.code == 403, path
    status, body = _get(image_server.url + "image/000000_rgb.png")
    assert status == 200 and body[:4] == b"\x89PNG"


def test_keypoints_resume_and_save_a_valid_set(image_server, tmp_path):
    url = image_server.url
    _post(url + "api/label", {"item": "000000_rgb.png", "uv": [40.0, 30.0]})
    _post(url + "api/label", {"item": "000001_rgb.png", "uv": None})  # skipped
    _post(url + "api/cursor", {"cursor": 2})
    with pytest.raises(urllib.error.HTTPError) as info:
        _post(url + "api/label", {"item": "000002_rgb.png", "uv": [81.0, 10.0]})
    assert info.value.code == 400 and "outside the 80x60 image" in json.loads(info.value.read())["error"]
    # a second session on the same --out resumes the labels and the cursor
    again = AnnotationServer(AnnotateConfig(tmp_path / "frames" / "overhead", tmp_path / "kp.hdf5", "images"))
    assert again.store.labels == {"000000_rgb.png": [40.0, 30.0], "000001_rgb.png": None} and again.store.cursor == 2
    again.httpd.server_close()
    assert _post(url + "api/save", {})["written"] == 1
    assert validate(tmp_path / "kp.hdf5") == []
    ks = read_keypoint_set(tmp_path / "kp.hdf5")
    np.testing.assert_allclose(ks.keypoints, [[40.0, 30.0]])
    assert ks.depth is not None and ks.cameras == ["overhead"]
    # the half-done set alone (progress file lost) is read back too
    (tmp_path / "kp.hdf5.progress.json").unlink()
    third = AnnotationServer(AnnotateConfig(tmp_path / "frames" / "overhead", tmp_path / "kp.hdf5", "images"))
    assert third.store.labels == {"000000_rgb.png": [40.0, 30.0]}
    third.httpd.server_close()


def test_restab_frames_save_a_valid_restab_set(tmp_path):
    source = episodes_file(tmp_path / "rollouts.hdf5")
    server = AnnotationServer(AnnotateConfig(source, tmp_path / "restab.hdf5", "episodes")).start()
    try:
        url = server.url
        assert _get(url + "frame?item=demo_0&t=3")[1][:4] == b"\x89PNG"
        with pytest.raises(urllib.error.HTTPError) as info:
            _get(url + "frame?item=../demo_0&t=3")
        assert info.value.code == 403
        _post(url + "api/label", {"item": "demo_0", "frame": 7})
        _post(url + "api/label", {"item": "demo_1", "frame": None})
        assert _post(url + "api/save", {})["written"] == 2
    finally:
        server.stop()
    assert validate(tmp_path / "restab.hdf5") == []
    rs = read_restab_set(tmp_path / "restab.hdf5")
    assert rs.cameras == ("overhead", "wrist")
    assert rs.labels[rs.episodes == 0].tolist() == [0] * 7 + [1] * 5
    assert rs.labels[rs.episodes == 1].tolist() == [0] * 12


def test_a_recording_with_poses_gives_a_restab_set_f_r_can_read_around_the_hold(tmp_path):
    """A ``buds run-real --record`` file carries the arms' poses, the cameras' calibration and the stabilizer arm;
    the restab set saved from it keeps them, so f^r trains with a point crop on real data."""
    from dataclasses import replace

    from buds.errors import DatasetError
    from buds.real.annotation_store import AnnotationStore
    from buds.training import run
    from buds.training.config import preset_config

    from .annotate_data import overhead_calibration

    source = episodes_file(tmp_path / "rollouts.hdf5", n=4, steps=6, pose=True)
    store = AnnotationStore(AnnotateConfig(source, tmp_path / "restab.hdf5", "episodes"))
    for k, demo in enumerate(store.items):
        store.set_restab_frame(demo, 3 if k % 2 else None)
    assert store.save() == 4 and validate(tmp_path / "restab.hdf5") == []
    rs = read_restab_set(tmp_path / "restab.hdf5")
    assert rs.calibration == {"overhead": overhead_calibration()} and rs.stabilizer_arm == "left"
    assert rs.ee_pose.shape == (24, 14)
    np.testing.assert_allclose(rs.ee_pose[rs.episodes == 1][:, 0], [0.02 * t - 0.1 for t in range(6)], atol=1e-6)
    config = preset_config(
        "restab",
        "quick",
        data=str(tmp_path / "restab.hdf5"),
        out=str(tmp_path / "fr"),
        point_crops=(("overhead", 0.5, 0.5),),
        epochs=1,
        image_size=(64, 48),
        augment_factor=1,
        valid_fraction=0.25,
        progress=False,
    )
    result = run(config)
    assert result.model.config.inputs == ("overhead", "wrist", "overhead_at_stabilizer")
    # without poses in the recording the set has none, and the crop is refused with what to do
    plain = episodes_file(tmp_path / "plain.hdf5")
    store = AnnotationStore(AnnotateConfig(plain, tmp_path / "plain_restab.hdf5", "episodes"))
    store.set_restab_frame("demo_0", 5)
    store.save()
    rs = read_restab_set(tmp_path / "plain_restab.hdf5")
    assert rs.ee_pose is None and rs.calibration is None
    with pytest.raises(DatasetError, match="annotate a recording"):
        run(replace(config, data=str(tmp_path / "plain_restab.hdf5"), out=str(tmp_path / "fr2")))


def test_depth_beside_any_image_name_is_stored(tmp_path):
    import imageio.v3 as iio

    from buds.real.annotation_store import AnnotationStore

    folder = tmp_path / "shots"
    folder.mkdir()
    iio.imwrite(folder / "a.png", np.zeros((6, 8, 3), np.uint8))
    np.save(folder / "a_depth.npy", np.full((6, 8), 0.7, np.float32))
    iio.imwrite(folder / "b.png", np.zeros((6, 8, 3), np.uint8))
    store = AnnotationStore(AnnotateConfig(folder, tmp_path / "kp.hdf5", "images"))
    assert store.items == ["a.png", "b.png"]  # the .npy is not an item
    assert store.depth_path("a.png").name == "a_depth.npy" and store.depth_path("b.png") is None
    store.set_keypoint("a.png", [4.0, 3.0])
    assert store.save() == 1
    assert float(read_keypoint_set(tmp_path / "kp.hdf5").depth[0, 0, 0]) == pytest.approx(0.7)
