"""The reproduction report: tables shaped like the paper's Tables 1 and 2, a bar chart, a results file."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from buds.pipeline.plan import FAILURE_LABELS, benchmark_tasks, curve_rows, starts_of
from buds.pipeline.report_stages import time_section
from buds.pipeline.times import STAGE_KEYS, stage_times
from buds.sim.task import task_class
from buds.taskspec import PaperFigures


def row_title(task: str, start: str = "") -> str:
    """A table row's name: the task's title, and its start condition in brackets (``Jacket Zip (Clean)``)."""
    return task_class(task).title + (f" ({start.capitalize()})" if start else "")


def _paper_of(task: str) -> PaperFigures | None:
    return task_class(task).paper


def _find(rows: list[dict], task: str, method: str, variant: str = "train", start: str = "") -> dict | None:
    for r in rows:
        if r["task"] == task and r["method"] == method and r["variant"] == variant and (r.get("start") or "") == start:
            return r
    return None


def _pct(row: dict | None) -> str:
    return "—" if row is None else f"{100 * row['mean']:.1f} ± {100 * row['std']:.0f}"


def _paper(value) -> str:
    return "—" if value is None else f"{value[0]:.1f} ± {value[1]:.0f}"


def _counts(counts: tuple[int, ...] | None) -> str:
    return "—" if counts is None else " / ".join(map(str, counts))


def _failures(row: dict | None) -> str:
    if row is None:
        return "—"
    errors = row["failures"].get("error", 0)  # trials that raised: not one of the paper's four parts
    return " / ".join(str(row["failures"].get(label, 0)) for label in FAILURE_LABELS) + (
        f" (+{errors} error)" if errors else ""
    )


def table1(rows: list[dict], tasks: tuple[str, ...]) -> str:
    """Markdown of Table 1: success (%) ± std per method, ours beside the paper's, and BUDS failure counts."""
    lines = [
        "| Task | BC-Stabilizer | No-Restable | BUDS | Monolithic | Oracle | BUDS failures ŵˢ / πᵃ / fʳ / G |",
        "|---|---|---|---|---|---|---|",
    ]
    for task in tasks:
        figures = _paper_of(task)
        for start in starts_of(task):
            paper = figures.table1.get(start, {}) if figures else {}
            cells = []
            for method in ("bc-stabilizer", "no-restable", "buds"):
                ours = _find(rows, task, method, start=start)
                cells.append(f"{_pct(ours)} (paper {_paper(paper.get(method))})")
            mono = _find(rows, task, "monolithic", start=start)
            oracle = _find(rows, task, "oracle", start=start)
            fails = figures.table1_failures.get(start) if figures else None
            cells += [
                f"{_pct(mono)} (paper {0 if figures else '—'})",
                _pct(oracle),
                f"{_failures(_find(rows, task, 'buds', start=start))} (paper {_counts(fails)})",
            ]
            lines.append(f"| {row_title(task, start)} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def table2(rows: list[dict], tasks: tuple[str, ...]) -> str:
    """Markdown of Table 2: BUDS on out-of-distribution objects, and 40-Demo on the hard ones."""
    lines = [
        "| Task | BUDS Easy | BUDS Hard | 40-Demo Hard | BUDS failures (Easy + Hard) ŵˢ / πᵃ / fʳ / G |",
        "|---|---|---|---|---|",
    ]
    for task in tasks:
        if "ood" not in task_class(task).tags:
            continue
        start = starts_of(task)[0]
        figures = _paper_of(task)
        easy, hard, hard40, fails = figures.table2 if figures and figures.table2 else (None, None, None, None)
        e, h = _find(rows, task, "buds", "easy", start), _find(rows, task, "buds", "hard", start)
        h40 = _find(rows, task, "buds-40demo", "hard", start)
        counts = "—"
        if e is not None and h is not None:
            counts = " / ".join(str(e["failures"].get(k, 0) + h["failures"].get(k, 0)) for k in FAILURE_LABELS)
        lines.append(
            f"| {row_title(task)} | {_pct(e)} (paper {_paper(easy)}) | {_pct(h)} (paper {_paper(hard)}) | "
            f"{_pct(h40)} (paper {_paper(hard40)}) | {counts} (paper {_counts(fails)}) |"
        )
    return "\n".join(lines)


def ablation_table(rows: list[dict], tasks: tuple[str, ...]) -> str:
    """Markdown: BUDS with one learned part replaced by its oracle, per task on its first start; the part whose
    oracle gains the most is the one that holds the task back."""
    from buds.evaluation.methods import ABLATIONS

    lines = [
        "| Task | BUDS | oracle f^k | oracle f^g | oracle f^r | oracle π^a | all oracle | BUDS failures ŵˢ / πᵃ / fʳ / G |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for task in tasks:
        start = starts_of(task)[0]
        cells = [_pct(_find(rows, task, "buds", start=start))]
        cells += [_pct(_find(rows, task, method, start=start)) for method in ABLATIONS]
        cells += [_pct(_find(rows, task, "oracle", start=start)), _failures(_find(rows, task, "buds", start=start))]
        lines.append(f"| {row_title(task, start)} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def trials_per_row(rows: list[dict]) -> str:
    """``"10 trials"``, or the range (``"10–20 trials"``) where the rows differ."""
    counts = sorted({len(r["trials"]) for r in rows}) or [0]
    return f"{counts[0]} trials" if len(counts) == 1 else f"{counts[0]}–{counts[-1]} trials"


def bar_chart(rows: list[dict], tasks: tuple[str, ...], path: Path) -> None:
    """Success ± std per task (and start) and method, on the training objects."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    methods = ("oracle", "buds", "no-restable", "bc-stabilizer", "monolithic")
    groups = [(t, s) for t in tasks for s in starts_of(t)]
    fig, ax = plt.subplots(figsize=(max(6, 2.2 * len(groups)), 3.6), dpi=110)
    width = 0.8 / len(methods)
    for k, method in enumerate(methods):
        means, stds = [], []
        for task, start in groups:
            r = _find(rows, task, method, start=start)
            means.append(np.nan if r is None else 100 * r["mean"])
            stds.append(0 if r is None else 100 * r["std"])
        x = np.arange(len(groups)) + (k - len(methods) / 2 + 0.5) * width
        ax.bar(x, means, width, yerr=stds, capsize=2, label=method)
    labelled = False
    for i, (task, start) in enumerate(groups):
        figures = _paper_of(task)
        paper = figures.table1.get(start, {}).get("buds") if figures else None
        if paper is not None:
            ax.plot([i - 0.4, i + 0.4], [paper[0]] * 2, "k--", lw=1, label=None if labelled else "paper BUDS")
            labelled = True
    ax.set_xticks(np.arange(len(groups)), [row_title(t, s) for t, s in groups], fontsize=8)
    ax.set_ylabel("task progress (%)")
    ax.set_ylim(0, 125)  # room above the 100 % bars for the legend
    ax.set_yticks(range(0, 101, 20))
    ax.legend(fontsize=7, ncol=6, loc="upper center")
    shown = [r for t, s in groups for m in methods if (r := _find(rows, t, m, start=s)) is not None]
    ax.set_title(f"buds reproduce: success on the training objects ({trials_per_row(shown)} per bar)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def demo_curve(rows: list[dict], tasks: tuple[str, ...], demos: tuple[int, ...]) -> dict[str, list[dict]]:
    """``results.json``'s ``"demos"``: per task, per N of ``demos``, the BUDS row with π^a on the first N demos
    (:func:`buds.pipeline.plan.curve_rows`) as ``{"demos", "method", "start", "mean", "std", "trials",
    "failures"}``; ``mean`` and ``std`` are None for a row not evaluated."""
    curve: dict[str, list[dict]] = {}
    for task in tasks:
        points = curve.setdefault(task, [])
        for n, row in zip(demos, curve_rows(task, demos), strict=True):
            r = _find(rows, task, row.method, row.variant, row.start)
            points.append(
                {
                    "demos": n,
                    "method": row.method,
                    "start": row.start,
                    "mean": None if r is None else r["mean"],
                    "std": None if r is None else r["std"],
                    "trials": 0 if r is None else len(r["trials"]),
                    "failures": {} if r is None else r["failures"],
                }
            )
    return curve


def demos_table(points: list[dict]) -> str:
    """Markdown: one task's curve, a line per N (success % ± std, trials, BUDS failure counts)."""
    lines = ["| Demos N | Method | Success % | Trials | BUDS failures ŵˢ / πᵃ / fʳ / G |", "|---|---|---|---|---|"]
    for p in points:
        row = None if p["mean"] is None else p
        lines.append(f"| {p['demos']} | {p['method']} | {_pct(row)} | {p['trials']} | {_failures(row)} |")
    return "\n".join(lines)


def demos_chart(curve: dict[str, list[dict]], tasks: tuple[str, ...], path: Path) -> None:
    """BUDS success ± std against the number of demonstrations π^a trained on, a line per task (and its start)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.6), dpi=110)
    demos: set[int] = set()
    for task in tasks:
        points = [p for p in curve.get(task, ()) if p["mean"] is not None]
        if not points:
            continue
        demos |= {p["demos"] for p in points}
        ax.errorbar(
            [p["demos"] for p in points],
            [100 * p["mean"] for p in points],
            yerr=[100 * p["std"] for p in points],
            marker="o",
            capsize=3,
            label=row_title(task, points[0]["start"]),
        )
    ax.set_xscale("log")  # 5, 10, 20, 40: evenly spaced
    ax.set_xticks(sorted(demos), [str(n) for n in sorted(demos)])
    ax.minorticks_off()
    ax.set_xlabel(r"demonstrations $\pi^a$ trained on (the first N of acting_40)")
    ax.set_ylabel("task progress (%)")
    ax.set_ylim(0, 105)
    ax.legend(fontsize=7)
    ax.set_title("buds reproduce: BUDS success against the number of demonstrations", fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def demos_section(results: dict, tasks: tuple[str, ...]) -> str:
    """The report's "BUDS success against the number of demonstrations" (``--demos``), or "" without a curve."""
    curve = results.get("demos")
    if not curve:
        return ""
    tables = "\n\n".join(f"### {row_title(task)}\n{demos_table(curve[task])}" for task in tasks if task in curve)
    tiny = (
        " The tiny preset cuts each set to max(2, N // 10) demos, as it does every dataset."
        if results["preset"] == "tiny"
        else ""
    )
    return f"""## BUDS success against the number of demonstrations
BUDS with π^a trained on the first N demonstrations of acting_40 (`--demos`; N = 20 is the `buds` row of Table 1,
N = 40 the 40-Demo model of Table 2), on the training objects and the first start condition; every other part is
the same. As in every dataset, about 10 % of the N demos (at least one from N = 2 on) are π^a's validation
episodes, not trained on.{tiny}

{tables}

![demos](demos.png)

"""


def selection_section(results: dict, tasks: tuple[str, ...]) -> str:
    """The report's "π^a chosen by rollouts" (``--acting-seeds`` > 1), or "" when no π^a was selected."""
    chosen = results.get("selection") or {}
    lines = []
    for task in (t for t in tasks if t in chosen):
        record = chosen[task]
        cells = ", ".join(
            f"{Path(c['candidate']).name} {100 * c['mean']:.1f} %"
            + (" (kept)" if c["candidate"] == record["chosen"] else "")
            for c in record["candidates"]
        )
        method = record.get("method", "buds")
        after = (
            f" — in `{method}`: f^r trains after this selection, on the kept π^a's rollouts" if method != "buds" else ""
        )
        lines.append(f"- {row_title(task)}: {cells}{after}")
    if not lines:
        return ""
    first, stop = chosen[next(t for t in tasks if t in chosen)]["seeds"]
    return f"""## π^a chosen by rollouts
π^a trained once per seed (`--acting-seeds`); each candidate ran in BUDS, every other part the same, on the
selection seeds {first}–{stop - 1}, which no row of this report uses. The `buds` rows use the kept one
(`models/<task>/acting/selection.json`).

{chr(10).join(lines)}

"""


def time_table(times: dict[str, dict[str, float]], tasks: tuple[str, ...]) -> str:
    """Markdown: minutes of collection, training and evaluation per task (summed finished stages), and the total."""
    lines = ["| Task | Collection | Training | Evaluation | Total |", "|---|---|---|---|---|"]
    total = dict.fromkeys(STAGE_KEYS, 0.0)
    for task in tasks:
        t = times.get(task, dict.fromkeys(STAGE_KEYS, 0.0))
        for k in total:
            total[k] += t[k]
        cells = [f"{t[k] / 60:.1f}" for k in total] + [f"{sum(t.values()) / 60:.1f}"]
        lines.append(f"| {row_title(task)} | " + " | ".join(cells) + " |")
    cells = [f"**{total[k] / 60:.1f}**" for k in total] + [f"**{sum(total.values()) / 60:.1f}**"]
    lines.append("| All | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def latency_table(rows: list[dict]) -> str:
    """Markdown: BUDS decision latency (median and p95 ms per step) per evaluated BUDS row ("—": no step ran)."""
    lines = ["| Task | Objects | Start | Method | Median ms | p95 ms |", "|---|---|---|---|---|---|"]
    for r in rows:
        if r["method"].startswith("buds"):
            lat = [r["latency_ms"][k] for k in ("median", "p95")]
            cells = " | ".join("—" if x is None else f"{x:.1f}" for x in lat)
            lines.append(
                f"| {row_title(r['task'])} | {r['variant']} | {r.get('start') or '—'} | {r['method']} | {cells} |"
            )
    return "\n".join(lines)


def write_report(out: Path, results: dict) -> None:
    """``report.md`` and ``success.png`` (and ``demos.png`` with a ``"demos"`` curve) in ``out`` from a
    ``results.json`` object."""
    rows = results["rows"]
    tasks = tuple(t for t in benchmark_tasks() if t in results["tasks"])
    bar_chart(rows, tasks, out / "success.png")
    if results.get("demos"):
        demos_chart(results["demos"], tasks, out / "demos.png")
    text = f"""# buds reproduce — preset `{results["preset"]}`

Success is the fraction of the task completed (the paper's metric), mean ± std over the trials of each row, in %;
our figure first, the paper's real-robot figure in brackets. Failure counts use the oracles' attribution:
ŵˢ = stabilized outside the valid region, πᵃ = acting policy, fʳ = a missed or spurious restabilize, G = a failed grasp.

## Table 1 — the four tasks
{table1(rows, tasks)}

## Table 2 — out-of-distribution objects
{table2(rows, tasks) if any("ood" in task_class(t).tags for t in tasks) else "(no task with out-of-distribution objects was run)"}

![success](success.png)

## BUDS with one part replaced by its oracle
Each column swaps exactly one learned part for its oracle (f^k and f^g: the oracle pixel, deprojected with depth;
fʳ: the oracle's "restabilize needed"; πᵃ: the scripted expert); "—": not run, or no such part (a pre-grasped tool).

{ablation_table(rows, tasks)}

{demos_section(results, tasks)}{selection_section(results, tasks)}## Time
This run took {results["wall_s"] / 60:.1f} min; stages finished by earlier runs were reused. Minutes per stage, each
summed over the stage's finished parts whichever run made them (what one run from scratch takes):

{time_table(stage_times(out), tasks)}

{time_section(results, tasks)}
## BUDS decision latency
Per step: restab classifier + acting policy, plus the keypoint model when restabilizing.

{latency_table(rows)}

Rollout videos: `videos/<task>__<method>.mp4`. Every row's trials, seeds and failure labels: `eval/*.json`.
"""
    (out / "report.md").write_text(text)
