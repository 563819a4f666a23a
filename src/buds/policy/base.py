"""The small interfaces the stabilize-and-act loop drives: point models, the restab decider, policies.

Every component takes the observation dict of the robot (``<camera>_rgb`` uint8 (H, W, 3), ``<camera>_depth``
float32 (H, W) m, ``proprio`` (14,), ``ee_pose`` (14,)). Learned components (:mod:`buds.policy.learned`) and
simulator oracles (:mod:`buds.policy.oracle`) implement the same interfaces, so the loop cannot tell them apart.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np


@dataclass(frozen=True)
class KeypointPrediction:
    """A predicted point: a pixel ``(u, v)`` of ``camera`` and, from oracles only, the world point itself.

    Attributes:
        px: (2,) pixel (u, v), origin at the top-left pixel's corner (docs/architecture.md, Conventions).
        camera: the camera the pixel belongs to.
        point_world: (3,) world point (m) when the source knows it (oracles); ``None``: deproject ``px``.
    """

    px: np.ndarray
    camera: str
    point_world: np.ndarray | None = None


@runtime_checkable
class PointModel(Protocol):
    """f^k (stabilizing keypoint) or f^g (actor grasp keypoint): observation -> pixel of one camera."""

    camera: str

    def predict(self, obs: dict[str, np.ndarray]) -> KeypointPrediction: ...


@runtime_checkable
class RestabModel(Protocol):
    """f^r: observation -> probability that the stabilizing point must be updated."""

    def probability(self, obs: dict[str, np.ndarray]) -> float: ...


@runtime_checkable
class Policy(Protocol):
    """A closed-loop policy with internal state: ``reset()`` at the start of a segment, then ``act(obs)``."""

    def reset(self) -> None: ...

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray: ...


class PolicyWrapper:
    """A trained policy network at run time: the run-time state (an LSTM state, an action queue) lives here,
    never in the network, so one network can drive several wrappers and a checkpoint holds no episode state.

    Subclasses implement :meth:`reset` and :meth:`full_action`; :meth:`act` keeps the entries ``dims``.
    Loaders build a wrapper with :meth:`from_trained`, which a subclass overrides to read run-time settings
    from the training config stored beside the weights.

    Attributes:
        net: the policy network (``net.config`` has ``cameras`` and ``action_dim``).
        dims: indices of the action kept (``None``: all), e.g. a BC-Stabilizer's Δxyz out of 14-D actions.
        cameras: the cameras the network reads (``<camera>_rgb`` observation keys; a crop's camera for a crop).
        action_dim: the network's full action dimension.
    """

    def __init__(self, net, dims: slice | None = None):
        self.net, self.dims = net, dims
        crops = {crop[0]: crop[1] for crop in getattr(net.config, "crops", ())}  # an input cut from a camera
        self.cameras = tuple(dict.fromkeys(crops.get(c, c) for c in net.config.cameras))
        self.action_dim = int(net.config.action_dim)

    @classmethod
    def from_trained(cls, net, train_config, dims: slice | None = None) -> PolicyWrapper:
        """The wrapper of a loaded network ``net`` trained with ``train_config`` (a ``PolicyTrainConfig``)."""
        return cls(net, dims)

    def reset(self) -> None:
        """Forget the run-time state (the loop calls it at the start of every segment)."""
        raise NotImplementedError

    def full_action(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """The network's whole action (action_dim,) float32 for this step; advances the run-time state."""
        raise NotImplementedError

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        a = self.full_action(obs)
        return a if self.dims is None else a[self.dims]


@runtime_checkable
class ArrivalOracle(Protocol):
    """BC-Stabilizer's arrival check: has the stabilizer's TCP reached a valid stabilizing position?"""

    def arrived(self, tcp_world: np.ndarray, speed_m_per_step: float) -> bool: ...


@dataclass
class Components:
    """What one method plugs into :class:`~buds.runtime.loop.StabilizeActLoop`.

    Attributes:
        keypoint: f^k; ``None`` when ``stabilizer_policy`` drives the stabilizer instead (BC-Stabilizer).
        grasp: f^g for the actor's pre-grasp; ``None``: the actor already holds its tool (or cannot pre-grasp).
        restab: f^r; ``None``: never restabilize (No-Restable).
        acting: the acting policy π^a, 3-D actions in the task's action space.
        stabilizer_policy: BC-Stabilizer's policy, Δxyz (3,) of the stabilizer's TCP per step.
        arrival: the oracle that stops ``stabilizer_policy``.
        restab_threshold: f^r fires when its probability is at least this.
    """

    acting: Policy
    keypoint: PointModel | None = None
    grasp: PointModel | None = None
    restab: RestabModel | None = None
    stabilizer_policy: Policy | None = None
    arrival: ArrivalOracle | None = None
    restab_threshold: float = 0.5
