"""buds: BUDS (Stabilize to Act) — bimanual manipulation from single-arm demonstrations."""

import os

# Headless by default: without a display, MuJoCo renders offscreen through EGL (set before mujoco is imported).
if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"

from buds.errors import BudsError  # noqa: E402
from buds.sim.registration import register_envs  # noqa: E402

register_envs()

__version__ = "0.1.0"
__all__ = ["BudsError", "__version__", "register_envs"]
