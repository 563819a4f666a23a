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
from typing import TYPE_CHECKING, Any, ClassVar

import mujoco
import numpy as np

from buds.errors import ConfigError, UnknownNameError
from buds.sim.workcell import TaskXml
from buds.taskspec import TaskSpec

if TYPE_CHECKING:
    from buds.sim.oracle import Oracle
    from buds.sim.scene import Scene

_REGISTRY: dict[str, type[Task]] = {}
_imported: set[str] = set()
TASK_MODULES_ENV = "BUDS_TASK_MODULES"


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


class Task(TaskSpec, abc.ABC):
    """Base class of a simulated task: a :class:`~buds.taskspec.TaskSpec` plus its scene.

    Class attributes (besides the spec's):
        max_step_motion_m: the furthest any free object (a body with degrees of freedom hanging from the world)
            may move in one control step under any stabilizer condition; more means the physics misbehaved. The
            smoke test over every task checks it.
        demo_noise: the scripted actor's noise when it records acting demonstrations (fraction of each phase's
            speed; the clean action is the label, DART-style), chosen per task so the demos still succeed.
        tinted_parts: groups of geoms or flexes that point sets under ``CollectConfig.random_colours="all"``
            recolour per episode, one drawn colour a group, away from :meth:`unseen_colours`
            (:func:`buds.sim.workcell.random_part_tints`; Jacket Zip: its slider and its cloth, whose colours the
            unseen jackets change); ``()``: none.
    """

    max_step_motion_m: ClassVar[float] = 0.05  # the arms' own limit per step: nothing they push moves faster
    demo_noise: ClassVar[float] = 0.0
    tinted_parts: ClassVar[tuple[tuple[str, ...], ...]] = ()

    def unseen_colours(self) -> list[tuple[float, float, float]]:
        """RGB colours of the task's unseen (out-of-distribution) objects, which no random part tint may come near
        (:func:`buds.sim.workcell.random_part_tints`); default: none."""
        return []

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

    # --- scripted actor and oracle region ------------------------------------------------------------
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
