"""Marker Cap whose episode kills its own Ray worker process once (loaded through ``$BUDS_TASK_MODULES``).

The first reset in a process that has ``$BUDS_TEST_DIE_MARKER`` set (the test's Ray cluster sets it for its
workers, never for the test process) creates that marker file and SIGKILLs its process; every later reset, in any
process, finds the marker and runs the episode. So exactly one worker dies, in the middle of a collection.
"""

from __future__ import annotations

import os

from die import die_if_first

from buds.sim.task import register_task
from buds.sim.tasks.marker_cap import MarkerCap

MARKER_ENV = "BUDS_TEST_DIE_MARKER"


@register_task("marker_cap_dies_once")
class MarkerCapDiesOnce(MarkerCap):
    title = "Marker Cap (kills its worker once)"
    tags = frozenset()  # not in the benchmark
    paper = None

    def reset(self, env, rng) -> None:
        marker = os.environ.get(MARKER_ENV)
        if marker:
            die_if_first(marker)
        super().reset(env, rng)
