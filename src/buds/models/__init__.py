"""Pure networks (no training code): ResNets, the keypoint heatmap model, the restab classifier, the acting
policies (BC-RNN, action chunking)."""

from buds.models.bc_rnn import BCRNN, BCRNNConfig
from buds.models.chunk import ChunkConfig, ChunkNet
from buds.models.classifier import ClassifierConfig, RestabClassifier
from buds.models.heatmap import (
    HeatmapConfig,
    KeypointHeatmapNet,
    gaussian_heatmap,
    heatmap_peak,
    heatmap_sigma,
)
from buds.models.resnet import ResNet
from buds.models.spatial_softmax import SpatialSoftmax
from buds.models.visual_core import VisualCore

__all__ = [
    "BCRNN",
    "BCRNNConfig",
    "ChunkConfig",
    "ChunkNet",
    "ClassifierConfig",
    "HeatmapConfig",
    "KeypointHeatmapNet",
    "RestabClassifier",
    "ResNet",
    "SpatialSoftmax",
    "VisualCore",
    "gaussian_heatmap",
    "heatmap_peak",
    "heatmap_sigma",
]
