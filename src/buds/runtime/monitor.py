"""The task-monitoring questions Algorithm 1 asks while the actor works, behind one interface.

Whether the actor holds its tool, whether it must let go now (a sub-goal is complete), whether the task is done and
how far it got: in simulation the task's oracle answers (:class:`OracleMonitor`); on a real robot an operator does
(:class:`buds.real.operator.OperatorMonitor`), and a learned success detector could. A robot adapter answers the
loop's questions from its monitor, so changing who answers changes no robot and no loop code.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

if TYPE_CHECKING:
    from buds.sim.env import BudsEnv

# Oracle facts logged with every loop event, for failure attribution.
ANNOTATION_KEYS = ("restabilize_needed", "stabilizer_in_region", "stabilizer_grasped", "actor_grasped", "subtask")


@runtime_checkable
class TaskMonitor(Protocol):
    """Answers to the loop's questions about the task (not about the arms)."""

    def actor_grasped(self) -> bool:
        """Whether the actor holds what it must act with."""

    def actor_release_needed(self) -> bool:
        """Whether the actor must let go now (a sub-goal is complete)."""

    def is_done(self) -> bool:
        """Whether the task is complete."""

    def progress(self) -> float | None:
        """Fraction of the task completed, where it can be told (``None`` otherwise)."""

    def annotations(self) -> dict[str, Any]:
        """Privileged facts for failure attribution, logged with each loop event (empty where there are none)."""


class AnsweredByMonitor:
    """Mixin of a robot adapter whose task-monitoring answers all come from its ``monitor``."""

    monitor: TaskMonitor

    def actor_grasped(self) -> bool:
        return self.monitor.actor_grasped()

    def actor_release_needed(self) -> bool:
        return self.monitor.actor_release_needed()

    def is_done(self) -> bool:
        return self.monitor.is_done()

    def progress(self) -> float | None:
        return self.monitor.progress()

    def annotations(self) -> dict[str, Any]:
        return self.monitor.annotations()


class OracleMonitor:
    """The simulator's answers, from the task's :class:`~buds.sim.oracle.Oracle` and progress."""

    def __init__(self, env: BudsEnv):
        self.env = env

    def actor_grasped(self) -> bool:
        oracle = self.env.task.oracle(self.env)
        return oracle is None or oracle.actor_grasped

    def actor_release_needed(self) -> bool:
        oracle = self.env.task.oracle(self.env)
        return oracle is not None and oracle.actor_release

    def is_done(self) -> bool:
        return self.progress() >= 1.0 - 1e-9

    def progress(self) -> float:
        return float(self.env.task.progress(self.env))

    def annotations(self) -> dict[str, Any]:
        oracle = self.env.task.oracle(self.env)
        out: dict[str, Any] = {} if oracle is None else {k: getattr(oracle, k) for k in ANNOTATION_KEYS}
        out["progress"] = self.progress()
        return out
