"""What the simulator knows that a real robot would have to be told: the oracle of a task, at one instant.

Data collection labels with it (the points to hold and grasp, when to restabilize), the ``oracle`` method acts on
it, and failure attribution compares the learned parts against it. Every field is declared here, once.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np


@dataclass(frozen=True, eq=False)
class Oracle:
    """Privileged facts of a task now. Points in m (world), pixels in the task's keypoint camera.

    Attributes:
        stabilize_point_world, stabilize_point_px: the point the stabilizer should hold now.
        poor_point_world: a point outside the valid region (the object's far end, the wrong plate).
        restabilize_needed: the current hold no longer serves; the stabilizer must move.
        actor_grasp_world, actor_grasp_px: where the actor grasps next.
        actor_grasped: the actor holds what it must act with.
        actor_release: the actor must let go now (a sub-goal is complete: a cap is seated, a plate ground).
        stabilizer_grasped: the stabilizer holds something.
        stabilizer_in_region: the stabilizer holds a valid point.
        subtask: index of the current sub-goal (cut, marker, plate; 0 for a continuous task).
        extra: task-specific facts for logs (JSON-ready values).
    """

    stabilize_point_world: np.ndarray
    stabilize_point_px: np.ndarray
    poor_point_world: np.ndarray
    restabilize_needed: bool
    actor_grasp_world: np.ndarray
    actor_grasp_px: np.ndarray
    actor_grasped: bool
    stabilizer_grasped: bool
    stabilizer_in_region: bool
    subtask: int
    actor_release: bool = False
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("stabilize_point_world", "poor_point_world", "actor_grasp_world"):
            object.__setattr__(self, name, np.asarray(getattr(self, name), dtype=float).reshape(3))
        for name in ("stabilize_point_px", "actor_grasp_px"):
            object.__setattr__(self, name, np.asarray(getattr(self, name), dtype=float).reshape(2))
        for name in ("restabilize_needed", "actor_grasped", "actor_release", "stabilizer_grasped"):
            object.__setattr__(self, name, bool(getattr(self, name)))
        object.__setattr__(self, "stabilizer_in_region", bool(self.stabilizer_in_region))
        object.__setattr__(self, "subtask", int(self.subtask))

    def __eq__(self, other: object) -> bool:  # arrays compare by value (gymnasium compares infos)
        if not isinstance(other, Oracle):
            return NotImplemented
        a, b = self.to_dict(), other.to_dict()
        return a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) if k != "extra" else a[k] == b[k] for k in a)

    __hash__ = None  # mutable arrays inside: not hashable

    def point(self, key: str) -> tuple[np.ndarray, np.ndarray]:
        """``(world (3,), pixel (2,))`` of ``"stabilize_point"``, ``"actor_grasp"`` (or ``"poor_point"``: pixel NaN)."""
        if key == "poor_point":
            return self.poor_point_world, np.full(2, np.nan)
        return getattr(self, f"{key}_world"), getattr(self, f"{key}_px")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready copy (arrays as lists), e.g. for event logs."""
        out = asdict(self)
        return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in out.items()}
