"""A write that fails half-way (a full disk: ``OSError(ENOSPC)``) leaves the previous file intact and loadable."""

from __future__ import annotations

import errno
import json

import h5py
import numpy as np
import pytest
import torch

from buds.data import atomic
from buds.data.episodes import EpisodeWriter, read_episodes
from buds.data.validate import validate
from buds.errors import CheckpointError, DatasetError
from buds.models.heatmap import HeatmapConfig, KeypointHeatmapNet
from buds.training import checkpoint, load_model, preset_config
from faults.files import digest


def _disk_full(*args, **kwargs):
    raise OSError(errno.ENOSPC, "No space left on device")


def _leftovers(folder) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if ".tmp" in p.name)


def test_checkpoint_save_on_a_full_disk_keeps_the_previous_checkpoint(tmp_path, monkeypatch):
    config = preset_config("keypoint", "quick", data="kp.hdf5", out=str(tmp_path))
    torch.manual_seed(0)
    model = KeypointHeatmapNet(HeatmapConfig(depth=18, image_size=(64, 48))).eval()
    checkpoint.save_checkpoint(tmp_path, model, config)
    before = {name: digest(tmp_path / name) for name in (checkpoint.MODEL_FILE, checkpoint.CONFIG_FILE)}

    real_save = checkpoint.save_file

    def half_written(state, path, metadata=None):
        real_save(state, path, metadata=metadata)
        with open(path, "r+b") as f:
            f.truncate(1000)  # what a full disk leaves behind
        _disk_full()

    monkeypatch.setattr(checkpoint, "save_file", half_written)
    with torch.no_grad():
        next(model.parameters()).add_(1.0)  # a newer model that could not be written
    with pytest.raises(CheckpointError, match="No space left.*the previous checkpoint is intact"):
        checkpoint.save_checkpoint(tmp_path, model, config)
    assert {name: digest(tmp_path / name) for name in before} == before
    assert _leftovers(tmp_path) == []
    load_model(tmp_path)  # the previous checkpoint still loads and verifies


def test_json_write_on_a_full_disk_keeps_the_previous_file(tmp_path, monkeypatch):
    path = tmp_path / "metrics.json"
    atomic.atomic_write_text(path, json.dumps({"f1": 0.9}))
    monkeypatch.setattr(atomic.os, "fsync", _disk_full)
    with pytest.raises(OSError):
        atomic.atomic_write_text(path, json.dumps({"f1": 0.1}))
    assert json.loads(path.read_text()) == {"f1": 0.9}
    assert _leftovers(tmp_path) == []


def test_episode_append_on_a_full_disk_keeps_the_finished_episodes(tmp_path, monkeypatch):
    path = tmp_path / "ep.hdf5"
    writer = EpisodeWriter(path, {"env_name": "test"})
    for e in range(2):
        for t in range(3):
            writer.add_step({"proprio": np.full(4, 10 * e + t, np.float32)}, np.zeros(3), 0.0, t == 2)
        writer.end_episode()
    for _ in range(3):
        writer.add_step({"proprio": np.zeros(4, np.float32)}, np.zeros(3))
    monkeypatch.setattr(h5py.Group, "create_dataset", _disk_full)
    with pytest.raises(DatasetError, match="data/demo_2: cannot be written.*No space left"):
        writer.end_episode()
    monkeypatch.undo()
    assert [str(p) for p in validate(path)] == [
        "data/_incomplete_demo_2: incomplete group left by an interrupted write (the next writer removes it)"
    ]
    assert [len(ep) for ep in read_episodes(path)] == [3, 3], "the finished episodes are intact"
    EpisodeWriter(path, {"env_name": "test"})  # the next writer removes the incomplete group
    assert validate(path) == []
