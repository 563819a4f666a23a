"""Observation and dataset key names, in one place (LeRobot style)."""

RGB = "rgb"
DEPTH = "depth"
PROPRIO = "proprio"
EE_POS = "ee_pos"
EE_QUAT = "ee_quat"

CAMERAS = ("overhead", "side", "wrist")
ARMS = ("left", "right")
ROLES = ("stabilizer", "actor")


def image_key(camera: str) -> str:
    """Dataset key of a camera's RGB image, e.g. ``overhead_rgb`` (robomimic's ``<camera>_image`` style)."""
    return f"{camera}_{RGB}"


def depth_key(camera: str) -> str:
    """Dataset key of a camera's metric depth image, e.g. ``overhead_depth``."""
    return f"{camera}_{DEPTH}"
