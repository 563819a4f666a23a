"""Marker Cap (``buds/MarkerCap-v0``): cap three markers in sequence, bottom to top, restabilizing after each.

Physics model. Each marker is a free body (≈ 15 g) lying on the table along world x, open end towards the actor
(+x). Its collision shape is a barrel box (table friction ≈ 0.3 through geom priority, so an unheld marker resists
only ≈ 0.05 N) and a thinner *tip section* that the cap slides over (the tip collides with the gripper pads but not
with the cap). Inside the tip sits a *plug* on a short slide joint along the marker axis with dry friction
(``frictionloss`` = the press-fit force, 8–15 N per variant): the cap's internal *stop* touches the plug through an
explicit contact pair whose faces are only a few millimetres wide, so only an aligned cap engages it. Pushing the cap
on with more than the fit force drives the plug to the end of its travel: the cap is then seated (aligned within
3 mm and 8°) and a weld switched on at the pose the contact produced keeps it on the marker. A misaligned cap misses
the plug and jams against the barrel's shoulder; an unheld marker slides away long before the fit force is reached.
MuJoCo's dry friction is a soft constraint: below the fit force the plug creeps ≈ 0.3 mm/s (measured with the
armature and ``solimpfriction`` used here), so a seat needs the fit force, not just patience.

Roles. The stabilizer holds the marker being capped on its barrel; a hold on the tip section (the ``poor`` point)
puts the pads where the cap must go and blocks it. Parameters per variant are in :data:`VARIANTS`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from buds.sim.oracle import Oracle
from buds.sim.scripted import ActorExpert
from buds.sim.task import Task, register_task
from buds.sim.workcell import R_DOWN, TaskXml
from buds.taskspec import PaperFigures

if TYPE_CHECKING:
    from buds.sim.scene import Scene

N_MARKERS = 3
PAD_HALF_WIDTH_M = 0.011  # gripper pad half-extent along the marker axis (yawed grasp)
PAD_HALF_HEIGHT_M = 0.012
SEAT_LATERAL_TOL_M = 0.003
SEAT_ANGLE_TOL_RAD = np.deg2rad(8.0)
SEAT_TRAVEL_FRACTION = 0.85  # plug travel (fraction of the seat depth) at which the cap counts as seated
STOP_HALF_M = 0.0012  # half-width of the cap's internal stop face
PLUG_HALF_M = 0.0015  # half-width of the plug face (stop + plug < lateral tolerance: only aligned caps engage)
REGION_REACH_M = 0.07  # valid stabilizing region: the barrel up to this far behind the tip section
CAP_HALF_HEIGHT_FRACTION = 0.92  # of the barrel radius: the cap floats 0.5 mm above the table when aligned
STABILIZE_BEHIND_M = 0.03  # oracle hold point: this far behind the tip section's shoulder


def _grasp_heights(spec: MarkerSpec) -> tuple[float, float]:
    """TCP heights of the stabilizer's hold (pads on the barrel's sides) and of the actor's cap grasp."""
    return 0.0125 + 0.5 * spec.radius, 0.0125 + 0.5 * CAP_HALF_HEIGHT_FRACTION * spec.radius


def _rot_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class MarkerSpec:
    """Geometry (m), dynamics and look of one marker brand.

    Attributes:
        length: marker length without the cap; radius: barrel half-width; flat: square barrel (else round).
        tip_length, tip_radius: the section the cap covers when seated.
        cap_length: cap length; seat_depth: plug travel from first contact to seated.
        mass, cap_mass: kg; friction: sliding friction against the table; fit_force: press-fit force (N).
        body_rgba, cap_rgba: per marker (bottom to top).
    """

    length: float
    radius: float
    flat: bool
    tip_length: float
    tip_radius: float
    cap_length: float
    seat_depth: float
    mass: float
    cap_mass: float
    friction: float
    fit_force: float
    body_rgba: tuple[tuple[float, ...], ...]
    cap_rgba: tuple[tuple[float, ...], ...]


VARIANTS = {
    # Crayola-like: thin round markers, body and cap the ink colour.
    "train": MarkerSpec(
        0.13, 0.006, False, 0.020, 0.0042, 0.045, 0.008, 0.015, 0.004, 0.30, 10.0,
        ((0.85, 0.12, 0.1, 1), (0.1, 0.65, 0.2, 1), (0.12, 0.25, 0.85, 1)),
        ((0.75, 0.08, 0.06, 1), (0.06, 0.5, 0.15, 1), (0.08, 0.18, 0.7, 1)),
    ),
    # Expo-like: thicker, heavier, slicker dark barrels with bright caps, an easier fit.
    "easy": MarkerSpec(
        0.135, 0.0075, False, 0.022, 0.0055, 0.050, 0.009, 0.022, 0.006, 0.22, 8.5,
        ((0.2, 0.2, 0.22, 1), (0.25, 0.24, 0.26, 1), (0.18, 0.18, 0.2, 1)),
        ((1.0, 0.55, 0.05, 1), (0.6, 0.2, 0.75, 1), (0.1, 0.7, 0.7, 1)),
    ),
    # Redimark-like: short, flat-sided, light, grippier, with a tight cap.
    "hard": MarkerSpec(
        0.10, 0.0055, True, 0.018, 0.0040, 0.042, 0.006, 0.012, 0.003, 0.40, 14.0,
        ((0.95, 0.85, 0.1, 1), (0.95, 0.95, 0.92, 1), (0.95, 0.4, 0.7, 1)),
        ((0.08, 0.08, 0.08, 1), (0.08, 0.08, 0.08, 1), (0.08, 0.08, 0.08, 1)),
    ),
}  # fmt: skip


def _f(v) -> str:
    return " ".join(f"{x:.6g}" for x in np.atleast_1d(v))


@register_task("marker_cap")
class MarkerCap(Task):
    """Cap three markers lying on the table, bottom (low y) to top; restabilize after each cap.

    | | |
    |---|---|
    | observation | ``overhead_rgb``, ``wrist_rgb`` (+ depth), ``proprio`` (14,), ``ee_pose`` (14,) |
    | actor action | Δ(x, y, z) of the actor's (right) TCP, m, \\|·\\| ≤ 0.05 per step, gripper closed on the cap |
    | stabilizer | holds the marker being capped on its barrel, within 7 cm of the tip section |
    | success | all three caps seated (progress = caps seated / 3) |

    A cap seats when it is pushed along the marker axis, aligned (≤ 3 mm, ≤ 8°), with more than the press-fit
    force; then the actor lets go (``actor_release``) and the stabilizer moves to the next marker
    (``restabilize_needed``). Variants: ``train`` (Crayola-like), ``easy`` (Expo-like), ``hard`` (Redimark-like).
    """

    title = "Marker Cap"
    tags = frozenset({"benchmark", "ood"})
    paper = PaperFigures(
        table1={"": {"bc-stabilizer": (0.0, 0), "no-restable": None, "buds": (90.1, 16)}},
        table1_failures={"": (1, 2, 0, 0)},
        table2=((60.0, 14), (53.3, 39), (56.7, 39), (17, 1, 0, 0)),
    )
    num_subtasks = N_MARKERS  # two restabilizes between three caps: restab rollouts delay each (f^r sees both)
    policy_cameras = ("overhead", "wrist")
    keypoint_min_width = 640  # the paper's 640x480, 1.9 mm per overhead pixel: a marker is 14 mm wide
    variants = ("train", "easy", "hard")
    max_steps = 420
    demo_noise = 0.3  # of the phase speed: 1.8 mm per step approaching, 0.36 mm pushing

    def __init__(self, variant: str = "train", start: str | None = None):
        super().__init__(variant, start)
        self.spec = VARIANTS[variant]
        s = self.spec
        self.barrel_half = (s.length - s.tip_length) / 2
        self.shoulder_x = s.length / 2 - s.tip_length  # marker frame: axis along x, open end at +x
        self.cap_half_h = CAP_HALF_HEIGHT_FRACTION * s.radius
        self.stab_z, self.cap_grasp_z = _grasp_heights(s)
        self.tip_z = 0.0125 + 0.5 * s.tip_radius
        # Grasp the cap towards its closed end so the pads stay 2 mm clear of the marker's end once seated.
        self.cap_grasp_x = max(0.0, -s.cap_length / 2 + s.tip_length + PAD_HALF_WIDTH_M + 0.002)
        self.seated = np.zeros(N_MARKERS, dtype=bool)

    # --- model -------------------------------------------------------------------------------------------
    def _marker_xml(self, i: int) -> str:
        s = self.spec
        L, r, rt = s.length, s.radius, s.tip_radius
        shape = "box" if s.flat else "cylinder"
        vis_size = (lambda half, rad: _f([half, rad, rad])) if s.flat else (lambda half, rad: _f([rad, half]))
        orient = "" if s.flat else ' quat="0.707107 0 0.707107 0"'
        body, cap = s.body_rgba[i], s.cap_rgba[i]
        I_long = s.mass * (L**2 + 4 * r**2) / 12
        I_ax = s.mass * 8 * r**2 / 12
        return (
            f'<body name="marker{i}" pos="0 {0.4 + 0.14 * i} {r}">'
            f'<freejoint name="marker{i}"/>'
            f'<inertial pos="0 0 0" mass="{s.mass}" diaginertia="{I_ax:.3g} {I_long:.3g} {I_long:.3g}"/>'
            f'<geom name="marker{i}/barrel" type="box" size="{_f([self.barrel_half, r, r])}" '
            f'pos="{-s.tip_length / 2} 0 0" class="object" group="3" friction="{s.friction} 0.005 0.0001" '
            f'priority="1"/>'
            f'<geom name="marker{i}/tip" type="box" size="{_f([s.tip_length / 2, rt, rt])}" '
            f'pos="{L / 2 - s.tip_length / 2} 0 0" contype="1" conaffinity="0" group="3" '
            f'friction="{s.friction} 0.005 0.0001" priority="1"/>'
            f'<geom type="{shape}" size="{vis_size(self.barrel_half, r)}" pos="{-s.tip_length / 2} 0 0"{orient} '
            f'rgba="{_f(body)}" class="visual"/>'
            f'<geom type="{shape}" size="{vis_size(0.006, r * 1.02)}" pos="{-L / 2 + 0.012} 0 0"{orient} '
            f'rgba="{_f(cap)}" class="visual"/>'
            f'<geom type="{shape}" size="{vis_size(s.tip_length / 2, rt)}" pos="{L / 2 - s.tip_length / 2} 0 0"'
            f'{orient} rgba="0.92 0.92 0.9 1" class="visual"/>'
            f'<site name="marker{i}/tip" pos="{L / 2} 0 0" size="0.002"/>'
            f'<body name="marker{i}/plug" pos="{L / 2 - 0.002} 0 0">'
            f'<inertial pos="0 0 0" mass="0.001" diaginertia="1e-8 1e-8 1e-8"/>'
            f'<joint name="marker{i}/plug" type="slide" axis="-1 0 0" range="0 {s.seat_depth}" '
            f'frictionloss="{s.fit_force}" damping="0.2" armature="0.05" solreffriction="0.004 1" solimpfriction="0.999 0.9999 0.001" '
            f'solreflimit="0.004 1" solimplimit="0.99 0.999 0.001"/>'
            f'<geom name="marker{i}/plug" type="box" size="0.002 {PLUG_HALF_M} {PLUG_HALF_M}" contype="0" '
            f'conaffinity="0" group="3"/>'
            "</body></body>"
        )

    def _cap_xml(self, i: int) -> str:
        s = self.spec
        r, Lc, h = s.radius, s.cap_length, self.cap_half_h
        shape = "box" if s.flat else "cylinder"
        orient = "" if s.flat else ' quat="0.707107 0 0.707107 0"'
        vis = _f([Lc / 2, r, r]) if s.flat else _f([r, Lc / 2])
        mouth_x = -Lc / 2 + s.tip_length - s.seat_depth  # stop face, cap frame (open end at -x)
        I_long = s.cap_mass * (Lc**2 + 4 * r**2) / 12
        return (
            f'<body name="cap{i}" pos="0.2 {0.35 + 0.14 * i} {h}">'
            f'<freejoint name="cap{i}"/>'
            f'<inertial pos="0 0 0" mass="{s.cap_mass}" diaginertia="{s.cap_mass * 8 * r**2 / 12:.3g} '
            f'{I_long:.3g} {I_long:.3g}"/>'
            f'<geom name="cap{i}/shell" type="box" size="{_f([Lc / 2 - 0.00075, h, h])}" pos="0.00075 0 0" '
            f'contype="1" conaffinity="2" group="3" friction="{s.friction} 0.005 0.0001" priority="1"/>'
            f'<geom name="cap{i}/stop" type="box" size="0.001 {STOP_HALF_M} {STOP_HALF_M}" '
            f'pos="{mouth_x + 0.001} 0 0" contype="0" conaffinity="0" group="3"/>'
            f'<geom type="{shape}" size="{vis}" pos="0 0 {r - h}"{orient} rgba="{_f(s.cap_rgba[i])}" '
            f'class="visual"/>'
            f'<geom type="box" size="{_f([0.012, 0.0015, 0.0015])}" pos="0.004 0 {2 * r - h}" '
            f'rgba="{_f(s.cap_rgba[i])}" class="visual"/>'
            f'<site name="cap{i}/mouth" pos="{mouth_x} 0 0" size="0.002"/>'
            "</body>"
        )

    def xml(self) -> TaskXml:
        worldbody = "".join(self._marker_xml(i) + self._cap_xml(i) for i in range(N_MARKERS))
        contact = "".join(
            f'<pair geom1="cap{i}/stop" geom2="marker{i}/plug" condim="3" friction="0.2 0.2 0.005 0.0001 0.0001" '
            'solref="0.004 1" solimp="0.99 0.999 0.001"/>'
            for i in range(N_MARKERS)
        )
        equality = "".join(
            f'<weld name="seat/{i}" body1="cap{i}" body2="marker{i}" active="false" solref="0.004 1" '
            'solimp="0.999 0.9999 0.001"/>'
            for i in range(N_MARKERS)
        )
        graspable = tuple(f"marker{i}" for i in range(N_MARKERS)) + tuple(f"cap{i}" for i in range(N_MARKERS))
        return TaskXml(worldbody=worldbody, contact=contact, equality=equality, graspable=graspable)

    def bind(self, model: mujoco.MjModel) -> None:
        self._m_body = np.array([model.body(f"marker{i}").id for i in range(N_MARKERS)])
        self._c_body = np.array([model.body(f"cap{i}").id for i in range(N_MARKERS)])
        self._m_qpos = np.array([model.joint(f"marker{i}").qposadr[0] for i in range(N_MARKERS)])
        self._c_qpos = np.array([model.joint(f"cap{i}").qposadr[0] for i in range(N_MARKERS)])
        self._plug_qpos = np.array([model.joint(f"marker{i}/plug").qposadr[0] for i in range(N_MARKERS)])
        self._tip_site = np.array([model.site(f"marker{i}/tip").id for i in range(N_MARKERS)])
        self._mouth_site = np.array([model.site(f"cap{i}/mouth").id for i in range(N_MARKERS)])
        self._seat_eq = np.array([model.equality(f"seat/{i}").id for i in range(N_MARKERS)])
        self._marker_names = [f"marker{i}" for i in range(N_MARKERS)]
        self._cap_names = [f"cap{i}" for i in range(N_MARKERS)]
        self._model = model

    # --- episode -----------------------------------------------------------------------------------------
    def reset(self, env: Scene, rng: np.random.Generator) -> None:
        s = self.spec
        self.seated[:] = False
        qpos = env.data.qpos
        for i in range(N_MARKERS):
            y = 0.40 + 0.14 * i + rng.uniform(-0.012, 0.012)
            xc = rng.uniform(-0.11, -0.06)
            yaw = rng.uniform(-1.0, 1.0) * np.deg2rad(2.0)
            qpos[self._m_qpos[i] : self._m_qpos[i] + 7] = [xc, y, s.radius, *self._yaw_quat(yaw)]
            qpos[self._plug_qpos[i]] = 0.0
            tip_x = xc + s.length / 2
            cx = tip_x + 0.075 + rng.uniform(0.0, 0.03)
            cy = y - 0.055 + rng.uniform(-0.006, 0.006)
            cyaw = rng.uniform(-1.0, 1.0) * np.deg2rad(2.0)
            qpos[self._c_qpos[i] : self._c_qpos[i] + 7] = [cx, cy, self.cap_half_h, *self._yaw_quat(cyaw)]

    @staticmethod
    def _yaw_quat(yaw: float) -> list[float]:
        return [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]

    def on_control_step(self, env: Scene) -> None:
        data = env.data
        for i in range(N_MARKERS):
            if self.seated[i] or data.qpos[self._plug_qpos[i]] < SEAT_TRAVEL_FRACTION * self.spec.seat_depth:
                continue
            lateral, angle = self._misalignment(data, i)
            if lateral <= SEAT_LATERAL_TOL_M and angle <= SEAT_ANGLE_TOL_RAD:
                self._weld_cap(data, i)
                self.seated[i] = True

    def _misalignment(self, data: mujoco.MjData, i: int) -> tuple[float, float]:
        """Lateral offset (m) of the cap's mouth from the marker axis and the angle (rad) between the axes."""
        m_axis = data.xmat[self._m_body[i]].reshape(3, 3)[:, 0]
        c_axis = data.xmat[self._c_body[i]].reshape(3, 3)[:, 0]
        e = data.site_xpos[self._mouth_site[i]] - data.site_xpos[self._tip_site[i]]
        lateral = float(np.linalg.norm(e - (e @ m_axis) * m_axis))
        angle = float(np.arccos(np.clip(m_axis @ c_axis, -1.0, 1.0)))
        return lateral, angle

    def _weld_cap(self, data: mujoco.MjData, i: int) -> None:
        """Keep the seated cap on its marker at the relative pose the push produced."""
        model, eq = self._model, self._seat_eq[i]
        c, m = self._c_body[i], self._m_body[i]
        # Weld data: anchor (3), pose of body2 (the marker) in body1's (the cap's) frame: pos (3), quat (4), torque
        # scale (checked against MuJoCo 4.0.1: this order keeps the bodies where they are).
        R_c = data.xmat[c].reshape(3, 3)
        q_rel, q_c_inv = np.empty(4), np.empty(4)
        mujoco.mju_negQuat(q_c_inv, data.xquat[c])
        mujoco.mju_mulQuat(q_rel, q_c_inv, data.xquat[m])
        model.eq_data[eq, 0:3] = 0.0
        model.eq_data[eq, 3:6] = R_c.T @ (data.xpos[m] - data.xpos[c])
        model.eq_data[eq, 6:10] = q_rel
        model.eq_data[eq, 10] = 1.0
        data.eq_active[eq] = 1

    def progress(self, env: Scene) -> float:
        return float(self.seated.sum()) / N_MARKERS

    # --- roles -------------------------------------------------------------------------------------------
    def stabilizer_grasp_rot(self) -> np.ndarray:
        return _rot_z(np.pi / 2) @ R_DOWN  # fingers close across the marker (world y)

    def actor_grasp_rot(self) -> np.ndarray:
        return _rot_z(-np.pi / 2) @ R_DOWN  # across the cap; the wrist camera looks back at the marker tip

    def make_actor_expert(self, rng: np.random.Generator, noise: float = 0.0) -> MarkerCapExpert:
        return MarkerCapExpert(rng, noise)

    # --- oracles -----------------------------------------------------------------------------------------
    def subtask(self) -> int:
        """Index of the marker to cap now (the first one without its cap; 2 once all are capped)."""
        open_ = np.flatnonzero(~self.seated)
        return int(open_[0]) if len(open_) else N_MARKERS - 1

    def _marker_point(self, data: mujoco.MjData, i: int, local: np.ndarray) -> np.ndarray:
        b = self._m_body[i]
        return data.xpos[b] + data.xmat[b].reshape(3, 3) @ local

    def stabilize_point(self, data: mujoco.MjData, i: int) -> np.ndarray:
        """World point of the oracle hold on marker ``i``: the barrel 3 cm behind the tip section, at pad height."""
        x = max(self.shoulder_x - STABILIZE_BEHIND_M, -self.spec.length / 2 + PAD_HALF_WIDTH_M)
        return self._marker_point(data, i, np.array([x, 0.0, self.stab_z - self.spec.radius]))

    def poor_point(self, data: mujoco.MjData, i: int) -> np.ndarray:
        """A hold on the tip section, where the cap has to go: the pads then block the cap."""
        x = self.spec.length / 2 - self.spec.tip_length / 2
        return self._marker_point(data, i, np.array([x, 0.0, self.tip_z - self.spec.radius]))

    def cap_grasp_point(self, data: mujoco.MjData, i: int) -> np.ndarray:
        b = self._c_body[i]
        return data.xpos[b] + data.xmat[b].reshape(3, 3) @ np.array(
            [self.cap_grasp_x, 0.0, self.cap_grasp_z - self.cap_half_h]
        )

    def in_stabilize_region(self, env: Scene, points_world: np.ndarray) -> np.ndarray:
        """On the barrel of the marker to cap, between 7 cm and 1.5 cm (pads clear of the cap) behind the tip
        section; laterally within the barrel, from its bottom up to grasp height above its top."""
        pts = np.atleast_2d(np.asarray(points_world, float))
        i = self.subtask()
        b = self._m_body[i]
        local = (pts - env.data.xpos[b]) @ env.data.xmat[b].reshape(3, 3)
        r = self.spec.radius
        x_hi = self.shoulder_x - PAD_HALF_WIDTH_M - 0.004
        x_lo = max(self.shoulder_x - REGION_REACH_M, -self.spec.length / 2)
        return (
            (local[:, 0] >= x_lo)
            & (local[:, 0] <= x_hi)
            & (np.abs(local[:, 1]) <= r + 1e-3)
            & (local[:, 2] >= -r - 1e-3)
            & (local[:, 2] <= r + 0.015)
        )

    def grasp_point_from_surface(self, point_world: np.ndarray, role: str) -> np.ndarray:
        """Top-down grasps of a lying marker or cap close at a fixed TCP height above the table (the training
        marker's: a per-task grasp depth, unknown objects included), not at the seen surface, whose height varies
        over the round barrel by millimetres from one pixel to the next."""
        point = super().grasp_point_from_surface(point_world, role)
        stab_z, cap_z = _grasp_heights(VARIANTS["train"])
        point[2] = max(point[2], stab_z if role == "stabilizer" else cap_z)
        return point

    def seen_surface_z(self, role: str) -> float | None:
        """Markers and caps lie on the table, their tops a barrel's width above it. The stabilizer holding the third
        marker covers the third cap from the overhead camera: f^g finds the cap's pixel, whose depth is the arm's
        (0.44 m up), and the point moves down the camera ray to the caps."""
        return 2.0 * VARIANTS["train"].radius

    def _held_index(self, env: Scene, arm: str, names: list[str]) -> int | None:
        for k, name in enumerate(names):
            if name in env.grasp.held[arm]:
                return k
        return None

    def _overhead_px(self, env: Scene, points: np.ndarray) -> np.ndarray:
        return env.camera(self.keypoint_camera).project(points)[0]

    def oracle(self, env: Scene) -> Oracle:
        data = env.data
        i = self.subtask()
        done = bool(self.seated.all())
        stab = self.stabilize_point(data, i)
        grasp = self.cap_grasp_point(data, i)
        px = self._overhead_px(env, np.stack([stab, grasp]))
        held_marker = self._held_index(env, self.stabilizer_arm, self._marker_names)
        held_cap = self._held_index(env, self.actor_arm, self._cap_names)
        actor_holds_seated = held_cap is not None and bool(self.seated[held_cap])
        tcp, _ = env.tcp_pose(self.stabilizer_arm)
        return Oracle(
            stabilize_point_world=stab,
            stabilize_point_px=px[0],
            poor_point_world=self.poor_point(data, i),
            restabilize_needed=bool(
                not done and held_marker is not None and held_marker != i and not actor_holds_seated
            ),
            actor_grasp_world=grasp,
            actor_grasp_px=px[1],
            actor_grasped=bool(held_cap == i and not self.seated[i]),
            stabilizer_grasped=held_marker is not None,
            stabilizer_in_region=bool(held_marker == i and self.in_stabilize_region(env, tcp[None])[0]),
            subtask=i,
            actor_release=actor_holds_seated,
        )


class MarkerCapExpert(ActorExpert):
    """Scripted actor: lift the grasped cap, line it up 3 cm off the marker's open end, push it on along the axis.

    Noise is a fraction of the phase's speed (6 mm/step approaching, 1.2 mm/step pushing), not of the 5 cm action
    limit: the fit tolerates 3 mm, so noise at the action limit's scale would make every demonstration fail.
    Closed loop on the marker's and cap's current poses; the push asks for at most 4 mm beyond where the cap is,
    so a blocked cap meets a bounded force (≈ 35 N) rather than a runaway target.

    A noisy expert (the demonstrations) also aims its approach off the axis, by up to :data:`AIM_OFF_M` (across,
    and above), drawn per segment, and lines up before it pushes. Without it every demo arrived within 0.5 mm of
    the axis, so π^a never saw how to line up: its own approach ended 4–5 mm off and the cap jammed on the
    shoulder. The aim is executed but not taught (DART): the recorded label (``clean_action``) of every approach
    step heads for the axis, so the demos visit off-axis states and say how to get back from each, instead of
    teaching an aim π^a cannot see. Measured: BUDS 53.6 against 44.7 % (3 training seeds each, 40 trials per
    seed), about one standard error (docs/learning.md). The clean expert (the oracle method) aims at the axis.
    Aims below the axis too (down to 4 mm, the cap pressed onto the table, where π^a's failed trials end) made π^a
    worse, not better: 11.7 / 36.7 / 11.7 % for three training seeds against 81.7 / 0.0 / 60.0 (docs/learning.md).
    """

    AIM_OFF_M = (0.005, 0.003)  # noisy expert: approach aim off the axis, at most (across in y, above in z)

    APPROACH_SPEED_M = 0.006  # per control step
    INSERT_SPEED_M = 0.0012
    PRE_INSERT_M = 0.03
    LIFT_M = 0.03
    PUSH_LEAD_M = 0.0025

    def reset(self, env: Scene) -> None:
        self.phase = 0
        self._start: np.ndarray | None = None
        self._aim = np.zeros(3)
        if self.noise > 0:
            across, above = self.AIM_OFF_M
            self._aim = np.array([0.0, self.rng.uniform(-across, across), self.rng.uniform(0.0, above)])

    def action(self, env: Scene) -> np.ndarray:
        task: MarkerCap = env.task  # type: ignore[assignment]
        data = env.data
        i = task._held_index(env, task.actor_arm, task._cap_names)
        if i is None:
            self.clean_action = np.zeros(3)
            return self.clean_action
        axis = data.xmat[task._m_body[i]].reshape(3, 3)[:, 0]
        tip = data.site_xpos[task._tip_site[i]]
        mouth = data.site_xpos[task._mouth_site[i]]
        lift = np.array([0.0, 0.0, self.LIFT_M])
        if self._start is None:
            self._start = mouth + lift
        pre = tip + self.PRE_INSERT_M * axis
        while self.phase < 3:
            goal = (self._start, pre + lift, pre)[self.phase]
            aimed = goal + (self._aim if self.phase else 0.0)
            if np.linalg.norm(aimed - mouth) >= 0.002:
                # DART: the executed step heads for the aimed point, the recorded label for the axis.
                executed = self._noisy(self._step_to(aimed - mouth), self.APPROACH_SPEED_M)
                self.clean_action = self._step_to(goal - mouth)
                return executed
            self.phase += 1
        e = mouth - tip
        lateral = e - (e @ axis) * axis
        along = (tip - (task.spec.seat_depth + 0.003) * axis - mouth) @ axis
        along = max(along, -self.PUSH_LEAD_M)
        if np.linalg.norm(lateral) > 0.0015:
            along = max(along, 0.0)  # line up before pushing further
        speed = self.INSERT_SPEED_M if np.linalg.norm(lateral) < 0.004 else self.APPROACH_SPEED_M
        tcp, _ = env.tcp_pose(task.actor_arm)
        # Along the axis, command relative to where the cap is, not where the target has run to: a bounded push
        # force. Across it, integrate (move the target) so loads cannot leave a steady offset.
        lag = (tcp - env.arms[task.actor_arm].target_pos) @ axis
        delta = (along + lag) * axis - lateral
        n = np.linalg.norm(delta)
        if n > speed:
            delta = delta * (speed / n)
        return self._noisy(delta, speed)

    def _step_to(self, err: np.ndarray) -> np.ndarray:
        """One approach step along ``err``, at most the approach speed."""
        return err * min(1.0, self.APPROACH_SPEED_M / max(float(np.linalg.norm(err)), 1e-12))
