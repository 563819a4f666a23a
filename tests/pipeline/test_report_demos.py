"""The report's data-efficiency curve (``buds reproduce --demos``), from fabricated evaluation rows."""

import json

from buds.pipeline.report import demo_curve, write_report


def _row(task, method, mean, start="", failures=None):
    return {"task": task, "method": method, "variant": "train", "start": start, "mean": mean, "std": 0.1,
            "trials": [{}] * 10, "failures": failures or {"acting": 3}, "latency_ms": {"median": 1.0, "p95": 2.0}}  # fmt: skip


def test_the_curve_takes_each_ns_buds_row_on_the_first_start_and_the_report_tables_and_plots_it(tmp_path):
    rows = [
        _row("marker_cap", "buds-5demo", 0.1),
        _row("marker_cap", "buds", 0.4),
        _row("marker_cap", "buds-40demo", 0.6),
        _row("jacket_zip", "buds", 0.5, "clean"),
        _row("jacket_zip", "buds", 0.0, "occluded"),  # not the curve's start
        _row("jacket_zip", "buds-40demo", 0.7, "clean"),
    ]
    curve = demo_curve(rows, ("jacket_zip", "marker_cap"), (5, 20, 40))
    assert [(p["demos"], p["method"], p["mean"]) for p in curve["marker_cap"]] == [
        (5, "buds-5demo", 0.1), (20, "buds", 0.4), (40, "buds-40demo", 0.6),
    ]  # fmt: skip
    assert [p["mean"] for p in curve["jacket_zip"]] == [None, 0.5, 0.7]  # N = 5 not evaluated there
    assert curve["marker_cap"][0]["trials"] == 10 and curve["jacket_zip"][0]["trials"] == 0
    results = {"preset": "quick", "tasks": ["marker_cap", "jacket_zip"], "wall_s": 60.0, "rows": rows, "demos": curve}
    write_report(tmp_path, json.loads(json.dumps(results)))  # as read back from results.json
    report = (tmp_path / "report.md").read_text()
    assert "## BUDS success against the number of demonstrations" in report and "![demos](demos.png)" in report
    assert "| 5 | buds-5demo | 10.0 ± 10 | 10 | 0 / 3 / 0 / 0 |" in report
    assert "| 5 | buds-5demo | — | 0 | — |" in report  # Jacket Zip's missing row
    assert report.index("### Jacket Zip") < report.index("### Marker Cap")  # the benchmark's order
    assert (tmp_path / "demos.png").stat().st_size > 1000


def test_a_report_without_a_curve_has_no_curve_section(tmp_path):
    results = {"preset": "quick", "tasks": ["marker_cap"], "wall_s": 1.0, "rows": [_row("marker_cap", "buds", 0.4)]}
    write_report(tmp_path, results)
    assert "number of demonstrations" not in (tmp_path / "report.md").read_text()
    assert not (tmp_path / "demos.png").exists()
