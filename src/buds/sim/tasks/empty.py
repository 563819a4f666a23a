"""The bare workcell: both arms over an empty table (``buds/Workcell-v0``)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from buds.sim.task import Task, register_task
from buds.sim.workcell import TaskXml

if TYPE_CHECKING:
    from buds.sim.scene import Scene


@register_task("workcell")
class EmptyTable(Task):
    """No objects; progress is always 0. Used to test the arms, control and cameras."""

    policy_cameras = ("overhead", "side")
    max_steps = 200

    def xml(self) -> TaskXml:
        return TaskXml()

    def progress(self, env: Scene) -> float:
        return 0.0
