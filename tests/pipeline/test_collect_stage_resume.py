"""A dataset a stopped ``buds reproduce`` left unfinished is continued, not deleted (no data lost)."""

from __future__ import annotations

import json

import h5py
import pytest

from buds import keys
from buds.errors import ConfigError


def _seeds(path) -> list[int]:
    with h5py.File(path, "r") as f:
        names = sorted(
            (n for n in f[keys.DATA] if n.startswith(keys.SAMPLE_PREFIX)), key=lambda n: int(n.split("_")[-1])
        )
        return [int(f[keys.DATA][n].attrs[keys.SEED]) for n in names]


@pytest.fixture
def one_keypoint_item(monkeypatch):
    from buds.pipeline import reproduce
    from buds.pipeline.items import StageItem

    items = [StageItem("collect", "marker_cap", "keypoint", "keypoint", 9)]
    monkeypatch.setattr(
        reproduce, "collect_items", lambda config, task, after_acting: items if not after_acting else []
    )
    return reproduce


def _stopped_run(reproduce, out, width):
    """What a run stopped during the keypoint collection leaves: 6 of 9 items, no done marker."""
    from buds.collection import CollectConfig
    from buds.collection import run as collect

    path = out / "data" / "marker_cap" / "keypoint.hdf5"
    collect(CollectConfig(task="marker_cap", kind="keypoint", out=path, n=6, width=width, height=48))
    return path


def test_an_unfinished_dataset_is_resumed_to_what_one_run_writes(one_keypoint_item, tmp_path):
    reproduce = one_keypoint_item
    config = reproduce.ReproduceConfig(preset="tiny", out=tmp_path / "a", width=64, height=48, progress=False)
    path = _stopped_run(reproduce, config.out, 64)
    first = _seeds(path)
    files = reproduce.collect_stage(config, "marker_cap")
    assert files["keypoint"] == path
    resumed = _seeds(path)
    assert len(resumed) == 9 and resumed[: len(first)] == first
    done = json.loads((config.out / "data" / "marker_cap" / "keypoint.done").read_text())
    assert done["items"] == 9 and done["new_items"] == 9 - len(first)  # beyond the items the stopped run left
    assert done["redone"] == first.count(first[-1]) > 0  # the last seed's items recorded again, the others kept

    fresh = reproduce.ReproduceConfig(preset="tiny", out=tmp_path / "b", width=64, height=48, progress=False)
    assert _seeds(reproduce.collect_stage(fresh, "marker_cap")["keypoint"]) == resumed


def test_an_unfinished_dataset_of_other_settings_is_refused_and_kept(one_keypoint_item, tmp_path):
    reproduce = one_keypoint_item
    config = reproduce.ReproduceConfig(preset="tiny", out=tmp_path / "a", width=64, height=48, progress=False)
    path = _stopped_run(reproduce, config.out, 80)  # another image size
    before = path.read_bytes()
    with pytest.raises(ConfigError, match="cannot resume.*image_size"):
        reproduce.collect_stage(config, "marker_cap")
    assert path.read_bytes() == before


def test_a_dataset_finished_to_another_size_is_kept_aside_and_its_model_is_stale(one_keypoint_item, tmp_path):
    """A task's set size changed (``TaskSpec.keypoint_images``): the finished set is collected again at the size
    the plan asks for, the old one kept under ``stale/``, and the model trained on it is no longer reused."""
    from buds.pipeline.items import StageItem, inputs_file, is_done, item_inputs

    reproduce = one_keypoint_item
    config = reproduce.ReproduceConfig(preset="tiny", out=tmp_path, width=64, height=48, progress=False)
    path = _stopped_run(reproduce, config.out, 64)  # 6 items, then marked finished: the plan asked for 6 then
    done = path.with_suffix(".done")
    done.write_text(json.dumps({"items": 6}))
    before = path.read_bytes()
    model = StageItem("train", "marker_cap", "keypoint", "keypoint", dataset="keypoint")
    folder = config.out / "models" / "marker_cap" / "keypoint"
    folder.mkdir(parents=True)
    (folder / "metrics.json").write_text("{}")
    inputs_file(config.out, model).write_text(json.dumps({"inputs": item_inputs(config.out, model)}))
    assert is_done(config.out, model)

    reproduce.collect_stage(config, "marker_cap")
    assert len(_seeds(path)) == 9 and json.loads(done.read_text())["items"] == 9
    assert (config.out / "data" / "marker_cap" / "stale" / "keypoint.0.hdf5").read_bytes() == before
    assert not is_done(config.out, model)  # f^k trained on the 6-item set: trained again
