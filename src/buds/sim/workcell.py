"""The bimanual UR16e workcell as one MJCF document, with a slot for each task's objects.

Layout (world frame: z up, origin on the table top between the arm bases, y towards the front of the table):
two UR16e arms on a vertical stand behind the table, 0.3 m apart, each base tilted 45° off vertical (outwards);
the table top spans x ∈ [-0.55, 0.55], y ∈ [0.1, 0.95] at z = 0. Cameras: ``overhead`` (looking straight down,
image right = +x, image up = +y), ``side`` (front of the table, angled down) and ``wrist`` (on the actor's gripper).
Physics: 2 ms step, implicit-fast integration. Lights cast no shadows: software-rendered shadow maps triple
the cost of a camera image (20 vs 7 ms at 160×120 here). No multisampling: MSAA resolves depth from an
off-centre sample, which biased depth on slanted surfaces by ~1.3 mm. Arm links are visual only (no collisions); fingertip pads, the
table and the task's objects collide.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from buds.errors import ConfigError
from buds.sim import gripper, ur16e
from buds.taskspec import R_DOWN  # noqa: F401  (re-exported: the grasp orientation is part of the spec)

ARMS = ("left", "right")
TIMESTEP_S = 0.002
CONTROL_HZ = 10.0
BASE_SEPARATION_M = 0.3
BASE_HEIGHT_M = 0.5
BASE_TILT_RAD = np.deg2rad(45.0)
TABLE_X = (-0.55, 0.55)
TABLE_Y = (0.1, 0.95)
# Workspace box for the tool centre point (m): targets outside are clipped and reported.
WORKSPACE_LOW = np.array([-0.5, 0.12, 0.005])
WORKSPACE_HIGH = np.array([0.5, 0.9, 0.75])
# Fixed grasp orientation: approach axis straight down, closing direction along world x.
CAMERA_FOVY_DEG = {"overhead": 40.0, "side": 55.0, "wrist": 75.0}
SIDE_POS = np.array([0.0, 1.25, 0.7])  # the side camera, in front of the table, looking back at the arms
TABLE_TINT_SEED_OFFSET = 10_000_019  # random_table_tint draws from seed + this, apart from the episode's other draws
PART_TINT_SEED_OFFSET = 20_000_033  # random_part_tints', apart from the table's
OWN_COLOUR_SHARE = 1 / 3  # --random-colours all: share of episodes whose table (or one group of parts) keeps its own
PART_TINT_MIN_DISTANCE = 0.4  # RGB distance (0-1 scale) a part tint keeps from every unseen colour
SIDE_TARGET = np.array([0.0, 0.42, 0.12])  # the point at its image centre (TaskXml.side_view moves both)


@dataclass(frozen=True)
class TaskXml:
    """The MJCF a task adds to the workcell; each field is inserted inside the element it names.

    Attributes:
        assets: inside ``<asset>`` (textures, materials).
        worldbody: inside ``<worldbody>`` (objects, their joints, sites).
        equality: inside ``<equality>`` (welds between object parts).
        contact: inside ``<contact>`` (pair/exclude).
        tools: per physical arm, MJCF placed inside that arm's gripper body (a knife, for example).
        graspable: body names a gripper may hold; the workcell creates an inactive weld per arm and body.
        option: extra attributes for ``<option>`` (e.g. ``{"integrator": "implicitfast"}``).
        extension: top-level elements (e.g. ``<extension>`` or ``<deformable>``).
        side_view: ``(target (3,), distance m)``: the side camera looks at this point from this far, from the
            workcell's side direction (front, 35° down), as one would mount it closer to a small scene; ``None``
            (default): it sees the whole table (:data:`SIDE_TARGET`, :data:`SIDE_POS`).
    """

    assets: str = ""
    worldbody: str = ""
    equality: str = ""
    contact: str = ""
    tools: dict[str, str] = field(default_factory=dict)
    graspable: tuple[str, ...] = ()
    option: dict[str, str] = field(default_factory=dict)
    extension: str = ""
    side_view: tuple[tuple[float, float, float], float] | None = None

    def __post_init__(self) -> None:
        unknown = set(self.tools) - set(ARMS)
        if unknown:
            raise ConfigError(f"TaskXml.tools has unknown arms {sorted(unknown)}; valid arms: {', '.join(ARMS)}")
        if self.side_view is not None and not 0.1 <= self.side_view[1] <= 2.0:
            raise ConfigError(f"TaskXml.side_view distance {self.side_view[1]} m; allowed: 0.1 .. 2.0")


def random_table_tint(seed: int, own_share: float = 0.0) -> np.ndarray | None:
    """An RGB tint (3,) of the table, drawn from ``seed``: hue anywhere, saturation 0.35–1, value 0.25–0.95,
    multiplied with the table's own colour (:meth:`buds.sim.env.BudsEnv.tint_table`); ``None`` (its own colour,
    the one the closed-loop trials see) in ``own_share`` of the episodes (``buds collect --random-colours all``:
    :data:`OWN_COLOUR_SHARE`).

    For point-model sets (``buds collect --random-colours table``): the object must be told apart from any ground, not
    from this table's tan. The tinted table is never a neutral grey, white or black (saturation ≥ 0.18, value
    0.16–0.74), so the colours of Jacket Zip's unseen jackets (grey and black) are not among them.
    """
    import colorsys

    rng = np.random.default_rng(seed + TABLE_TINT_SEED_OFFSET)
    if own_share > 0 and rng.uniform() < own_share:  # drawn only then: without, the tints of earlier sets
        return None
    return np.array(colorsys.hsv_to_rgb(rng.uniform(0, 1), rng.uniform(0.35, 1.0), rng.uniform(0.25, 0.95)))


def random_part_tints(seed: int, groups: int, avoid: list | tuple = ()) -> list[np.ndarray | None]:
    """An RGB colour (3,) for each of a task's ``groups`` of ``tinted_parts``, drawn from ``seed``; ``None``
    (the group's own colour) in :data:`OWN_COLOUR_SHARE` of the episodes, a draw of its own per group.

    Hue anywhere, saturation 0.35–1, value 0.35–0.95: never grey, white or black. A draw within
    :data:`PART_TINT_MIN_DISTANCE` of a colour in ``avoid`` (the task's unseen objects, ``Task.unseen_colours``)
    or of an earlier group's tint is drawn again: no unseen colour enters a training set, and two parts never
    take one colour.

    Raises:
        ConfigError: ``avoid`` leaves no colour (after 1000 draws).
    """
    import colorsys

    rng = np.random.default_rng(seed + PART_TINT_SEED_OFFSET)
    taken = list(np.asarray(avoid, dtype=float).reshape(-1, 3))
    tints: list[np.ndarray | None] = []
    for _ in range(groups):
        if rng.uniform() < OWN_COLOUR_SHARE:
            tints.append(None)
            continue
        for _ in range(1000):
            rgb = np.array(colorsys.hsv_to_rgb(rng.uniform(0, 1), rng.uniform(0.35, 1.0), rng.uniform(0.35, 0.95)))
            if not taken or np.linalg.norm(np.asarray(taken) - rgb, axis=1).min() >= PART_TINT_MIN_DISTANCE:
                break
        else:
            raise ConfigError(
                f"random_part_tints: no colour at least {PART_TINT_MIN_DISTANCE} from every one of "
                f"{np.round(taken, 3).tolist()}"
            )
        tints.append(rgb)
        taken.append(rgb)
    return tints


def base_pose(arm: str) -> tuple[np.ndarray, np.ndarray]:
    """World position (3,) and rotation (3, 3) of an arm's base frame."""
    sign = -1.0 if arm == "left" else 1.0
    pos = np.array([sign * BASE_SEPARATION_M / 2, 0.0, BASE_HEIGHT_M])
    angle = sign * BASE_TILT_RAD  # rotate about world y: left base z points to -x, right to +x
    c, s = np.cos(angle), np.sin(angle)
    rot = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    return pos, rot


def _mat_to_quat(R: np.ndarray) -> np.ndarray:
    w = np.sqrt(max(0.0, 1.0 + R[0, 0] + R[1, 1] + R[2, 2])) / 2
    x = np.copysign(np.sqrt(max(0.0, 1.0 + R[0, 0] - R[1, 1] - R[2, 2])) / 2, R[2, 1] - R[1, 2])
    y = np.copysign(np.sqrt(max(0.0, 1.0 - R[0, 0] + R[1, 1] - R[2, 2])) / 2, R[0, 2] - R[2, 0])
    z = np.copysign(np.sqrt(max(0.0, 1.0 - R[0, 0] - R[1, 1] + R[2, 2])) / 2, R[1, 0] - R[0, 1])
    return np.array([w, x, y, z])


def _fmt(v) -> str:
    return " ".join(f"{x:.6f}" for x in v)


def _wrist_camera_xml() -> str:
    # Camera looks along the gripper's approach (+z of the gripper), mounted behind the palm, tilted to the TCP.
    fovy = CAMERA_FOVY_DEG["wrist"]
    return f'<camera name="wrist" pos="0 0.075 0.06" xyaxes="1 0 0 0 -0.955 -0.298" fovy="{fovy}"/>'


def _arm_mount_xml(arm: str, tools: dict[str, str]) -> str:
    pos, rot = base_pose(arm)
    prefix = f"{arm}/"
    camera = _wrist_camera_xml() if arm == "right" else ""
    tool = tools.get(arm, "")
    grip = gripper.gripper_xml(prefix, camera + tool)
    return (
        f'<body name="{prefix}base" pos="{_fmt(pos)}" quat="{_fmt(_mat_to_quat(rot))}">'
        f'<geom name="{prefix}base_geom" type="cylinder" size="0.085 0.03" pos="0 0 -0.03" rgba="0.3 0.3 0.32 1" '
        f'class="arm_geom"/>' + ur16e.arm_xml(prefix, grip) + "</body>"
    )


def _cameras_xml(side_view: tuple[tuple[float, float, float], float] | None = None) -> str:
    f = CAMERA_FOVY_DEG
    side_pos, target = SIDE_POS, SIDE_TARGET
    forward = target - side_pos
    forward /= np.linalg.norm(forward)
    if side_view is not None:
        target = np.asarray(side_view[0], float)
        side_pos = target - side_view[1] * forward
    x_axis = np.array([-1.0, 0.0, 0.0])  # image right = -x when looking back at the arms
    y_axis = np.cross(-forward, x_axis)  # camera z = -forward; y = z × x
    return (
        f'<camera name="overhead" pos="0 0.5 1.25" xyaxes="1 0 0 0 1 0" fovy="{f["overhead"]}"/>'
        f'<camera name="side" pos="{_fmt(side_pos)}" xyaxes="{_fmt(x_axis)} {_fmt(y_axis)}" fovy="{f["side"]}"/>'
    )


def build_xml(task: TaskXml | None = None, grip: gripper.GripperConfig | None = None) -> str:
    """The whole MJCF document: workcell plus the task's objects."""
    task = task or TaskXml()
    grip = grip or gripper.GripperConfig()
    tx0, tx1 = TABLE_X
    ty0, ty1 = TABLE_Y
    table = (
        f'<body name="table" pos="{(tx0 + tx1) / 2} {(ty0 + ty1) / 2} -0.02">'
        f'<geom name="table_top" type="box" size="{(tx1 - tx0) / 2} {(ty1 - ty0) / 2} 0.02" material="table" '
        f'class="object" friction="0.6 0.005 0.0001"/>'
        f'<geom type="box" size="0.03 0.03 0.36" pos="{tx0 - (tx0 + tx1) / 2 + 0.05} {-(ty1 - ty0) / 2 + 0.05} -0.38" '
        f'rgba="0.4 0.4 0.4 1" class="visual"/>'
        f'<geom type="box" size="0.03 0.03 0.36" pos="{tx1 - (tx0 + tx1) / 2 - 0.05} {-(ty1 - ty0) / 2 + 0.05} -0.38" '
        f'rgba="0.4 0.4 0.4 1" class="visual"/>'
        "</body>"
    )
    stand = (
        '<body name="stand" pos="0 -0.09 0">'
        '<geom type="box" size="0.06 0.06 0.66" pos="0 0 -0.1" rgba="0.25 0.25 0.27 1" class="visual"/>'
        f'<geom type="box" size="0.24 0.04 0.07" pos="0 0.05 {BASE_HEIGHT_M - 0.03}" rgba="0.25 0.25 0.27 1" '
        'class="visual"/>'
        "</body>"
    )
    welds = "".join(
        f'<weld name="grasp/{arm}/{body}" body1="{arm}/gripper" body2="{body}" active="false" '
        'solref="0.004 1" solimp="0.99 0.999 0.001 0.5 2"/>'
        for arm in ARMS
        for body in task.graspable
    )
    actuators = "".join(ur16e.actuators_xml(f"{arm}/") + gripper.gripper_actuators_xml(f"{arm}/", grip) for arm in ARMS)
    option = {"timestep": str(TIMESTEP_S), "integrator": "implicitfast", **task.option}
    option_attrs = " ".join(f'{k}="{v}"' for k, v in option.items())
    finger_excludes = "".join(
        f'<exclude body1="{arm}/finger_a" body2="{arm}/finger_b"/>'
        f'<exclude body1="{arm}/gripper" body2="{arm}/finger_a"/><exclude body1="{arm}/gripper" body2="{arm}/finger_b"/>'
        for arm in ARMS
    )
    return f"""<mujoco model="buds_workcell">
  <compiler angle="radian" autolimits="true"/>
  <option {option_attrs}/>
  <visual><global offwidth="1280" offheight="960"/><quality shadowsize="1024" offsamples="0"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.45 0.45 0.45" specular="0.05 0.05 0.05"/></visual>
  <default>
    <default class="arm_geom"><geom contype="0" conaffinity="0" group="1"/></default>
    <default class="visual"><geom contype="0" conaffinity="0" group="1"/></default>
    <default class="pad"><geom contype="1" conaffinity="1" friction="1.2 0.01 0.001" group="1"
      solref="0.004 1" solimp="0.95 0.99 0.001" condim="4"/></default>
    <default class="object"><geom contype="1" conaffinity="1" group="0"/></default>
  </default>
  <asset>
    <texture name="floor" type="2d" builtin="checker" rgb1="0.55 0.57 0.6" rgb2="0.5 0.52 0.55" width="256"
      height="256"/>
    <material name="floor" texture="floor" texrepeat="6 6"/>
    <texture name="table" type="2d" builtin="flat" rgb1="0.78 0.72 0.62" width="64" height="64"/>
    <material name="table" texture="table" texrepeat="4 4" specular="0.1"/>
    {task.assets}
  </asset>
  <worldbody>
    <light name="key" pos="0.4 0.9 1.8" dir="-0.2 -0.3 -1" diffuse="0.55 0.55 0.55" castshadow="false"/>
    <light name="fill" pos="-0.6 0.2 1.5" dir="0.3 0.2 -1" diffuse="0.25 0.25 0.25" castshadow="false"/>
    <geom name="floor" type="plane" size="3 3 0.1" pos="0 0 -0.75" material="floor" class="visual"/>
    {table}
    {stand}
    {_arm_mount_xml("left", task.tools)}
    {_arm_mount_xml("right", task.tools)}
    {_cameras_xml(task.side_view)}
    {task.worldbody}
  </worldbody>
  <contact>{finger_excludes}{task.contact}</contact>
  <equality>{welds}{task.equality}</equality>
  <actuator>{actuators}</actuator>
  {task.extension}
</mujoco>"""
