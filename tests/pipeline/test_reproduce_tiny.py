"""The whole pipeline, tiny: collect a few demonstrations, train a few steps, evaluate two trials, report."""

import json
from dataclasses import replace

import pytest

from buds.pipeline.reproduce import ReproduceConfig, run

pytestmark = pytest.mark.slow


def test_reproduce_tiny_end_to_end_and_rerun_reuses_stages(tmp_path):
    out = tmp_path / "rep"
    config = ReproduceConfig(
        tasks=("marker_cap",),
        preset="tiny",
        out=out,
        workers=1,
        videos=True,
        only_methods=("oracle", "buds", "monolithic"),
        progress=False,
        demos=(10, 20, 40),  # the curve: one model more (acting_10), acting and acting_40 as they are
    )
    results = run(config)
    rows = {(r["method"], r["variant"]): r for r in results["rows"]}
    assert set(rows) == {
        ("oracle", "train"),
        ("buds", "train"),
        ("monolithic", "train"),
        ("buds", "easy"),
        ("buds", "hard"),
        ("buds-10demo", "train"),
        ("buds-40demo", "train"),
    }  # Table 2's out-of-distribution rows come with the method; the curve's 20-demo row is buds's
    for r in rows.values():
        assert len(r["trials"]) == 2 and 0.0 <= r["mean"] <= 1.0
        assert set(r["failures"]) >= {"stabilize_point", "restabilize", "grasp", "acting"}
    assert rows[("oracle", "train")]["mean"] > 0.6  # the oracle upper bound works through the runtime
    trained = {p.name for p in (out / "models" / "marker_cap").iterdir() if (p / "model.safetensors").exists()}
    assert trained == {"keypoint", "grasp", "restab", "acting", "monolithic", "acting_10", "acting_40"}  # only these
    report = (out / "report.md").read_text()
    assert "Table 1" in report and "Marker Cap" in report and "90.1" in report  # the paper's figure beside ours
    assert (out / "success.png").stat().st_size > 1000
    assert json.loads((out / "results.json").read_text())["preset"] == "tiny"
    curve = results["demos"]["marker_cap"]
    assert [(p["demos"], p["method"], p["trials"]) for p in curve] == [
        (10, "buds-10demo", 2), (20, "buds", 2), (40, "buds-40demo", 2),
    ]  # fmt: skip
    assert "## BUDS success against the number of demonstrations" in report and (out / "demos.png").exists()
    assert (out / "videos" / "marker_cap__buds.mp4").stat().st_size > 1000
    # Every item's wall and CPU seconds, the totals per task and stage, per stage and of the whole run.
    stages = results["stages"]
    items = {"collect/marker_cap/keypoint", "collect/marker_cap/acting", "train/marker_cap/acting",
             "train/marker_cap/monolithic", "eval/marker_cap/buds__train", "eval/marker_cap/oracle__train"}  # fmt: skip
    totals = {"collect/marker_cap", "train/marker_cap", "eval/marker_cap", "collect", "train", "eval", "all"}
    assert items | totals <= set(stages)
    assert all(stages[k]["wall_s"] > 0 and stages[k]["cpu_s"] > 0 and not stages[k]["reused"] for k in items | totals)
    assert stages["train/marker_cap/acting"]["cpu_s"] > 0.1  # measured in its own training process
    assert stages["all"]["items"] == len([k for k in stages if k.count("/") == 2]) and stages["all"]["reused"] == 0
    assert "## Where the time goes" in report and "| **train marker_cap** |" in report
    # A rerun reuses every finished stage: nothing is collected, trained or evaluated again.
    stamp = (out / "models" / "marker_cap" / "acting" / "model.safetensors").stat().st_mtime
    again = run(config)
    assert (out / "models" / "marker_cap" / "acting" / "model.safetensors").stat().st_mtime == stamp
    made = again["stages"]["train/marker_cap/acting"]
    assert made["reused"] and made["wall_s"] == stages["train/marker_cap/acting"]["wall_s"]  # the time when made
    assert again["stages"]["all"]["reused"] == again["stages"]["all"]["items"]
    # --profile: one trial of the oracle under cProfile, its time by category.
    profiled = run(replace(config, only_methods=("oracle",), demos=(), profile=True))["profile"]
    assert set(profiled["units"]) == {"eval/marker_cap/oracle__train"}
    assert profiled["stages"]["eval"]["physics"] > 0 and profiled["stages"]["eval"]["rendering"] > 0
    assert "Inside the stages" in (out / "report.md").read_text()


def test_reproduce_tiny_selects_pi_a_among_its_seeds_by_rollouts(tmp_path):
    out = tmp_path / "rep"
    config = ReproduceConfig(
        tasks=("marker_cap",), preset="tiny", out=out, workers=1, videos=False, only_methods=("buds",),
        progress=False, acting_seeds=2,
    )  # fmt: skip
    results = run(config)
    models = out / "models" / "marker_cap"
    record = json.loads((models / "acting" / "selection.json").read_text())
    names = [c["candidate"].rsplit("/", 1)[-1] for c in record["candidates"]]
    assert names == ["acting_seed0", "acting_seed1"] and record["trials"] == 2 and record["seeds"] == [101000, 101002]
    chosen = record["chosen"].rsplit("/", 1)[-1]
    best = max(record["candidates"], key=lambda c: c["mean"])["mean"]
    assert record["candidates"][names.index(chosen)]["mean"] == best
    kept = (models / "acting" / "model.safetensors").read_bytes()
    assert kept == (models / chosen / "model.safetensors").read_bytes()  # the buds rows ran with the kept one
    assert (models / "acting_seed0" / "model.safetensors").read_bytes() != (
        models / "acting_seed1" / "model.safetensors"
    ).read_bytes()  # two seeds, two policies
    assert results["selection"]["marker_cap"]["chosen"] == record["chosen"]
    assert "## π^a chosen by rollouts" in (report := (out / "report.md").read_text())
    assert "selection seeds 101000–101001" in report and f"{chosen} " in report
    assert results["stages"]["train/marker_cap/acting"]["wall_s"] > 0
    again = run(config)  # reused: neither trained nor selected again
    assert again["stages"]["train/marker_cap/acting"]["reused"]
    assert [k for k, v in again["stages"].items() if k.count("/") == 2 and not v["reused"]] == []  # selection too


def test_an_acting_model_trained_without_selection_is_not_overwritten(tmp_path):
    from buds.errors import ConfigError
    from buds.pipeline.reproduce import train_stage

    config = ReproduceConfig(tasks=("marker_cap",), preset="tiny", out=tmp_path, only_methods=("buds",),
                             progress=False, acting_seeds=2)  # fmt: skip
    plain = tmp_path / "models" / "marker_cap" / "acting"
    plain.mkdir(parents=True)
    (plain / "metrics.json").write_text("{}")
    with pytest.raises(ConfigError, match="without selection"):
        train_stage(config, "marker_cap", {})
    assert (plain / "metrics.json").read_text() == "{}"
