"""A fifth task in one file, outside buds: how a user adds one (loaded through ``$BUDS_TASK_MODULES``).

It reuses Marker Cap's scene and scripted actor and declares everything the layers above the simulator read:
title, start conditions, keypoint variants, tags. The ``far`` start moves every marker and cap 1 cm away from the
arms' bases, so the two start conditions are different episodes.
"""

from __future__ import annotations

from buds.sim.task import register_task
from buds.sim.tasks.marker_cap import MarkerCap

FAR_SHIFT_M = 0.01


@register_task("toy_markers")
class ToyMarkers(MarkerCap):
    title = "Toy Markers"
    starts = ("near", "far")
    tags = frozenset({"benchmark"})
    keypoint_variants = ("train", "easy")
    paper = None

    def reset(self, env, rng) -> None:
        super().reset(env, rng)
        if self.start == "far":
            for adr in (*self._m_qpos, *self._c_qpos):
                env.data.qpos[adr + 1] += FAR_SHIFT_M
