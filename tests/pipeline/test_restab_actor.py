"""f^r on π^a's rollouts: ``buds reproduce`` collects restab rollouts in which the trained (and selected) π^a acts,
joins them to the scripted ones and trains f^r on both (``TaskSpec.restab_actor_rollouts``)."""

import json
from pathlib import Path

import h5py
import numpy as np
import pytest

from buds import keys
from buds.data.restab import RestabSetWriter, read_restab_set, write_restab_union
from buds.data.validate import validate
from buds.errors import ConfigError, DatasetError
from buds.pipeline.items import (
    collect_items,
    done_file,
    inputs_file,
    is_done,
    item_inputs,
    set_aside,
    stage_items,
    train_items,
)
from buds.pipeline.plan import MIXED, models_for
from buds.pipeline.reproduce import ReproduceConfig, run, train_job_for


def _names(config: ReproduceConfig) -> list[str]:
    return [f"{i.stage} {i.name}" for i in stage_items(config) if i.stage != "eval"]


def test_cut_vegetable_trains_f_r_after_pi_a_is_selected_on_its_rollouts():
    names = _names(ReproduceConfig(tasks=("cut_vegetable",), acting_seeds=2))
    assert names.index("train acting") < names.index("collect restab_actor") < names.index("collect restab_mixed")
    assert names.index("collect restab_mixed") < names.index("train restab") == len(names) - 1
    assert models_for("cut_vegetable")["restab"] == ("restab", MIXED)
    # 0: the scripted rollouts only (the paper); f^r trains with the others, before π^a's selection.
    paper = _names(ReproduceConfig(tasks=("cut_vegetable",), acting_seeds=2, restab_actor_rollouts=0))
    assert "collect restab_actor" not in paper and paper.index("train restab") < paper.index("train acting")
    assert "collect restab_actor" not in _names(ReproduceConfig(tasks=("marker_cap",)))  # the task's own: none
    # A method that loads f^r and not π^a still gets the π^a f^r's rollouts need.
    assert set(models_for("cut_vegetable", ("buds+oracle-acting",))) == {"keypoint", "restab", "acting"}
    with pytest.raises(ConfigError, match="must be ≥ 0"):
        ReproduceConfig(tasks=("cut_vegetable",), restab_actor_rollouts=-1)


@pytest.mark.parametrize(
    ("preset", "rollouts", "overrides", "epochs"),
    [
        ("quick", None, {}, 3),  # 20 scripted + 20 of π^a: half of quick's 6 epochs, the scripted set's steps
        ("quick", 60, {}, 2),  # 20 + 60: 6 / 4, rounded
        ("paper", None, {}, 12),  # 25 / 2, rounded
        ("quick", 0, {}, None),  # the scripted set alone: the preset's own epochs (no override)
        ("quick", None, {"restab": {"epochs": 5}}, 5),  # asked for: as asked
        ("tiny", None, {}, 1),
    ],
)
def test_f_r_on_pi_a_s_rollouts_trains_as_many_steps_as_on_the_scripted_set(preset, rollouts, overrides, epochs):
    config = ReproduceConfig(
        tasks=("cut_vegetable",), preset=preset, out=Path("unused"), restab_actor_rollouts=rollouts,
        overrides=overrides,
    )  # fmt: skip
    item = next(i for i in train_items(config, "cut_vegetable") if i.name == "restab")
    assert train_job_for(config, item).overrides.get("epochs") == epochs


@pytest.mark.parametrize(("preset", "rollouts", "sizes"), [("quick", None, (20, 20, 40)), ("tiny", 2, (2, 2, 4))])
def test_the_union_is_planned_at_the_size_of_its_parts(preset, rollouts, sizes):
    config = ReproduceConfig(tasks=("cut_vegetable",), preset=preset, restab_actor_rollouts=rollouts)
    counts = {i.name: i.count for i in collect_items(config, "cut_vegetable")}
    assert (counts["restab"], counts["restab_actor"], counts[MIXED]) == sizes  # a finished union is not remade


def test_a_replaced_pi_a_makes_its_rollouts_the_union_and_f_r_stale_and_sets_them_aside(tmp_path):
    config = ReproduceConfig(tasks=("cut_vegetable",), out=tmp_path)
    data, models = tmp_path / "data" / "cut_vegetable", tmp_path / "models" / "cut_vegetable"
    late = {i.name: i for i in collect_items(config, "cut_vegetable", after_acting=True)}
    restab = next(i for i in train_items(config, "cut_vegetable", after_acting=True))
    actor, union = late["restab_actor"], late[MIXED]
    assert restab.name == "restab" and restab.dataset == MIXED
    (models / "acting").mkdir(parents=True)
    (models / "acting" / "model.safetensors").write_bytes(b"pi_a one")
    data.mkdir(parents=True)

    def make(item, marker):  # what the stage writes when the item is made: its files, then its inputs
        done = done_file(tmp_path, item)
        if item.stage == "collect":
            done.with_suffix(".hdf5").write_bytes(marker.encode())
            done.write_text(json.dumps({"items": item.count, "wall_s": 1.0, "inputs": item_inputs(tmp_path, item)}))
        else:
            done.parent.mkdir(parents=True, exist_ok=True)
            done.write_text(json.dumps({"marker": marker}))
            inputs_file(tmp_path, item).write_text(json.dumps({"inputs": item_inputs(tmp_path, item)}))

    (data / "restab.done").write_text(json.dumps({"items": 20}))  # the scripted set: no inputs
    for item in (actor, union, restab):
        make(item, "first")
    assert all(is_done(tmp_path, i) for i in (actor, union, restab))
    (models / "acting" / "model.safetensors").write_bytes(b"pi_a two")  # π^a retrained or selected anew
    assert not is_done(tmp_path, actor) and is_done(tmp_path, union) and is_done(tmp_path, restab)
    stale = set_aside(tmp_path, actor)
    assert (stale / "restab_actor.0.hdf5").read_bytes() == b"first" and (stale / "restab_actor.0.done").exists()
    assert not (data / "restab_actor.hdf5").exists() and not is_done(tmp_path, actor)
    make(actor, "second")  # collected again: the union it was part of, then f^r, are stale in turn
    assert is_done(tmp_path, actor) and not is_done(tmp_path, union)
    set_aside(tmp_path, union)
    make(union, "second")
    assert not is_done(tmp_path, restab)
    assert set_aside(tmp_path, restab) == models / "stale"
    assert json.loads((models / "stale" / "restab.0" / "metrics.json").read_text()) == {"marker": "first"}
    make(restab, "second")
    assert all(is_done(tmp_path, i) for i in (actor, union, restab))
    set_aside(tmp_path, actor)  # numbered on: nothing set aside is overwritten
    assert {p.name for p in (data / "stale").glob("restab_actor.*")} == {
        f"restab_actor.{k}.{e}" for k in (0, 1) for e in ("hdf5", "done")
    }
    (inputs_file(tmp_path, restab)).unlink()
    assert is_done(tmp_path, restab)  # a model from before its inputs were stored is reused as it is


def test_unfinished_rollouts_begun_by_another_pi_a_are_not_continued(tmp_path):
    """A stopped run left ``restab_actor.hdf5`` unfinished (no ``.done``), and ``models/<task>/acting`` now holds
    another π^a: the pipeline sets the file aside instead of continuing it with the new π^a."""
    from buds.pipeline.reproduce import _begun_by_another_actor

    config = ReproduceConfig(tasks=("cut_vegetable",), out=tmp_path)
    late = {i.name: i for i in collect_items(config, "cut_vegetable", after_acting=True)}
    acting = tmp_path / "models" / "cut_vegetable" / "acting"
    acting.mkdir(parents=True)
    (acting / "config.json").write_text(json.dumps({"model_sha256": "one"}))
    path = tmp_path / "data" / "cut_vegetable" / "restab_actor.hdf5"
    path.parent.mkdir(parents=True)

    def begun_with(env_args: dict) -> bool:
        with h5py.File(path, "w") as f:
            f.create_group(keys.DATA).attrs[keys.ENV_ARGS] = json.dumps(env_args)
        return _begun_by_another_actor(config, late["restab_actor"], path)

    assert not begun_with({"kind": "restab", "actor": str(acting), "actor_model": "one"})  # the same π^a: go on
    assert begun_with({"kind": "restab", "actor": str(acting), "actor_model": "two"})  # the same folder, another π^a
    assert not begun_with({"kind": "restab", "actor": str(acting)})  # from before the digest was stored: as before
    assert not _begun_by_another_actor(config, late[MIXED], path)  # only π^a's rollouts have an actor
    assert not _begun_by_another_actor(config, late["restab_actor"], tmp_path / "nothing.hdf5")


def _restab_set(path, seeds, cameras=("wrist",), size=(8, 6)):
    with RestabSetWriter(path, cameras, meta={"task": "t"}, calibration={"side": {"fx": 1.0}}) as w:
        for seed in seeds:
            for t in range(3):
                image = np.full((size[1], size[0], 3), seed % 256, np.uint8)
                w.add_step({c: image for c in cameras}, int(t == 2), step=t)
            w.end_episode(seed)


def test_a_union_of_restab_sets_holds_every_rollout_in_order(tmp_path):
    a, b, dst = tmp_path / "a.hdf5", tmp_path / "b.hdf5", tmp_path / "ab.hdf5"
    _restab_set(a, [30000, 30001])
    _restab_set(b, [30002, 30003, 30004])
    assert write_restab_union([a, b], dst) == 5 and validate(dst) == []
    rs = read_restab_set(dst)
    assert list(np.unique(rs.episodes)) == [30000, 30001, 30002, 30003, 30004] and len(rs) == 15
    assert rs.images["wrist"][rs.episodes == 30003][0, 0, 0, 0] == 30003 % 256  # each rollout's own images
    assert list(rs.labels[:3]) == [0, 0, 1] and rs.calibration == {"side": {"fx": 1.0}}
    with h5py.File(dst) as f:
        assert json.loads(f[keys.DATA].attrs["union_of"]) == [
            {"file": "a.hdf5", "rollouts": 2},
            {"file": "b.hdf5", "rollouts": 3},
        ]
        assert int(f[keys.DATA].attrs[keys.TOTAL]) == 15
    other = tmp_path / "other.hdf5"
    _restab_set(other, [30005], cameras=("side",))
    with pytest.raises(DatasetError, match="cameras differ"):
        write_restab_union([a, other], tmp_path / "bad.hdf5")
    assert not (tmp_path / "bad.hdf5").exists() and not list(tmp_path.glob("bad.hdf5.tmp*"))


@pytest.mark.slow
def test_reproduce_tiny_trains_f_r_on_the_selected_pi_a_s_rollouts(tmp_path, monkeypatch):
    """The π^a is a stand-in that acts like the clean expert (a tiny π^a never reaches a restabilize, so its
    rollouts give no frames); which folder it was loaded from is recorded, and it acts from the observation."""
    from buds.collection import episode
    from expert_actor import ExpertLike

    loaded, acted = [], []
    monkeypatch.setattr(episode, "_load_actor", lambda path: loaded.append(path) or ExpertLike(acted))
    out = tmp_path / "rep"
    config = ReproduceConfig(
        tasks=("marker_cap",), preset="tiny", out=out, workers=1, videos=False, only_methods=("buds",),
        progress=False, acting_seeds=2, restab_actor_rollouts=2,
    )  # fmt: skip
    results = run(config)
    data, models = out / "data" / "marker_cap", out / "models" / "marker_cap"
    assert set(loaded) == {str(models / "acting")} and len(acted) > 50  # the kept π^a acted
    record = json.loads((models / "acting" / "selection.json").read_text())
    assert record["method"] == "buds+oracle-restab"  # no f^r yet when π^a is selected
    assert "f^r trains after this selection" in (out / "report.md").read_text()
    with h5py.File(data / "restab_actor.hdf5") as f:
        assert json.loads(f[keys.DATA].attrs[keys.ENV_ARGS])["actor"] == str(models / "acting")
    mixed = read_restab_set(data / "restab_mixed.hdf5")
    assert list(np.unique(mixed.episodes)) == [30000, 30001, 30002, 30003]  # 2 scripted, then 2 of π^a's
    assert validate(data / "restab_mixed.hdf5") == []
    assert json.loads((models / "restab" / "config.json").read_text())["train"]["data"] == str(
        data / "restab_mixed.hdf5"
    )
    stages = results["stages"]
    assert stages["collect/marker_cap/restab_actor"]["wall_s"] > 0 and stages["train/marker_cap/restab"]["wall_s"] > 0
    assert {r["method"] for r in results["rows"]} == {"buds"}
    again = run(config)  # every stage reused, the late ones too
    assert [k for k, v in again["stages"].items() if k.count("/") == 2 and not v["reused"]] == []
    # Another π^a in models/<task>/acting (the candidate not kept): its rollouts, the union and f^r are made
    # again from it, the old ones kept under stale/, and the row that loads them is evaluated again.
    other = next(c["candidate"] for c in record["candidates"] if c["candidate"] != record["chosen"])
    for name in ("model.safetensors", "config.json"):
        (models / "acting" / name).write_bytes((Path(other) / name).read_bytes())
    third = run(config)
    made = [k for k in ("collect/marker_cap/restab_actor", "collect/marker_cap/restab_mixed",
                        "train/marker_cap/restab", "eval/marker_cap/buds__train") if not third["stages"][k]["reused"]]  # fmt: skip
    assert len(made) == 4 and third["stages"]["train/marker_cap/keypoint"]["reused"]
    assert (data / "stale" / "restab_actor.0.hdf5").exists() and (
        models / "stale" / "restab.0" / "metrics.json"
    ).exists()
    assert (out / "eval" / "stale").is_dir() and validate(data / "restab_mixed.hdf5") == []
