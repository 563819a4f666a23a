"""The stage items of a ``buds reproduce`` run, in the order it runs them: each dataset collection, each model
training, each evaluation row. The progress display, ``--dry-run``, the estimates and ``results.json``'s
``stages`` all count and name the same list."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from buds.pipeline.plan import Row, datasets_for, models_for, rows_for

if TYPE_CHECKING:
    from buds.pipeline.reproduce import ReproduceConfig

STAGES = ("collect", "train", "eval")
ACTING_SUBSET = "acting"  # the 20-demo set, cut from acting_40 (no collection of its own)


def dataset_size(preset: str, n: int) -> int:
    """Items of a dataset: the paper's ``n``, or ``max(2, n // 10)`` in the tiny smoke test (acting_40: 4)."""
    return n if preset != "tiny" else max(2, n // 10)


@dataclass(frozen=True)
class StageItem:
    """One unit of work of a stage.

    Attributes:
        stage: ``collect``, ``train`` or ``eval``.
        task: the task.
        name: the dataset name, model folder or evaluation row (``method__variant[__start]``).
        kind: the collection kind (``subset`` for the acting set cut from acting_40), training kind or method.
        count: items to collect or trials to run; 0 for a model.
        row: the evaluation row (``eval`` items only).
    """

    stage: str
    task: str
    name: str
    kind: str
    count: int = 0
    row: Row | None = None

    @property
    def key(self) -> str:
        """``stage/task/name``: the item's name in ``results.json``'s ``stages``."""
        return f"{self.stage}/{self.task}/{self.name}"

    @property
    def label(self) -> str:
        """``train marker_cap/acting``: how the progress display names it."""
        return f"{self.stage} {self.task}/{self.name}"


def collect_items(config: ReproduceConfig, task: str) -> list[StageItem]:
    """The datasets of ``task`` (and the acting set cut from acting_40 when a method acts with a learned policy)."""
    items = [
        StageItem("collect", task, name, kind, dataset_size(config.preset, n))
        for name, (kind, n) in datasets_for(task, config.only_methods).items()
    ]
    if any(i.name == "acting_40" for i in items):
        items.append(StageItem("collect", task, ACTING_SUBSET, "subset", dataset_size(config.preset, 20)))
    return items


def train_items(config: ReproduceConfig, task: str) -> list[StageItem]:
    """The models of ``task``; ``kind`` is the training kind, ``name`` the run folder."""
    return [StageItem("train", task, name, kind) for name, (kind, _) in models_for(task, config.only_methods).items()]


def eval_items(config: ReproduceConfig, task: str) -> list[StageItem]:
    """The evaluation rows of ``task`` (only the chosen methods' when ``config.only_methods`` is set)."""
    return [
        StageItem("eval", task, row.key[len(task) + 2 :], row.method, config.n_trials, row)
        for row in rows_for(task)
        if not config.only_methods or row.method in config.only_methods
    ]


def stage_items(config: ReproduceConfig) -> list[StageItem]:
    """Every item of the run, in order: per task its collections, then its trainings, then its evaluations."""
    items: list[StageItem] = []
    for task in config.task_list:
        items += collect_items(config, task) + train_items(config, task) + eval_items(config, task)
    return items


def done_file(out: Path, item: StageItem) -> Path:
    """The file whose presence marks ``item`` finished (a rerun reuses it)."""
    if item.stage == "collect":
        return out / "data" / item.task / f"{item.name}.done"
    if item.stage == "train":
        return out / "models" / item.task / item.name / "metrics.json"
    return out / "eval" / f"{item.task}__{item.name}.json"


def record_file(out: Path, item: StageItem) -> Path:
    """The file that holds ``item``'s recorded ``wall_s`` (and ``cpu_s``, since they are recorded)."""
    if item.stage == "train":
        return out / "models" / item.task / item.name / "wall_s.json"
    return done_file(out, item)
