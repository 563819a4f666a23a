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
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from buds import keys
from buds.errors import ConfigError, UnknownNameError
from buds.runtime.roles import Roles
from buds.runtime.scripted import run_scripted_episode
from buds.runtime.sim_robot import SimRobot
from buds.seeds import COLLECT_SEED_BASE, EVAL_SEED_BASE
from buds.sim.env import ARMS, BudsEnv, check_image_size
from buds.sim.scripted import ActorExpert

KINDS = ("acting", "keypoint", "grasp", "restab", "stabilizer", "bimanual")
DEFAULT_N = {"acting": 20, "keypoint": 30, "grasp": 30, "restab": 20, "stabilizer": 20, "bimanual": 20}
RESTAB_FRAMES = 100  # per rollout, as the paper
MAX_ATTEMPT_FACTOR = 4  # give up after n * this many episodes


@dataclass(frozen=True)
class CollectConfig:
    """Args of :func:`run`.

    Attributes:
        task, kind, out: task name, dataset kind (:data:`KINDS`), output HDF5 file.
        resume: ``out`` exists: add to it, from the next seed it has not used, until it holds ``n`` items.
        overwrite: ``out`` exists: replace it. Without either, an existing ``out`` is refused.
        n: number of demos / images / rollouts (default: the paper's, :data:`DEFAULT_N`).
        variant, start: object variant and start condition (Jacket Zip).
        seed: first seed (default: the kind's block in :mod:`buds.seeds`).
        width, height: image size.
        noise: the scripted actor's action noise (fraction of each phase's speed); ``None``: the task's
            ``demo_noise`` for ``acting`` demos, 0 for every other kind. The noisy action is executed and the
            expert's clean action recorded as the label (DART), so ``acting`` demos show corrections.
        min_progress: episodes below this progress give no demos.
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

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise UnknownNameError("collection kind", self.kind, KINDS)
        if self.resume and self.overwrite:
            raise ConfigError("CollectConfig: resume and overwrite exclude each other; choose one")
        check_image_size(self.width, self.height)
        if self.n is not None and self.n < 1:
            raise ConfigError(f"CollectConfig.n={self.n} must be ≥ 1")
        if self.seed is not None and not 0 <= self.seed < EVAL_SEED_BASE:
            raise ConfigError(f"CollectConfig.seed={self.seed}: training seeds must lie in [0, {EVAL_SEED_BASE})")
        if self.noise is not None and not 0.0 <= self.noise <= 0.5:
            raise ConfigError(f"CollectConfig.noise={self.noise} outside [0, 0.5]")

    @property
    def count(self) -> int:
        return self.n or DEFAULT_N[self.kind]

    @property
    def first_seed(self) -> int:
        return COLLECT_SEED_BASE[self.kind] if self.seed is None else self.seed


class _Recorder:
    """Observer that remembers the observation before each step and labels steps by the roles' phase."""

    def __init__(self, roles: Roles, first_obs: dict, first_info: dict, expert: ActorExpert):
        self.roles, self.expert = roles, expert
        self.prev_obs, self.prev_info = first_obs, first_info
        # (phase, obs_before, action14, info_before, info, actor label: the expert's clean action in act steps)
        self.steps: list[tuple[str, dict, np.ndarray, dict, dict, np.ndarray | None]] = []

    def __call__(self, obs: dict, action14: np.ndarray, info: dict) -> None:
        phase = self.roles.phase
        label = np.asarray(self.expert.clean_action, np.float32) if phase == "act" else None
        self.steps.append((phase, self.prev_obs, np.asarray(action14, np.float32), self.prev_info, info, label))
        self.prev_obs, self.prev_info = obs, info


def _env_meta(env: BudsEnv, config: CollectConfig) -> dict:
    return {
        "env_name": f"buds/{config.task}",
        "task": config.task,
        "variant": config.variant,
        "start": config.start,
        "cameras": list(env.cameras),
        "policy_cameras": list(env.task.policy_cameras),
        "actor_space": env.task.actor_space,
        "image_size": [config.width, config.height],
        "control_hz": 10,
        "kind": config.kind,
    }


def _obs_subset(obs: dict, cameras: tuple[str, ...]) -> dict:
    out = {keys.image_key(c): obs[keys.image_key(c)] for c in cameras}
    out[keys.PROPRIO] = obs[keys.PROPRIO]
    out[keys.EE_POSE] = obs[keys.EE_POSE]
    out[keys.TCP_OFFSET] = obs[keys.TCP_OFFSET]
    return out


def _arm_slice(arm: str) -> slice:
    k = ARMS.index(arm)
    return slice(7 * k, 7 * k + 7)


def _segments(steps, phase: str):
    """Runs of consecutive steps in ``phase``."""
    run: list = []
    for step in steps:
        if step[0] == phase:
            run.append(step)
        elif run:
            yield run
            run = []
    if run:
        yield run


def _region_mask(env: BudsEnv, camera: str, depth: np.ndarray, kind: str, point_world: np.ndarray) -> np.ndarray:
    """Pixels (H, W) whose surface point is a valid stabilizing point (keypoint sets) or within 1.5 cm of the
    grasp point (grasp sets)."""
    cam = env.camera(camera)
    vs, us = np.mgrid[0 : cam.height, 0 : cam.width]
    uv = np.stack([us.ravel() + 0.5, vs.ravel() + 0.5], axis=1)
    z = depth.ravel()
    mask = np.zeros(z.shape, dtype=bool)
    valid = z > 0
    pts = cam.deproject(uv[valid], z[valid])
    if kind == "keypoint":
        mask[valid] = env.task.in_stabilize_region(env, pts)
    else:
        mask[valid] = np.linalg.norm(pts - point_world, axis=1) < 0.015
    return mask.reshape(cam.height, cam.width)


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

    if out.exists() and not (config.resume or config.overwrite):
        raise ConfigError(
            f"{out} exists; pass --resume to add to it (from the next unused seed, until it holds --n items) or "
            "--overwrite to replace it"
        )

    from buds.data.episodes import EpisodeWriter
    from buds.data.keypoints import KeypointSetWriter
    from buds.data.restab import RestabSetWriter
    from buds.sim.task import make_task

    probe = make_task(config.task, variant=config.variant, start=config.start)
    if config.kind == "grasp" and probe.actor_pregrasped:
        raise ConfigError(
            f"{config.task}'s actor holds its tool from the start and never grasps: there is no grasp data to "
            "collect (the task needs no grasp model)"
        )
    cameras = tuple(dict.fromkeys((probe.keypoint_camera, *probe.policy_cameras)))
    record_cameras = {
        "acting": tuple(probe.policy_cameras),
        "restab": tuple(probe.policy_cameras),
        "stabilizer": cameras,
        "bimanual": cameras,
    }.get(config.kind, (probe.keypoint_camera,))
    # Keypoint images of the training objects cycle through the task's keypoint-training variants (Jacket Zip:
    # three jackets); any other variant (a user's explicit --variant easy) is collected as asked.
    variants = probe.keypoint_variants if config.kind == "keypoint" and config.variant == "train" else (config.variant,)
    # Keypoint and grasp sets need one image per (re)stabilize / pre-grasp: render on demand, not every step.
    obs_cameras = () if config.kind in ("keypoint", "grasp") else record_cameras
    envs = {
        v: BudsEnv(
            config.task, variant=v, cameras=obs_cameras, width=config.width, height=config.height, start=config.start
        )
        for v in variants
    }
    meta = _env_meta(next(iter(envs.values())), config)
    made, seed = _existing(config, out, meta)
    episodes = max(0, seed - config.first_seed)  # as an uninterrupted run: variants and late restabs cycle by it
    already = made
    if config.kind in ("acting", "stabilizer", "bimanual"):
        writer = EpisodeWriter(out, meta)
    elif config.kind == "restab":
        writer = RestabSetWriter(out, cameras=record_cameras, meta=meta)
    else:
        writer = KeypointSetWriter(out, meta=meta)
    noise = config.noise if config.noise is not None else (probe.demo_noise if config.kind == "acting" else 0.0)
    bar = tqdm(
        total=config.count, desc=f"collect {config.kind} {config.task}", unit="item", disable=not config.progress_bar
    )
    try:
        while made < config.count:
            if episodes >= config.count * MAX_ATTEMPT_FACTOR + 10:
                raise ConfigError(
                    f"collected only {made}/{config.count} {config.kind} items in {episodes} episodes: the scripted "
                    f"expert rarely finishes {config.task} ({config.variant}); lower --min-progress or check the task"
                )
            env = envs[variants[episodes % len(variants)]]
            obs, info = env.reset(seed=seed)
            robot = SimRobot(env, obs)
            expert = env.task.make_actor_expert(np.random.default_rng(seed + 7919), noise=noise)
            recorder = _Recorder(robot.roles, obs, info, expert)
            robot.roles.observers.append(recorder)
            snapshots: list[dict] = []
            if config.kind in ("keypoint", "grasp"):
                robot.roles.phase_listeners.append(_snapshotter(env, config.kind, snapshots))
            late = None
            if config.kind == "restab":  # delay the j-th restabilize so frames after the moment exist
                late = (episodes % env.task.restabilizations, RESTAB_FRAMES // 2)
            result = run_scripted_episode(env, "oracle", expert, robot=robot, late_restab=late)
            episodes += 1
            seed += 1
            if config.kind in ("keypoint", "grasp"):
                made += _write_snapshots(config, env, writer, snapshots, seed - 1, made)
            else:
                made += _write(config, env, writer, recorder.steps, record_cameras, result.progress, seed - 1, made)
            bar.n = min(made, config.count)
            bar.refresh()
    finally:
        bar.close()
        for env in envs.values():
            env.close()
        if hasattr(writer, "close"):
            writer.close()
    return {
        "task": config.task,
        "kind": config.kind,
        "items": made,
        "new_items": made - already,
        "episodes": episodes,
        "out": str(out),
    }


# Per kind: the group prefix of one item and the attribute holding the seed it came from.
_ITEM = {"keypoint": (keys.SAMPLE_PREFIX, keys.SEED), "grasp": (keys.SAMPLE_PREFIX, keys.SEED)}
_ITEM["restab"] = (keys.EPISODE_PREFIX, keys.EPISODE)
_ITEM.update({k: (keys.DEMO_PREFIX, "seed") for k in ("acting", "stabilizer", "bimanual")})
_SAME = ("task", "kind", "variant", "start", "image_size")  # settings a resumed file must share


def _existing(config: CollectConfig, out: Path, meta: dict) -> tuple[int, int]:
    """(items kept in ``out``, the seed to go on from) after applying ``config``'s resume / overwrite rule.

    A resume redoes the last seed in the file (its items were possibly cut short by a kill or by the previous
    ``n``), so a collection resumed any number of times holds what one uninterrupted run would have.
    """
    if not out.exists():
        return 0, config.first_seed
    if config.overwrite:
        out.unlink()
        return 0, config.first_seed
    from buds.data.h5append import drop_units, open_dataset

    prefix, seed_attr = _ITEM[config.kind]
    with open_dataset(out) as f:
        names = sorted((n for n in f[keys.DATA] if n.startswith(prefix)), key=lambda n: int(n[len(prefix) :]))
        seeds = [int(f[keys.DATA][n].attrs.get(seed_attr, -1)) for n in names]
        try:
            stored = json.loads(f[keys.DATA].attrs.get(keys.ENV_ARGS, "{}"))
        except (TypeError, ValueError):
            stored = {}
    different = {k: (stored.get(k), meta[k]) for k in _SAME if stored.get(k) != meta[k]}
    if different:
        detail = ", ".join(f"{k} {a!r} in the file, {b!r} now" for k, (a, b) in different.items())
        raise ConfigError(f"{out}: cannot resume, it was collected with other settings ({detail})")
    if min(seeds, default=0) < 0:
        raise ConfigError(f"{out}: cannot resume, some items carry no seed (not written by `buds collect`)")
    if not seeds:
        return 0, config.first_seed
    if len(seeds) >= config.count:
        return len(seeds), seeds[-1] + 1
    keep = seeds.index(seeds[-1])  # items come in seed order: the last seed's are the trailing ones
    drop_units(out, prefix, keep)
    return keep, seeds[-1]


def _snapshotter(env: BudsEnv, kind: str, snapshots: list[dict]):
    """Phase listener: when the stabilizer starts to (re)stabilize (``keypoint``) or the actor starts its
    pre-grasp (``grasp``), render the keypoint camera and read the oracle — the scene just before the arm moves."""
    phase = "stabilize" if kind == "keypoint" else "actor_grasp"
    which = "stabilize_point" if kind == "keypoint" else "actor_grasp"
    camera = env.task.keypoint_camera

    def listen(new_phase: str) -> None:
        if new_phase != phase:
            return
        point, px = env.task.oracle(env).point(which)
        if not np.all(np.isfinite(px)):  # no labelled pixel now
            return
        rgb, depth = env.render_camera(camera, depth=True)
        cam = env.camera(camera)
        snapshots.append(
            {
                "image": rgb,
                "keypoint": np.asarray(px, np.float32),
                "depth": depth,
                "region": _region_mask(env, camera, depth, kind, point),
                "point_world": point,
                "K": cam.K,
                "T_world_cam": cam.T_world_cam,
            }
        )

    return listen


def _write_snapshots(config, env, writer, snapshots, seed, made) -> int:
    written = 0
    for snap in snapshots[: config.count - made]:
        image, keypoint = snap.pop("image"), snap.pop("keypoint")
        writer.add(image, keypoint, camera=env.task.keypoint_camera, task=config.task, episode=seed, seed=seed, **snap)
        written += 1
    return written


def _write_restab(writer, steps, cameras, seed) -> int:
    """One restab rollout of ``RESTAB_FRAMES`` frames over the acting and pre-grasp steps, in three thirds: the 1s
    from the first one on (the delayed restabilize), the 0s just before it (the hard negatives at the boundary) and 0s
    spread evenly over the rest of the episode — every segment, including the first frames after each hold and the
    segment after the last restabilize, which f^r sees at run time and must call 0."""
    frames = [s for s in steps if s[0] in ("act", "actor_grasp")]
    labels = np.array([s[3]["oracle"].restabilize_needed for s in frames])
    ones = np.flatnonzero(labels)
    if len(ones) == 0:
        return 0
    third = RESTAB_FRAMES // 3
    ones = ones[: RESTAB_FRAMES - 2 * third]
    zeros = np.flatnonzero(~labels)
    boundary = zeros[zeros < ones[0]][-third:]
    rest = np.setdiff1d(zeros, boundary)
    take = min(len(rest), RESTAB_FRAMES - len(ones) - len(boundary))
    spread = rest[np.round(np.linspace(0, len(rest) - 1, take)).astype(int)] if take else rest[:0]
    for k in np.union1d(np.union1d(ones, boundary), spread):
        obs = frames[k][1]
        writer.add_step({c: obs[keys.image_key(c)] for c in cameras}, int(labels[k]), step=int(k))
    writer.end_episode(seed)
    return 1


def _write(config, env, writer, steps, cameras, progress, seed, made) -> int:
    """Write what one episode gives for ``config.kind``; returns the number of items written."""
    remaining = config.count - made
    if config.kind == "restab":
        return _write_restab(writer, steps, cameras, seed)
    if progress < config.min_progress:
        return 0
    if config.kind == "bimanual":
        for _, obs, action, *_ in steps:
            writer.add_step(_obs_subset(obs, cameras), action, reward=0.0, done=False)
        writer.end_episode({"seed": seed, "progress": progress})
        return 1
    phase = "act" if config.kind == "acting" else "stabilize"
    written = 0
    for segment in _segments(steps, phase):
        if written >= remaining:
            break
        if config.kind == "stabilizer":
            moving = [s for s in segment if np.linalg.norm(s[2][_arm_slice(env.task.stabilizer_arm)][:3]) > 1e-6]
            segment = moving
            if len(segment) < 2:
                continue
        for k, (_, obs, action, _, _, label) in enumerate(segment):
            if config.kind == "acting":
                a = label  # the expert's clean action (DART); the executed one is in ``action``
            else:
                a = action[_arm_slice(env.task.stabilizer_arm)][:3]
            writer.add_step(_obs_subset(obs, cameras), a, reward=0.0, done=k == len(segment) - 1)
        writer.end_episode({"seed": seed, "progress": progress})
        written += 1
    return written
