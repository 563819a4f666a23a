"""What ``buds reproduce`` collects, trains and evaluates per task, and the paper's figures to compare with."""

from __future__ import annotations

from dataclasses import dataclass

from buds.errors import UnknownNameError
from buds.sim.task import task_class, task_names

DEFAULT_TASK = "marker_cap"
BENCHMARK = "benchmark"  # the tag of the tasks ``buds reproduce`` runs (:attr:`buds.sim.task.Task.tags`)


def benchmark_tasks() -> tuple[str, ...]:
    """The tasks ``buds reproduce --task all`` runs: every registered task tagged ``benchmark``, in order."""
    return tuple(task_names(BENCHMARK))


def check_task(task: str) -> str:
    """``task`` if it is a benchmark task; else an error listing the valid ones."""
    if task not in benchmark_tasks():
        raise UnknownNameError("task", task, benchmark_tasks())
    return task


def starts_of(task: str) -> tuple[str, ...]:
    """The start conditions evaluated for ``task``: its own, or ``("",)`` (one row, no start) if it has none."""
    return task_class(task).starts or ("",)


# Dataset name -> (collection kind, n). ``acting`` is the first 20 demos of ``acting_40``.
DATASETS = {
    "acting_40": ("acting", 40),
    "keypoint": ("keypoint", 30),
    "grasp": ("grasp", 30),
    "restab": ("restab", 20),
    "stabilizer": ("stabilizer", 20),
    "bimanual": ("bimanual", 20),
}
# Model folder -> (training kind, dataset name).
MODELS = {
    "keypoint": ("keypoint", "keypoint"),
    "grasp": ("grasp", "grasp"),
    "restab": ("restab", "restab"),
    "acting": ("acting", "acting"),
    "acting_40": ("acting", "acting_40"),
    "bc_stabilizer": ("bc-stabilizer", "stabilizer"),
    "monolithic": ("monolithic", "bimanual"),
}


def models_for(task: str, methods: tuple[str, ...] = ()) -> dict[str, tuple[str, str]]:
    """:data:`MODELS` of ``task``: no ``grasp`` model when its actor holds its tool from the start (Cut Vegetable);
    with ``methods``, only the models those methods load (:data:`buds.evaluation.methods.MODEL_PARTS`)."""
    from buds.evaluation.methods import ABLATIONS, MODEL_PARTS, OPTIONAL_PARTS, ORACLE_METHODS

    models = {k: v for k, v in MODELS.items() if not (k == "grasp" and task_class(task).actor_pregrasped)}
    if methods:
        needed = {part for m in methods for part in MODEL_PARTS[m]}
        # An actor that may need to grasp first: every stabilize-and-act method with a learned f^g.
        no_grasp = {"monolithic", *ORACLE_METHODS, *(m for m, part in ABLATIONS.items() if part == "grasp")}
        if any(m not in no_grasp for m in methods):
            needed |= set(OPTIONAL_PARTS)
        models = {k: v for k, v in models.items() if k in needed}
    return models


def datasets_for(task: str, methods: tuple[str, ...] = ()) -> dict[str, tuple[str, int]]:
    """:data:`DATASETS` the models of :func:`models_for` train on (``acting`` is cut from ``acting_40``)."""
    used = {dataset for _, dataset in models_for(task, methods).values()}
    return {k: v for k, v in DATASETS.items() if k in used or (k == "acting_40" and "acting" in used)}


@dataclass(frozen=True)
class Row:
    """One evaluation: a method on a task's variant and start condition."""

    task: str
    method: str
    variant: str = "train"
    start: str = ""

    @property
    def key(self) -> str:
        return "__".join(p for p in (self.task, self.method, self.variant, self.start) if p)


def rows_for(task: str) -> list[Row]:
    """The paper's Table 1 and Table 2 rows for ``task`` (plus the oracle upper bound, Monolithic and the
    component ablation: BUDS with one part replaced by its oracle).

    The task's tags say which: ``no_restable`` adds the No-Restable rows (the paper evaluates it on Jacket Zip and
    Cut Vegetable), ``ood`` the out-of-distribution rows of Table 2 on the first start condition.
    """
    from buds.evaluation.methods import ABLATIONS

    tags = task_class(check_task(task)).tags
    starts = starts_of(task)
    rows: list[Row] = []
    for start in starts:
        rows.append(Row(task, "oracle", start=start))
        rows.append(Row(task, "buds", start=start))
        rows.append(Row(task, "bc-stabilizer", start=start))
        if "no_restable" in tags:
            rows.append(Row(task, "no-restable", start=start))
    rows.append(Row(task, "monolithic", start=starts[0]))
    # BUDS with one part replaced by its oracle, on the first start (no f^g when the actor starts holding its tool).
    for method, part in ABLATIONS.items():
        if not (part == "grasp" and task_class(task).actor_pregrasped):
            rows.append(Row(task, method, start=starts[0]))
    if "ood" in tags:  # Table 2: out-of-distribution objects
        start = starts[0]
        rows += [
            Row(task, "buds", "easy", start),
            Row(task, "buds", "hard", start),
            Row(task, "buds-40demo", "hard", start),
        ]
    return rows


FAILURE_LABELS = ("stabilize_point", "acting", "restabilize", "grasp")  # the paper's w_s, pi^a, f^r, G
