"""The task interface every simulated BUDS task implements, and the task registry.

A task adds objects to the workcell (:class:`~buds.sim.workcell.TaskXml`), randomises them on reset from an
explicit generator, turns contact and motion into task events, and reports progress and oracles. The
environment (:class:`~buds.sim.env.BudsEnv`) owns the arms, cameras and control; a task never steps physics.
"""

from __future__ import annotations

import abc
import importlib
import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import mujoco
import numpy as np

from buds.errors import ConfigError, UnknownNameError
from buds.sim.workcell import R_DOWN, TaskXml

if TYPE_CHECKING:
    from buds.sim.oracle import Oracle
    from buds.sim.scene import Scene

_REGISTRY: dict[str, type[Task]] = {}
_imported: set[str] = set()
TASK_MODULES_ENV = "BUDS_TASK_MODULES"
# The pads reach 12 mm below the TCP: a top-down grasp lower than this would press them into the table.
MIN_TOPDOWN_GRASP_Z_M = 0.014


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


def register_task(name: str) -> Callable[[type[Task]], type[Task]]:
    """Class decorator registering a task under its CLI name (e.g. ``"cut_vegetable"``)."""

    def wrap(cls: type[Task]) -> type[Task]:
        cls.name = name
        cls.title = cls.__dict__.get("title") or name.replace("_", " ").title()
        _REGISTRY[name] = cls
        return cls

    return wrap


def task_names(tag: str | None = None) -> list[str]:
    """Names of every registered task, in registration order; with ``tag``, only the tasks carrying it."""
    _import_tasks()
    return [name for name, cls in _REGISTRY.items() if tag is None or tag in cls.tags]


def task_class(name: str) -> type[Task]:
    """The registered class of a task; unknown names raise an error listing the valid ones."""
    _import_tasks()
    if name not in _REGISTRY:
        raise UnknownNameError("task", name, _REGISTRY)
    return _REGISTRY[name]


def make_task(name: str, **kwargs: Any) -> Task:
    """Instantiate a registered task by name (``variant=``, ``start=``); bad names list the valid ones."""
    cls = task_class(name)
    unknown = sorted(set(kwargs) - {"variant", "start"})
    if unknown:
        raise ConfigError(f"task {name!r} takes no option {', '.join(unknown)}; its options: variant, start")
    return cls(**kwargs)


def env_id(name: str) -> str:
    """Gymnasium id of a task: ``cut_vegetable`` -> ``buds/CutVegetable-v0``."""
    return "buds/" + "".join(part.capitalize() for part in name.split("_")) + "-v0"


def _import_tasks() -> None:
    """Import the built-in tasks, then the modules named in ``$BUDS_TASK_MODULES`` (comma-separated).

    Importing a task module registers its task. The environment variable lets a task that lives outside
    :mod:`buds` (a user's package, a test) reach every process, including spawned collection and evaluation
    workers and the ``buds`` command.
    """
    import buds.sim.tasks  # noqa: F401  (registers the built-in tasks)

    for module in filter(None, (m.strip() for m in os.environ.get(TASK_MODULES_ENV, "").split(","))):
        if module not in _imported:
            try:
                importlib.import_module(module)
            except ImportError as exc:
                raise ConfigError(
                    f"${TASK_MODULES_ENV} names {module!r}, which cannot be imported ({exc}); fix the module path"
                ) from exc
            _imported.add(module)


class Task(abc.ABC):
    """Base class of a simulated task.

    Class attributes:
        name: registry / CLI name.
        title: the name people read (reports, tables): ``"Cut Vegetable"``.
        starts: start conditions (Jacket Zip: clean, occluded); the first is the default; empty: none.
        tags: what the benchmark does with the task: ``benchmark`` (``buds reproduce`` runs it), ``no_restable``
            (the No-Restable baseline is evaluated on it, as in the paper's Table 1), ``ood`` (the easy and
            hard variants are evaluated, Table 2).
        keypoint_variants: the variants whose images train the keypoint model (Jacket Zip: three jackets).
        paper: the paper's figures for the task (:class:`PaperFigures`), ``None`` for a task not in the paper.
        max_step_motion_m: the furthest any free object (a body with degrees of freedom hanging from the world)
            may move in one control step under any stabilizer condition; more means the physics misbehaved. The
            smoke test over every task checks it.
        policy_cameras: cameras of the acting policy and the restabilizing classifier (the paper's camera table).
        keypoint_camera: camera of the stabilizing and grasp keypoint models (overhead in the paper).
        actor_space: ``"xyz"`` (Δ position) or ``"rpy"`` (Δ roll, pitch, yaw; Pepper Grinder).
        stabilizer_arm, actor_arm: which physical arm plays each role (the actor carries the wrist camera).
        variants: object variants this task offers; ``"train"`` first.
        max_steps: control steps (10 Hz) before an episode is truncated.
        num_subtasks: sub-goals the progress metric counts (3 cuts, markers, plates); 1 for a continuous task.
        demo_noise: the scripted actor's noise when it records acting demonstrations (fraction of each phase's
            speed; the clean action is the label, DART-style), chosen per task so the demos still succeed.
        actor_pregrasped: the actor holds its tool from the start and never grasps (Cut Vegetable's knife): the
            task has no grasp keypoint data or model.
    """

    name: ClassVar[str] = ""
    title: ClassVar[str] = ""
    starts: ClassVar[tuple[str, ...]] = ()
    tags: ClassVar[frozenset[str]] = frozenset()
    keypoint_variants: ClassVar[tuple[str, ...]] = ("train",)
    paper: ClassVar[PaperFigures | None] = None
    max_step_motion_m: ClassVar[float] = 0.05  # the arms' own limit per step: nothing they push moves faster
    policy_cameras: ClassVar[tuple[str, ...]] = ("overhead", "side")
    keypoint_camera: ClassVar[str] = "overhead"
    actor_space: ClassVar[str] = "xyz"
    stabilizer_arm: ClassVar[str] = "left"
    actor_arm: ClassVar[str] = "right"
    variants: ClassVar[tuple[str, ...]] = ("train",)
    max_steps: ClassVar[int] = 300
    num_subtasks: ClassVar[int] = 1  # sub-goals in the progress metric (cuts, markers, plates); 1 = continuous
    demo_noise: ClassVar[float] = 0.0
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

    # --- model -------------------------------------------------------------------------------------------
    @abc.abstractmethod
    def xml(self) -> TaskXml:
        """The MJCF this task adds to the workcell."""

    def bind(self, model: mujoco.MjModel) -> None:
        """Resolve names to ids once, after compilation (no name look-ups in ``step``)."""

    # --- episode -----------------------------------------------------------------------------------------
    def reset(self, env: Scene, rng: np.random.Generator) -> None:
        """Randomise the objects (write ``env.data.qpos``; the env calls ``mj_forward`` after)."""

    def after_reset(self, env: Scene) -> None:
        """Called once the scene has settled after ``reset`` (e.g. to pre-grasp a tool)."""

    def on_substep(self, env: Scene) -> None:
        """Called after every physics step when ``needs_substep`` is true (events that need 2 ms resolution)."""

    needs_substep: ClassVar[bool] = False

    def on_control_step(self, env: Scene) -> None:
        """Called after every 10 Hz control step: detect task events from contact and motion."""

    @abc.abstractmethod
    def progress(self, env: Scene) -> float:
        """Fraction of the task completed, in [0, 1]."""

    def oracle(self, env: Scene) -> Oracle | None:
        """Privileged simulator knowledge for labels and failure attribution (:class:`~buds.sim.oracle.Oracle`);
        ``None`` for a scene without a task (the bare workcell)."""
        return None

    def select_grasp(self, env: Scene, arm: str, touching: set[str]) -> list[str]:
        """Bodies the closing gripper of ``arm`` takes hold of; default: bodies touching both pads."""
        return sorted(touching)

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

    def park_position(self, arm: str) -> np.ndarray:
        """Where an arm waits when it has no role to play (the ``none`` stabilizer condition)."""
        x = -0.42 if arm == "left" else 0.42
        return np.array([x, 0.25, 0.35])

    def make_actor_expert(self, rng: np.random.Generator, noise: float = 0.0):
        """The task's scripted actor (:class:`~buds.sim.scripted.ActorExpert`)."""
        raise NotImplementedError(f"task {self.name!r} has no scripted actor")

    # --- oracles -----------------------------------------------------------------------------------------
    def in_stabilize_region(self, env: Scene, points_world: np.ndarray) -> np.ndarray:
        """Whether world points (N, 3) lie in the valid stabilizing region now; returns bool (N,)."""
        return np.zeros(len(np.atleast_2d(points_world)), dtype=bool)


def check_fraction(name: str, value: float) -> float:
    """Validate a config fraction in [0, 1]."""
    if not 0.0 <= value <= 1.0:
        raise ConfigError(f"{name}={value} outside [0, 1]")
    return value
