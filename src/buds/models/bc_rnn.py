"""BC-RNN in robomimic's style: the acting policy, BC-Stabilizer (2-mode GMM) and Monolithic (14-D actions).

Per camera a ResNet-18 conv trunk + spatial softmax + linear -> 64-d feature; features of all cameras and the
(normalised) proprioception feed an LSTM; a head gives either one action (deterministic, tanh) or a Gaussian
mixture over actions. Actions are normalised to [-1, 1] by per-dimension min/max statistics stored as buffers,
so they travel with the checkpoint. The network is stateless: training uses ``forward``/``loss``, and the
run-time wrapper :class:`buds.policy.bc_rnn.BCRNNPolicy` keeps the LSTM state between steps, passing it to
``predict`` and clearing it every ``seq_len`` steps (robomimic's horizon).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn
from torch.distributions import Categorical, Independent, MixtureSameFamily, Normal

from buds import keys
from buds.errors import ConfigError
from buds.models.image import check_crops
from buds.models.normalization import PolicyNormalization
from buds.models.visual_core import VisualCore

HEADS = ("deterministic", "gmm")


@dataclass(frozen=True)
class BCRNNConfig:
    """Architecture of :class:`BCRNN`. ``image_size`` is (W, H); ``proprio_keys`` concatenate in order.
    ``cameras`` names the image inputs, one encoder each: cameras, and the names of ``crops``."""

    cameras: tuple[str, ...] = ("overhead", "wrist")
    proprio_keys: tuple[str, ...] = (keys.EE_POSE,)
    proprio_dim: int = 3
    action_dim: int = 3
    image_size: tuple[int, int] = (128, 96)
    feature_dim: int = 64
    num_kp: int = 32
    encoder_width: float = 1.0  # ResNet-18 width multiplier of the camera encoders (1 = torchvision's layout)
    encoder_stages: int = 4  # ResNet-18 stages the camera encoders keep (4 = the whole trunk, robomimic's)
    rnn_hidden: int = 1000
    rnn_layers: int = 2
    seq_len: int = 20
    head: str = "gmm"
    num_modes: int = 5
    min_std: float = 1e-4
    crops: tuple = ()  # image inputs among ``cameras`` cut from a camera's image (buds.models.image.Crop)
    # Proprio entries also fed at a fine scale: ((start, stop, scale), ...) -> tanh(proprio[start:stop] / scale).
    fine_inputs: tuple = ()

    def __post_init__(self):
        object.__setattr__(self, "crops", check_crops(self.crops, "BCRNNConfig.crops"))
        fine = tuple((int(a), int(b), float(s)) for a, b, s in self.fine_inputs)
        for a, b, s in fine:
            if not (0 <= a < b <= self.proprio_dim and s > 0):
                raise ConfigError(
                    f"BCRNNConfig.fine_inputs entry {(a, b, s)}: need 0 <= start < stop <= proprio_dim "
                    f"({self.proprio_dim}) and scale > 0"
                )
        object.__setattr__(self, "fine_inputs", fine)
        if self.head not in HEADS:
            raise ConfigError(f"BCRNNConfig.head={self.head!r}; allowed: {', '.join(HEADS)}")
        for name in (
            "proprio_dim",
            "action_dim",
            "feature_dim",
            "num_kp",
            "rnn_hidden",
            "rnn_layers",
            "seq_len",
            "num_modes",
            "encoder_stages",
        ):
            value = getattr(self, name)
            if not isinstance(value, int) or value < (0 if name == "proprio_dim" else 1):
                raise ConfigError(f"BCRNNConfig.{name}={value!r}; must be an integer >= 1")
        if len(self.image_size) != 2 or min(self.image_size) < 32:
            raise ConfigError(f"BCRNNConfig.image_size={self.image_size}; need (W, H) with both >= 32")


class BCRNN(PolicyNormalization):
    """Images ``{camera: (B, T, 3, H, W)}`` float in [0, 255] + proprio (B, T, P) -> action distribution."""

    def __init__(self, config: BCRNNConfig):
        super().__init__()
        self.config = config
        c = config
        self.encoders = nn.ModuleDict(
            {cam: VisualCore(c.feature_dim, c.num_kp, c.encoder_width, c.encoder_stages) for cam in c.cameras}
        )
        fine_dim = sum(b - a for a, b, _ in c.fine_inputs)
        self.rnn = nn.LSTM(
            c.feature_dim * len(c.cameras) + c.proprio_dim + fine_dim, c.rnn_hidden, c.rnn_layers, batch_first=True
        )
        out = c.action_dim if c.head == "deterministic" else c.num_modes * (2 * c.action_dim + 1)
        self.decoder = nn.Linear(c.rnn_hidden, out)
        self.register_normalization(c.action_dim, c.proprio_dim)

    def output_shape(self, input_shape=None) -> tuple[int]:
        """Per time step the policy outputs one action of ``action_dim``."""
        return (self.config.action_dim,)

    def forward(self, images: dict[str, torch.Tensor], proprio: torch.Tensor, hidden=None):
        """Returns (head output, new hidden). Head output: normalised actions (B, T, A) for the deterministic
        head, or the GMM's (means (B,T,K,A), stds (B,T,K,A), logits (B,T,K))."""
        b, t = proprio.shape[:2]
        feats = [self.encoders[cam](images[cam].flatten(0, 1)).reshape(b, t, -1) for cam in self.config.cameras]
        feats.append(self.normalize_proprio(proprio))
        feats.extend(torch.tanh(proprio[..., a:b] / s) for a, b, s in self.config.fine_inputs)
        out, hidden = self.rnn(torch.cat(feats, dim=-1), hidden)
        raw = self.decoder(out)
        if self.config.head == "deterministic":
            return torch.tanh(raw), hidden
        k, a = self.config.num_modes, self.config.action_dim
        means = torch.tanh(raw[..., : k * a].reshape(b, t, k, a))
        stds = F.softplus(raw[..., k * a : 2 * k * a].reshape(b, t, k, a)) + self.config.min_std
        return (means, stds, raw[..., 2 * k * a :]), hidden

    def loss(self, images, proprio, actions, mask: torch.Tensor | None = None) -> torch.Tensor:
        """Imitation loss on raw ``actions`` (B, T, A): MSE (deterministic) or GMM negative log-likelihood,
        averaged over the steps where ``mask`` (B, T) is true."""
        return self.loss_of(self(images, proprio)[0], actions, mask)

    def loss_of(self, out, actions, mask: torch.Tensor | None = None) -> torch.Tensor:
        """:meth:`loss` of a head output ``out`` that :meth:`forward` gave (validation: one forward pass for the
        loss and the actions)."""
        target = self.normalize_actions(actions)
        if self.config.head == "deterministic":
            per_step = ((out - target) ** 2).mean(-1)
        else:
            per_step = -gmm(*out).log_prob(target)
        if mask is None:
            return per_step.mean()
        mask = mask.float()
        return (per_step * mask).sum() / mask.sum().clamp(min=1)

    def predict(self, images, proprio, hidden=None):
        """Raw (unnormalised) actions (B, T, A): the deterministic output, or the mean of the most likely
        mixture component (robomimic's low-noise evaluation, without sampling). Returns (actions, hidden)."""
        out, hidden = self(images, proprio, hidden)
        return self.actions_of(out), hidden

    def actions_of(self, out) -> torch.Tensor:
        """The raw actions of a head output ``out`` (see :meth:`predict`)."""
        if self.config.head == "gmm":
            means, _, logits = out
            best = logits.argmax(-1)[..., None, None].expand(*means.shape[:2], 1, means.shape[-1])
            out = means.gather(2, best)[:, :, 0]
        return self.unnormalize_actions(out)


def gmm(means: torch.Tensor, stds: torch.Tensor, logits: torch.Tensor) -> MixtureSameFamily:
    """The Gaussian mixture over actions: ``means``/``stds`` (..., K, A), ``logits`` (..., K)."""
    return MixtureSameFamily(Categorical(logits=logits), Independent(Normal(means, stds), 1))
