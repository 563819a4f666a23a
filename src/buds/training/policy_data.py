"""What every acting-policy algorithm reads from an episode file: keys, dimensions, episodes, statistics."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from buds import keys
from buds.data.episodes import Episode, read_episodes, read_split
from buds.errors import ConfigError, DatasetError
from buds.models.normalization import PolicyNormalization
from buds.training.config import PolicyTrainConfig
from buds.training.datasets import proprio_array


def infer_keys(ep: Episode) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """Cameras (from ``<camera>_rgb`` keys) and proprio keys (other (T, D) float obs) of an episode."""
    cameras = tuple(k[: -len(keys.RGB) - 1] for k in sorted(ep.obs) if k.endswith("_" + keys.RGB))
    proprio = tuple(
        k
        for k in sorted(ep.obs)
        if ep.obs[k].ndim == 2 and np.issubdtype(ep.obs[k].dtype, np.floating) and not k.endswith("_" + keys.DEPTH)
    )
    return cameras, proprio


@dataclass
class PolicyData:
    """The training and validation episodes of a policy, with the keys and sizes its network is built for.

    Attributes:
        cameras: cameras read (``config.cameras`` or every ``<camera>_rgb`` key of the file).
        proprio_keys: proprio keys concatenated in order (``config.proprio_keys`` or every other float key).
        proprio_dim, action_dim: sizes of the concatenated proprio vector and of one action.
        train, valid: episodes of ``mask/train`` and ``mask/valid``.
    """

    cameras: tuple[str, ...]
    proprio_keys: tuple[str, ...]
    proprio_dim: int
    action_dim: int
    train: list[Episode]
    valid: list[Episode]

    def fit_normalization(self, net: PolicyNormalization) -> None:
        """Set ``net``'s action and proprio statistics from every training step."""
        net.set_normalization(
            np.concatenate([ep.actions for ep in self.train]).astype(np.float32),
            np.concatenate([proprio_array(ep, self.proprio_keys).numpy() for ep in self.train]),
        )

    def fine_inputs(self, fine_proprio: tuple) -> tuple[tuple[int, int, float], ...]:
        """``config.fine_proprio`` ((key, scale), ...) as slices of the concatenated proprio vector:
        ((start, stop, scale), ...) for :class:`buds.models.bc_rnn.BCRNNConfig`.

        Raises:
            ConfigError: a key that is not among :attr:`proprio_keys`.
        """
        sizes = [proprio_array(self.train[0], (k,)).shape[1] for k in self.proprio_keys]
        starts = dict(zip(self.proprio_keys, np.cumsum([0, *sizes[:-1]]).tolist(), strict=True))
        ends = {k: starts[k] + n for k, n in zip(self.proprio_keys, sizes, strict=True)}
        unknown = [k for k, _ in fine_proprio if k not in starts]
        if unknown:
            raise ConfigError(
                f"fine_proprio names {unknown}, which are not among the policy's proprio keys {self.proprio_keys}"
            )
        return tuple((starts[k], ends[k], scale) for k, scale in fine_proprio)


def read_policy_data(config: PolicyTrainConfig) -> PolicyData:
    """Read the episode file ``config.data`` (only the observation keys the policy uses).

    Raises:
        DatasetError: ``mask/train`` is empty (or the file is not an episode file).
    """
    train_names, valid_names = read_split(config.data)
    if not train_names:
        raise DatasetError(f"{config.data}: mask/train is empty; record more episodes")
    first = read_episodes(config.data, names=train_names[:1])[0]
    cameras, proprio_keys = infer_keys(first)
    cameras, proprio_keys = tuple(config.cameras) or cameras, tuple(config.proprio_keys) or proprio_keys
    obs_keys = [keys.image_key(c) for c in cameras] + list(proprio_keys)
    return PolicyData(
        cameras=cameras,
        proprio_keys=proprio_keys,
        proprio_dim=int(proprio_array(first, proprio_keys).shape[1]),
        action_dim=int(first.actions.shape[1]),
        train=read_episodes(config.data, obs_keys, train_names),
        valid=read_episodes(config.data, obs_keys, valid_names) if valid_names else [],
    )
