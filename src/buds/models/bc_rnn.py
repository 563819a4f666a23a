"""BC-RNN in robomimic's style: the acting policy, BC-Stabilizer (2-mode GMM) and Monolithic (14-D actions).

Per camera a ResNet-18 conv trunk + spatial softmax + linear -> 64-d feature; features of all cameras and the
(normalised) proprioception feed an LSTM; a head gives either one action (deterministic, tanh) or a Gaussian
mixture over actions. Actions are normalised to [-1, 1] by per-dimension min/max statistics stored as buffers,
so they travel with the checkpoint. Training uses ``forward``/``loss``; the runtime uses ``reset``/``act``,
which keep the LSTM state inside the policy and clear it every ``seq_len`` steps (robomimic's horizon).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn
from torch.distributions import Categorical, Independent, MixtureSameFamily, Normal

from buds import keys
from buds.errors import ConfigError
from buds.models.image import to_tensor
from buds.models.resnet import ImageNormalize, ResNet
from buds.models.spatial_softmax import SpatialSoftmax

HEADS = ("deterministic", "gmm")


@dataclass(frozen=True)
class BCRNNConfig:
    """Architecture of :class:`BCRNN`. ``image_size`` is (W, H); ``proprio_keys`` concatenate in order."""

    cameras: tuple[str, ...] = ("overhead", "wrist")
    proprio_keys: tuple[str, ...] = (keys.EE_POSE,)
    proprio_dim: int = 3
    action_dim: int = 3
    image_size: tuple[int, int] = (128, 96)
    feature_dim: int = 64
    num_kp: int = 32
    encoder_width: float = 1.0  # ResNet-18 width multiplier of the camera encoders (1 = torchvision's layout)
    rnn_hidden: int = 1000
    rnn_layers: int = 2
    seq_len: int = 20
    head: str = "gmm"
    num_modes: int = 5
    min_std: float = 1e-4

    def __post_init__(self):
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
        ):
            value = getattr(self, name)
            if not isinstance(value, int) or value < (0 if name == "proprio_dim" else 1):
                raise ConfigError(f"BCRNNConfig.{name}={value!r}; must be an integer >= 1")
        if len(self.image_size) != 2 or min(self.image_size) < 32:
            raise ConfigError(f"BCRNNConfig.image_size={self.image_size}; need (W, H) with both >= 32")


class VisualCore(nn.Module):
    """(B, 3, H, W) float in [0, 255] -> (B, feature_dim): ResNet-18 trunk, spatial softmax, linear."""

    def __init__(self, feature_dim: int = 64, num_kp: int = 32, width: float = 1.0):
        super().__init__()
        self.normalize = ImageNormalize()
        self.backbone = ResNet(18, width=width)
        del self.backbone.fc
        self.pool = SpatialSoftmax(self.backbone.out_channels, num_kp)
        self.fc = nn.Linear(2 * num_kp, feature_dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.fc(self.pool(self.backbone.trunk(self.normalize(x))))


class BCRNN(nn.Module):
    """Images ``{camera: (B, T, 3, H, W)}`` float in [0, 255] + proprio (B, T, P) -> action distribution."""

    def __init__(self, config: BCRNNConfig):
        super().__init__()
        self.config = config
        c = config
        self.encoders = nn.ModuleDict({cam: VisualCore(c.feature_dim, c.num_kp, c.encoder_width) for cam in c.cameras})
        self.rnn = nn.LSTM(c.feature_dim * len(c.cameras) + c.proprio_dim, c.rnn_hidden, c.rnn_layers, batch_first=True)
        out = c.action_dim if c.head == "deterministic" else c.num_modes * (2 * c.action_dim + 1)
        self.decoder = nn.Linear(c.rnn_hidden, out)
        self.register_buffer("action_min", -torch.ones(c.action_dim))
        self.register_buffer("action_max", torch.ones(c.action_dim))
        self.register_buffer("proprio_mean", torch.zeros(c.proprio_dim))
        self.register_buffer("proprio_std", torch.ones(c.proprio_dim))
        self._hidden: tuple[torch.Tensor, torch.Tensor] | None = None
        self._steps = 0

    # ----- normalisation (statistics are buffers: they are saved in model.safetensors) -----
    def set_normalization(self, actions: np.ndarray, proprio: np.ndarray) -> None:
        """Fit statistics from all training ``actions`` (N, A) and ``proprio`` (N, P)."""
        a_min, a_max = actions.min(0), actions.max(0)
        span = np.maximum(a_max - a_min, 1e-6)  # constant dimensions map to 0
        mid = (a_max + a_min) / 2
        self.action_min.copy_(torch.as_tensor(mid - span / 2))
        self.action_max.copy_(torch.as_tensor(mid + span / 2))
        if self.config.proprio_dim:
            self.proprio_mean.copy_(torch.as_tensor(proprio.mean(0)))
            self.proprio_std.copy_(torch.as_tensor(np.maximum(proprio.std(0), 1e-6)))

    def normalize_actions(self, actions: torch.Tensor) -> torch.Tensor:
        return 2 * (actions - self.action_min) / (self.action_max - self.action_min) - 1

    def unnormalize_actions(self, actions: torch.Tensor) -> torch.Tensor:
        return (actions + 1) / 2 * (self.action_max - self.action_min) + self.action_min

    # ----- training -----
    def output_shape(self, input_shape=None) -> tuple[int]:
        """Per time step the policy outputs one action of ``action_dim``."""
        return (self.config.action_dim,)

    def forward(self, images: dict[str, torch.Tensor], proprio: torch.Tensor, hidden=None):
        """Returns (head output, new hidden). Head output: normalised actions (B, T, A) for the deterministic
        head, or the GMM's (means (B,T,K,A), stds (B,T,K,A), logits (B,T,K))."""
        b, t = proprio.shape[:2]
        feats = [self.encoders[cam](images[cam].flatten(0, 1)).reshape(b, t, -1) for cam in self.config.cameras]
        feats.append((proprio - self.proprio_mean) / self.proprio_std)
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
        out, _ = self(images, proprio)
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
        if self.config.head == "gmm":
            means, _, logits = out
            best = logits.argmax(-1)[..., None, None].expand(*means.shape[:2], 1, means.shape[-1])
            out = means.gather(2, best)[:, :, 0]
        return self.unnormalize_actions(out), hidden

    # ----- runtime -----
    def reset(self) -> None:
        """Forget the LSTM state (call at the start of every episode)."""
        self._hidden, self._steps = None, 0

    @torch.no_grad()
    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """One action (A,) float32 from one observation: ``obs["<camera>_rgb"]`` uint8 (H, W, 3) for each
        camera and ``obs[key]`` for each proprio key. The LSTM state is kept between calls and cleared every
        ``seq_len`` steps, matching the sequence length seen in training."""
        if self._steps % self.config.seq_len == 0:
            self._hidden = None
        device = self.action_min.device
        images = {
            cam: to_tensor(obs[keys.image_key(cam)], self.config.image_size)[None].to(device)
            for cam in self.config.cameras
        }
        missing = [k for k in self.config.proprio_keys if k not in obs]
        if missing:
            raise KeyError(f"observation lacks {missing}, which this policy was trained on; it has {sorted(obs)}")
        parts = [np.asarray(obs[k], dtype=np.float32).reshape(-1) for k in self.config.proprio_keys]
        proprio = torch.as_tensor(np.concatenate(parts) if parts else np.zeros(0, np.float32), device=device)
        action, self._hidden = self.predict(images, proprio.view(1, 1, -1), self._hidden)
        self._steps += 1
        return action[0, 0].cpu().numpy().astype(np.float32)


def gmm(means: torch.Tensor, stds: torch.Tensor, logits: torch.Tensor) -> MixtureSameFamily:
    """The Gaussian mixture over actions: ``means``/``stds`` (..., K, A), ``logits`` (..., K)."""
    return MixtureSameFamily(Categorical(logits=logits), Independent(Normal(means, stds), 1))
