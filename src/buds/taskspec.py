"""What every layer reads about a task, simulated or real: the :class:`TaskSpec` (no MuJoCo here).

Names, variants, start conditions, cameras, which arm plays which role, the grasp geometry, the carry pose, the
parking positions, the restabilization count and the paper's figures. The simulated scene (MJCF, physics events,
oracle, scripted actor) extends it in :class:`buds.sim.task.Task`; a real-robot setup reads the same spec.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from buds.errors import ConfigError, UnknownNameError

R_DOWN = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])  # TCP z pointing down, x along world x
# The pads reach 12 mm below the TCP: a top-down grasp lower than this would press them into the table.
MIN_TOPDOWN_GRASP_Z_M = 0.014
# Random colours of a keypoint or grasp set (CollectConfig.random_colours): none, the table's, the table's and the
# task's own parts' (Task.tinted_parts).
RANDOM_COLOURS = ("", "table", "all")


Figure = tuple[float, float]  # success %, its std


@dataclass(frozen=True)
class PaperFigures:
    """The paper's real-robot results for one task, which reports print beside ours.

    Attributes:
        table1: start condition (``""``: none) -> method (``bc-stabilizer``, ``no-restable``, ``buds``) -> figure,
            ``None`` where the paper did not evaluate the method.
        table1_failures: start -> BUDS failure counts (ŵˢ, πᵃ, fʳ, G) over 10 trials.
        table2: out-of-distribution figures (BUDS easy, BUDS hard, 40-Demo hard) and the BUDS failure counts
            over their 20 trials, or ``None`` where the paper has none.
    """

    table1: dict[str, dict[str, Figure | None]]
    table1_failures: dict[str, tuple[int, int, int, int]]
    table2: tuple[Figure, Figure, Figure, tuple[int, int, int, int]] | None = None


class TaskSpec:
    """The robot-agnostic part of a task.

    Class attributes:
        name: registry / CLI name.
        title: the name people read (reports, tables): ``"Cut Vegetable"``.
        starts: start conditions (Jacket Zip: clean, occluded); the first is the default; empty: none.
        tags: what the benchmark does with the task: ``benchmark`` (``buds reproduce`` runs it), ``no_restable``
            (the No-Restable baseline is evaluated on it, as in the paper's Table 1), ``ood`` (the easy and
            hard variants are evaluated, Table 2).
        keypoint_variants: the variants whose images train the keypoint model (Jacket Zip: three jackets).
        paper: the paper's figures for the task (:class:`PaperFigures`), ``None`` for a task not in the paper.
        policy_cameras: cameras of the acting policy and the restabilizing classifier (the paper's camera table).
        keypoint_camera: camera of the stabilizing and grasp keypoint models (overhead in the paper).
        keypoint_min_width: the keypoint camera's images are at least this wide (px): it renders at the smallest
            whole multiple of the policy image size that reaches it (0: the policy size). A point model is only as
            precise as its camera's pixel: at 160×120 the overhead camera sees 7.6 mm per pixel, about half a
            marker's width; the paper's 640×480 camera saw 1.9 mm. See :meth:`keypoint_image_scale`.
        keypoint_images: image–keypoint pairs in f^k's set, ``buds collect --kind keypoint``'s default and the
            quick and tiny presets' (``0``: the paper's 30, :data:`buds.collection.DEFAULT_N`; the paper preset
            always takes 30). Pepper Grinder sets 60: with 30,
            its f^k pointed at the blue plate instead of the pink one after the first restabilize on 3 of 20 seeds,
            with 60 on none (BUDS 83.3 -> 95.0 %, 20 trials; docs/learning.md, twenty-sixth pass).
        keypoint_colour_augment: the colour augmentation f^k trains with on this task
            (``ImageTrainConfig.colour_augment``; ``""``: the preset's). A task whose target is told by its colour
            sets ``"paper"``: Pepper Grinder's next plate is the next colour in the order, and with colours drawn
            from the whole hue circle its f^k put 16 of 30 held-out points on another plate.
        grasp_colour_augment: the colour augmentation f^g trains with on this task (``""``: the preset's).
            Jacket Zip sets ``"strong_negative"``: its unseen jackets invert the training ones' contrast (a dark
            slider on light cloth, a gold one on black), and f^g trained with negatives among its images lost
            fewer sliders (easy 15.1 -> 30.0 %, hard 25.4 -> 34.3 %; docs/learning.md, twenty-first pass).
        point_random_colours: the random colours the task's keypoint and grasp sets are collected with, one of
            :data:`RANDOM_COLOURS` (``CollectConfig.random_colours``, ``buds collect --random-colours``): ``"table"``
            a table tint per episode, ``"all"`` also colours for the task's ``tinted_parts``, ``""`` none; so f^k
            and f^g cannot find the object by one table's (or one object's) colour. Jacket Zip sets ``"table"``:
            with one grey table its f^k put 0 of 9 first holds on the unseen jackets in the region (7 of 9 with
            table tints), and its f^g lost the easy jacket's slider by 394 px (5 px with table tints). ``"all"``
            scored higher on the easy jacket and lower on the training ones (docs/learning.md, nineteenth pass).
        keypoint_lr_schedule: the learning-rate schedule f^k trains with on this task (``TrainConfig.lr_schedule``;
            ``""``: the preset's). Pepper Grinder's f^k, on the paper's colour table, sets ``"cosine"``.
        acting_crops: extra image inputs of the quick preset's acting policy π^a (``PolicyTrainConfig.crops``,
            :data:`buds.models.image.Crop`): parts of a policy camera's stored image, seen at that image's full
            resolution instead of the policy's 64×48 (``()``: none). The paper preset takes none.
        restab_point_crops: extra inputs of the quick preset's restabilizing classifier f^r
            (``RestabTrainConfig.point_crops``, :data:`buds.models.image.PointCrop`): windows of a static policy
            camera's image centred on the stabilizer's TCP (``()``: none). The paper preset takes none.
        restab_tcp_offset: the quick preset's f^r also reads the arms' TCP offset (``RestabTrainConfig.tcp_offset``,
            :func:`buds.keys.tcp_offset`: where the actor is relative to the stabilizer), beside its images. The
            paper preset reads images only.
        restab_actor_rollouts: rollouts of the learned π^a that ``buds reproduce`` adds to f^r's scripted ones
            (``0``: none, the paper's 20 demonstration rollouts only). With N > 0, f^r trains after π^a (after
            its selection by rollouts) on the scripted set and N rollouts in which that π^a acts beside the oracle
            stabilizer, labelled by the oracle (DAgger-style: f^r sees the frames of the policy it runs beside).
            Cut Vegetable sets 20 (docs/learning.md, twenty-fifth pass). ``--restab-actor-rollouts`` overrides it.
        actor_space: ``"xyz"`` (Δ position) or ``"rpy"`` (Δ roll, pitch, yaw; Pepper Grinder).
        stabilizer_arm, actor_arm: which physical arm plays each role (the actor carries the wrist camera).
        variants: object variants this task offers; ``"train"`` first.
        max_steps: control steps (10 Hz) before an episode is truncated.
        num_subtasks: sub-goals the progress metric counts (3 cuts, markers, plates); 1 for a continuous task.
        actor_pregrasped: the actor holds its tool from the start and never grasps (Cut Vegetable's knife): the
            task has no grasp keypoint data or model.
    """

    name: ClassVar[str] = ""
    title: ClassVar[str] = ""
    starts: ClassVar[tuple[str, ...]] = ()
    tags: ClassVar[frozenset[str]] = frozenset()
    keypoint_variants: ClassVar[tuple[str, ...]] = ("train",)
    paper: ClassVar[PaperFigures | None] = None
    policy_cameras: ClassVar[tuple[str, ...]] = ("overhead", "side")
    keypoint_camera: ClassVar[str] = "overhead"
    keypoint_min_width: ClassVar[int] = 0
    keypoint_images: ClassVar[int] = 0
    keypoint_colour_augment: ClassVar[str] = ""
    keypoint_lr_schedule: ClassVar[str] = ""
    grasp_colour_augment: ClassVar[str] = ""
    point_random_colours: ClassVar[str] = ""
    acting_crops: ClassVar[tuple] = ()
    restab_point_crops: ClassVar[tuple] = ()
    restab_tcp_offset: ClassVar[bool] = False
    restab_actor_rollouts: ClassVar[int] = 0
    actor_space: ClassVar[str] = "xyz"
    stabilizer_arm: ClassVar[str] = "left"
    actor_arm: ClassVar[str] = "right"
    variants: ClassVar[tuple[str, ...]] = ("train",)
    max_steps: ClassVar[int] = 300
    num_subtasks: ClassVar[int] = 1  # sub-goals in the progress metric (cuts, markers, plates); 1 = continuous
    actor_pregrasped: ClassVar[bool] = False

    def __init__(self, variant: str = "train", start: str | None = None):
        if variant not in self.variants:
            raise UnknownNameError(f"{self.name} variant", variant, self.variants)
        if start is not None and not self.starts:
            raise ConfigError(f"task {self.name!r} has no start conditions (got start {start!r}); leave it out")
        if start is not None and start not in self.starts:
            raise UnknownNameError(f"{self.name} start", start, self.starts)
        self.variant = variant
        self.start = start if start is not None else (self.starts[0] if self.starts else None)

    # --- roles -------------------------------------------------------------------------------------------
    stabilizer_carries: ClassVar[bool] = False
    """The stabilizer starts with the object grasped (``after_reset``) and stabilizes by carrying it to the point
    and holding it still there, instead of grasping the scene at the point (Pepper Grinder). ``Roles.hold`` then
    moves to :meth:`carry_pose`, ``Roles.release`` keeps the gripper closed, and parking lets go first."""

    def carry_pose(self, point_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Stabilizer TCP pose (position (3,), rotation (3, 3)) holding the carried object at a stabilizing point.

        Only used when ``stabilizer_carries``; default: the TCP at the point, in the stabilizer's grasp orientation.
        """
        return np.asarray(point_world, dtype=float).copy(), self.stabilizer_grasp_rot()

    def stabilizer_grasp_rot(self) -> np.ndarray:
        """The stabilizer's fixed grasp orientation (world rotation of its TCP); default: straight down."""
        return R_DOWN.copy()

    def actor_grasp_rot(self) -> np.ndarray:
        """The actor's fixed grasp orientation; default: straight down."""
        return R_DOWN.copy()

    def grasp_point_from_surface(self, point_world: np.ndarray, role: str) -> np.ndarray:
        """The TCP point of a grasp at a surface point seen by a depth camera (``role``: stabilizer / actor).

        A keypoint deprojects onto the object's visible surface; the fixed-orientation grasp closes its pads
        around the object below it. Default: a top-down grasp is raised so the pads (reaching 12 mm below the
        TCP) stay clear of the table. Tasks override it with their grasp height (e.g. a cloth pin).
        """
        point = np.asarray(point_world, dtype=float).copy()
        rot = self.stabilizer_grasp_rot() if role == "stabilizer" else self.actor_grasp_rot()
        if rot[2, 2] < -0.9:
            point[2] = max(point[2], MIN_TOPDOWN_GRASP_Z_M)
        return point

    @classmethod
    def keypoint_image_scale(cls, width: int) -> int:
        """The whole factor by which the keypoint camera's images exceed the policy image ``width``."""
        return max(1, -(-int(cls.keypoint_min_width) // int(width)))

    @property
    def restabilizations(self) -> int:
        """Restabilizes a successful episode makes: one between sub-goals. Restab rollouts delay each in turn, so
        f^r sees every one of them needed (a continuous task such as Jacket Zip overrides it)."""
        return max(self.num_subtasks - 1, 1)

    def seen_surface_z(self, role: str) -> float | None:
        """Height (m) of the surface ``role``'s keypoints lie on, for objects lying flat (``None``: not known).

        A deprojected keypoint far above it saw an arm in front of the object, and the robot moves it along the
        camera ray down to this height (:meth:`buds.runtime.sim_robot.SimRobot.hold`)."""
        return None

    def actor_aside_position(self) -> np.ndarray | None:
        """Where an actor that holds its tool waits while the stabilizer restabilizes, out of the keypoint camera's
        view (world TCP position (3,), orientation kept); it moves back before it acts again
        (:meth:`buds.runtime.roles.Roles.step_aside`). ``None`` (default): it stays where it is."""
        return None

    def park_position(self, arm: str) -> np.ndarray:
        """Where an arm waits when it has no role to play (the ``none`` stabilizer condition)."""
        x = -0.42 if arm == "left" else 0.42
        return np.array([x, 0.25, 0.35])
