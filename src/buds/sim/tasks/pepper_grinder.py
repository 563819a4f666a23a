"""Pepper Grinder: grind pepper on three plates in colour order, restabilizing the grinder over each plate.

The grinder is a free body with a top on a hinge about its axis; the hinge resists turning with Coulomb friction
(0.2–0.5 N·m by variant) and damping. The stabilizer (left arm) grasps the grinder's body from the side; the actor
(right arm) grasps the top from above, at a fixed height above the stabilizer's grasp, and twists it. Grinding is
the top's rotation *relative to the body* (the hinge angle) while the grinder is upright above a plate: a body that
nothing holds turns along with the top (the table resists ≈ 0.03 N·m) and grinds nothing.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import mujoco
import numpy as np

from buds.geometry.rotations import slerp_matrix
from buds.sim.controller import MAX_DROT_RAD
from buds.sim.ik import ArmKinematics
from buds.sim.oracle import Oracle
from buds.sim.scripted import ActorExpert
from buds.sim.task import Task, register_task
from buds.sim.ur16e import JOINT_NAMES
from buds.sim.workcell import TaskXml, base_pose
from buds.taskspec import PaperFigures

if TYPE_CHECKING:
    from buds.sim.scene import Scene

# Stabilizer grasp: approach along world +x (from the left arm's side), fingers closing along world y.
R_SIDE = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
PLATE_COLOURS = {"yellow": "0.95 0.80 0.12 1", "pink": "0.92 0.30 0.62 1", "blue": "0.18 0.38 0.92 1"}
PLATE_ORDER = ("yellow", "pink", "blue")
PLATE_RADIUS_M = 0.07
# The pepper lands around the grinder's base: its disc reaches well beyond the grinder (radius 0.024–0.030 m), so
# the cameras see it while the grinder is over the plate, and the plate's colour shows as a ring around it.
PEPPER_RADIUS_M = 0.045
PLATE_HALF_THICKNESS_M = 0.004
PLATE_TOP_M = 2 * PLATE_HALF_THICKNESS_M
COUNT_RADIUS_M = 0.035  # grinder axis within this of the plate centre: the pepper lands on the plate
MAX_GRIND_HEIGHT_M = 0.10  # grinder bottom at most this high above the plate top
MIN_UPRIGHT_COS = np.cos(np.deg2rad(20.0))
KNOB_CAP_FRACTION = 0.45  # radius of the knob's round cap, as a fraction of the knob's radius
CLEARANCE_M = 0.03  # carry height of the grinder's bottom above the plate top
GRIND_RAD = 4 * np.pi  # two full turns of the top (either direction) grind one plate
# The centre of each plate darkens as pepper lands on it: what a camera (and f^r) sees of the grinding.
PEPPER_NONE = np.array([0.97, 0.97, 0.95, 1.0])
PEPPER_FULL = np.array([0.16, 0.13, 0.11, 1.0])
PLATE_SPACING_M = 0.17
# Time constant of the hinge's friction constraint: MuJoCo's default (0.02 s) makes dry friction so soft that, on a
# top of small inertia, it lets the top slip past a free body that should turn along with it; 2·dt is near-rigid.
TWIST_SOLREF = "0.004 1"
START_SPACING_M = 0.16


class Region(NamedTuple):
    """An axis-aligned spawn rectangle on the table (m)."""

    x: tuple[float, float]
    y: tuple[float, float]


GRINDER_START = Region(x=(-0.30, -0.26), y=(0.40, 0.46))
PLATE_REGION = Region(x=(-0.16, 0.24), y=(0.38, 0.72))


def _rgba(c: np.ndarray) -> str:
    return " ".join(f"{v:.3f}" for v in c)


@dataclass(frozen=True)
class GrinderSpec:
    """Geometry (m), mass (kg), hinge dynamics and colours of one grinder variant."""

    body_radius: float
    body_height: float
    knob_radius: float
    knob_height: float
    body_mass: float
    knob_mass: float
    twist_friction_nm: float  # Coulomb friction of the top's hinge
    twist_damping: float  # N·m·s/rad
    surface_friction: float  # sliding friction of the body on the table
    body_rgba: str
    knob_rgba: str

    @property
    def grasp_height(self) -> float:
        """Height of the stabilizer's grasp above the grinder's bottom."""
        return 0.45 * self.body_height

    @property
    def actor_grasp_offset(self) -> float:
        """The actor's fixed grasp height above the stabilizer's grasp (the middle of the top)."""
        return self.body_height + self.knob_height / 2 - self.grasp_height


GRINDERS = {
    "train": GrinderSpec(0.028, 0.11, 0.024, 0.04, 0.35, 0.05, 0.3, 0.02, 0.6, "0.45 0.26 0.12 1", "0.72 0.72 0.75 1"),
    "easy": GrinderSpec(0.030, 0.10, 0.026, 0.04, 0.30, 0.04, 0.2, 0.01, 0.5, "0.12 0.12 0.13 1", "0.80 0.16 0.10 1"),
    "hard": GrinderSpec(0.024, 0.13, 0.021, 0.035, 0.50, 0.06, 0.5, 0.04, 0.8, "0.90 0.90 0.86 1", "0.15 0.45 0.25 1"),
}

_NOMINAL_Q: dict[str, np.ndarray] = {}


def _start_ik_seed(kin: ArmKinematics, q_home: np.ndarray, spec: GrinderSpec) -> np.ndarray:
    """Joint angles of the stabilizer grasping a grinder at the middle of the start region (cached per spec)."""
    key = repr(spec)
    if key not in _NOMINAL_Q:
        q = np.array(q_home, float)
        p0, R0 = kin.forward(q)
        target = np.array([np.mean(GRINDER_START.x), np.mean(GRINDER_START.y), spec.grasp_height])
        for t in np.linspace(0.0, 1.0, 61)[1:]:  # follow a path: DLS from far away can land in a bad branch
            q = kin.solve(q, p0 + t * (target - p0), slerp_matrix(R0, R_SIDE, t), max_iters=8).q
        _NOMINAL_Q[key] = kin.solve(q, target, R_SIDE, max_iters=100).q
    return _NOMINAL_Q[key]


@register_task("pepper_grinder")
class PepperGrinder(Task):
    """Grind pepper on the yellow, pink, then blue plate; the stabilizer carries the grinder over each plate.

    The grinder starts standing on the table, grasped by the stabilizer; three plates lie at seeded positions.

    ===========  ================================================================================================
    observation  ``overhead_rgb``/``side_rgb`` (+ depth) at the env's resolution, ``proprio`` (14,), ``ee_pose`` (14,)
    action       actor: Δ(roll, pitch, yaw) of its TCP (world axis-angle, rad, ≤ 0.3 per step); 14-D env action
    stabilizing  the centre of the next plate in colour order (carry the grinder there and hold it still)
    restabilize  after each plate is ground (the actor lets go of the top before the grinder is carried on)
    success      progress = plates ground in order / 3; a plate is ground when the top has turned 2 full turns
                 relative to the body (|Δ hinge angle| summed, either direction) while the grinder is upright with
                 its axis within 3.5 cm of the plate centre and its bottom ≤ 10 cm above the plate
    ===========  ================================================================================================

    Variants: ``train`` (brown wooden body, steel top, 0.3 N·m), ``easy`` (wider black body, red top, 0.2 N·m,
    lighter), ``hard`` (slim tall white body, green top, 0.5 N·m, heavier, grippier base).
    """

    title = "Pepper Grinder"
    tags = frozenset({"benchmark"})
    paper = PaperFigures(
        table1={"": {"bc-stabilizer": (39.9, 21), "no-restable": None, "buds": (100.0, 0)}},
        table1_failures={"": (0, 0, 0, 0)},
    )
    policy_cameras = ("overhead", "side")
    keypoint_colour_augment = "paper"  # the plates are ground in order of colour: f^k must see the colours
    # At a constant rate f^k's validation error jumped between epochs and the last was saved: held-out in region
    # 0.92 / 0.97 -> 1.00 / 1.00 with a cosine decay (two seeds), BUDS 76.7 -> 100.0 % (20 trials).
    keypoint_lr_schedule = "cosine"
    # After the yellow plate, f^k on the paper's 30 images pointed at the blue plate instead of the pink one on 3
    # of 20 seeds; on 60 on none (BUDS 83.3 -> 95.0 %). With f^r on 20 rollouts of π^a too: 98.3 % (twenty-sixth
    # and twenty-seventh passes, docs/learning.md).
    keypoint_images = 60
    restab_actor_rollouts = 20
    actor_space = "rpy"
    variants = ("train", "easy", "hard")
    max_steps = 360
    demo_noise = 0.1  # of the full twist speed: 0.03 rad per step
    stabilizer_carries = True
    max_step_motion_m = 0.06  # carried at the arm's 5 cm per step; its origin swings a little about the TCP

    num_subtasks = len(PLATE_ORDER)

    def __init__(self, variant: str = "train", start: str | None = None):
        super().__init__(variant, start)
        self.spec = GRINDERS[variant]
        self._kin = ArmKinematics(*base_pose(self.stabilizer_arm))

    # --- model -------------------------------------------------------------------------------------------
    def xml(self) -> TaskXml:
        s = self.spec
        plates = "".join(
            f'<body name="plate_{c}" mocap="true" pos="{0.1 * k} 0.8 {PLATE_HALF_THICKNESS_M}">'
            f'<geom type="cylinder" size="{PLATE_RADIUS_M} {PLATE_HALF_THICKNESS_M}" rgba="{rgba}" class="object"/>'
            f'<geom name="plate_{c}/pepper" type="cylinder" size="{PEPPER_RADIUS_M} 0.0005" '
            f'pos="0 0 {PLATE_HALF_THICKNESS_M}" rgba="{_rgba(PEPPER_NONE)}" class="visual"/>'
            "</body>"
            for k, (c, rgba) in enumerate(PLATE_COLOURS.items())
        )
        r, h = s.body_radius, s.body_height
        grinder = (
            f'<body name="grinder" pos="-0.28 0.43 0">'
            '<freejoint name="grinder/free"/>'
            f'<geom name="grinder/body" type="cylinder" size="{r} {h / 2}" pos="0 0 {h / 2}" mass="{s.body_mass}" '
            f'rgba="{s.body_rgba}" friction="{s.surface_friction} 0.005 0.0001" class="object"/>'
            f'<geom type="cylinder" size="{r * 1.04} 0.006" pos="0 0 0.006" rgba="0.2 0.2 0.2 1" class="visual"/>'
            f'<body name="grinder/top" pos="0 0 {h}">'
            f'<joint name="grinder/twist" type="hinge" axis="0 0 1" frictionloss="{s.twist_friction_nm}" '
            f'damping="{s.twist_damping}" armature="0.001" solreffriction="{TWIST_SOLREF}"/>'
            f'<geom name="grinder/knob" type="cylinder" size="{s.knob_radius} {s.knob_height / 2}" '
            f'pos="0 0 {s.knob_height / 2}" mass="{s.knob_mass}" rgba="{s.knob_rgba}" class="object"/>'
            f'<geom type="sphere" size="{s.knob_radius * KNOB_CAP_FRACTION}" pos="0 0 {s.knob_height}" rgba="{s.knob_rgba}" '
            'class="visual"/>'
            f'<geom type="box" size="{s.knob_radius * 0.5} 0.004 0.0015" pos="{s.knob_radius * 0.5} 0 '
            f'{s.knob_height + 0.001}" rgba="0.1 0.1 0.1 1" class="visual"/>'
            "</body></body>"
        )
        return TaskXml(worldbody=plates + grinder, graspable=("grinder", "grinder/top"))

    def bind(self, model: mujoco.MjModel) -> None:
        self._model = model
        self._pepper_geom = np.array([model.geom(f"plate_{c}/pepper").id for c in PLATE_ORDER])
        self._plate_mocap = np.array([model.body_mocapid[model.body(f"plate_{c}").id] for c in PLATE_ORDER])
        self._grinder_q = model.joint("grinder/free").qposadr[0]
        self._twist_q = model.joint("grinder/twist").qposadr[0]
        self._body = model.body("grinder").id
        self._top = model.body("grinder/top").id
        arm = self.stabilizer_arm
        self._stab_q = np.array([model.joint(f"{arm}/{j}").qposadr[0] for j in JOINT_NAMES])
        self._stab_act = np.array([model.actuator(f"{arm}/{j}").id for j in JOINT_NAMES])

    # --- episode -----------------------------------------------------------------------------------------
    def reset(self, env: Scene, rng: np.random.Generator) -> None:
        start = np.array([rng.uniform(*GRINDER_START.x), rng.uniform(*GRINDER_START.y)])
        plates: list[np.ndarray] = []
        while len(plates) < self.num_subtasks:  # rejection sampling: plates apart from each other and the grinder
            p = np.array([rng.uniform(*PLATE_REGION.x), rng.uniform(*PLATE_REGION.y)])
            if np.linalg.norm(p - start) >= START_SPACING_M and all(
                np.linalg.norm(p - q) >= PLATE_SPACING_M for q in plates
            ):
                plates.append(p)
        self.plate_xy = np.array(plates)
        env.data.mocap_pos[self._plate_mocap, :2] = self.plate_xy
        env.data.mocap_pos[self._plate_mocap, 2] = PLATE_HALF_THICKNESS_M
        yaw = rng.uniform(-np.pi, np.pi)
        qa = self._grinder_q
        env.data.qpos[qa : qa + 7] = [*start, 0.0, np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]
        env.data.qpos[self._twist_q] = 0.0
        # The stabilizer starts at its grasp around the grinder's body (the paper's pre-grasped grinder).
        ctl = env.arms[self.stabilizer_arm]
        target = np.array([*start, self.spec.grasp_height])
        q = self._kin.solve(_start_ik_seed(self._kin, ctl.q_home, self.spec), target, R_SIDE, max_iters=100).q
        env.data.qpos[self._stab_q] = q
        env.data.ctrl[self._stab_act] = q
        ctl.reset(q)
        self._next = 0  # plates ground in order
        self._ground_rad = 0.0  # hinge rotation accumulated over the next plate
        self._model.geom_rgba[self._pepper_geom] = PEPPER_NONE
        self._last_angle = 0.0
        self._release_pending = False

    def after_reset(self, env: Scene) -> None:
        for _ in range(4):  # close on the body: the grasp weld switches on from pad contact
            env.step_targets(grip={self.stabilizer_arm: True})
        self._last_angle = float(env.data.qpos[self._twist_q])

    def on_control_step(self, env: Scene) -> None:
        angle = float(env.data.qpos[self._twist_q])
        turned = abs(angle - self._last_angle)
        self._last_angle = angle
        if self._next < self.num_subtasks and self._over_plate(env, self._next):
            self._ground_rad += turned
            k = self._next
            fraction = min(self._ground_rad / GRIND_RAD, 1.0)
            self._model.geom_rgba[self._pepper_geom[k]] = PEPPER_NONE + fraction * (PEPPER_FULL - PEPPER_NONE)
            if self._ground_rad >= GRIND_RAD:
                self._next += 1
                self._ground_rad = 0.0
                self._release_pending = True
        if self._release_pending and not self._actor_grasped(env):
            self._release_pending = False

    def progress(self, env: Scene) -> float:
        return self._next / self.num_subtasks

    # --- state -------------------------------------------------------------------------------------------
    def _over_plate(self, env: Scene, k: int) -> bool:
        """The grinder is upright above plate ``k``, low enough for the pepper to land on it."""
        pos = env.data.xpos[self._body]
        axis_z = env.data.xmat[self._body][8]
        return bool(
            np.hypot(*(pos[:2] - self.plate_xy[k])) < COUNT_RADIUS_M
            and 0.0 <= pos[2] - PLATE_TOP_M <= MAX_GRIND_HEIGHT_M
            and axis_z >= MIN_UPRIGHT_COS
        )

    def _actor_grasped(self, env: Scene) -> bool:
        return "grinder/top" in env.grasp.held[self.actor_arm]

    def plate_point(self, k: int) -> np.ndarray:
        """World point (3,) at the centre of plate ``k``'s top surface."""
        return np.array([*self.plate_xy[k], PLATE_TOP_M])

    def knob_centre(self, env: Scene) -> np.ndarray:
        """World position (3,) of the middle of the grinder's top (where the actor grasps)."""
        R = env.data.xmat[self._top].reshape(3, 3)
        return env.data.xpos[self._top] + R[:, 2] * (self.spec.knob_height / 2)

    # --- oracles -----------------------------------------------------------------------------------------
    def oracle(self, env: Scene) -> Oracle:
        k = min(self._next, self.num_subtasks - 1)
        stab = self.plate_point(k)
        poor = self.plate_point((k + 2) % self.num_subtasks)  # the wrong plate: grinding there does not count
        grasp = self.knob_centre(env)
        cam = env.camera(self.keypoint_camera)
        px, _ = cam.project(np.stack([stab, grasp]))
        actor_grasped = self._actor_grasped(env)
        stab_grasped = "grinder" in env.grasp.held[self.stabilizer_arm]
        over_next = self._next < self.num_subtasks and self._over_plate(env, self._next)
        return Oracle(
            stabilize_point_world=stab,
            stabilize_point_px=px[0],
            poor_point_world=poor,
            restabilize_needed=bool(0 < self._next < self.num_subtasks and not over_next),
            actor_grasp_world=grasp,
            actor_grasp_px=px[1],
            actor_grasped=actor_grasped,
            stabilizer_grasped=stab_grasped,
            stabilizer_in_region=bool(stab_grasped and over_next),
            subtask=k,
            actor_release=bool(self._release_pending and actor_grasped),
        )

    def in_stabilize_region(self, env: Scene, points_world: np.ndarray) -> np.ndarray:
        pts = np.atleast_2d(np.asarray(points_world, float))
        k = min(self._next, self.num_subtasks - 1)
        return np.hypot(pts[:, 0] - self.plate_xy[k, 0], pts[:, 1] - self.plate_xy[k, 1]) < COUNT_RADIUS_M

    # --- roles -------------------------------------------------------------------------------------------
    def grasp_point_from_surface(self, point_world: np.ndarray, role: str) -> np.ndarray:
        """The overhead camera sees the top of the knob's cap, 3 cm above the middle of the knob where the actor's
        pads close. The actor grasps once the stabilizer holds the grinder at its carry height over a plate, so
        the knob's middle is at a fixed height: the training grinder's (a per-task grasp height; the robot does not
        know an unseen grinder's knob). Idempotent, so oracle grasp points pass through unchanged."""
        point = super().grasp_point_from_surface(point_world, role)
        if role == "actor":
            train = GRINDERS["train"]
            point[2] = PLATE_TOP_M + CLEARANCE_M + train.body_height + train.knob_height / 2
        return point

    def stabilizer_grasp_rot(self) -> np.ndarray:
        return R_SIDE.copy()

    def carry_pose(self, point_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p = np.asarray(point_world, float)
        return np.array([p[0], p[1], PLATE_TOP_M + CLEARANCE_M + self.spec.grasp_height]), R_SIDE.copy()

    def make_actor_expert(self, rng: np.random.Generator, noise: float = 0.0) -> GrinderExpert:
        return GrinderExpert(rng, noise)


class GrinderExpert(ActorExpert):
    """Twists the grasped top back and forth (yaw ±``amplitude_rad`` about the grasp yaw) at near full speed,
    with roll/pitch keeping its approach axis on the grinder's axis. Closed loop on the measured TCP yaw."""

    amplitude_rad = 1.2
    tilt_gain = 0.5

    def reset(self, env: Scene) -> None:
        _, self._R0 = env.tcp_pose(env.task.actor_arm)
        self._dir = 1.0

    def action(self, env: Scene) -> np.ndarray:
        _, R = env.tcp_pose(env.task.actor_arm)
        R_rel = R @ self._R0.T
        yaw = np.arctan2(R_rel[1, 0], R_rel[0, 0])
        if yaw >= self.amplitude_rad:
            self._dir = -1.0
        elif yaw <= -self.amplitude_rad:
            self._dir = 1.0
        task: PepperGrinder = env.task
        grinder_down = -env.data.xmat[task._body].reshape(3, 3)[:, 2]
        tilt = np.cross(R[:, 2], grinder_down)  # world axis-angle (small) taking the approach axis onto it
        a = np.array([self.tilt_gain * tilt[0], self.tilt_gain * tilt[1], 0.95 * MAX_DROT_RAD * self._dir])
        return self._noisy(a, MAX_DROT_RAD)
