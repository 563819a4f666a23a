"""The report's time and latency tables, from stage records on disk."""

import json

from buds.pipeline.report import latency_table, time_table
from buds.pipeline.times import stage_times


def test_stage_times_sum_per_task_and_the_table_totals_them(tmp_path):
    for task, collect, train, ev in (("marker_cap", 60, 120, 30), ("pepper_grinder", 6, 12, 3)):
        (tmp_path / "data" / task).mkdir(parents=True)
        (tmp_path / "data" / task / "keypoint.done").write_text(json.dumps({"wall_s": collect}))
        (tmp_path / "data" / task / "acting.done").write_text(json.dumps({"items": 20}))  # no wall time: 0
        for model in ("acting", "restab"):
            (tmp_path / "models" / task / model).mkdir(parents=True)
            (tmp_path / "models" / task / model / "wall_s.json").write_text(json.dumps({"wall_s": train / 2}))
        (tmp_path / "eval").mkdir(exist_ok=True)
        (tmp_path / "eval" / f"{task}__buds__train.json").write_text(json.dumps({"task": task, "wall_s": ev}))
    times = stage_times(tmp_path)
    assert times["marker_cap"] == {"collect_s": 60, "train_s": 120, "eval_s": 30}
    assert times["pepper_grinder"] == {"collect_s": 6, "train_s": 12, "eval_s": 3}
    table = time_table(times, ("pepper_grinder", "marker_cap", "cut_vegetable"))
    assert "| Marker Cap | 1.0 | 2.0 | 0.5 | 3.5 |" in table
    assert "| Cut Vegetable | 0.0 | 0.0 | 0.0 | 0.0 |" in table  # not run yet: zeros, not a crash
    assert table.splitlines()[-1] == "| All | **1.1** | **2.2** | **0.6** | **3.9** |"


def test_latency_table_lists_buds_rows_only():
    rows = [
        {"task": "marker_cap", "variant": "train", "start": "", "method": "buds",
         "latency_ms": {"median": 12.34, "p95": 20.0}},
        {"task": "marker_cap", "variant": "hard", "start": "", "method": "buds-40demo",
         "latency_ms": {"median": 6.0, "p95": 9.0}},
        {"task": "marker_cap", "variant": "train", "start": "", "method": "oracle",
         "latency_ms": {"median": 0.1, "p95": 0.2}},
        {"task": "jacket_zip", "variant": "easy", "start": "clean", "method": "buds",
         "latency_ms": {"median": None, "p95": None}},
    ]  # fmt: skip
    lines = latency_table(rows).splitlines()
    assert lines[2] == "| Marker Cap | train | — | buds | 12.3 | 20.0 |"
    assert lines[3].startswith("| Marker Cap | hard | — | buds-40demo |")
    assert lines[4] == "| Jacket Zip | easy | clean | buds | — | — |"  # every trial ended before acting
    assert len(lines) == 5  # the oracle's row is not a BUDS decision
