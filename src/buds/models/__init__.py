"""Pure networks (no training code): ResNets, the keypoint heatmap model, the restab classifier, BC-RNN."""

from buds.models.bc_rnn import BCRNN, BCRNNConfig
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

__all__ = [
    "BCRNN",
    "BCRNNConfig",
    "ClassifierConfig",
    "HeatmapConfig",
    "KeypointHeatmapNet",
    "RestabClassifier",
    "ResNet",
    "SpatialSoftmax",
    "gaussian_heatmap",
    "heatmap_peak",
    "heatmap_sigma",
]
