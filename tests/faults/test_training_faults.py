"""Training refuses data ``buds data validate`` flags, stops on a non-finite loss, never marks a failed run
finished, and resumes after a SIGKILL to the weights of an uninterrupted run."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest
import torch
from safetensors import SafetensorError, safe_open
from safetensors.torch import load_file

from buds.data.keypoints import read_keypoint_set
from buds.data.synthetic import write_episodes, write_keypoint_set, write_restab_set
from buds.errors import DatasetError, TrainingError
from buds.models.heatmap import KeypointHeatmapNet
from buds.training import preset_config, run
from buds.training.checkpoint import RESUME_FILE

SIZE = (64, 48)


def _keypoint_config(data, out, **kw):
    kw = {"epochs": 1, "progress": False, "valid_fraction": 0.25, "image_size": SIZE, "augment_factor": 1, **kw}
    return preset_config("keypoint", "quick", data=str(data), out=str(out), **kw)


def test_nan_keypoint_is_refused_before_training(tmp_path, fails_cleanly):
    data = write_keypoint_set(tmp_path / "kp.hdf5", n=6, size=SIZE)
    with h5py.File(data, "a") as f:
        f["data/sample_3/keypoint"][0] = np.nan
    out = tmp_path / "run"
    fails_cleanly("train", "keypoint", "--data", data, "--out", out, expect=(str(data), "data/sample_3/keypoint"))
    assert not (out / "metrics.json").exists() and not (out / "model.safetensors").exists()


def test_nan_action_is_refused_before_training(tmp_path, fails_cleanly):
    data = write_episodes(tmp_path / "ep.hdf5", episodes=3, steps=4, size=SIZE)
    with h5py.File(data, "a") as f:
        f["data/demo_1/actions"][2, 0] = np.nan
    out = tmp_path / "run"
    fails_cleanly("train", "acting", "--data", data, "--out", out, expect=("data/demo_1/actions", "non-finite"))
    assert not (out / "metrics.json").exists()


def test_incomplete_keypoint_file(tmp_path, fails_cleanly):
    data = write_keypoint_set(tmp_path / "kp.hdf5", n=4, size=SIZE)
    with h5py.File(data, "a") as f:
        del f["data/sample_2/keypoint"]
    with pytest.raises(DatasetError, match="data/sample_2/keypoint: missing"):
        read_keypoint_set(data)  # the reader itself says file: location: problem
    fails_cleanly("train", "keypoint", "--data", data, "--out", tmp_path / "run", expect=("data/sample_2/keypoint",))


def test_nan_loss_stops_training_and_removes_the_done_marker(tmp_path, monkeypatch):
    data = write_keypoint_set(tmp_path / "kp.hdf5", n=6, size=SIZE)
    out = tmp_path / "run"
    run(_keypoint_config(data, out))
    assert (out / "metrics.json").exists()  # a finished run

    def nan_loss(self, images, keypoints):
        return (self(images) * float("nan")).mean()

    monkeypatch.setattr(KeypointHeatmapNet, "loss", nan_loss)
    with pytest.raises(TrainingError, match="epoch 1, step 1: the loss is nan"):
        run(_keypoint_config(data, out))  # retraining into the same folder
    assert not (out / "metrics.json").exists(), "a failed run is never marked finished"


TRAIN = """
import sys
from buds.training import preset_config, run
data, out, resume = sys.argv[1], sys.argv[2], sys.argv[3] == "1"
run(preset_config("restab", "quick", data=data, out=out, epochs=3, image_size=(32, 32), augment_factor=2, width=0.25,
                  batch_size=4, valid_fraction=0.25, seed=5, progress=False, resume=resume))
"""


def _epoch_done(out) -> int:
    try:
        with safe_open(str(out / RESUME_FILE), "pt") as f:
            return json.loads(f.metadata()["state"])["epoch"]
    except (OSError, KeyError, ValueError, SafetensorError):  # absent or being replaced
        return 0


def _train(data, out, resume: bool, kill_after_epoch: int | None = None) -> int:
    proc = subprocess.Popen([sys.executable, "-c", TRAIN, str(data), str(out), "1" if resume else "0"])
    if kill_after_epoch is None:
        return proc.wait(timeout=300)
    deadline = time.monotonic() + 300
    while _epoch_done(out) < kill_after_epoch:
        assert proc.poll() is None, "training finished before it could be killed"
        assert time.monotonic() < deadline
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGKILL)
    return proc.wait(timeout=60)


@pytest.mark.slow
def test_sigkill_during_training_then_resume_gives_the_uninterrupted_weights(tmp_path):
    data = write_restab_set(tmp_path / "rs.hdf5", episodes=4, steps=6, size=(32, 24))
    assert _train(data, tmp_path / "straight", resume=False) == 0
    assert _train(data, tmp_path / "killed", resume=False, kill_after_epoch=1) == -signal.SIGKILL
    assert not (tmp_path / "killed" / "metrics.json").exists(), "a killed run is not marked finished"
    assert _train(data, tmp_path / "killed", resume=True) == 0
    a = load_file(str(tmp_path / "straight" / "model.safetensors"))
    b = load_file(str(tmp_path / "killed" / "model.safetensors"))
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    rows = (tmp_path / "killed" / "metrics.csv").read_text().splitlines()
    assert len(rows) == 1 + 3, "one metrics row per epoch, none duplicated by the resume"
    assert json.loads((tmp_path / "killed" / "metrics.json").read_text()) == json.loads(
        (tmp_path / "straight" / "metrics.json").read_text()
    )
