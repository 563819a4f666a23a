"""An evaluation row is reused only while the models it loads and its trial count are those it was made with; a
model, or a set cut from another, only while the dataset it was made from is the one it was made from."""

from __future__ import annotations

import json

import pytest

from buds.pipeline.items import (
    collect_items,
    done_file,
    eval_items,
    inputs_file,
    is_done,
    item_inputs,
    row_inputs,
    train_items,
)
from buds.pipeline.reproduce import ReproduceConfig, eval_stage


def _models(out, parts=("keypoint", "grasp", "restab", "acting", "monolithic")):
    for part in parts:
        folder = out / "models" / "marker_cap" / part
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "model.safetensors").write_bytes(part.encode())
        (folder / "config.json").write_text("{}")


def _item(config, method):
    return next(i for i in eval_items(config, "marker_cap") if i.kind == method and i.row.variant == "train")


def test_a_row_is_done_while_its_models_and_trials_are_unchanged(tmp_path):
    config = ReproduceConfig(out=tmp_path, trials=3)
    _models(tmp_path)
    buds, mono = _item(config, "buds"), _item(config, "monolithic")
    assert set(row_inputs(tmp_path, buds)["models"]) == {"keypoint", "grasp", "restab", "acting"}
    assert set(row_inputs(tmp_path, mono)["models"]) == {"monolithic"}
    for item in (buds, mono):
        done_file(tmp_path, item).parent.mkdir(parents=True, exist_ok=True)
        done_file(tmp_path, item).write_text(json.dumps({"inputs": row_inputs(tmp_path, item)}))
    assert is_done(tmp_path, buds) and is_done(tmp_path, mono)
    (tmp_path / "models" / "marker_cap" / "acting" / "model.safetensors").write_bytes(b"another pi^a")
    assert not is_done(tmp_path, buds) and is_done(tmp_path, mono)  # only the rows that load π^a
    more = _item(ReproduceConfig(out=tmp_path, trials=20), "monolithic")
    assert not is_done(tmp_path, more)  # another --trials
    done_file(tmp_path, buds).write_text(json.dumps({"mean": 0.5}))
    assert is_done(tmp_path, buds)  # a row from before inputs were stored is reused as it is


def test_a_stale_row_is_kept_aside_and_evaluated_again(tmp_path, monkeypatch):
    from buds.evaluation import evaluate

    calls = []

    def fake(cfg):
        calls.append(cfg.method)
        return {"task": cfg.task, "method": cfg.method, "variant": cfg.variant, "mean": 0.25 * len(calls)}

    monkeypatch.setattr(evaluate, "run", fake)
    config = ReproduceConfig(out=tmp_path, trials=2, only_methods=("monolithic",), videos=False, progress=False)
    _models(tmp_path, ("monolithic",))
    first = eval_stage(config, "marker_cap")
    assert calls == ["monolithic"] and first[0]["inputs"]["trials"] == 2
    assert eval_stage(config, "marker_cap") == first and calls == ["monolithic"]  # reused
    (tmp_path / "models" / "marker_cap" / "monolithic" / "model.safetensors").write_bytes(b"retrained")
    again = eval_stage(config, "marker_cap")
    assert calls == ["monolithic"] * 2 and again[0]["mean"] == pytest.approx(0.5)
    kept = list((tmp_path / "eval" / "stale").glob("*.json"))
    assert [json.loads(p.read_text())["mean"] for p in kept] == [0.25]  # the old result, not lost


def test_a_model_and_a_cut_acting_set_are_stale_when_their_dataset_is_collected_again(tmp_path):
    config = ReproduceConfig(out=tmp_path)
    data = tmp_path / "data" / "marker_cap"
    data.mkdir(parents=True)
    for name, n in (("acting_40", 40), ("keypoint", 30)):
        (data / f"{name}.done").write_text(json.dumps({"items": n, "wall_s": 1.0}))
    cut = next(i for i in collect_items(config, "marker_cap") if i.name == "acting")
    assert cut.dataset == "acting_40" and set(item_inputs(tmp_path, cut)["datasets"]) == {"acting_40"}
    keypoint = next(i for i in train_items(config, "marker_cap") if i.name == "keypoint")
    done_file(tmp_path, cut).write_text(json.dumps({"items": 20, "inputs": item_inputs(tmp_path, cut)}))
    done_file(tmp_path, keypoint).parent.mkdir(parents=True)
    done_file(tmp_path, keypoint).write_text("{}")
    inputs_file(tmp_path, keypoint).write_text(json.dumps({"inputs": item_inputs(tmp_path, keypoint)}))
    assert is_done(tmp_path, cut) and is_done(tmp_path, keypoint)
    (data / "acting_40.done").write_text(json.dumps({"items": 40, "wall_s": 2.0}))  # collected again
    assert not is_done(tmp_path, cut) and is_done(tmp_path, keypoint)
    (data / "keypoint.done").write_text(json.dumps({"items": 30, "wall_s": 2.0}))
    assert not is_done(tmp_path, keypoint)


def test_the_run_collects_the_keypoint_set_of_its_preset():
    def images(preset):
        items = collect_items(ReproduceConfig(preset=preset), "pepper_grinder")
        return next(i.count for i in items if i.name == "keypoint")

    assert (images("quick"), images("paper"), images("tiny")) == (60, 30, 6)  # TaskSpec.keypoint_images


def test_pi_a_s_selection_is_made_again_when_its_candidates_change(tmp_path, monkeypatch):
    from buds.pipeline import reproduce
    from buds.pipeline.plan import SELECT_KIND

    config = ReproduceConfig(out=tmp_path, only_methods=("buds",), acting_seeds=2, progress=False)
    items = train_items(config, "marker_cap")
    select = next(i for i in items if i.kind == SELECT_KIND)
    _models(tmp_path, ("keypoint", "grasp", "restab", "acting_seed0", "acting_seed1", "acting"))
    for item in items:  # every training finished, and the selection made, with these inputs
        done_file(tmp_path, item).write_text("{}")
        inputs_file(tmp_path, item).write_text(json.dumps({"inputs": item_inputs(tmp_path, item)}))
    assert set(item_inputs(tmp_path, select)["models"]) == {"acting_seed0", "acting_seed1"}
    assert all(is_done(tmp_path, i) for i in items)
    assert not is_done(tmp_path, next(i for i in train_items(ReproduceConfig(out=tmp_path, acting_seeds=3),
                                                            "marker_cap") if i.kind == SELECT_KIND))  # fmt: skip
    fewer = ReproduceConfig(out=tmp_path, only_methods=("buds",), acting_seeds=2, selection_trials=5)
    assert not is_done(tmp_path, next(i for i in train_items(fewer, "marker_cap") if i.kind == SELECT_KIND))
    candidate = tmp_path / "models" / "marker_cap" / "acting_seed1"
    (candidate / "model.safetensors").write_bytes(b"trained again")
    assert not is_done(tmp_path, select) and is_done(tmp_path, items[0])
    selected = []
    monkeypatch.setattr(reproduce, "_select_acting", lambda config, item, progress: selected.append(item.name))
    reproduce.train_stage(config, "marker_cap", {})  # no ConfigError: the old selection is set aside, not in the way
    assert selected == ["acting"]
    kept = tmp_path / "models" / "marker_cap" / "stale" / "acting.0"
    assert (kept / "selection.json").exists() and (kept / "model.safetensors").read_bytes() == b"acting"
