"""Episode / keypoint / restab writers: robomimic layout, round trips, crash safety under SIGKILL."""

import json
import os
import signal
import subprocess
import sys
import textwrap

import h5py
import numpy as np
import pytest

from buds import keys
from buds.data import (
    EpisodeWriter,
    KeypointSetWriter,
    RestabSetWriter,
    read_env_meta,
    read_episodes,
    read_keypoint_set,
    read_restab_set,
    read_split,
    validate,
)
from buds.data.synthetic import write_episodes, write_keypoint_set, write_restab_set
from buds.errors import DatasetError


def _obs(t):
    return {"overhead_rgb": np.full((8, 10, 3), t, np.uint8), keys.EE_POSE: np.array([t, 0, 0], np.float32)}


def test_episode_file_has_robomimic_layout(tmp_path):
    path = tmp_path / "demos.hdf5"
    with EpisodeWriter(path, {"env_name": "cut_vegetable", "type": 1}) as w:
        for e in range(5):
            for t in range(3 + e):
                w.add_step(_obs(t), [t, 1.0, 2.0], reward=0.0, done=t == 2 + e)
            w.end_episode({"success": e % 2 == 0, "seed": e})
    with h5py.File(path, "r") as f:
        assert json.loads(f["data"].attrs["env_args"])["env_name"] == "cut_vegetable"
        assert f["data"].attrs["total"] == sum(3 + e for e in range(5))
        g = f["data/demo_2"]
        assert g.attrs["num_samples"] == 5
        assert g["obs/overhead_rgb"].shape == (5, 8, 10, 3) and g["obs/overhead_rgb"].dtype == np.uint8
        assert g["actions"].shape == (5, 3) and g["rewards"].shape == (5,) and g["dones"][-1] == 1
        train = {s.decode() for s in f["mask/train"][()]}
        valid = {s.decode() for s in f["mask/valid"][()]}
    assert train | valid == {f"demo_{i}" for i in range(5)} and not train & valid and len(valid) == 1
    assert read_env_meta(path)["type"] == 1
    eps = read_episodes(path)
    assert [len(e) for e in eps] == [3, 4, 5, 6, 7]
    np.testing.assert_array_equal(eps[1].obs[keys.EE_POSE][:, 0], np.arange(4))
    assert eps[0].attrs["success"]
    assert validate(path) == []
    assert sorted(sum(read_split(path), [])) == sorted(f"demo_{i}" for i in range(5))


def test_writer_appends_and_rejects_inconsistent_steps(tmp_path):
    path = tmp_path / "demos.hdf5"
    with EpisodeWriter(path, {}) as w:
        w.add_step(_obs(0), [0.0])
        with pytest.raises(DatasetError, match="overhead_rgb"):
            w.add_step({**_obs(1), "overhead_rgb": np.zeros((4, 4, 3), np.uint8)}, [0.0])
        w.end_episode()
    w = EpisodeWriter(path, {})
    assert w.num_episodes == 1
    w.add_step(_obs(0), [0.0])
    assert w.end_episode() == 1
    with pytest.raises(DatasetError, match="no steps"):
        w.end_episode()


def test_context_manager_discards_episode_on_exception(tmp_path):
    path = tmp_path / "demos.hdf5"
    with pytest.raises(RuntimeError), pytest.warns(UserWarning, match="discarding"):
        with EpisodeWriter(path, {}) as w:
            w.add_step(_obs(0), [0.0])
            w.end_episode()
            w.add_step(_obs(1), [0.0])
            raise RuntimeError("simulator crashed")
    assert len(read_episodes(path)) == 1


KILL_SCRIPT = textwrap.dedent(
    """
    import sys, time
    import numpy as np
    from buds.data import EpisodeWriter
    w = EpisodeWriter(sys.argv[1], {"env_name": "x"})
    for e in range(3):
        for t in range(4):
            w.add_step({"overhead_rgb": np.full((16, 16, 3), e, np.uint8)}, [0.1, 0.2], 0.0, t == 3)
        w.end_episode()
    for t in range(1000):  # the fourth episode never finishes
        w.add_step({"overhead_rgb": np.zeros((16, 16, 3), np.uint8)}, [0.1, 0.2], 0.0, False)
        if t == 5:
            print("READY", flush=True)
    time.sleep(60)
    """
)


def test_sigkill_mid_episode_keeps_finished_episodes(tmp_path):
    path = tmp_path / "demos.hdf5"
    proc = subprocess.Popen([sys.executable, "-c", KILL_SCRIPT, str(path)], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "READY"
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    assert validate(path) == []
    eps = read_episodes(path)
    assert [len(e) for e in eps] == [4, 4, 4]
    EpisodeWriter(path, {}).add_step({"overhead_rgb": np.zeros((16, 16, 3), np.uint8)}, [0.0, 0.0])


def test_keypoint_set_round_trip(tmp_path):
    path = write_keypoint_set(tmp_path / "kp.hdf5", n=6, size=(32, 24))
    ks = read_keypoint_set(path)
    assert ks.images.shape == (6, 24, 32, 3) and ks.images.dtype == np.uint8
    assert ks.keypoints.shape == (6, 2) and ks.depth.shape == (6, 24, 32) and ks.region.dtype == bool
    assert ks.K.shape == (6, 3, 3) and ks.T_world_cam.shape == (6, 4, 4) and ks.point_world.shape == (6, 3)
    assert ks.episodes.tolist() == [0, 0, 1, 1, 2, 2] and ks.cameras[0] == "overhead"
    for uv, region in zip(ks.keypoints, ks.region, strict=True):  # the keypoint is inside its disk
        assert region[int(uv[1]), int(uv[0])]
    with KeypointSetWriter(path) as w, pytest.raises(DatasetError, match="uint8"):
        w.add(np.zeros((4, 4, 3), np.float32), (1, 1), camera="overhead", task="t")


def test_restab_set_round_trip(tmp_path):
    path = write_restab_set(tmp_path / "rs.hdf5", episodes=3, steps=5, size=(32, 24))
    rs = read_restab_set(path)
    assert rs.cameras == ("overhead", "side") and rs.images["side"].shape == (15, 24, 32, 3)
    assert rs.labels.tolist() == [0, 0, 0, 1, 1] * 3 and rs.episodes.tolist() == [0] * 5 + [1] * 5 + [2] * 5
    assert rs.steps.tolist() == list(range(5)) * 3
    with RestabSetWriter(path, ("overhead", "side")) as w, pytest.raises(DatasetError, match="label"):
        w.add_step({"overhead": rs.images["overhead"][0], "side": rs.images["side"][0]}, 2)


def test_restab_set_keeps_the_stabilizer_pose_and_the_calibration(tmp_path):
    path = write_restab_set(tmp_path / "rs.hdf5", episodes=2, steps=3, size=(32, 24), pose=True)
    rs = read_restab_set(path)
    assert rs.ee_pose.shape == (6, 14) and rs.stabilizer_arm == "left" and rs.calibration["side"]["width"] == 32
    assert validate(path) == []
    assert read_restab_set(write_restab_set(tmp_path / "old.hdf5", episodes=1, steps=2)).ee_pose is None
    images = {"overhead": rs.images["overhead"][0], "side": rs.images["side"][0]}
    with RestabSetWriter(path, ("overhead", "side")) as w:
        with pytest.raises(DatasetError, match="14 finite"):
            w.add_step(images, 0, ee_pose=np.full(14, np.nan))
        w.add_step(images, 0, ee_pose=np.zeros(14))
        with pytest.raises(DatasetError, match="every step of a rollout or on none"):
            w.add_step(images, 0)
    with h5py.File(path, "a") as f:
        f["data/episode_0/ee_pose"][0, 0] = np.nan
    assert [p.location for p in validate(path)] == ["data/episode_0/ee_pose"]


def test_synthetic_episode_file_validates(tmp_path):
    path = write_episodes(tmp_path / "ep.hdf5", episodes=3, steps=4, size=(32, 24), action_dim=14)
    assert validate(path) == []
    assert read_episodes(path)[0].actions.shape == (4, 14)


def test_frames_are_stored_compressed_and_read_back_exactly(tmp_path):
    """Rendered frames go to disk lzf-compressed, one chunk per step; small arrays stay plain."""
    rng = np.random.default_rng(0)
    frames = np.repeat(rng.integers(0, 255, (4, 120, 160, 1), dtype=np.uint8), 3, axis=-1)  # 58 KiB each
    with EpisodeWriter(tmp_path / "e.hdf5", {"env_name": "marker_cap"}) as w:
        for t in range(4):
            w.add_step({"overhead_rgb": frames[t], keys.EE_POSE: np.zeros(14, np.float32)}, [0.0, 0.0, 0.0])
        w.end_episode()
    with h5py.File(tmp_path / "e.hdf5") as f:
        obs = f["data/demo_0/obs"]
        assert obs["overhead_rgb"].compression == "lzf" and obs["overhead_rgb"].chunks == (1, 120, 160, 3)
        assert obs[keys.EE_POSE].compression is None
    np.testing.assert_array_equal(read_episodes(tmp_path / "e.hdf5")[0].obs["overhead_rgb"], frames)
    assert validate(tmp_path / "e.hdf5") == []

    with RestabSetWriter(tmp_path / "r.hdf5", ["overhead"]) as w:
        for t in range(4):
            w.add_step({"overhead": frames[t]}, t // 2, step=t)
        w.end_episode()
    np.testing.assert_array_equal(read_restab_set(tmp_path / "r.hdf5").images["overhead"], frames)

    image = np.repeat(rng.integers(0, 255, (240, 320, 1), dtype=np.uint8), 3, axis=-1)
    with KeypointSetWriter(tmp_path / "k.hdf5") as w:
        w.add(image, (10.0, 20.0), camera="overhead", task="marker_cap")
    with h5py.File(tmp_path / "k.hdf5") as f:
        (group,) = f["data"].values()
        assert group[keys.IMAGE].compression == "lzf" and group[keys.IMAGE].chunks == (240, 320, 3)
    np.testing.assert_array_equal(read_keypoint_set(tmp_path / "k.hdf5").images[0], image)
