"""buds: BUDS (Stabilize to Act) — bimanual manipulation from single-arm demonstrations."""

from buds.errors import BudsError

__version__ = "0.1.0"
__all__ = ["BudsError", "__version__"]
