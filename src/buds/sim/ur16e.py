"""UR16e kinematics (UR's published DH parameters) and its MJCF body chain, built from primitives.

The chain follows the DH convention literally: body ``link{i}`` carries joint ``i`` about its local z axis, and
the next body sits at ``(a_i, 0, d_i)`` rotated by ``alpha_i`` about x. Forward kinematics in MuJoCo therefore
equals the textbook DH product, which :func:`dh_forward` computes independently for tests.
"""

from __future__ import annotations

import numpy as np

# UR16e DH parameters (metres, radians), from Universal Robots' published table.
D = (0.1807, 0.0, 0.0, 0.17415, 0.11985, 0.11655)
A = (0.0, -0.4784, -0.36, 0.0, 0.0, 0.0)
ALPHA = (np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0)

JOINT_NAMES = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")
# Joint limits (rad): ±360° on every joint but the elbow, which the controller limits to ±180°.
JOINT_LIMITS = tuple((-np.pi, np.pi) if name == "elbow" else (-2 * np.pi, 2 * np.pi) for name in JOINT_NAMES)
# Link masses (kg) from UR's published dynamics, used for realistic inertia.
LINK_MASSES = (7.369, 10.45, 4.321, 2.18, 2.033, 0.907)
# Position-servo stiffness (N·m/rad) and damping per joint: stiff, as a non-compliant industrial arm.
KP = (30000.0, 30000.0, 20000.0, 6000.0, 6000.0, 4000.0)
KV = (1500.0, 1500.0, 800.0, 150.0, 150.0, 80.0)
ARMATURE = (2.0, 2.0, 1.0, 0.2, 0.2, 0.1)
TORQUE_LIMITS = (330.0, 330.0, 150.0, 56.0, 56.0, 56.0)


def dh_transform(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    """Standard DH link transform ``Rz(theta) Tz(d) Tx(a) Rx(alpha)`` as a 4×4 matrix."""
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def dh_forward(q: np.ndarray) -> np.ndarray:
    """Flange pose in the arm's base frame for joint angles ``q`` (6,), as a 4×4 matrix."""
    T = np.eye(4)
    for i in range(6):
        T = T @ dh_transform(q[i], D[i], A[i], ALPHA[i])
    return T


def _quat_rx(angle: float) -> str:
    return f"{np.cos(angle / 2):.9f} {np.sin(angle / 2):.9f} 0 0"


def _capsule(p0, p1, radius: float, rgba: str, name: str) -> str:
    fromto = " ".join(f"{v:.5f}" for v in (*p0, *p1))
    return f'<geom name="{name}" type="capsule" fromto="{fromto}" size="{radius}" rgba="{rgba}" class="arm_geom"/>'


def arm_xml(prefix: str, tool_xml: str) -> str:
    """MJCF of one arm's body chain (to place inside a mount body), ending in ``{prefix}flange``.

    Args:
        prefix: name prefix, e.g. ``"left/"``; every body, joint and geom name starts with it.
        tool_xml: MJCF placed inside the flange body (the gripper).
    """
    blue, grey, dark = "0.35 0.55 0.75 1", "0.82 0.83 0.85 1", "0.2 0.2 0.22 1"
    # Visual/collision primitives per link, in that link's frame (before its joint rotates the next link).
    shapes = [
        [_capsule((0, 0, 0.0), (0, 0, D[0]), 0.075, blue, f"{prefix}link1_geom")],
        [
            _capsule((0, 0, -0.09), (0, 0, 0.09), 0.075, blue, f"{prefix}link2_joint_geom"),
            _capsule((0, 0, 0.12), (A[1], 0, 0.12), 0.06, grey, f"{prefix}link2_geom"),
        ],
        [
            _capsule((0, 0, 0.0), (0, 0, 0.12), 0.062, blue, f"{prefix}link3_joint_geom"),
            _capsule((0, 0, 0.02), (A[2], 0, 0.02), 0.045, grey, f"{prefix}link3_geom"),
        ],
        [_capsule((0, 0, -0.03), (0, 0, D[3]), 0.045, blue, f"{prefix}link4_geom")],
        [_capsule((0, 0, -0.04), (0, 0, D[4]), 0.045, blue, f"{prefix}link5_geom")],
        [_capsule((0, 0, -0.04), (0, 0, D[5] - 0.02), 0.045, dark, f"{prefix}link6_geom")],
    ]
    inertia = ["0.03", "0.3", "0.08", "0.006", "0.006", "0.002"]
    close = ""
    xml = ""
    for i in range(6):
        lo, hi = JOINT_LIMITS[i]
        xml += (
            f'<body name="{prefix}link{i + 1}" gravcomp="1">'
            f'<inertial pos="{A[i] / 2:.4f} 0 {D[i] / 2:.4f}" mass="{LINK_MASSES[i]}" '
            f'diaginertia="{inertia[i]} {inertia[i]} {inertia[i]}"/>'
            f'<joint name="{prefix}{JOINT_NAMES[i]}" axis="0 0 1" range="{lo:.6f} {hi:.6f}" '
            f'armature="{ARMATURE[i]}" damping="5"/>' + "".join(shapes[i])
        )
        # Next frame: translate (a_i, 0, d_i) then rotate alpha_i about x.
        nxt = f"{prefix}link{i + 2}" if i < 5 else f"{prefix}flange"
        if i < 5:
            xml += f'<frame pos="{A[i]:.5f} 0 {D[i]:.5f}" quat="{_quat_rx(ALPHA[i])}">'
            close = "</frame></body>" + close
        else:
            xml += f'<body name="{nxt}" gravcomp="1" pos="{A[i]:.5f} 0 {D[i]:.5f}" quat="{_quat_rx(ALPHA[i])}">{tool_xml}</body>'
            close = "</body>" + close
    return xml + close


def actuators_xml(prefix: str) -> str:
    """Position servos for the six joints of one arm."""
    out = ""
    for i, name in enumerate(JOINT_NAMES):
        lo, hi = JOINT_LIMITS[i]
        t = TORQUE_LIMITS[i]
        out += (
            f'<position name="{prefix}{name}" joint="{prefix}{name}" kp="{KP[i]}" kv="{KV[i]}" '
            f'ctrlrange="{lo:.6f} {hi:.6f}" forcerange="{-t} {t}"/>'
        )
    return out
