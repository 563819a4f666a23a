"""Wall time of each finished stage of a ``buds reproduce`` output folder, per task."""

from __future__ import annotations

import json
from pathlib import Path

STAGE_KEYS = ("collect_s", "train_s", "eval_s")  # :func:`stage_times` per task


def stage_times(out: Path) -> dict[str, dict[str, float]]:
    """Wall seconds of each finished stage under ``out``, per task: ``{task: {collect_s, train_s, eval_s}}``.

    Every stage records its own wall time when it finishes, so the sums add up work done across reruns: what a run
    from scratch would take when the stages run one after another.
    """
    times: dict[str, dict[str, float]] = {}

    def add(task: str, stage: str, seconds: float) -> None:
        times.setdefault(task, dict.fromkeys(STAGE_KEYS, 0.0))[stage] += seconds

    for done in (out / "data").glob("*/*.done"):
        add(done.parent.name, "collect_s", json.loads(done.read_text()).get("wall_s", 0.0))
    for wall in (out / "models").glob("*/*/wall_s.json"):
        add(wall.parent.parent.name, "train_s", json.loads(wall.read_text())["wall_s"])
    for ev in (out / "eval").glob("*.json"):
        row = json.loads(ev.read_text())
        add(row["task"], "eval_s", row.get("wall_s", 0.0))
    return times


def item_record(out: Path, item) -> dict | None:
    """The recorded ``{"wall_s", "cpu_s"}`` of a finished :class:`~buds.pipeline.items.StageItem` under ``out``
    (``cpu_s`` None where a run before CPU times were recorded made it), or None if it is not finished."""
    from buds.pipeline.items import is_done, record_file

    if not is_done(out, item):
        return None
    path = record_file(out, item)
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError):
        record = {}
    return {"wall_s": float(record.get("wall_s", 0.0)), "cpu_s": record.get("cpu_s")}
