"""One collection episode as an independent job: ``(seed, episode index)`` -> the items it gives, in memory.

:func:`record_episode` runs one scripted episode (the stabilize-and-act loop with oracle parts) and returns what
it gives for the dataset kind as a list of *items* (a demo, a restab rollout, one keypoint or grasp image), each
the writer calls that store it. The episode does not know how many items the dataset still needs, so it returns
every item it gives; :mod:`buds.collection.collect`, the one process that writes the file, replays them in seed
order and keeps only as many as it needs. So one, two or a cluster of workers write the same dataset.

An episode depends only on its seed and its index (which object variant it uses, which restabilize a restab
rollout delays), never on the episodes a worker ran before it: ``env.reset(seed)`` starts every episode afresh.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from buds import keys
from buds.errors import ConfigError
from buds.parallel import process_state
from buds.runtime.roles import Roles
from buds.runtime.scripted import run_scripted_episode
from buds.runtime.sim_robot import SimRobot
from buds.sim.env import BudsEnv
from buds.sim.scripted import ActorExpert
from buds.sim.workcell import OWN_COLOUR_SHARE, random_part_tints, random_table_tint

RESTAB_FRAMES = 100  # per rollout, as the paper
AFTER_HOLD_FRAMES = 11  # of them the first 0s of each acting segment (after each hold), hard negatives for f^r

# One writer call: (method name, positional args, keyword args); an item is the calls that store one unit.
Call = tuple[str, tuple, dict]
Item = list[Call]


@dataclass(frozen=True)
class EpisodePlan:
    """What the settings of a collection mean for its episodes (the same in the parent and every worker).

    Attributes:
        record_cameras: cameras whose images the items hold.
        obs_cameras: cameras rendered every step (none for keypoint and grasp sets: they render on demand).
        variants: object variants the episodes cycle through by their index.
        noise: the scripted actor's action noise.
        meta: the dataset's environment record (``env_args``).
    """

    record_cameras: tuple[str, ...]
    obs_cameras: tuple[str, ...]
    variants: tuple[str, ...]
    noise: float
    meta: dict


def episode_plan(config) -> EpisodePlan:
    """The :class:`EpisodePlan` of a :class:`~buds.collection.collect.CollectConfig`.

    Raises:
        UnknownNameError: unknown task, variant or start.
        ConfigError: grasp data of a task whose actor holds its tool from the start.
    """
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
    noise = config.noise if config.noise is not None else (probe.demo_noise if config.kind == "acting" else 0.0)
    meta = {
        "env_name": f"buds/{config.task}",
        "task": config.task,
        "variant": config.variant,
        "start": config.start,
        "cameras": list(obs_cameras),
        "policy_cameras": list(probe.policy_cameras),
        "actor_space": probe.actor_space,
        "image_size": [config.width, config.height],
        "control_hz": 10,
        "kind": config.kind,
        "random_colours": config.random_colours,
        # The π^a that acted (restab rollouts): its folder, and its weights' digest, which a resume must share.
        **({"actor": str(config.actor), "actor_model": actor_model(config.actor)} if config.actor else {}),
    }
    return EpisodePlan(tuple(record_cameras), tuple(obs_cameras), tuple(variants), float(noise), meta)


class _Envs:
    """A worker's environments, one per variant, and the learned actor of ``config.actor`` (else ``None``),
    built on its first episode of a collection."""

    def __init__(self, config):
        self.plan = episode_plan(config)
        self.actor = _load_actor(config.actor) if config.actor else None
        self.envs = {
            v: BudsEnv(
                config.task,
                variant=v,
                cameras=self.plan.obs_cameras,
                width=config.width,
                height=config.height,
                start=config.start,
            )
            for v in self.plan.variants
        }

    def close(self) -> None:
        for env in self.envs.values():
            env.close()


def record_episode(config, job: tuple[int, int]) -> list[Item]:
    """Run the episode of ``job = (seed, episode index)``; returns every item it gives for ``config.kind``."""
    seed, index = job
    state: _Envs = process_state(("collect", config), lambda: _Envs(config))
    plan = state.plan
    env = state.envs[plan.variants[index % len(plan.variants)]]
    if config.random_colours:  # before the reset, whose observation renders
        every = config.random_colours == "all"
        env.tint_table(random_table_tint(seed, own_share=OWN_COLOUR_SHARE if every else 0.0))
        if every:
            env.tint_parts(random_part_tints(seed, len(env.task.tinted_parts), env.task.unseen_colours()))
    obs, info = env.reset(seed=seed)
    robot = SimRobot(env, obs)
    expert = env.task.make_actor_expert(np.random.default_rng(seed + 7919), noise=plan.noise)
    recorder = _Recorder(robot.roles, obs, info, expert)
    robot.roles.observers.append(recorder)
    snapshots: list[dict] = []
    if config.kind in ("keypoint", "grasp"):
        robot.roles.phase_listeners.append(_snapshotter(env, config.kind, snapshots))
    late = None
    if config.kind == "restab":  # delay the j-th restabilize so frames after the moment exist
        late = (index % env.task.restabilizations, RESTAB_FRAMES // 2)
    result = run_scripted_episode(env, "oracle", expert, robot=robot, late_restab=late, acting=state.actor)
    tape = _Tape()
    if config.kind in ("keypoint", "grasp"):
        _record_snapshots(config, env, tape, snapshots, seed)
    elif config.kind == "restab":
        _record_restab(tape, recorder.steps, plan.record_cameras, seed)
    else:
        _record_demos(config, env, tape, recorder.steps, plan.record_cameras, result.progress, seed)
    return tape.items


def actor_model(path) -> str:
    """The ``model_sha256`` a π^a run folder's ``config.json`` records (its trainer's digest of the weights);
    empty where it records none."""
    import json
    from pathlib import Path

    return str(json.loads((Path(path) / "config.json").read_text()).get("model_sha256", ""))


def _load_actor(path: str):
    from buds.policy.learned import load_bc_policy

    return load_bc_policy(path, (3,))


class _Tape:
    """Stands in for a dataset writer: records its calls, grouped into items (one per stored unit)."""

    def __init__(self):
        self.items: list[Item] = []
        self._open: Item = []

    def add_step(self, *args: Any, **kwargs: Any) -> None:
        self._open.append(("add_step", args, kwargs))

    def end_episode(self, *args: Any, **kwargs: Any) -> None:
        self.items.append([*self._open, ("end_episode", args, kwargs)])
        self._open = []

    def add(self, *args: Any, **kwargs: Any) -> None:  # a keypoint or grasp image: a unit of its own
        self.items.append([("add", args, kwargs)])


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


def _obs_subset(obs: dict, cameras: tuple[str, ...]) -> dict:
    out = {keys.image_key(c): obs[keys.image_key(c)] for c in cameras}
    out[keys.PROPRIO] = obs[keys.PROPRIO]
    out[keys.EE_POSE] = obs[keys.EE_POSE]
    out[keys.TCP_OFFSET] = obs[keys.TCP_OFFSET]
    return out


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


def _record_snapshots(config, env, tape: _Tape, snapshots: list[dict], seed: int) -> None:
    for snap in snapshots:
        image, keypoint = snap.pop("image"), snap.pop("keypoint")
        tape.add(image, keypoint, camera=env.task.keypoint_camera, task=config.task, episode=seed, seed=seed, **snap)


def _record_restab(tape: _Tape, steps, cameras, seed: int) -> None:
    """One restab rollout of ``RESTAB_FRAMES`` frames over the acting and pre-grasp steps: a third the 1s from the
    first one on (the delayed restabilize); hard negatives, two thirds of a third the 0s just before it and one
    third the first 0s after each hold (:data:`AFTER_HOLD_FRAMES`); and 0s spread evenly over the rest of the
    episode — every segment, including the segment after the last restabilize, which f^r sees at run time and must
    call 0."""
    acting = [i for i, s in enumerate(steps) if s[0] in ("act", "actor_grasp")]
    frames = [steps[i] for i in acting]
    labels = np.array([s[3]["oracle"].restabilize_needed for s in frames])
    ones = np.flatnonzero(labels)
    if len(ones) == 0:
        return
    third = RESTAB_FRAMES // 3
    ones = ones[: RESTAB_FRAMES - 2 * third]
    zeros = np.flatnonzero(~labels)
    boundary = zeros[zeros < ones[0]][-(third - AFTER_HOLD_FRAMES) :]
    # Just after a hold the scene is the one f^r called 1 a moment before, but for where the stabilizer holds:
    # a Cut Vegetable knife back over the last cut fired f^r again 10 steps after a good restabilize.
    starts = [k for k in range(len(acting)) if k == 0 or acting[k] != acting[k - 1] + 1]
    per_start = -(-AFTER_HOLD_FRAMES // len(starts))
    after = np.array([k for p in starts for k in range(p, min(p + per_start, len(frames))) if not labels[k]], int)
    after = np.setdiff1d(after, boundary)[:AFTER_HOLD_FRAMES]
    rest = np.setdiff1d(zeros, np.union1d(boundary, after))
    take = min(len(rest), RESTAB_FRAMES - len(ones) - len(boundary) - len(after))
    spread = rest[np.round(np.linspace(0, len(rest) - 1, take)).astype(int)] if take else rest[:0]
    for k in np.union1d(np.union1d(ones, boundary), np.union1d(after, spread)):
        obs = frames[k][1]
        tape.add_step(
            {c: obs[keys.image_key(c)] for c in cameras}, int(labels[k]), step=int(k), ee_pose=obs[keys.EE_POSE]
        )
    tape.end_episode(seed)


def _record_demos(config, env, tape: _Tape, steps, cameras, progress: float, seed: int) -> None:
    """The acting, stabilizer or bimanual demos of one episode (none below ``config.min_progress``)."""
    if progress < config.min_progress:
        return
    if config.kind == "bimanual":
        for _, obs, action, *_ in steps:
            tape.add_step(_obs_subset(obs, cameras), action, reward=0.0, done=False)
        tape.end_episode({"seed": seed, "progress": progress})
        return
    phase = "act" if config.kind == "acting" else "stabilize"
    for segment in _segments(steps, phase):
        if config.kind == "stabilizer":
            segment = [s for s in segment if np.linalg.norm(s[2][keys.arm_slice(env.task.stabilizer_arm)][:3]) > 1e-6]
            if len(segment) < 2:
                continue
        for k, (_, obs, action, _, _, label) in enumerate(segment):
            if config.kind == "acting":
                a = label  # the expert's clean action (DART); the executed one is in ``action``
            else:
                a = action[keys.arm_slice(env.task.stabilizer_arm)][:3]
            tape.add_step(_obs_subset(obs, cameras), a, reward=0.0, done=k == len(segment) - 1)
        tape.end_episode({"seed": seed, "progress": progress})
