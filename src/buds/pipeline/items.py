"""The stage items of a ``buds reproduce`` run, in the order it runs them: each dataset collection, each model
training, each evaluation row. The progress display, ``--dry-run``, the estimates and ``results.json``'s
``stages`` all count and name the same list."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from buds.pipeline.plan import (
    ACTOR_ROLLOUTS,
    AFTER_ACTING,
    MIXED,
    SELECT_KIND,
    SUBSET_SOURCE,
    UNION_KIND,
    UNION_PARTS,
    Row,
    acting_candidates,
    curve_rows,
    datasets_for,
    models_for,
    parts_loaded,
    rows_for,
    subsets_for,
)

if TYPE_CHECKING:
    from buds.pipeline.reproduce import ReproduceConfig

STAGES = ("collect", "train", "eval")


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
        kind: the collection kind (``subset`` for an acting set cut from acting_40), training kind or method.
        count: items to collect or trials to run; 0 for a model, π^a's candidates for its selection.
        row: the evaluation row (``eval`` items only).
        dataset: the dataset a model trains on, or a ``subset`` is cut from (empty for π^a's selection).
        trials: BUDS trials per candidate of π^a's selection (``select`` items only).
    """

    stage: str
    task: str
    name: str
    kind: str
    count: int = 0
    row: Row | None = None
    dataset: str = ""
    trials: int = 0

    @property
    def key(self) -> str:
        """``stage/task/name``: the item's name in ``results.json``'s ``stages``."""
        return f"{self.stage}/{self.task}/{self.name}"

    @property
    def label(self) -> str:
        """``train marker_cap/acting``: how the progress display names it."""
        return f"{self.stage} {self.task}/{self.name}"


def collect_items(config: ReproduceConfig, task: str, after_acting: bool | None = None) -> list[StageItem]:
    """The datasets of ``task``, then the acting sets cut from acting_40 (``acting``, and ``acting_<N>`` per N of
    ``config.demos``) that its models train on. ``after_acting``: only those that need the trained π^a
    (:data:`~buds.pipeline.plan.AFTER_ACTING`: f^r's rollouts of π^a and the set that joins them to the scripted
    ones; True) or only the others (False); None: all, in the order the run makes them."""
    if after_acting is None:
        return collect_items(config, task, False) + collect_items(config, task, True)
    methods, demos, rollouts = config.only_methods, config.demos, config.restab_actor_rollouts
    sizes = {
        name: (kind, dataset_size(config.preset, n))
        for name, (kind, n) in datasets_for(task, methods, demos, rollouts, config.preset).items()
    }
    if MIXED in sizes:  # the union holds its parts, each at its own size (tiny: 2 + 2, not 22 // 10)
        sizes[MIXED] = (UNION_KIND, sum(sizes[part][1] for part in UNION_PARTS))
    items = [StageItem("collect", task, name, kind, n) for name, (kind, n) in sizes.items()]
    items += [
        StageItem("collect", task, name, "subset", dataset_size(config.preset, n), dataset=SUBSET_SOURCE)
        for name, n in subsets_for(task, methods, demos, rollouts).items()
    ]
    return [i for i in items if (i.name in AFTER_ACTING) == after_acting]


def train_items(config: ReproduceConfig, task: str, after_acting: bool | None = None) -> list[StageItem]:
    """The models of ``task``; ``kind`` is the training kind, ``name`` the run folder. ``after_acting``: only the
    models whose dataset needs the trained π^a (f^r on ``restab_mixed``; True) or only the others (False); None:
    all, in the order the run makes them.

    With ``config.acting_seeds`` K > 1, π^a (``acting``) is K candidates, one per training seed
    (``acting_seed0`` ..., kind ``acting``), and then the item ``acting`` of kind ``select``, which keeps the one
    BUDS does best with on the selection seeds (:mod:`buds.evaluation.select`); it comes after every training.
    """
    if after_acting is None:
        return train_items(config, task, False) + train_items(config, task, True)
    models = models_for(task, config.only_methods, config.demos, config.restab_actor_rollouts)
    items, select = [], []
    for name, (kind, dataset) in models.items():
        if (dataset in AFTER_ACTING) != after_acting:
            continue
        if name == "acting" and config.acting_seeds > 1:
            items += [
                StageItem("train", task, c, kind, dataset=dataset) for c in acting_candidates(config.acting_seeds)
            ]
            select.append(
                StageItem("train", task, name, SELECT_KIND, config.acting_seeds, trials=config.n_selection_trials)
            )
        else:
            items.append(StageItem("train", task, name, kind, dataset=dataset))
    return items + select


def eval_items(config: ReproduceConfig, task: str) -> list[StageItem]:
    """The evaluation rows of ``task`` (only the chosen methods' when ``config.only_methods`` is set), then the
    rows of the data-efficiency curve of ``config.demos`` that are not among them (the 20-demo one is ``buds``'s)."""
    rows = [r for r in rows_for(task) if not config.only_methods or r.method in config.only_methods]
    rows += [r for r in curve_rows(task, config.demos) if r not in rows]
    return [StageItem("eval", task, row.key[len(task) + 2 :], row.method, config.n_trials, row) for row in rows]


def stage_items(config: ReproduceConfig) -> list[StageItem]:
    """Every item of the run, in order: per task its collections, then its trainings, then those that need the
    trained π^a (f^r's rollouts of π^a, f^r on them), then its evaluations."""
    items: list[StageItem] = []
    for task in config.task_list:
        for after_acting in (False, True):
            items += collect_items(config, task, after_acting) + train_items(config, task, after_acting)
        items += eval_items(config, task)
    return items


def done_file(out: Path, item: StageItem) -> Path:
    """The file whose presence marks ``item`` finished (a rerun reuses it)."""
    if item.stage == "collect":
        return out / "data" / item.task / f"{item.name}.done"
    if item.stage == "train":
        from buds.evaluation.select import SELECTION_FILE

        return out / "models" / item.task / item.name / (SELECTION_FILE if item.kind == SELECT_KIND else "metrics.json")
    return out / "eval" / f"{item.task}__{item.name}.json"


def row_inputs(out: Path, item: StageItem) -> dict:
    """What an evaluation row's result depends on beyond the code: its trial count and a digest of each model
    it loads (``models/<task>/<part>``: ``model.safetensors`` and ``config.json``), as stored in its JSON
    (``"inputs"``). A row whose inputs changed since (a π^a replaced by ``--acting-seeds``, a retrained part,
    another ``--trials``) is evaluated again."""
    digests = {}
    for part in parts_loaded(item.kind):
        folder = out / "models" / item.task / part
        if (folder / "model.safetensors").exists():
            digests[part] = _model_digest(folder)
    return {"trials": item.count, "models": digests}


def item_inputs(out: Path, item: StageItem) -> dict | None:
    """What ``item``'s result depends on beyond the code and its settings, where that is something an earlier item
    of the run makes and a rerun may have remade: an evaluation row's :func:`row_inputs`; f^r's rollouts of π^a
    (:data:`~buds.pipeline.plan.ACTOR_ROLLOUTS`): the π^a that acted (``models/<task>/acting``); a set cut from
    ``acting_40``, the set joining f^r's scripted rollouts to π^a's, and every model: the datasets they were made
    from (a digest of each one's ``.done``, unique to one collection; a dataset collected again, to another size
    say, remakes what was made from it); π^a's selection: its candidates (``acting_seed<k>``) and its trials per
    candidate (a selection from before they were stored is made again). None for every
    other item (a dataset the run collects): it is reused while its done file exists and holds the items the plan
    asks for."""
    data = out / "data" / item.task
    if item.stage == "eval":
        return row_inputs(out, item)
    if item.stage == "collect" and item.name == ACTOR_ROLLOUTS:
        return {"models": {"acting": _model_digest(out / "models" / item.task / "acting")}}
    if item.stage == "collect" and item.kind == UNION_KIND:
        return {"datasets": {name: _digest(data / f"{name}.done") for name in UNION_PARTS}}
    if item.stage == "train" and item.kind == SELECT_KIND:
        folder = out / "models" / item.task
        return {"models": {c: _model_digest(folder / c) for c in acting_candidates(item.count)}, "trials": item.trials}
    if item.dataset:  # a set cut from another, or a model
        return {"datasets": {item.dataset: _digest(data / f"{item.dataset}.done")}}
    return None


def inputs_file(out: Path, item: StageItem) -> Path:
    """The JSON file whose ``"inputs"`` hold the :func:`item_inputs` ``item`` was made with: a dataset's ``.done``,
    an evaluation row's JSON, a model's ``inputs.json`` (its ``metrics.json`` is the trainer's)."""
    if item.stage == "train":
        return out / "models" / item.task / item.name / "inputs.json"
    return done_file(out, item)


def set_aside(out: Path, item: StageItem) -> Path:
    """Move a finished ``item`` whose inputs changed out of the way, into a ``stale/`` folder beside it, so that
    it is made again and nothing is lost: a dataset's ``.hdf5`` and ``.done``, a model's run folder, an evaluation
    row's JSON, each numbered (``restab_actor.0.hdf5``, ``restab.1``, ...); returns the stale folder."""
    if item.stage == "train":
        paths = [out / "models" / item.task / item.name]
    elif item.stage == "collect":
        done = done_file(out, item)
        paths = [done.with_suffix(".hdf5"), done]
    else:
        paths = [done_file(out, item)]
    stale = paths[0].parent / "stale"
    stale.mkdir(exist_ok=True)
    stem = paths[0].name if item.stage == "train" else paths[0].stem
    number = len({p.name.split(".")[1] for p in stale.glob(f"{stem}.*") if p.name.split(".")[0] == stem})
    for path in paths:
        if path.exists():
            path.rename(stale / f"{stem}.{number}{'' if item.stage == 'train' else path.suffix}")
    return stale


def _model_digest(folder: Path) -> str:
    """A model folder's :func:`_digest` (``model.safetensors`` and ``config.json``; a missing model: empty)."""
    return _digest(folder / "model.safetensors", folder / "config.json")


_DIGESTS: dict[tuple, str] = {}


def _digest(*files: Path) -> str:
    """sha256 of the files' bytes (missing ones count as empty), cached per path, size and mtime."""
    stats = tuple((str(f), *((s.st_size, s.st_mtime_ns) if (s := _stat(f)) else (0, 0))) for f in files)
    if stats not in _DIGESTS:
        h = hashlib.sha256()
        for f in files:
            h.update(f.read_bytes() if f.exists() else b"")
        _DIGESTS[stats] = h.hexdigest()[:16]
    return _DIGESTS[stats]


def _stat(path: Path):
    try:
        return path.stat()
    except OSError:
        return None


def is_done(out: Path, item: StageItem) -> bool:
    """``item`` is finished and a rerun may reuse it: its :func:`done_file` exists and its :func:`item_inputs`,
    where it has any, are those it was made with (an item from before they were stored is reused as it is)."""
    done = done_file(out, item)
    if not done.exists():
        return False
    if item.stage == "collect" and _items_of(done) not in (None, item.count):
        return False  # collected to another size (a task's keypoint_images, the preset): made again
    wanted = item_inputs(out, item)
    if wanted is None:
        return True
    path = inputs_file(out, item)
    if not path.exists() and item.stage == "train":
        return True  # a model from before its inputs were stored
    try:
        made = json.loads(path.read_text()).get("inputs")
    except (OSError, ValueError):
        return False
    return made is None or made == wanted


def _items_of(done: Path) -> int | None:
    """The items a dataset's ``.done`` says it holds; None where it does not say (or cannot be read)."""
    try:
        items = json.loads(done.read_text()).get("items")
    except (OSError, ValueError, AttributeError):
        return None
    return items if isinstance(items, int) else None


def record_file(out: Path, item: StageItem) -> Path:
    """The file that holds ``item``'s recorded ``wall_s`` (and ``cpu_s``, since they are recorded)."""
    if item.stage == "train":
        return out / "models" / item.task / item.name / "wall_s.json"
    return done_file(out, item)
