"""Draw docs/results.png from the README's Table 1, so the chart shows what the table says.

The README's rows come from several runs (each task's row names its commit), so there is no one ``results.json``
to draw them from; the table is their one record. Run after editing the table:

    python docs/make_results_chart.py            # writes docs/results.png
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

from buds.pipeline.plan import benchmark_tasks, starts_of
from buds.pipeline.report import bar_chart, row_title

ROOT = Path(__file__).resolve().parent.parent
COLUMNS = ("bc-stabilizer", "no-restable", "buds", "monolithic", "oracle")  # Table 1's order after the task
CELL = re.compile(r"\*{0,2}(\d+(?:\.\d+)?) ± (\d+)")
TRIALS = re.compile(r"(\d+) trials")


def table1_rows(readme: str, default_trials: int = 10) -> list[dict]:
    """Rows (``task``, ``start``, ``method``, ``mean``, ``std``, ``trials``) of the README's Table 1.

    A cell naming ``N trials`` gives its own count, else a task cell naming one gives the row's, else
    ``default_trials``; a ``—`` cell is no row.

    Raises:
        ValueError: the README has no Table 1 (a ``| Task | BC-Stabilizer |`` header) or a task it does not know.
    """
    lines = readme.splitlines()
    header = next((i for i, line in enumerate(lines) if line.startswith("| Task | BC-Stabilizer |")), None)
    if header is None:
        raise ValueError("README.md has no Table 1 (a line starting '| Task | BC-Stabilizer |')")
    titles = {row_title(t, s): (t, s) for t in benchmark_tasks() for s in starts_of(t)}
    rows = []
    for line in lines[header + 2 :]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        label = cells[0] if cells[0] in titles else re.sub(r"\s*\([^()]*\)$", "", cells[0])  # "(20 trials, ...)"
        if label not in titles:
            raise ValueError(f"Table 1 row {cells[0]!r}: not one of {sorted(titles)}")
        task, start = titles[label]
        count = TRIALS.search(cells[0])
        for method, cell in zip(COLUMNS, cells[1:], strict=False):
            m = CELL.match(cell)
            if m is None:
                continue
            own = TRIALS.search(cell)
            n = int(own.group(1)) if own else int(count.group(1)) if count else default_trials
            rows.append({"task": task, "start": start, "variant": "train", "method": method,
                         "mean": float(m.group(1)) / 100, "std": float(m.group(2)) / 100,
                         "trials": [None] * n})  # fmt: skip
    return rows


def main() -> int:
    rows = table1_rows((ROOT / "README.md").read_text())
    tasks = tuple(dict.fromkeys(r["task"] for r in rows))
    bar_chart(rows, tasks, ROOT / "docs" / "results.png")
    print(f"docs/results.png: {len(rows)} bars from README.md's Table 1")
    return 0


if __name__ == "__main__":
    sys.exit(main())
