"""Damaged or edited checkpoints: every one is a CheckpointError naming the folder and the problem, never a model
that loads silently; NaN weights are neither saved nor loaded."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import torch
from safetensors.torch import load_file, save_file

from buds.errors import CheckpointError, TrainingError
from buds.models.heatmap import HeatmapConfig, KeypointHeatmapNet
from buds.training import load_model, preset_config
from buds.training.checkpoint import CONFIG_FILE, HASH_KEY, MODEL_FILE, save_checkpoint, sha256


@pytest.fixture(scope="module")
def template(tmp_path_factory):
    folder = tmp_path_factory.mktemp("checkpoint")
    torch.manual_seed(0)
    model = KeypointHeatmapNet(HeatmapConfig(depth=18, image_size=(64, 48))).eval()
    save_checkpoint(folder, model, preset_config("keypoint", "quick", data="kp.hdf5", out=str(folder)))
    return folder


@pytest.fixture
def saved(template, tmp_path):
    """A saved keypoint model (18 layers, 64x48), a fresh copy per test: its folder."""
    return Path(shutil.copytree(template, tmp_path / "run"))


def _edit_config(folder, edit) -> None:
    meta = json.loads((folder / CONFIG_FILE).read_text())
    meta = edit(meta)
    (folder / CONFIG_FILE).write_text(json.dumps(meta))


def test_the_hash_is_recorded_and_a_clean_checkpoint_loads(saved):
    meta = json.loads((saved / CONFIG_FILE).read_text())
    assert meta[HASH_KEY] == sha256(saved / MODEL_FILE)
    model, _ = load_model(saved)
    assert model.config.image_size == (64, 48)


def test_flipped_bytes_in_a_tensor(saved):
    path = saved / MODEL_FILE
    data = bytearray(path.read_bytes())
    data[-100] ^= 0xFF  # inside the last tensor's data: safetensors alone would not notice
    path.write_bytes(bytes(data))
    with pytest.raises(CheckpointError, match=f"{MODEL_FILE}: SHA-256 differs"):
        load_model(saved)


@pytest.mark.parametrize("damage", ["truncate", "header"])
def test_truncated_file_or_damaged_header(saved, damage):
    path = saved / MODEL_FILE
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 3] if damage == "truncate" else b"\xff" * 16 + data[16:])
    with pytest.raises(CheckpointError, match="SHA-256 differs"):
        load_model(saved)
    # Without a recorded hash (an older checkpoint), the damage is still a CheckpointError, not a SafetensorError.
    _edit_config(saved, lambda m: {k: v for k, v in m.items() if k != HASH_KEY})
    with pytest.raises(CheckpointError, match=f"{saved}.*damaged tensor file"):
        load_model(saved)


@pytest.mark.parametrize(
    "edit, words",
    [
        (lambda m: [m], "JSON list"),
        (lambda m: {**m, "model": [1, 2]}, "'model' missing or not a JSON dict"),
        (lambda m: {**m, "model": {**m["model"], "decoder_channels": [-256, 128, 64, 32]}}, "does not"),
        (lambda m: {**m, "model": {**m["model"], "image_size": [640, 480]}}, "does not match"),
        (lambda m: {**m, "model": {**m["model"], "depth": "deep"}}, "does not describe"),
        (lambda m: {**m, "model_class": "Nope"}, "unknown"),
        (lambda m: {**m, "train": {**m["train"], "lr": -1}}, "does not describe"),
    ],
    ids=["list", "model-list", "negative-channels", "image-size", "bad-type", "class", "train-range"],
)
def test_edited_config_json(saved, edit, words):
    _edit_config(saved, edit)
    with pytest.raises(CheckpointError, match=str(saved)) as info:
        load_model(saved)
    assert words in str(info.value)


def test_config_not_json(saved):
    (saved / CONFIG_FILE).write_text("{not json")
    with pytest.raises(CheckpointError, match="not valid JSON"):
        load_model(saved)


def test_nan_weights_are_not_loaded(saved):
    """A NaN model would predict a finite corner pixel at run time; it is refused at load instead."""
    path = saved / MODEL_FILE
    state = load_file(str(path))
    name = next(k for k, v in state.items() if v.is_floating_point())
    state[name][...] = float("nan")
    save_file(state, str(path))
    _edit_config(saved, lambda m: {**m, HASH_KEY: sha256(path)})  # a consistent hash: only the values are bad
    with pytest.raises(CheckpointError, match="NaN or inf"):
        load_model(saved)


def test_nan_weights_are_not_saved(tmp_path):
    model = KeypointHeatmapNet(HeatmapConfig(depth=18, image_size=(64, 48)))
    with torch.no_grad():
        next(model.parameters()).fill_(float("nan"))
    with pytest.raises(TrainingError, match="NaN or inf"):
        save_checkpoint(tmp_path, model, preset_config("keypoint", "quick", data="kp.hdf5", out=str(tmp_path)))
    assert not (tmp_path / MODEL_FILE).exists() and not (tmp_path / CONFIG_FILE).exists()


def test_eval_on_a_damaged_models_folder_is_one_line(saved, tmp_path, fails_cleanly):
    models = tmp_path / "models"
    (models / "marker_cap").mkdir(parents=True)
    saved.rename(models / "marker_cap" / "keypoint")
    folder = models / "marker_cap" / "keypoint"
    (folder / MODEL_FILE).write_bytes((folder / MODEL_FILE).read_bytes()[:1000])
    fails_cleanly("eval", "--task", "marker_cap", "--method", "no-restable", "--models", models, "--trials", "1")
