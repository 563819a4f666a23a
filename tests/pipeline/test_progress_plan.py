"""The pipeline's progress line, its estimates, ``--dry-run`` and the profiler's attribution: fast, no simulation."""

import io
import json

import pytest

from buds.cli.main import main
from buds.pipeline.estimate import Estimate, estimate_items, makespan
from buds.pipeline.items import stage_items
from buds.pipeline.profile import attribute, category_of
from buds.pipeline.progress import PipelineProgress, clock_text, progress_line
from buds.pipeline.reproduce import ReproduceConfig


def test_progress_line_format():
    line = progress_line(7, 31, "train marker_cap/acting", 12 * 60 + 3, 41 * 60)
    assert line == "[reproduce 7/31 · train marker_cap/acting · 12:03 elapsed · ~41 min left]"
    assert progress_line(1, 2, "eval t/x", 3725, 20).endswith("· 1:02:05 elapsed · <1 min left]")
    assert "time left unknown" in progress_line(1, 2, "x", 0, None)
    assert clock_text(-1) == "0:00"


def test_progress_prints_a_line_per_started_item_counting_reused_ones_and_nothing_when_off(tmp_path):
    config = ReproduceConfig(preset="tiny", out=tmp_path / "nothing", only_methods=("oracle",), progress=False)
    items = stage_items(config)
    assert [i.key for i in items] == ["eval/marker_cap/oracle__train"]  # the oracle needs no data and no model
    config = ReproduceConfig(preset="tiny", out=tmp_path / "nothing", only_methods=("buds",))
    items = stage_items(config)
    estimates = {i.key: Estimate(60.0, "built-in") for i in items}
    stream = io.StringIO()
    progress = PipelineProgress(items, estimates, stream=stream)
    progress.reuse(items[0])
    progress.start(items[1])
    progress.finish(items[1], 120.0)  # twice its estimate: what is left is expected to take twice as long too
    progress.start(items[2])
    lines = stream.getvalue().splitlines()
    assert lines[0].startswith(f"[reproduce 2/{len(items)} · {items[1].label} · 0:00 elapsed · ~{len(items) - 1} min")
    assert lines[1].startswith(f"[reproduce 3/{len(items)} · {items[2].label} · ")
    assert lines[1].endswith(f"~{2 * (len(items) - 2)} min left]")
    assert progress.made == {items[1].key}
    quiet = io.StringIO()
    off = PipelineProgress(items, estimates, enabled=False, stream=quiet)
    off.start(items[0])
    off.finish(items[0])
    off.done()
    assert quiet.getvalue() == ""


def test_estimates_use_the_recorded_time_of_a_finished_item_and_like_items_of_the_folder(tmp_path):
    config = ReproduceConfig(preset="tiny", out=tmp_path, only_methods=("buds",))
    (tmp_path / "data" / "marker_cap").mkdir(parents=True)
    (tmp_path / "data" / "marker_cap" / "keypoint.done").write_text(json.dumps({"items": 3, "wall_s": 9.0}))
    estimates = estimate_items(config, stage_items(config))
    assert estimates["collect/marker_cap/keypoint"] == Estimate(9.0, "recorded")
    assert estimates["collect/marker_cap/grasp"].source == "built-in"
    assert estimates["train/marker_cap/acting"].source == "built-in"  # no results.json: no preset to match
    assert makespan([5, 4, 3, 3, 1], 2) == 8 and makespan([5, 4], 1) == 9


def test_built_in_estimates_give_every_row_that_runs_buds_loop_buds_rate(tmp_path):
    from buds.pipeline.estimate import EVAL_S_PER_TRIAL

    config = ReproduceConfig(("cut_vegetable",), "quick", tmp_path / "new", trials=20, workers=2, demos=(5,))
    estimates = estimate_items(config, stage_items(config))
    per_trial = {k.split("/")[-1]: e.seconds * 2 / 20 for k, e in estimates.items() if k.startswith("eval/")}
    buds = EVAL_S_PER_TRIAL["buds"]
    assert per_trial["buds__train"] == per_trial["buds+oracle-restab__train"] == per_trial["buds-5demo__train"] == buds
    # No-Restable is BUDS's loop without f^r (Cut Vegetable: 29.4 s a trial against BUDS's 32.0), not a 3-s default.
    assert per_trial["no-restable__train"] == EVAL_S_PER_TRIAL["no-restable"] > 0.8 * buds
    assert per_trial["oracle__train"] == EVAL_S_PER_TRIAL["oracle"]


def test_built_in_collection_estimates_use_a_tasks_own_rates_where_it_has_them(tmp_path):
    from buds.pipeline.estimate import COLLECT_S_PER_ITEM, COLLECT_S_PER_ITEM_BY_TASK

    config = ReproduceConfig(("marker_cap", "jacket_zip"), "quick", tmp_path / "new", only_methods=("buds",))
    estimates = estimate_items(config, stage_items(config))
    mc, jz = estimates["collect/marker_cap/grasp"], estimates["collect/jacket_zip/grasp"]
    assert mc.seconds == 30 * COLLECT_S_PER_ITEM["grasp"]
    assert jz.seconds == 30 * COLLECT_S_PER_ITEM_BY_TASK["jacket_zip"]["grasp"] > 10 * mc.seconds  # cloth settling
    assert jz.source == mc.source == "built-in"


def test_dry_run_prints_the_plan_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "never"
    assert main(["reproduce", "--task", "marker_cap", "--preset", "quick", "--out", str(out), "--dry-run"]) == 0
    text = capsys.readouterr().out
    assert not out.exists()
    assert "marker_cap:" in text and "collect (7)" in text and "train (7)" in text
    assert "acting_40" in text and "40 items (acting)" in text and "kind bc-stabilizer" in text
    assert "oracle__train" in text and "10 trials" in text and "[built-in]" in text
    assert text.strip().splitlines()[-2].startswith("total: ~")


def test_profile_gives_each_function_a_category_and_the_rest_to_its_callers():
    mj_step = ("~", 0, "<built-in method mujoco._functions.mj_step>")
    env_step = ("/x/buds/sim/env.py", 1, "step")
    render = ("/x/buds/sim/renderer.py", 62, "render")
    helper = ("/x/numpy/core.py", 5, "copy")
    root = ("/x/buds/runtime/loop.py", 1, "run")
    # (cc, nc, tt, ct, callers{caller: (cc, nc, tt, ct)})
    stats = {
        root: (1, 1, 1.0, 10.0, {}),
        env_step: (5, 5, 0.5, 6.0, {root: (5, 5, 0.5, 6.0)}),
        mj_step: (50, 50, 2.5, 2.5, {env_step: (50, 50, 2.5, 2.5)}),
        render: (5, 5, 1.0, 3.0, {env_step: (5, 5, 1.0, 3.0)}),
        # copy: 1.5 s called from render, 0.5 s from the loop -> 75 % rendering, 25 % other
        helper: (10, 10, 2.0, 2.0, {render: (5, 5, 1.5, 1.5), root: (5, 5, 0.5, 0.5)}),
    }
    seconds = attribute(stats)
    assert seconds["physics"] == pytest.approx(2.5)
    assert seconds["rendering"] == pytest.approx(1.0 + 1.5)
    assert seconds["other"] == pytest.approx(1.0 + 0.5 + 0.5)
    assert sum(seconds.values()) == pytest.approx(sum(v[2] for v in stats.values()))
    assert category_of("/v/torch/nn/modules/module.py", "_call_impl") == "model forward"
    assert category_of("/v/h5py/_hl/dataset.py", "__setitem__") == "HDF5"
    assert category_of("/v/buds/sim/ik.py", "solve") == "IK"


def test_dry_run_lists_the_demos_curve_and_a_bad_count_is_a_usage_error(tmp_path, capsys):
    out = tmp_path / "never"
    argv = ["reproduce", "--preset", "quick", "--out", str(out), "--methods", "oracle", "--dry-run"]
    assert main([*argv, "--demos", "40,5,20"]) == 0
    text = capsys.readouterr().out
    assert not out.exists()
    assert "5 items (first of acting_40)" in text and "buds-5demo__train" in text
    assert (
        "curve, BUDS success against demos N: 5 → buds-5demo__train, 20 → buds__train, 40 → buds-40demo__train" in text
    )
    assert text.count("kind acting ") == 3  # acting, acting_40, acting_5: each once
    for bad, why in (("5,41", "demos 41: each N must be a whole number from 1 to 40"), ("5,x", "'x' is not a whole"),
                     ("", "'': give comma-separated numbers")):  # fmt: skip
        assert main([*argv, "--demos", bad]) == 2
        assert f"argument --demos: {why}" in capsys.readouterr().err


def test_a_training_on_other_demos_is_estimated_between_the_20_and_40_demo_ones(tmp_path):
    config = ReproduceConfig(preset="quick", out=tmp_path, only_methods=("oracle",), demos=(5, 20, 30, 40))
    estimates = estimate_items(config, stage_items(config))
    low, high = (estimates[f"train/marker_cap/{m}"].seconds for m in ("acting", "acting_40"))
    assert estimates["train/marker_cap/acting_30"].seconds == pytest.approx((low + high) / 2)
    assert estimates["train/marker_cap/acting_5"].seconds < low
    assert estimates["eval/marker_cap/buds-5demo__train"] == estimates["eval/marker_cap/buds__train"]  # BUDS's loop


def test_time_left_scales_by_the_finished_items_only_once_they_were_expected_to_take_a_minute(tmp_path):
    config = ReproduceConfig(preset="tiny", out=tmp_path / "nothing", only_methods=("buds",), progress=False)
    items = stage_items(config)
    first, rest = items[0], items[1:]
    estimates = {first.key: Estimate(1.0, "built-in"), **{i.key: Estimate(100.0, "built-in") for i in rest}}
    progress = PipelineProgress(items, estimates, enabled=False)
    progress.start(first)
    progress.finish(first, wall_s=20.0)  # 20 times its 1 s estimate: too little to judge the rest by
    assert progress.left_s() == pytest.approx(100.0 * len(rest))
    second = rest[0]
    progress.start(second)
    progress.finish(second, wall_s=202.0)  # 222 s for 101 s expected: the rest is scaled by 2.2
    assert progress.left_s() == pytest.approx(100.0 * (len(rest) - 1) * 222.0 / 101.0)
