"""The report's bar chart: its title says how many trials its bars hold."""

from buds.pipeline.report import bar_chart, trials_per_row


def _row(method: str, trials: int) -> dict:
    return {"task": "marker_cap", "variant": "train", "start": "", "method": method, "mean": 0.5, "std": 0.1,
            "trials": [{"seed": s} for s in range(trials)]}  # fmt: skip


def test_trials_per_row_gives_the_count_or_its_range():
    assert trials_per_row([_row("buds", 20), _row("oracle", 20)]) == "20 trials"
    assert trials_per_row([_row("buds", 20), _row("oracle", 10)]) == "10–20 trials"


def test_bar_chart_writes_a_png(tmp_path):
    bar_chart([_row("buds", 20), _row("oracle", 10)], ("marker_cap",), tmp_path / "success.png")
    assert (tmp_path / "success.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
