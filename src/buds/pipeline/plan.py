"""What ``buds reproduce`` collects, trains and evaluates per task, and the paper's figures to compare with."""

from __future__ import annotations

from dataclasses import dataclass

from buds.collection.collect import DEFAULT_N, default_count
from buds.errors import ConfigError, UnknownNameError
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


# Dataset name -> (collection kind, n): the paper's sizes (:data:`buds.collection.DEFAULT_N`), but ``acting_40``,
# twice the paper's demos, of which ``acting`` is the first 20 (:func:`acting_sets`), and f^k's set, whose size
# a task may set (:func:`keypoint_images`).
DATASETS = {
    "acting_40": ("acting", 2 * DEFAULT_N["acting"]),
    **{kind: (kind, DEFAULT_N[kind]) for kind in ("keypoint", "grasp", "restab", "stabilizer", "bimanual")},
}
SUBSET_SOURCE = "acting_40"  # the acting sets of :func:`acting_sets` are its first demos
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


# f^r's set with π^a's rollouts (TaskSpec.restab_actor_rollouts N > 0): ``restab_actor`` holds N rollouts in which
# the kept π^a acts (collected after π^a is trained and selected), ``restab_mixed`` the scripted ``restab`` set and
# those together (written from the two, kind ``union``); f^r (``restab``) trains on ``restab_mixed``.
ACTOR_ROLLOUTS, MIXED = "restab_actor", "restab_mixed"
UNION_KIND = "union"
UNION_PARTS = ("restab", ACTOR_ROLLOUTS)  # what MIXED joins, in its order
AFTER_ACTING = (ACTOR_ROLLOUTS, MIXED)  # datasets that need the trained π^a


def actor_rollouts(task: str, override: int | None = None) -> int:
    """π^a rollouts added to f^r's set of ``task``: ``override`` (``--restab-actor-rollouts``) if given, else the
    task's :attr:`~buds.taskspec.TaskSpec.restab_actor_rollouts`."""
    return task_class(task).restab_actor_rollouts if override is None else override


def mixed_epochs(epochs: int, task: str, rollouts: int | None = None) -> int:
    """f^r's epochs on :data:`MIXED`: as many gradient steps as ``epochs`` passes over the scripted ``restab`` set
    alone, since a pass over the union is (scripted + :func:`actor_rollouts`) / scripted of one; at least 1.

    Cut Vegetable: 3 of quick's 6 (20 + 20 rollouts). On ``runs/cv27``'s union, 3 epochs trained in 11.5 CPU min
    against 21.1 for 6, and BUDS scored 73.3 against 66.7 (20 trials; docs/learning.md, twenty-sixth pass)."""
    scripted = DATASETS["restab"][1]
    return max(1, round(epochs * scripted / (scripted + actor_rollouts(task, rollouts))))


SELECT_KIND = "select"  # the train item that keeps the best of π^a's training seeds (``acting_seeds`` > 1)
MAX_ACTING_SEEDS = 8


def acting_candidates(seeds: int) -> list[str]:
    """The model folders of π^a's candidates, one per training seed: ``acting_seed0`` ... (``seeds`` > 1)."""
    return [f"acting_seed{k}" for k in range(seeds)]


def candidate_seed(name: str) -> int | None:
    """The training seed of a candidate folder (``acting_seed3`` -> 3); None for any other model folder."""
    if name.startswith("acting_seed") and name[len("acting_seed") :].isdigit():
        return int(name[len("acting_seed") :])
    return None


def check_demos(demos: tuple[int, ...]) -> tuple[int, ...]:
    """``demos`` (the numbers of demonstrations of the data-efficiency curve) sorted, each once; an error unless
    each is a whole number from 1 to 40, as π^a trains on the first N demos of ``acting_40``."""
    full = DATASETS[SUBSET_SOURCE][1]
    bad = [n for n in demos if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= full]
    if bad:
        raise ConfigError(
            f"demos {', '.join(map(repr, bad))}: each N must be a whole number from 1 to {full} "
            f"(π^a trains on the first N demos of acting_40, which holds {full})"
        )
    return tuple(sorted(set(demos)))


def acting_sets(demos: tuple[int, ...] = ()) -> dict[str, int]:
    """The acting datasets cut from ``acting_40`` (no collection of their own), name -> its first n demos:
    ``acting`` (the paper's 20) and ``acting_<N>`` for each N of ``demos`` but 20 and 40."""
    from buds.evaluation.methods import ACTING_DEMOS, acting_part

    return {acting_part(n): n for n in (ACTING_DEMOS, *demos) if n != DATASETS[SUBSET_SOURCE][1]}


def models_for(
    task: str, methods: tuple[str, ...] = (), demos: tuple[int, ...] = (), rollouts: int | None = None
) -> dict[str, tuple[str, str]]:
    """:data:`MODELS` of ``task``: no ``grasp`` model when its actor holds its tool from the start (Cut Vegetable);
    with ``methods``, only the models those methods load (:func:`buds.evaluation.methods.model_parts`), and π^a
    too where f^r trains on its rollouts. ``demos`` adds π^a on the first N demos for each N (``acting_<N>``; 20
    and 40 are ``acting`` and ``acting_40``), with what the curve's rows (:func:`curve_rows`) load. With
    :func:`actor_rollouts` (``rollouts`` overrides the task's) > 0, f^r trains on :data:`MIXED`. Without
    ``methods``, those of the task's rows (:func:`rows_for`): no π^a-40 where no row loads it (Pepper Grinder has
    no Table 2 row)."""
    from buds.evaluation.methods import acting_part, demo_method

    models = {k: v for k, v in MODELS.items() if not (k == "grasp" and task_class(task).actor_pregrasped)}
    if actor_rollouts(task, rollouts) > 0:
        models["restab"] = ("restab", MIXED)
    for n in demos:
        models.setdefault(acting_part(n), ("acting", acting_part(n)))
    methods = methods or tuple(dict.fromkeys(r.method for r in rows_for(task)))
    needed = {part for m in (*methods, *map(demo_method, demos)) for part in parts_loaded(m)}
    if "restab" in needed and models["restab"][1] == MIXED:
        needed.add("acting")  # f^r's set holds π^a's rollouts
    return {k: v for k, v in models.items() if k in needed}


def parts_loaded(method: str) -> tuple[str, ...]:
    """The model folders of ``models/<task>/`` a method reads: its own parts
    (:func:`buds.evaluation.methods.model_parts`) and f^g for an actor that may need to grasp first (every
    stabilize-and-act method with a learned f^g), where the task has one."""
    from buds.evaluation.methods import ABLATIONS, OPTIONAL_PARTS, ORACLE_METHODS, model_parts

    no_grasp = {"monolithic", *ORACLE_METHODS, *(m for m, part in ABLATIONS.items() if part == "grasp")}
    return (*model_parts(method), *(OPTIONAL_PARTS if method not in no_grasp else ()))


def subsets_for(
    task: str, methods: tuple[str, ...] = (), demos: tuple[int, ...] = (), rollouts: int | None = None
) -> dict[str, int]:
    """:func:`acting_sets` the models of :func:`models_for` train on."""
    used = {dataset for _, dataset in models_for(task, methods, demos, rollouts).values()}
    return {k: n for k, n in acting_sets(demos).items() if k in used}


def keypoint_images(task: str, preset: str = "quick") -> int:
    """Image–keypoint pairs of f^k's set (``keypoint``): what ``buds collect`` records for the task
    (:func:`buds.collection.collect.default_count`: its :attr:`~buds.taskspec.TaskSpec.keypoint_images` where it
    sets one), but in the paper preset, which takes the paper's 30 (:data:`DATASETS`)."""
    return DATASETS["keypoint"][1] if preset == "paper" else default_count(task, "keypoint")


def datasets_for(
    task: str,
    methods: tuple[str, ...] = (),
    demos: tuple[int, ...] = (),
    rollouts: int | None = None,
    preset: str = "quick",
) -> dict[str, tuple[str, int]]:
    """:data:`DATASETS` the models of :func:`models_for` train on, ``acting_40`` also when only a set cut from it
    (:func:`subsets_for`) is, f^k's of :func:`keypoint_images` in ``preset``; where f^r trains on :data:`MIXED`,
    the scripted ``restab`` set, then :data:`ACTOR_ROLLOUTS` (kind ``restab``, :func:`actor_rollouts` of them) and
    :data:`MIXED` (kind :data:`UNION_KIND`, the two together), last."""
    used = {dataset for _, dataset in models_for(task, methods, demos, rollouts).values()}
    cut = bool(subsets_for(task, methods, demos, rollouts))
    sets = {
        k: v
        for k, v in DATASETS.items()
        if k in used or (k == SUBSET_SOURCE and cut) or (k == "restab" and MIXED in used)
    }
    if "keypoint" in sets:
        sets["keypoint"] = ("keypoint", keypoint_images(task, preset))
    if MIXED in used:
        n = actor_rollouts(task, rollouts)
        sets[ACTOR_ROLLOUTS] = ("restab", n)
        sets[MIXED] = (UNION_KIND, DATASETS["restab"][1] + n)
    return sets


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


def curve_rows(task: str, demos: tuple[int, ...]) -> list[Row]:
    """The rows of the data-efficiency curve: BUDS with π^a on the first N demos, per N of ``demos``, on the
    training objects and the first start condition (N = 20 is the ``buds`` row of :func:`rows_for`)."""
    from buds.evaluation.methods import demo_method

    start = starts_of(check_task(task))[0]
    return [Row(task, demo_method(n), start=start) for n in demos]


FAILURE_LABELS = ("stabilize_point", "acting", "restabilize", "grasp")  # the paper's w_s, pi^a, f^r, G
