"""What ``buds reproduce`` collects, trains and evaluates per task, and the paper's figures to compare with."""

from __future__ import annotations

from dataclasses import dataclass

from buds.errors import UnknownNameError

TASKS = ("pepper_grinder", "jacket_zip", "marker_cap", "cut_vegetable")
DEFAULT_TASK = "marker_cap"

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


def _pregrasped(task: str) -> bool:
    from buds.sim.task import make_task

    return make_task(task).actor_pregrasped


def datasets_for(task: str) -> dict[str, tuple[str, int]]:
    """:data:`DATASETS` of ``task``: no ``grasp`` set when its actor holds its tool from the start (Cut Vegetable)."""
    return {k: v for k, v in DATASETS.items() if not (k == "grasp" and _pregrasped(task))}


def models_for(task: str) -> dict[str, tuple[str, str]]:
    """:data:`MODELS` of ``task`` whose dataset it has."""
    have = datasets_for(task)
    return {k: v for k, v in MODELS.items() if v[1] in have or v[1] == "acting"}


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
    """The paper's Table 1 and Table 2 rows for ``task`` (plus the oracle upper bound and Monolithic)."""
    if task not in TASKS:
        raise UnknownNameError("task", task, TASKS)
    starts = ("clean", "occluded") if task == "jacket_zip" else ("",)
    rows: list[Row] = []
    for start in starts:
        rows.append(Row(task, "oracle", start=start))
        rows.append(Row(task, "buds", start=start))
        rows.append(Row(task, "bc-stabilizer", start=start))
        if task in ("jacket_zip", "cut_vegetable"):  # the paper evaluates No-Restable only there
            rows.append(Row(task, "no-restable", start=start))
    rows.append(Row(task, "monolithic", start=starts[0]))
    if task != "pepper_grinder":  # Table 2: out-of-distribution objects
        start = starts[0]
        rows += [
            Row(task, "buds", "easy", start),
            Row(task, "buds", "hard", start),
            Row(task, "buds-40demo", "hard", start),
        ]
    return rows


# The paper's real-robot figures (success %, ± std), Table 1 and Table 2.
PAPER_TABLE1 = {
    ("pepper_grinder", ""): {"bc-stabilizer": (39.9, 21), "no-restable": None, "buds": (100.0, 0)},
    ("jacket_zip", "clean"): {"bc-stabilizer": (28.2, 24), "no-restable": (58.8, 39), "buds": (72.1, 18)},
    ("jacket_zip", "occluded"): {"bc-stabilizer": (21.6, 17), "no-restable": (51.1, 37), "buds": (55.7, 37)},
    ("marker_cap", ""): {"bc-stabilizer": (0.0, 0), "no-restable": None, "buds": (90.1, 16)},
    ("cut_vegetable", ""): {"bc-stabilizer": (15.0, 17), "no-restable": (46.6, 28), "buds": (66.8, 24)},
}
PAPER_TABLE1_FAILURES = {  # w_s, pi^a, f^r, G
    ("pepper_grinder", ""): (0, 0, 0, 0),
    ("jacket_zip", "clean"): (0, 3, 3, 1),
    ("jacket_zip", "occluded"): (1, 2, 1, 2),
    ("marker_cap", ""): (1, 2, 0, 0),
    ("cut_vegetable", ""): (2, 4, 0, 3),
}
PAPER_TABLE2 = {  # easy, hard, 40-demo hard, failures (w_s, pi^a, f^r, G) over 20 trials
    "jacket_zip": ((62.3, 40), (28.8, 27), (23.1, 25), (10, 3, 0, 2)),
    "marker_cap": ((60.0, 14), (53.3, 39), (56.7, 39), (17, 1, 0, 0)),
    "cut_vegetable": ((85.0, 13), (26.6, 26), (30.0, 33), (4, 6, 0, 6)),
}
FAILURE_LABELS = ("stabilize_point", "acting", "restabilize", "grasp")  # the paper's w_s, pi^a, f^r, G
