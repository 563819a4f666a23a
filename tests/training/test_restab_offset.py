"""f^r with the arms' TCP offset beside its images: it learns what the images cannot show, and refuses without
the pose."""

import json

import numpy as np
import pytest
import torch

from buds.cli.main import main
from buds.data.restab import RestabSetWriter
from buds.data.synthetic import write_restab_set
from buds.errors import ConfigError, DatasetError
from buds.models.classifier import ClassifierConfig, RestabClassifier
from buds.policy.learned import ClassifierRestab, load_restab
from buds.training import preset_config, run
from buds.training.config import task_overrides

SIZE = (64, 48)


def _blind_set(path, episodes=8, steps=10):
    """Rollouts whose images are the same grey frame throughout; the label is 1 once the actor's TCP is more
    than 0.1 m from the stabilizer's along x: only the TCP offset tells."""
    grey = np.full((SIZE[1], SIZE[0], 3), 128, np.uint8)
    with RestabSetWriter(path, ("overhead",), stabilizer_arm="left") as writer:
        for e in range(episodes):
            for t in range(steps):
                pose = np.zeros(14, np.float32)
                pose[:3] = [0.3, 0.1 * e, 0.0]  # the stabilizer: elsewhere in every episode
                pose[7:10] = pose[:3] + [0.2 * t / (steps - 1), 0.0, 0.0]
                writer.add_step({"overhead": grey}, int(0.2 * t / (steps - 1) > 0.1), step=t, ee_pose=pose)
            writer.end_episode(e)
    return path


def _train(data, out, **kw):
    fields = dict(image_size=SIZE, epochs=15, batch_size=8, lr=3e-3, lr_schedule="constant", augment_factor=1)
    fields |= dict(progress=False, valid_fraction=0.25, width=0.25) | kw
    return run(preset_config("restab", "quick", data=str(data), out=str(out), **fields))


def test_the_offset_tells_what_the_images_cannot(tmp_path):
    data = _blind_set(tmp_path / "rs.hdf5")
    with_offset = _train(data, tmp_path / "offset", tcp_offset=True)
    images_only = _train(data, tmp_path / "images", tcp_offset=False)
    assert with_offset.metrics["accuracy"] >= 0.9, with_offset.metrics
    assert images_only.metrics["accuracy"] <= 0.7, images_only.metrics  # half the frames are 1: a grey frame is a coin
    meta = json.loads((tmp_path / "offset" / "config.json").read_text())
    assert meta["model"]["tcp_offset"] is True and meta["train"]["tcp_offset"] is True

    restab = load_restab(tmp_path / "offset")  # the run-time wrapper hands the pose to the network
    grey = np.full((SIZE[1], SIZE[0], 3), 128, np.uint8)
    near, far = np.zeros(14, np.float32), np.zeros(14, np.float32)
    far[7] = 0.2
    p_near = restab.probability({"overhead_rgb": grey, "ee_pose": near})
    p_far = restab.probability({"overhead_rgb": grey, "ee_pose": far})
    assert p_near < restab.threshold <= p_far, (p_near, p_far, restab.threshold)


def test_an_offset_classifier_needs_the_pose():
    net = RestabClassifier(ClassifierConfig(depth=18, cameras=("overhead",), image_size=SIZE, tcp_offset=True))
    grey = np.zeros((SIZE[1], SIZE[0], 3), np.uint8)
    with pytest.raises(ConfigError, match="ee_pose"):
        net.predict({"overhead": grey})
    with pytest.raises(ConfigError, match="offset"):
        net(torch.zeros(1, 1, 3, SIZE[1], SIZE[0]))
    assert 0.0 <= ClassifierRestab(net).probability({"overhead_rgb": grey, "ee_pose": np.zeros(14)}) <= 1.0


def test_a_set_without_poses_is_refused_with_what_to_do(tmp_path):
    data = write_restab_set(tmp_path / "rs.hdf5", episodes=4, steps=4, size=SIZE)  # no ee_pose
    with pytest.raises(DatasetError, match="ee_pose.*collect it again"):
        _train(data, tmp_path / "run", tcp_offset=True, epochs=1)
    with pytest.raises(ConfigError, match="tcp_offset"):
        preset_config("restab", "quick", data="x", out="y", tcp_offset="yes")


def test_the_task_and_the_flag_choose_the_offset(tmp_path, capsys):
    # No task turns it on (Jacket Zip's hard jacket and Marker Cap's easy markers did no better: docs/learning.md)
    assert all("tcp_offset" not in task_overrides("restab", t) for t in ("jacket_zip", "marker_cap", "cut_vegetable"))
    data = _blind_set(tmp_path / "rs.hdf5", episodes=4, steps=4)
    out = tmp_path / "run"
    args = ["train", "restab", "--data", str(data), "--out", str(out), "--epochs", "1", "--no-progress"]
    assert main([*args, "--tcp-offset"]) == 0
    assert json.loads((out / "config.json").read_text())["train"]["tcp_offset"] is True
    assert main([*args, "--no-tcp-offset"]) == 0
    assert json.loads((out / "config.json").read_text())["train"]["tcp_offset"] is False
    assert main(["train", "keypoint", "--data", str(data), "--out", str(out), "--tcp-offset"]) == 2
    assert "--tcp-offset is for the restabilizing classifier" in capsys.readouterr().err
