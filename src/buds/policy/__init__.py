"""Policies and models at run time: learned wrappers over checkpoints and simulator oracles."""

from buds.policy.base import ArrivalOracle, Components, KeypointPrediction, PointModel, Policy, RestabModel

__all__ = ["ArrivalOracle", "Components", "KeypointPrediction", "PointModel", "Policy", "RestabModel"]
