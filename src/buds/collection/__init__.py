"""Datasets from the simulator: scripted experts and oracles in place of teleoperation and annotation."""

from buds.collection.collect import DEFAULT_N, KINDS, CollectConfig, default_count, run

__all__ = ["DEFAULT_N", "KINDS", "CollectConfig", "default_count", "run"]
