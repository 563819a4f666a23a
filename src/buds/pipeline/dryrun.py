"""``buds reproduce --dry-run``: the plan of a run (per task its datasets, models and evaluation rows) with the
expected time of each item and stage, and nothing written."""

from __future__ import annotations

from typing import TYPE_CHECKING

from buds.pipeline.estimate import estimate_items, makespan
from buds.pipeline.items import STAGES, StageItem, stage_items
from buds.pipeline.plan import SELECT_KIND, curve_rows
from buds.pipeline.progress import clock_text

if TYPE_CHECKING:
    from buds.pipeline.reproduce import ReproduceConfig

SOURCE_MARK = {"recorded": "done, reused", "previous run": "from a like item in --out", "built-in": "built-in"}


def _what(config: ReproduceConfig, item: StageItem) -> str:
    if item.stage == "collect":
        return f"{item.count} items" + (" (first of acting_40)" if item.kind == "subset" else f" ({item.kind})")
    if item.kind == SELECT_KIND:
        return f"π^a of {config.acting_seeds} seeds, {config.n_selection_trials} trials each"
    if item.stage == "train":
        return f"kind {item.kind}"
    return f"{item.count} trials"


def plan_text(config: ReproduceConfig) -> str:
    """The plan as text: a line per item (what, ~minutes, the estimate's source), a total per stage, the rows of
    the ``--demos`` curve, and the whole run (a stage's trainings side by side count as ``config.jobs`` at a
    time)."""
    items = stage_items(config)
    estimates = estimate_items(config, items)
    lines = [
        f"buds reproduce --preset {config.preset} --out {config.out}: {len(items)} items, "
        f"{config.jobs} training(s) side by side, {config.workers} evaluation worker(s)"
    ]
    run_s = 0.0
    for task in config.task_list:
        lines.append(f"{task}:")
        for stage in STAGES:
            mine = [i for i in items if i.task == task and i.stage == stage]
            if not mine:
                continue
            todo = [estimates[i.key].seconds for i in mine if not estimates[i.key].reused and i.kind != SELECT_KIND]
            after = [estimates[i.key].seconds for i in mine if not estimates[i.key].reused and i.kind == SELECT_KIND]
            wall = makespan(todo, config.jobs if stage == "train" else 1) + sum(after)  # selection: after them
            run_s += wall
            lines.append(f"  {stage} ({len(mine)}): ~{clock_text(wall)} to run")
            for item in mine:
                est = estimates[item.key]
                lines.append(
                    f"    {item.name:<36} {_what(config, item):<30} ~{clock_text(est.seconds):>7}  [{SOURCE_MARK[est.source]}]"
                )
        if config.demos:
            rows = curve_rows(task, config.demos)
            points = [f"{n} → {row.key[len(task) + 2 :]}" for n, row in zip(config.demos, rows, strict=True)]
            lines.append(f"  curve, BUDS success against demos N: {', '.join(points)}")
    lines.append(f"total: ~{clock_text(run_s)} (h:mm:ss) to run; nothing was written")
    if any(e.source == "built-in" for e in estimates.values()):
        lines.append(
            "built-in: rates measured on a 2-core CPU, mostly on Marker Cap (Jacket Zip's collection on its own; "
            "buds.pipeline.estimate); other tasks differ and evaluation takes longer the further trials get"
        )
    return "\n".join(lines)
