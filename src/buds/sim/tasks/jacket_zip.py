"""Jacket Zip (``buds/JacketZip-v0``): pin the jacket next to its zipper and pull the slider to the top.

Physical model. The jacket's front panel is a coarse elastic flex cloth (``dof="full"``: every vertex is a
body ``jacket_<i>``, edges are soft equality constraints) lying flat on the table; its right edge is the zipper
tape, running from the hem (material coordinate 0) to the collar. The slider is a small body (three slide
joints) with a pull tab the actor grasps. It engages the tape through a stick–slip coupling computed at every
2 ms physics step (:meth:`JacketZip.on_substep`): a stiff spring ties the slider to its engaged point on the
tape (material coordinate ``s``), and the spring's reaction acts on the two tape vertices around ``s``. The
engaged point only moves along the tape — the zipper only zips — when the pull along the tape exceeds the
zipper's resistance ``zip_force_n``; otherwise the cloth is dragged with the slider. The slider jams (cannot
advance) when the teeth cannot mesh:

- the tape between the hem and the slider is stretched by more than ``jam_stretch_m`` (a hold far behind the
  slider lets the pulled tape stretch until the teeth no longer line up),
- the tape is kinked at the slider by more than ``jam_kink_rad`` (a hold away from the zipper lets the cloth
  turn about it), or lifted off the table.

The jacket's total friction on the table (≈ 1–1.5 N) is below the zipper's resistance, so without a hold it
slides along with the slider and nothing zips; with the hold just below the slider it zips; with a hold far
behind it the tape stretches and jams, so the hold must be moved up as the slider rises (restabilizing).

The stabilizer pins by pressing: when its gripper has closed with the pads within a few mm above the cloth, the
cloth vertices within 2.5 cm of its TCP are welded to the gripper (the pads' closing sweep is kept off the
cloth, which a coarse grid would buckle under: the jacket lies below the pads, the fold does not collide with them). Oracles: the point to pin is 3.5 cm below the slider along the
tape and 1.2 cm inside the cloth; restabilizing is needed once the pin lies more than ``restab_m`` behind the
slider along the tape; the poor point is the far edge of the jacket at the same height.

======================  =====================================================================================
observation             overhead + side RGB(-D) (policy cameras), ``proprio`` (14,), ``ee_pose`` (14,)
actor action            Δ(x, y, z) of the right arm's TCP, m, |·| ≤ 0.05 per 10 Hz step
stabilizer              left arm: pins the cloth (welds the cloth vertices near its closed gripper)
progress                zipped length / zipper length: (s − s₀) / (s_end − s₀), clipped to [0, 1]
success                 progress = 1 (slider at the collar)
======================  =====================================================================================

Options: ``variant`` ∈ {train (red), train_dark_grey, train_blue, easy (light grey), hard (black: softer, more
slippery cloth, stiffer zipper)}; ``start`` ∈ {clean, occluded} (occluded: a loose fold of cloth lies over
20–30 % of the zipper, hiding it from the overhead camera; the slider runs under it).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import mujoco
import numpy as np

from buds.sim.oracle import Oracle
from buds.sim.scripted import ActorExpert
from buds.sim.task import Task, register_task
from buds.sim.workcell import TABLE_X, TABLE_Y, TaskXml
from buds.taskspec import PaperFigures

if TYPE_CHECKING:
    from buds.sim.scene import Scene

NX, NY = 6, 10  # cloth vertices across (x) and along the zipper (y)
GRASP_RADIUS_M = 0.025  # the stabilizer's closed gripper pins the vertices this close to its TCP (horizontally)
HOLD_HEIGHT_M = 0.019  # TCP height of a pin: pad bottoms just above the cloth (they press it, not sweep it)
SLIDER_HEIGHT_M = 0.008  # slider centre above the tape vertices
TAB_HEIGHT_M = 0.03  # the actor grasps the pull tab here (above the cloth, so its pads never drag the cloth)
PIN_BELOW_M = 0.035  # the oracle pins this far (along the tape) below the slider
PIN_INSET_M = 0.012  # ... and this far inside the cloth from the tape
PAD_HALF_HEIGHT_M = 0.012  # the gripper pads extend this far below the TCP
CLOTH_RADIUS_M = 0.003
CLOTH_TOP_M = 0.006  # the cloth's top surface above the table (tape vertices at z ≈ 0.003 plus the cloth radius)
PRESS_GAP_M = 0.004  # pads this close above the cloth press it onto the table
GRASP_Z_M = 0.003 + TAB_HEIGHT_M  # the actor's TCP height while pulling (tape vertices lie at z ≈ 0.003)


@dataclass(frozen=True)
class JacketSpec:
    """Appearance and dynamics of one jacket.

    Attributes:
        rgba: cloth colour; slider_rgba: slider colour.
        spacing_m: cloth vertex spacing (x across, y along the zipper).
        mass_kg: cloth mass; friction: cloth–table sliding friction.
        edge_solref: time constant of the cloth's edge constraints (larger = softer cloth).
        zip_force_n: the zipper's resistance along the tape; jam_stretch_m: tape stretch that jams the teeth.
        restab_m: tape length between the pin and the slider after which the oracle re-pins.
    """

    rgba: tuple[float, float, float]
    slider_rgba: tuple[float, float, float]
    spacing_m: tuple[float, float] = (0.036, 0.04)
    mass_kg: float = 0.25
    friction: float = 0.5
    edge_solref: float = 0.01
    zip_force_n: float = 3.0
    jam_stretch_m: float = 0.0065
    jam_kink_rad: float = 0.6
    restab_m: float = 0.09


JACKETS = {
    "train": JacketSpec(rgba=(0.75, 0.08, 0.08), slider_rgba=(0.85, 0.85, 0.88)),
    "train_dark_grey": JacketSpec(rgba=(0.28, 0.28, 0.3), slider_rgba=(0.85, 0.85, 0.88), mass_kg=0.27),
    "train_blue": JacketSpec(rgba=(0.1, 0.25, 0.7), slider_rgba=(0.85, 0.85, 0.88), mass_kg=0.23, friction=0.55),
    "easy": JacketSpec(
        rgba=(0.72, 0.72, 0.74),
        slider_rgba=(0.2, 0.2, 0.22),
        edge_solref=0.0105,
        friction=0.55,
        mass_kg=0.24,
        jam_stretch_m=0.007,
    ),
    "hard": JacketSpec(
        rgba=(0.06, 0.06, 0.07),
        slider_rgba=(0.8, 0.65, 0.2),
        spacing_m=(0.038, 0.042),
        mass_kg=0.3,
        friction=0.35,
        edge_solref=0.011,
        zip_force_n=3.4,
        jam_stretch_m=0.009,
        restab_m=0.085,
    ),
}


def _fmt(v) -> str:
    return " ".join(f"{x:.5f}" for x in v)


@register_task("jacket_zip")
class JacketZip(Task):
    __doc__ = __doc__

    title = "Jacket Zip"
    tags = frozenset({"benchmark", "no_restable", "ood"})
    paper = PaperFigures(
        table1={
            "clean": {"bc-stabilizer": (28.2, 24), "no-restable": (58.8, 39), "buds": (72.1, 18)},
            "occluded": {"bc-stabilizer": (21.6, 17), "no-restable": (51.1, 37), "buds": (55.7, 37)},
        },
        table1_failures={"clean": (0, 3, 3, 1), "occluded": (1, 2, 1, 2)},
        table2=((62.3, 40), (28.8, 27), (23.1, 25), (10, 3, 0, 2)),
    )
    starts = ("clean", "occluded")  # occluded: a fold hides 20–30 % of the zipper
    keypoint_variants = ("train", "train_dark_grey", "train_blue")  # the paper's three training jackets
    policy_cameras = ("overhead", "side")
    keypoint_min_width = 640  # 1.9 mm per overhead pixel; at 160x120 (7.4 mm) f^k's pin missed the slider
    point_random_colours = "table"  # f^k and f^g learn the jacket apart from one table ("all": docs/learning.md)
    grasp_colour_augment = "strong_negative"  # the unseen jackets invert the slider's contrast (twenty-first pass)
    # Recoloured under --random-colours all; the unseen jackets have grey and black cloth, dark and gold sliders.
    tinted_parts = (("jz_slider_body", "jz_slider_tab"), ("jacket",))
    variants = tuple(JACKETS)
    max_steps = 450
    demo_noise = 0.0  # 1 mm per step (0.1) spoiled all of 18 demos: the zipper jams; noise-free demos
    needs_substep = True

    # Engagement spring of the slider on the tape.
    K_N_PER_M: ClassVar[float] = 400.0
    DAMP_NS_PER_M: ClassVar[float] = 1.0
    MAX_FORCE_N: ClassVar[float] = 8.0

    def __init__(self, variant: str = "train", start: str | None = None):
        super().__init__(variant, start)
        self.spec = JACKETS[variant]
        sx, sy = self.spec.spacing_m
        self.length_m = (NY - 1) * sy
        self.s0 = 0.04
        self.s_end = self.length_m - 0.02

    def unseen_colours(self) -> list[tuple[float, float, float]]:
        """Cloth and slider colours of the jackets no training set holds (easy, hard)."""
        unseen = [spec for name, spec in JACKETS.items() if name not in self.keypoint_variants]
        return [c for spec in unseen for c in (spec.rgba, spec.slider_rgba)]

    # --- model -------------------------------------------------------------------------------------------
    def xml(self) -> TaskXml:
        spec = self.spec
        sx, sy = spec.spacing_m
        cloth = (
            f'<flexcomp name="jacket" type="grid" count="{NX} {NY} 1" spacing="{sx} {sy} 0.01" pos="0 0.55 0.003" '
            f'dim="2" mass="{spec.mass_kg}" radius="0.003" rgba="{_fmt(spec.rgba)} 1" dof="full">'
            f'<edge equality="true" solref="{spec.edge_solref} 1"/>'
            f'<contact condim="3" solref="0.004 1" solimp="0.95 0.99 0.001" friction="{spec.friction} 0.005 0.0001" '
            'selfcollide="none" contype="4" conaffinity="1"/>'
            "</flexcomp>"
        )
        # Slider: collides with pads and table (conaffinity 1) but not with the cloth (contype 2 vs cloth's 1).
        sr = _fmt(spec.slider_rgba)
        slider = (
            '<body name="jz_slider" pos="0.1 0.4 0.011">'
            '<joint name="jz_slider_x" type="slide" axis="1 0 0" damping="0.05"/>'
            '<joint name="jz_slider_y" type="slide" axis="0 1 0" damping="0.05"/>'
            '<joint name="jz_slider_z" type="slide" axis="0 0 1" damping="0.05"/>'
            f'<geom name="jz_slider_body" type="box" size="0.009 0.012 0.004" rgba="{sr} 1" mass="0.015" '
            'contype="2" conaffinity="1"/>'
            f'<geom name="jz_slider_tab" type="box" size="0.005 0.008 0.011" pos="0 -0.004 0.015" rgba="{sr} 1" '
            'mass="0.005" contype="2" conaffinity="1" friction="1 0.005 0.0001"/>'
            "</body>"
        )
        flap = ""
        if self.start == "occluded":
            # A loose fold of the same cloth lying over part of the zipper (hides it; the slider runs under it).
            # It rests on the jacket and on a floor of its own, an invisible copy of the table top, and not on the
            # table itself: the fold must not collide with the gripper pads (which share the table's collision
            # bits), as flex contacts ignore <exclude>. The fold lies higher than the jacket, so a pin's closing
            # pads swept it: they crumpled it and, lifting off, flung it onto the tape, which buckled into the
            # table and jammed the zipper (issue 10).
            (x0, x1), (y0, y1) = TABLE_X, TABLE_Y
            flap = (
                f'<geom name="jz_fold_floor" type="box" size="{(x1 - x0) / 2} {(y1 - y0) / 2} 0.02" '
                f'pos="{(x0 + x1) / 2} {(y0 + y1) / 2} -0.02" class="object" friction="0.6 0.005 0.0001" '
                'contype="0" conaffinity="8" group="5" rgba="0 0 0 0"/>'
            )
            flap += (
                f'<flexcomp name="jzflap" type="grid" count="3 3 1" spacing="0.035 0.04 0.01" pos="0.1 0.6 0.012" '
                f'dim="2" mass="0.03" radius="0.003" rgba="{_fmt(0.8 * np.asarray(spec.rgba))} 1" dof="full">'
                f'<edge equality="true" solref="{spec.edge_solref} 1"/>'
                f'<contact condim="3" solref="0.004 1" solimp="0.95 0.99 0.001" friction="{spec.friction} 0.005 '
                '0.0001" selfcollide="none" contype="8" conaffinity="4"/>'
                "</flexcomp>"
            )
        graspable = tuple(f"jacket_{i}" for i in range(NX * NY)) + ("jz_slider",)
        if self.start == "occluded":
            graspable += tuple(f"jzflap_{i}" for i in range(9))
        return TaskXml(worldbody=cloth + slider + flap, graspable=graspable)

    def bind(self, model: mujoco.MjModel) -> None:
        self._vert_body = np.array([model.body(f"jacket_{i}").id for i in range(NX * NY)])
        # flexcomp grid order: index = ix * NY + iy (checked against the reference positions below).
        self._grid = self._vert_body.reshape(NX, NY)
        self._track = self._grid[NX - 1]  # right edge = zipper tape, hem (iy = 0) to collar
        self._far = self._grid[0]  # left edge = the far side of the jacket
        self._vert_qadr = np.array(
            [[model.jnt_qposadr[model.body_jntadr[b] + k] for k in range(3)] for b in self._vert_body]
        )
        self._slider = model.body("jz_slider").id
        self._slider_qadr = model.jnt_qposadr[model.body_jntadr[self._slider]]
        self._slider_dofadr = model.jnt_dofadr[model.body_jntadr[self._slider]]
        self._flap_qadr = None
        self._flap_body = None
        if self.start == "occluded":
            fb = np.array([model.body(f"jzflap_{i}").id for i in range(9)])
            self._flap_body = fb
            self._flap_qadr = np.array([[model.jnt_qposadr[model.body_jntadr[b] + k] for k in range(3)] for b in fb])
        self._ref = model.body_pos[self._vert_body].copy()  # reference positions (qpos = 0)
        grid_ref = self._ref.reshape(NX, NY, 3)
        assert grid_ref[0, 1, 1] > grid_ref[0, 0, 1] and grid_ref[1, 0, 0] > grid_ref[0, 0, 0], "grid order"
        # Bodies a pin may take: the jacket's vertices and, in the occluded start, the fold's.
        self._pin_names = [f"jacket_{i}" for i in range(NX * NY)]
        self._pin_body = list(self._vert_body)
        if self._flap_body is not None:
            self._pin_names += [f"jzflap_{i}" for i in range(9)]
            self._pin_body += list(self._flap_body)
        self._pin_body = np.array(self._pin_body)

    # --- episode -----------------------------------------------------------------------------------------
    def reset(self, env: Scene, rng: np.random.Generator) -> None:
        sx, sy = self.spec.spacing_m
        width = (NX - 1) * sx
        # Pose of the jacket: the tape's hem end at (x_t, y_h), yawed by a small angle.
        x_t = rng.uniform(0.02, 0.07)
        y_h = rng.uniform(0.37, 0.41)
        yaw = rng.uniform(-0.12, 0.12)
        c, s = np.cos(yaw), np.sin(yaw)
        rot = np.array([[c, -s], [s, c]])
        local = np.stack(np.meshgrid(np.arange(NX) * sx - width, np.arange(NY) * sy, indexing="ij"), -1).reshape(-1, 2)
        xy = local @ rot.T + np.array([x_t, y_h])
        env.data.qpos[self._vert_qadr[:, 0]] = xy[:, 0] - self._ref[:, 0]
        env.data.qpos[self._vert_qadr[:, 1]] = xy[:, 1] - self._ref[:, 1]
        env.data.qpos[self._vert_qadr[:, 2]] = 0.0
        self._s = self.s0
        self._tangent_sign = 1.0
        p, t = self._track_point_ref(xy, self.s0)
        slider_pos = np.array([p[0], p[1], 0.003 + SLIDER_HEIGHT_M])
        ref_slider = env.model.body_pos[self._slider]
        env.data.qpos[self._slider_qadr : self._slider_qadr + 3] = slider_pos - ref_slider
        if self._flap_body is not None:
            frac = rng.uniform(0.5, 0.6)  # centre of the fold along the zipper
            fl = np.stack(np.meshgrid((np.arange(3) - 1.6) * 0.035, (np.arange(3) - 1) * 0.04, indexing="ij"), -1)
            fl = fl.reshape(-1, 2) + np.array([0.0, frac * self.length_m])
            fxy = fl @ rot.T + np.array([x_t, y_h])
            fref = env.model.body_pos[self._flap_body]
            env.data.qpos[self._flap_qadr[:, 0]] = fxy[:, 0] - fref[:, 0]
            env.data.qpos[self._flap_qadr[:, 1]] = fxy[:, 1] - fref[:, 1]
            env.data.qpos[self._flap_qadr[:, 2]] = 0.0
        self._jammed = False
        self._last_k = 0

    def _track_point_ref(self, xy: np.ndarray, s: float) -> tuple[np.ndarray, np.ndarray]:
        track = xy.reshape(NX, NY, 2)[NX - 1]
        return self._interp(track, s)

    def _interp(self, track: np.ndarray, s: float) -> tuple[np.ndarray, np.ndarray]:
        sy = self.spec.spacing_m[1]
        u = float(np.clip(s / sy, 0.0, NY - 1 - 1e-9))
        k = int(u)
        f = u - k
        seg = track[k + 1] - track[k]
        return track[k] + f * seg, seg / max(np.linalg.norm(seg), 1e-9)

    # --- zipper physics ----------------------------------------------------------------------------------
    def on_substep(self, env: Scene) -> None:
        d = env.data
        spec = self.spec
        sy = spec.spacing_m[1]
        u = min(max(self._s / sy, 0.0), NY - 1 - 1e-9)
        k = int(u)
        f = u - k
        b0, b1 = self._track[k], self._track[k + 1]
        p0, p1 = d.xpos[b0], d.xpos[b1]
        seg = p1 - p0
        t = seg / max(np.sqrt(seg @ seg), 1e-9)
        anchor = p0 + f * seg
        anchor[2] += SLIDER_HEIGHT_M
        sp = d.xpos[self._slider]
        e = sp - anchor
        et = float(e @ t)
        en = e - et * t
        force_t = -self.K_N_PER_M * et
        if abs(force_t) > spec.zip_force_n:
            slip = (abs(force_t) - spec.zip_force_n) / self.K_N_PER_M * np.sign(et)
            if slip > 0 and self._jammed:
                slip = 0.0
            s_new = min(max(self._s + slip, 0.0), self.s_end)
            et -= s_new - self._s
            self._s = s_new
            force_t = -self.K_N_PER_M * et
        v = d.qvel[self._slider_dofadr : self._slider_dofadr + 3]
        force = force_t * t - self.K_N_PER_M * en - self.DAMP_NS_PER_M * v
        norm = np.sqrt(force @ force)
        if norm > self.MAX_FORCE_N:  # the slider's grip on the tape is finite
            force *= self.MAX_FORCE_N / norm
        d.xfrc_applied[self._slider, :3] = force
        d.xfrc_applied[b0, :3] = -(1.0 - f) * force
        d.xfrc_applied[b1, :3] = -f * force
        # Previous substep's tape vertices may differ: clear them when the engaged segment changes.
        if k != self._last_k:
            for b in self._track[[self._last_k, self._last_k + 1]]:
                if b not in (b0, b1):
                    d.xfrc_applied[b, :3] = 0.0
        self._last_k = k

    def on_control_step(self, env: Scene) -> None:
        self._jammed = self._jam_state(env)[0]

    def _jam_state(self, env: Scene) -> tuple[bool, float, float, float]:
        """(jammed, tape stretch hem→slider m, kink angle at the slider rad, tape height at the slider m)."""
        track = env.data.xpos[self._track]
        sy = self.spec.spacing_m[1]
        u = min(max(self._s / sy, 0.0), NY - 1 - 1e-9)
        k = int(u)
        f = u - k
        seglen = np.linalg.norm(np.diff(track, axis=0), axis=1)
        arc = seglen[:k].sum() + f * seglen[k]
        stretch = float(arc - self._s)
        p, _ = self._interp(track, self._s)
        lo, _ = self._interp(track, max(self._s - 0.04, 0.0))
        hi, _ = self._interp(track, min(self._s + 0.04, self.length_m))
        a, b = p - lo, hi - p
        kink = 0.0
        if np.linalg.norm(a) > 0.01 and np.linalg.norm(b) > 0.01:
            kink = float(np.arccos(np.clip(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)), -1.0, 1.0)))
        lift = float(p[2])
        jammed = stretch > self.spec.jam_stretch_m or kink > self.spec.jam_kink_rad or lift > 0.02
        return jammed, stretch, kink, lift

    def progress(self, env: Scene) -> float:
        return float(np.clip((self._s - self.s0) / (self.s_end - self.s0), 0.0, 1.0))

    # --- grasping ----------------------------------------------------------------------------------------
    def select_grasp(self, env: Scene, arm: str, touching: set[str]) -> list[str]:
        if arm == self.actor_arm:
            return [b for b in touching if b == "jz_slider"]
        # The stabilizer pins cloth: its closed pads press on the cloth lying on the table. The pads' sweep is not
        # simulated as contact (a coarse cloth would buckle under it); the pin welds the vertices between them.
        if env.gripper_opening(arm) > 0.01:
            return []
        tcp, _ = env.tcp_pose(arm)
        verts = env.data.xpos[self._pin_body]
        dist = np.linalg.norm(verts[:, :2] - tcp[:2], axis=1)
        pad_bottom = tcp[2] - PAD_HALF_HEIGHT_M
        near = np.flatnonzero((dist < GRASP_RADIUS_M) & (pad_bottom - (verts[:, 2] + CLOTH_RADIUS_M) < PRESS_GAP_M))
        return [self._pin_names[i] for i in near]

    def grasp_point_from_surface(self, point_world: np.ndarray, role: str) -> np.ndarray:
        """A pin presses the cloth: the stabilizer's TCP goes to the pin height above the seen cloth point. The
        actor closes on the pull tab at its pulling height."""
        point = np.asarray(point_world, dtype=float).copy()
        point[2] = HOLD_HEIGHT_M if role == "stabilizer" else GRASP_Z_M
        return point

    @property
    def restabilizations(self) -> int:
        """The scripted expert re-pins 6 times on the way to the collar (measured on clean and occluded starts)."""
        return 6

    def seen_surface_z(self, role: str) -> float | None:
        """The cloth lies flat on the table, the tab just above it. Mid-zip, the actor's forearm covers the cloth
        behind the slider from the overhead camera, and the stabilizer's gripper covers the tab."""
        return CLOTH_TOP_M if role == "stabilizer" else GRASP_Z_M

    # --- oracles -----------------------------------------------------------------------------------------
    def _inset_point(self, env: Scene, edge: np.ndarray, s: float, inward: float) -> np.ndarray:
        """World point on the cloth at material height ``s`` near an edge, ``inward`` m into the cloth."""
        track = env.data.xpos[edge]
        p, t = self._interp(track, s)
        n = np.array([-t[1], t[0], 0.0])  # left of the tape direction = into the cloth for the right edge
        if edge is self._far:
            n = -n
        q = p + inward * n
        return np.array([q[0], q[1], HOLD_HEIGHT_M])

    def _track_coords(self, env: Scene, points_world: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Material coordinate along the tape (m), horizontal distance to it (m) and whether each point (N, 3) lies
        on the cloth side of the tape."""
        pts = np.atleast_2d(np.asarray(points_world, float))
        track = env.data.xpos[self._track]
        a, b = track[:-1, :2], track[1:, :2]
        ab = b - a
        rel = pts[:, None, :2] - a[None]
        w = np.clip((rel * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-12), 0.0, 1.0)
        dist = np.linalg.norm(rel - w[..., None] * ab[None], axis=-1)
        j = np.argmin(dist, axis=1)
        n = np.arange(len(pts))
        sigma = (j + w[n, j]) * self.spec.spacing_m[1]
        cross = ab[j, 0] * rel[n, j, 1] - ab[j, 1] * rel[n, j, 0]
        return sigma, dist[n, j], cross >= -0.005

    def in_stabilize_region(self, env: Scene, points_world: np.ndarray) -> np.ndarray:
        pts = np.atleast_2d(np.asarray(points_world, float))
        sigma, lat, inside = self._track_coords(env, pts)
        lo = self._s - self.spec.restab_m
        hi = max(self._s - 0.01, 0.01)
        return (lat < 0.03) & inside & (sigma >= lo) & (sigma <= hi) & (pts[:, 2] < 0.05)

    def oracle(self, env: Scene) -> Oracle:
        s_pin = max(self._s - PIN_BELOW_M, 0.0)
        point = self._inset_point(env, self._track, s_pin, PIN_INSET_M)
        poor = self._inset_point(env, self._far, s_pin, PIN_INSET_M)
        cam = env.camera(self.keypoint_camera)
        slider = env.data.xpos[self._slider]
        grasp_pt = slider + np.array([0.0, -0.004, TAB_HEIGHT_M - SLIDER_HEIGHT_M])
        uv, _ = cam.project(np.stack([point, grasp_pt]))
        tcp, _ = env.tcp_pose(self.stabilizer_arm)
        held = any(b.startswith("jacket_") for b in env.grasp.held[self.stabilizer_arm])
        in_region = held and bool(self.in_stabilize_region(env, tcp[None])[0])
        held_s = self._track_coords(env, tcp[None])[0][0]
        restab = held and (self._s - held_s) > self.spec.restab_m and self.progress(env) < 1.0
        return Oracle(
            stabilize_point_world=point,
            stabilize_point_px=uv[0],
            poor_point_world=poor,
            restabilize_needed=bool(restab),
            actor_grasp_world=grasp_pt,
            actor_grasp_px=uv[1],
            actor_grasped="jz_slider" in env.grasp.held[self.actor_arm],
            stabilizer_grasped=held,
            stabilizer_in_region=in_region,
            subtask=0,
        )

    def make_actor_expert(self, rng: np.random.Generator, noise: float = 0.0) -> ActorExpert:
        return ZipperExpert(rng, noise)


class ZipperExpert(ActorExpert):
    """Pulls the slider along the tape direction at a steady pace, easing off while the zipper resists."""

    SPEED_M = 0.003  # per control step
    MAX_LAG_M = 0.012  # slider ahead of its engaged point: stop pulling (the zipper is jammed or the cloth drags)

    def action(self, env: Scene) -> np.ndarray:
        task: JacketZip = env.task  # type: ignore[assignment]
        track = env.data.xpos[task._track]
        p, _ = task._interp(track, task._s)
        ahead, _ = task._interp(track, min(task._s + 0.03, task.length_m))
        direction = ahead - p
        direction[2] = 0.0
        direction /= max(np.linalg.norm(direction), 1e-9)
        slider = env.data.xpos[task._slider]
        lag = float((slider - p - [0, 0, SLIDER_HEIGHT_M]) @ direction)
        tcp, _ = env.tcp_pose(task.actor_arm)
        a = np.zeros(3)
        if lag < self.MAX_LAG_M and task._s < task.s_end:
            a += self.SPEED_M * direction
            # Stay over the tape line (lateral correction only while pulling).
            lateral = p[:2] - slider[:2]
            lateral -= (lateral @ direction[:2]) * direction[:2]
            a[:2] += 0.3 * lateral
        a[2] = 0.3 * (GRASP_Z_M - tcp[2])
        return self._noisy(a, 0.01)
