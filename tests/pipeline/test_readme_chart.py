"""docs/make_results_chart.py reads every row of the README's Table 1 (the chart docs/results.png is drawn from)."""

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _module():
    spec = importlib.util.spec_from_file_location("make_results_chart", ROOT / "docs" / "make_results_chart.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_task_and_start_of_the_readme_table_has_its_buds_and_oracle_bars():
    rows = _module().table1_rows((ROOT / "README.md").read_text())
    groups = {(r["task"], r["start"]) for r in rows if r["method"] == "buds"}
    assert groups == {("pepper_grinder", ""), ("jacket_zip", "clean"), ("jacket_zip", "occluded"),
                      ("marker_cap", ""), ("cut_vegetable", "")}  # fmt: skip
    assert all(0.0 <= r["mean"] <= 1.0 and len(r["trials"]) in (10, 20) for r in rows)


def test_a_row_names_its_trial_count_and_a_dash_is_no_bar():
    table = (
        "| Task | BC-Stabilizer | No-Restable | BUDS | Monolithic | Oracle | failures |\n|---|---|---|---|---|---|---|\n"
        "| Marker Cap (20 trials, `abc1234`) | 0.0 ± 0 (paper 0.0 ± 0) | — (paper —) | **73.3 ± 33** (paper 90.1 ± 16) "
        "| 0.0 ± 0 | 100.0 ± 0 | 0 / 10 / 0 / 0 |\n"
    )
    rows = _module().table1_rows(table)
    assert [r["method"] for r in rows] == ["bc-stabilizer", "buds", "monolithic", "oracle"]
    buds = rows[1]
    assert (buds["mean"], buds["std"], len(buds["trials"])) == (pytest.approx(0.733), pytest.approx(0.33), 20)


def test_a_cell_naming_its_own_trial_count_overrides_the_rows():
    table = (
        "| Task | BC-Stabilizer | No-Restable | BUDS | Monolithic | Oracle | failures |\n|---|---|---|---|---|---|---|\n"
        "| Marker Cap (20 trials, `abc1234`) | 0.0 ± 0, `29921a8`, 10 trials (paper 0.0 ± 0) | — (paper —) "
        "| 73.3 ± 33 (paper 90.1 ± 16) | 0.0 ± 0 | 100.0 ± 0 | 0 / 8 / 0 / 2 |\n"
    )
    counts = {r["method"]: len(r["trials"]) for r in _module().table1_rows(table)}
    assert counts == {"bc-stabilizer": 10, "buds": 20, "monolithic": 20, "oracle": 20}


def test_no_table_is_a_clear_error():
    with pytest.raises(ValueError, match="no Table 1"):
        _module().table1_rows("# a README without results\n")
