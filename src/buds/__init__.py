"""buds: BUDS (Stabilize to Act) — bimanual manipulation from single-arm demonstrations."""

from buds.errors import BudsError
from buds.sim.registration import register_envs

register_envs()

__version__ = "0.1.0"
__all__ = ["BudsError", "__version__", "register_envs"]
