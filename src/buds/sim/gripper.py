"""A parallel-jaw gripper sized like a Robotiq 2F-85, built from boxes.

Stroke 85 mm (each finger travels 42.5 mm), fingertips 0.15 m from the flange, grasp force limited by the
finger servos' force range (default 225 N, the paper's grasp force). ``{prefix}tcp`` is the tool centre point
between the fingertip pads, z out of the flange (the approach direction), x along the closing direction.
"""

from __future__ import annotations

from dataclasses import dataclass

from buds.errors import ConfigError

STROKE_M = 0.085
FINGER_TRAVEL_M = STROKE_M / 2
TCP_OFFSET_M = 0.15  # flange to the centre of the pads along the approach axis


@dataclass(frozen=True)
class GripperConfig:
    """Gripper parameters.

    Attributes:
        grasp_force_n: force limit of each finger servo (the squeeze force on a grasped object), N.
        finger_kp: finger servo stiffness, N/m.
    """

    grasp_force_n: float = 225.0
    finger_kp: float = 20000.0

    def __post_init__(self) -> None:
        if not 1.0 <= self.grasp_force_n <= 500.0:
            raise ConfigError(f"GripperConfig.grasp_force_n={self.grasp_force_n} outside [1, 500] N")
        if not 100.0 <= self.finger_kp <= 1e6:
            raise ConfigError(f"GripperConfig.finger_kp={self.finger_kp} outside [100, 1e6] N/m")


def gripper_xml(prefix: str, camera_xml: str = "") -> str:
    """MJCF of the gripper (inside the flange body): palm, two sliding fingers with pads, TCP site."""
    dark, pad = "0.15 0.15 0.17 1", "0.25 0.25 0.25 1"
    fingers = ""
    for side, sign in (("a", 1), ("b", -1)):
        axis = f"{-sign} 0 0"
        fingers += (
            f'<body name="{prefix}finger_{side}" gravcomp="1" pos="{sign * (FINGER_TRAVEL_M + 0.009):.4f} 0 0.095">'
            f'<inertial pos="0 0 0.025" mass="0.08" diaginertia="2e-5 2e-5 1e-5"/>'
            f'<joint name="{prefix}finger_{side}" type="slide" axis="{axis}" range="0 {FINGER_TRAVEL_M}" '
            f'armature="0.3" damping="20"/>'
            f'<geom name="{prefix}finger_{side}_geom" type="box" size="0.006 0.011 0.03" pos="{sign * 0.004} 0 0.03" '
            f'rgba="{dark}" class="arm_geom"/>'
            f'<geom name="{prefix}pad_{side}" type="box" size="0.003 0.011 0.012" pos="{-sign * 0.005} 0 0.055" '
            f'rgba="{pad}" class="pad"/>'
            "</body>"
        )
    return (
        f'<body name="{prefix}gripper" gravcomp="1">'
        f'<inertial pos="0 0 0.05" mass="0.9" diaginertia="0.002 0.002 0.001"/>'
        f'<geom name="{prefix}gripper_mount" type="cylinder" size="0.038 0.02" pos="0 0 0.02" rgba="{dark}" '
        f'class="arm_geom"/>'
        f'<geom name="{prefix}palm" type="box" size="0.06 0.025 0.03" pos="0 0 0.065" rgba="{dark}" '
        f'class="arm_geom"/>'
        f"{fingers}"
        f'<site name="{prefix}tcp" pos="0 0 {TCP_OFFSET_M}" size="0.004" rgba="1 0.2 0.2 0.6" group="4"/>'
        f"{camera_xml}"
        "</body>"
    )


def gripper_actuators_xml(prefix: str, config: GripperConfig) -> str:
    """Finger servos whose force range is the grasp force limit; ctrl 0 = open, FINGER_TRAVEL_M = closed."""
    f = config.grasp_force_n
    return "".join(
        f'<position name="{prefix}finger_{side}" joint="{prefix}finger_{side}" kp="{config.finger_kp}" '
        f'kv="200" ctrlrange="0 {FINGER_TRAVEL_M}" forcerange="{-f} {f}"/>'
        for side in ("a", "b")
    )
