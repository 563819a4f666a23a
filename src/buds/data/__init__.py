"""Datasets on disk (HDF5): episode files in robomimic's layout, keypoint sets and restabilize sets.

This package does not import torch; the training datasets that wrap these files live in :mod:`buds.training`.
"""

from buds.data.episodes import Episode, EpisodeWriter, read_env_meta, read_episodes, read_split
from buds.data.keypoints import KeypointSet, KeypointSetWriter, read_keypoint_set
from buds.data.restab import RestabSet, RestabSetWriter, read_restab_set
from buds.data.validate import Problem, validate

__all__ = [
    "Episode",
    "EpisodeWriter",
    "KeypointSet",
    "KeypointSetWriter",
    "Problem",
    "RestabSet",
    "RestabSetWriter",
    "read_env_meta",
    "read_episodes",
    "read_keypoint_set",
    "read_restab_set",
    "read_split",
    "validate",
]
