"""``buds collect``: record the datasets BUDS and the baselines train on, from scripted episodes in simulation.

Kinds (defaults are the paper's sizes):

| kind | what is recorded | default n |
|---|---|---|
| ``acting`` | actor acting segments (obs, 3-D action) while the stabilizer holds the oracle point | 20 demos |
| ``keypoint`` | overhead image + oracle stabilizing pixel, depth, valid-region mask, calibration | 30 images |
| ``grasp`` | overhead image + the actor's oracle grasp pixel | 30 images |
| ``restab`` | 100 policy-camera frames per rollout, labelled by the oracle's "restabilize needed": a third 1s (one restabilize is delayed 50 steps), a third the 0s just before them, a third 0s spread over the episode | 20 rollouts |
| ``stabilizer`` | the stabilizer moving to the oracle point (obs, its Δxyz) for BC-Stabilizer | 20 demos |
| ``bimanual`` | whole episodes with 14-D actions for Monolithic | 20 demos |

Only episodes the scripted expert finished (progress ≥ ``min_progress``) give acting/stabilizer/bimanual demos.

Each episode is an independent job (:mod:`buds.collection.episode`) run by :mod:`buds.parallel` in this process,
in worker processes (``workers``) or on a Ray cluster (``ray``); this process writes what they give, in seed order.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass
from pathlib import Path

from buds import keys
from buds.collection.episode import Item, episode_plan, record_episode
from buds.errors import ConfigError, UnknownNameError
from buds.seeds import COLLECT_SEED_BASE, EVAL_SEED_BASE
from buds.sim.env import BudsEnv, check_image_size  # noqa: F401  (BudsEnv: tests patch collect.BudsEnv.reset)
from buds.taskspec import RANDOM_COLOURS

KINDS = ("acting", "keypoint", "grasp", "restab", "stabilizer", "bimanual")
DEFAULT_N = {"acting": 20, "keypoint": 30, "grasp": 30, "restab": 20, "stabilizer": 20, "bimanual": 20}  # the paper's


def default_count(task: str, kind: str) -> int:
    """Items ``buds collect`` records of ``kind`` for ``task`` when no ``n`` is given: the paper's
    (:data:`DEFAULT_N`), but f^k's images where the task sets its own
    (:attr:`~buds.taskspec.TaskSpec.keypoint_images`: Pepper Grinder's 60), as ``buds reproduce`` collects."""
    from buds.sim.task import task_class

    if kind not in DEFAULT_N:
        raise UnknownNameError("collection kind", kind, KINDS)
    own = task_class(task).keypoint_images if kind == "keypoint" else 0
    return own or DEFAULT_N[kind]


MAX_ATTEMPT_FACTOR = 4  # give up after n * this many episodes
RETRIES = 2  # reruns of an episode whose worker died


@dataclass(frozen=True)
class CollectConfig:
    """Args of :func:`run`.

    Attributes:
        task, kind, out: task name, dataset kind (:data:`KINDS`), output HDF5 file.
        resume: ``out`` exists: add to it, from the next seed it has not used, until it holds ``n`` items.
        overwrite: ``out`` exists: replace it. Without either, an existing ``out`` is refused.
        n: number of demos / images / rollouts (default: :func:`default_count`, the paper's but where a task
            sets its own).
        variant, start: object variant and start condition (Jacket Zip).
        seed: first seed (default: the kind's block in :mod:`buds.seeds`).
        width, height: image size.
        noise: the scripted actor's action noise (fraction of each phase's speed); ``None``: the task's
            ``demo_noise`` for ``acting`` demos, 0 for every other kind. The noisy action is executed and the
            expert's clean action recorded as the label (DART), so ``acting`` demos show corrections.
        min_progress: episodes below this progress give no demos.
        workers: processes running episodes on this machine (1: this process).
        ray: a Ray cluster's address (``HOST:PORT`` of a running cluster, :mod:`buds.parallel.ray_tasks`) to
            run the episodes as Ray tasks instead; empty: no Ray. Needs ``pip install buds[cluster]``.
        actor: ``restab`` only: a π^a run folder (``buds train acting``) that acts instead of the scripted actor,
            the oracle still holding, restabilizing (one restabilize late) and labelling. f^r then sees the frames
            of the policy it runs beside (DAgger-style); ``--resume`` into a copy of a scripted set adds them to
            it (from its last seed, which a resume always redoes).
        random_colours: ``keypoint`` and ``grasp`` only, one of :data:`RANDOM_COLOURS`: ``"table"``, each
            episode's table takes a random tint (:func:`buds.sim.workcell.random_table_tint`), so a point model
            cannot find its object by its contrast with one table; ``"all"``, the table and each group of the
            task's ``tinted_parts`` (Jacket Zip's slider and cloth) take random colours away from the task's
            unseen objects' (:func:`buds.sim.workcell.random_part_tints`), a third of each their own; ``""``: none.
            ``None``: the task's choice for its keypoint and grasp sets (``TaskSpec.point_random_colours``;
            Jacket Zip ``"table"``), ``""`` for every other kind (docs/learning.md, unseen objects).

    Every choice of ``workers`` and ``ray`` writes the same file for the same settings: episodes are independent
    jobs and this process writes their items in seed order. An episode whose worker died is rerun
    (:data:`RETRIES` times); the file never holds a part of one.
    """

    task: str
    kind: str
    out: Path
    n: int | None = None
    variant: str = "train"
    start: str | None = None
    seed: int | None = None
    width: int = 160
    height: int = 120
    noise: float | None = None
    min_progress: float = 0.95
    progress_bar: bool = True
    resume: bool = False
    overwrite: bool = False
    workers: int = 1
    ray: str = ""
    actor: str = ""
    random_colours: str | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise UnknownNameError("collection kind", self.kind, KINDS)
        if self.random_colours is None:
            from buds.sim.task import task_class

            own = task_class(self.task).point_random_colours if self.kind in ("keypoint", "grasp") else ""
            object.__setattr__(self, "random_colours", own)
        if self.random_colours not in RANDOM_COLOURS:
            raise ConfigError(
                f"random_colours={self.random_colours!r}; choose one of {', '.join(map(repr, RANDOM_COLOURS))}"
            )
        if self.resume and self.overwrite:
            raise ConfigError("CollectConfig: resume and overwrite exclude each other; choose one")
        check_image_size(self.width, self.height)
        if self.n is not None and self.n < 1:
            raise ConfigError(f"CollectConfig.n={self.n} must be ≥ 1")
        if self.seed is not None and not 0 <= self.seed < EVAL_SEED_BASE:
            raise ConfigError(f"CollectConfig.seed={self.seed}: training seeds must lie in [0, {EVAL_SEED_BASE})")
        if self.noise is not None and not 0.0 <= self.noise <= 0.5:
            raise ConfigError(f"CollectConfig.noise={self.noise} outside [0, 0.5]")
        if self.workers < 1:
            raise ConfigError(f"CollectConfig.workers={self.workers} must be ≥ 1")
        if self.actor and self.kind != "restab":
            raise ConfigError(f"CollectConfig.actor applies to restab rollouts only, not to {self.kind!r} data")
        if self.random_colours and self.kind not in ("keypoint", "grasp"):
            raise ConfigError(
                f"random_colours={self.random_colours!r} (--random-colours) recolours keypoint and grasp sets only, "
                f"not {self.kind!r} data; drop it"
            )
        if self.actor and not (Path(self.actor) / "config.json").exists():
            raise ConfigError(f"CollectConfig.actor={self.actor!r}: no π^a run folder there (config.json missing)")

    @property
    def count(self) -> int:
        return self.n or default_count(self.task, self.kind)

    @property
    def first_seed(self) -> int:
        return COLLECT_SEED_BASE[self.kind] if self.seed is None else self.seed


def run(config: CollectConfig) -> dict:
    """Collect ``config.count`` items into ``config.out``; returns a summary (items, episodes, seeds used).

    Raises:
        ConfigError: ``out`` exists and neither ``resume`` nor ``overwrite`` is set, or it was collected with other
            settings than ``config``'s (resume).
        LockError: another process writes ``out``.
    """
    from buds.data.lock import WriterLock

    out = Path(config.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with WriterLock(out):
        return _collect(config, out)


def _collect(config: CollectConfig, out: Path) -> dict:
    from tqdm import tqdm

    from buds.parallel import imap_jobs

    if out.exists() and not (config.resume or config.overwrite):
        raise ConfigError(
            f"{out} exists; pass --resume to add to it (from the next unused seed, until it holds --n items) or "
            "--overwrite to replace it"
        )

    from buds.data.episodes import EpisodeWriter
    from buds.data.keypoints import KeypointSetWriter
    from buds.data.restab import RestabSetWriter

    plan = episode_plan(config)
    made, seed, stored = _existing(config, out, plan.meta)
    first = max(0, seed - config.first_seed)  # as an uninterrupted run: variants and late restabs cycle by it
    limit = config.count * MAX_ATTEMPT_FACTOR + 10
    kept, episodes = made, first
    if made >= config.count:
        return _summary(config, out, made, stored, kept, episodes)
    if config.kind in ("acting", "stabilizer", "bimanual"):
        writer = EpisodeWriter(out, plan.meta)
    elif config.kind == "restab":
        from buds.sim.env import static_calibration
        from buds.sim.task import make_task

        calibration = static_calibration(
            config.task, config.width, config.height, variant=config.variant, start=config.start
        )
        arm = make_task(config.task).stabilizer_arm
        writer = RestabSetWriter(out, plan.record_cameras, plan.meta, calibration=calibration, stabilizer_arm=arm)
    else:
        writer = KeypointSetWriter(out, meta=plan.meta)
    # Episodes are jobs (seed, episode index), run in this process, in worker processes or on Ray; this process
    # alone writes, whole items in seed order, so every backend writes the same file. Episodes past the one that
    # completes the dataset (run ahead by the workers) are discarded.
    jobs = ((seed + k, first + k) for k in range(limit - first))
    results = imap_jobs(
        functools.partial(record_episode, config), jobs, workers=config.workers, ray_address=config.ray, retries=RETRIES
    )
    bar = tqdm(
        total=config.count, desc=f"collect {config.kind} {config.task}", unit="item", disable=not config.progress_bar
    )
    try:
        for _, items in results:
            episodes += 1
            made += _replay(writer, items[: config.count - made])
            bar.n = min(made, config.count)
            bar.refresh()
            if made >= config.count:
                break
        else:
            raise ConfigError(
                f"collected only {made}/{config.count} {config.kind} items in {episodes} episodes: the scripted "
                f"expert rarely finishes {config.task} ({config.variant}); lower --min-progress or check the task"
            )
    finally:
        results.close()  # stops the episodes still running ahead
        bar.close()
        if hasattr(writer, "close"):
            writer.close()
    return _summary(config, out, made, stored, kept, episodes)


def _replay(writer, items: list[Item]) -> int:
    """Store ``items`` (see :mod:`buds.collection.episode`) with ``writer``; returns how many were stored."""
    for item in items:
        for method, args, kwargs in item:
            getattr(writer, method)(*args, **kwargs)
    return len(items)


def _summary(config: CollectConfig, out: Path, made: int, stored: int, kept: int, episodes: int) -> dict:
    """``items`` the file holds now; ``new_items`` beyond the ``stored`` ones it held before; ``redone`` those of
    its last seed that a resume dropped and recorded again (``stored - kept``)."""
    return {
        "task": config.task,
        "kind": config.kind,
        "items": made,
        "new_items": made - stored,
        "redone": stored - kept,
        "episodes": episodes,
        "out": str(out),
    }


# Per kind: the group prefix of one item and the attribute holding the seed it came from.
_ITEM = {"keypoint": (keys.SAMPLE_PREFIX, keys.SEED), "grasp": (keys.SAMPLE_PREFIX, keys.SEED)}
_ITEM["restab"] = (keys.EPISODE_PREFIX, keys.EPISODE)
_ITEM.update({k: (keys.DEMO_PREFIX, "seed") for k in ("acting", "stabilizer", "bimanual")})
_SAME = ("task", "kind", "variant", "start", "image_size", "random_colours")  # settings a resumed file must share


def env_args_of(path: Path) -> dict:
    """The settings a dataset file was collected with (its ``env_args``: task, kind, cameras, the π^a that acted,
    ...); empty where it stores none."""
    from buds.data.h5append import open_dataset

    with open_dataset(path) as f:
        try:
            return json.loads(f[keys.DATA].attrs.get(keys.ENV_ARGS, "{}"))
        except (TypeError, ValueError):
            return {}


def _existing(config: CollectConfig, out: Path, meta: dict) -> tuple[int, int, int]:
    """(items kept in ``out``, the seed to go on from, items it held before) after applying ``config``'s resume /
    overwrite rule.

    A resume redoes the last seed in the file (its items were possibly cut short by a kill or by the previous
    ``n``), so a collection resumed any number of times holds what one uninterrupted run would have.
    """
    if not out.exists():
        return 0, config.first_seed, 0
    if config.overwrite:
        out.unlink()
        return 0, config.first_seed, 0
    from buds.data.h5append import drop_units, open_dataset

    prefix, seed_attr = _ITEM[config.kind]
    with open_dataset(out) as f:
        names = sorted((n for n in f[keys.DATA] if n.startswith(prefix)), key=lambda n: int(n[len(prefix) :]))
        seeds = [int(f[keys.DATA][n].attrs.get(seed_attr, -1)) for n in names]
    stored = env_args_of(out)
    # Files from before random_colours stored random_table (table tints: "table") or nothing.
    stored = {"random_colours": "table" if stored.get("random_table") else "", **stored}
    different = {k: (stored.get(k), meta[k]) for k in _SAME if stored.get(k) != meta[k]}
    if different:
        detail = ", ".join(f"{k} {a!r} in the file, {b!r} now" for k, (a, b) in different.items())
        raise ConfigError(f"{out}: cannot resume, it was collected with other settings ({detail})")
    # Rollouts of one π^a go on with that π^a only (a scripted set, which names none, takes any).
    if meta.get("actor_model") and stored.get("actor_model", meta["actor_model"]) != meta["actor_model"]:
        raise ConfigError(
            f"{out}: cannot resume, its rollouts were collected with another π^a (weights "
            f"{stored['actor_model'][:12]}… in the file, {meta['actor_model'][:12]}… in {config.actor}); collect "
            f"into a new file, or move this one away"
        )
    if min(seeds, default=0) < 0:
        raise ConfigError(f"{out}: cannot resume, some items carry no seed (not written by `buds collect`)")
    if not seeds:
        return 0, config.first_seed, 0
    if len(seeds) >= config.count:
        return len(seeds), seeds[-1] + 1, len(seeds)
    keep = seeds.index(seeds[-1])  # items come in seed order: the last seed's are the trailing ones
    drop_units(out, prefix, keep)
    return keep, seeds[-1], len(seeds)
