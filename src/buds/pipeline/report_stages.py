"""The report's "Where the time goes": every stage item's wall and CPU time from ``results.json``'s ``stages``,
and, from ``--profile``, the share of each category (physics, rendering, ...) inside each stage kind."""

from __future__ import annotations

from buds.pipeline.items import STAGES
from buds.pipeline.profile import CATEGORY_NAMES


def _min(seconds: float | None) -> str:
    return "—" if seconds is None else f"{seconds / 60:.1f}"


def _cores(record: dict) -> str:
    wall, cpu = record.get("wall_s"), record.get("cpu_s")
    return "—" if cpu is None or not wall else f"{cpu / wall:.2f}"


def stages_table(stages: dict[str, dict], tasks: tuple[str, ...]) -> str:
    """Markdown: per task its stages (this run's wall and CPU minutes, cores kept busy = CPU / wall), each stage's
    items beneath it, then the stage totals and the whole run. A reused item shows the time recorded when an
    earlier run made it, marked *reused*."""
    lines = [
        "| Stage / item | Wall min | CPU min | Cores busy | Note |",
        "|---|---|---|---|---|",
    ]
    for task in tasks:
        for stage in STAGES:
            total = stages.get(f"{stage}/{task}")
            if total is None:
                continue
            reused = total.get("reused", 0)
            note = f"{total.get('items', 0)} items" + (f", {reused} reused" if reused else "")
            lines.append(
                f"| **{stage} {task}** | {_min(total['wall_s'])} | {_min(total['cpu_s'])} | {_cores(total)} | {note} |"
            )
            prefix = f"{stage}/{task}/"
            for key, record in stages.items():
                if key.startswith(prefix):
                    note = "reused (time when made)" if record.get("reused") else ""
                    lines.append(
                        f"| {key[len(prefix) :]} | {_min(record['wall_s'])} | {_min(record.get('cpu_s'))} | "
                        f"{_cores(record)} | {note} |"
                    )
    for key in (*STAGES, "all"):
        if key in stages:
            r = stages[key]
            lines.append(
                f"| **{'whole run' if key == 'all' else key + ', all tasks'}** | **{_min(r['wall_s'])}** | "
                f"**{_min(r['cpu_s'])}** | {_cores(r)} | {r.get('items', 0)} items, {r.get('reused', 0)} reused |"
            )
    return "\n".join(lines)


def profile_table(profile: dict) -> str:
    """Markdown: per stage kind, the seconds and share of each category in the profiled pieces; then each
    piece."""
    used = [c for c in CATEGORY_NAMES if any(s.get(c, 0) > 0.0005 for s in profile["stages"].values())]
    lines = ["| Stage | " + " | ".join(used) + " | Profiled s |", "|---" * (len(used) + 2) + "|"]
    for stage, cats in profile["stages"].items():
        total = sum(cats.values()) or 1.0
        cells = [f"{100 * cats.get(c, 0) / total:.0f} %" for c in used]
        lines.append(f"| **{stage}** | " + " | ".join(cells) + f" | {total:.1f} |")
    for key, unit in profile["units"].items():
        total = sum(unit["categories"].values()) or 1.0
        cells = [f"{100 * unit['categories'].get(c, 0) / total:.0f} %" for c in used]
        lines.append(f"| {key} ({unit['what']}) | " + " | ".join(cells) + f" | {total:.1f} |")
    return "\n".join(lines)


def time_section(results: dict, tasks: tuple[str, ...]) -> str:
    """The "Where the time goes" section, or "" for results without ``stages``."""
    if "stages" not in results:
        return ""
    text = f"""## Where the time goes
This run's wall and CPU minutes per stage and item (CPU includes the worker and training processes; cores
busy = CPU / wall, {results.get("jobs", 1)} training(s) side by side). Machine-readable: `results.json`, `"stages"`.

{stages_table(results["stages"], tasks)}
"""
    if "profile" in results:
        text += f"""
Inside the stages (`--profile`): cProfile on one collection episode per dataset kind, a few training steps per
model and one evaluation trial per method, each function's time given to a category (see
`buds.pipeline.profile`). Shares of the profiled time; cProfile inflates Python calls against C work (MuJoCo,
torch), so the Python-heavy categories read high.

{profile_table(results["profile"])}
"""
    return text
