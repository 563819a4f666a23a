"""Cut Vegetable (``buds/CutVegetable-v0``): three cuts through a vegetable half, restabilizing at each cut."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from buds.sim.oracle import Oracle
from buds.sim.scripted import ActorExpert
from buds.sim.task import Task, register_task
from buds.sim.workcell import TaskXml
from buds.taskspec import PaperFigures

if TYPE_CHECKING:
    from buds.sim.scene import Scene

PITCH_M = 0.005  # slice pitch along the vegetable: cuts can only fall in the gaps between slices
GAP_M = 0.001  # gap between the collision boxes of neighbouring slices (the visuals touch)
N_FINE = 15  # slices from the actor's end (7.5 cm, enough for three 1–4 cm pieces)
TAIL_SEGMENT_M = 0.015  # the rest: coarser segments, still joined by compliant flesh
N_CUTS = 3
PIECE_RANGE_M = (0.01, 0.04)  # the paper's good piece length
MAX_CUT_MOTION_M = 0.0015  # the vegetable next to the cut may move this much during a cut
MAX_CUT_TWIST_RAD = np.deg2rad(2.5)
MIN_TWIST_SLICES = 3  # the twist is measured along at least 1.5 cm of vegetable (where there is that much)
MAX_DRAG_N = 3.0  # cap of the cutting resistance
GRASP_FORCE_N = 20.0  # the stabilizer's squeeze on the vegetable
BOARD_CENTRE = np.array([0.0, 0.55])
BOARD_HALF = np.array([0.17, 0.09, 0.006])
BOARD_TOP_M = 2 * BOARD_HALF[2]
KNIFE_REACH_M = 0.055  # TCP to the blade's lowest point
EDGE_RADIUS_M = 0.0015  # collision edge of the blade: it stops on the board and on the stabilizer's pads
BLADE_HALF_M = 0.04  # half length of the blade along world y
HOLD_OFFSET_M = 0.014  # oracle hold: this far from the next cut line, on the side that remains (pads clear it)
POOR_FROM_END_M = 0.008  # the poor hold: the far end
REGION_M = (0.0125, 0.026)  # valid hold centres, distance from the next cut line on the remaining side
# The oracle's hold centre at least this far from the far end: the pads (11 mm half-wide along the vegetable) wholly
# on the flesh. At 6 mm they hung 5 mm past the jalapeño's end at its third hold, and f^k's point 2.5 mm further out
# pushed the end away as the pads closed (11 of 20 BUDS trials with the oracle π^a); the third piece is now 1.5 cm.
END_HOLD_M = 0.011
BLADE_CLEAR_M = 0.05  # blade lifted this far above the vegetable: safe to restabilize
CUT_LINE_HALF_M = 0.001  # a cut shows as a dark line this wide either side of its gap (see CutVegetable.xml)
CUT_LINE_RGB = (0.05, 0.06, 0.03)
SPAWN_X = (-0.03, 0.03)  # vegetable centre
SPAWN_Y = (0.50, 0.58)
# Light slices (≈1 g) need near-hard contacts, or the pads squeeze straight through them (docs/simulation.md); the
# priority makes these parameters win in the vegetable's contacts with the pads; the board (priority 2) sets the
# vegetable-board friction per variant, and the low friction here keeps opening pads from dragging the vegetable.
# contype 4 / conaffinity 5: the vegetable touches the board, table, pads and itself but not the knife, which cuts
# through it (see the cutting model in :meth:`CutVegetable.on_substep`).
_CONTACT = (
    'class="object" contype="4" conaffinity="5" priority="1" solref="0.004 1" solimp="0.999 0.9999 0.001" '
    'friction="0.05 0.001 0.0001"'
)
# The side camera (π^a's and f^r's, with the wrist's) looks at the board from 35 cm instead of the table from 1 m:
# from there the 8 cm vegetable was 10 of 160 pixels, and f^r could not see a cut or where the knife was over it.
SIDE_TARGET = (0.0, 0.55, 0.03)
SIDE_DISTANCE_M = 0.35
ACTOR_ASIDE = np.array([0.25, 0.40, 0.35])  # knife TCP while f^k looks: its arm is out of the vegetable's view
R_STABILIZER = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])  # fingers close across the vegetable


@dataclass(frozen=True)
class VegetableSpec:
    """Geometry, dynamics and appearance of one vegetable half (lying along world x, cut face up).

    Attributes:
        length_m, width_m, height_m: size of the half (height = cut face above the board).
        mass_kg: total mass.
        friction: sliding friction against the board.
        weld_solref, weld_solimp: compliance of the flesh joining neighbouring slices.
        piece_m: nominal piece length the actor cuts.
        drag_ns_per_m: cutting resistance: horizontal force on the flesh per m/s of blade motion through it
            (at full depth).
        skin_rgba, face_rgba: colours of the skin and the cut face.
    """

    label: str
    length_m: float
    width_m: float
    height_m: float
    mass_kg: float
    friction: float
    weld_solref: tuple[float, float]
    weld_solimp: tuple[float, float]
    piece_m: float
    drag_ns_per_m: float
    skin_rgba: tuple[float, float, float]
    face_rgba: tuple[float, float, float]


VEGETABLES = {
    # Hollow jalapeño: light and compliant, it twists and tears.
    "train": VegetableSpec(
        label="jalapeno",
        length_m=0.080,
        width_m=0.030,
        height_m=0.014,
        mass_kg=0.015,
        friction=0.5,
        weld_solref=(0.02, 1.0),
        weld_solimp=(0.95, 0.99),
        piece_m=0.02,
        drag_ns_per_m=10.0,
        skin_rgba=(0.1, 0.42, 0.06),
        face_rgba=(0.18, 0.42, 0.08),
    ),
    # Solid zucchini: long, heavy and stiff, it withstands shear.
    "easy": VegetableSpec(
        label="zucchini",
        length_m=0.165,
        width_m=0.040,
        height_m=0.020,
        mass_kg=0.110,
        friction=0.7,
        weld_solref=(0.01, 1.0),
        weld_solimp=(0.97, 0.995),
        piece_m=0.02,
        drag_ns_per_m=20.0,
        skin_rgba=(0.07, 0.22, 0.08),
        face_rgba=(0.8, 0.8, 0.55),
    ),
    # Celery stick: narrow, slippery and fibrous.
    "hard": VegetableSpec(
        label="celery",
        length_m=0.090,
        width_m=0.022,
        height_m=0.015,
        mass_kg=0.022,
        friction=0.35,
        weld_solref=(0.02, 1.0),
        weld_solimp=(0.94, 0.99),
        piece_m=0.02,
        drag_ns_per_m=12.0,
        skin_rgba=(0.45, 0.72, 0.3),
        face_rgba=(0.4, 0.62, 0.25),
    ),
}


def _profile(s_m: float, length_m: float) -> float:
    """Height factor along the vegetable: full in the middle, tapering to 0.6 at the ends."""
    t = abs(2 * s_m / length_m - 1)
    return float(0.6 + 0.4 * np.sqrt(max(0.0, 1 - t**4)))


def _fmt(v) -> str:
    return " ".join(f"{x:.6g}" for x in np.atleast_1d(v))


@register_task("cut_vegetable")
class CutVegetable(Task):
    """Cut a vegetable half into four pieces with three cuts, the stabilizer holding next to each cut.

    Physics. The vegetable is a chain of 5 mm slices (free bodies, actor's 7.5 cm) and 1.5 cm segments (the
    rest) joined by compliant weld equalities (the flesh; compliance, mass, size and board friction per variant).
    The actor's knife (a tool in its gripper, pre-grasped) passes through the flesh but collides with the board
    and the stabilizer's pads. While the blade is in the flesh the two bodies either side of it feel a cutting
    resistance, viscous in the blade's motion relative to the flesh (∝ depth); the scripted actor saws along the
    blade as it descends, so the vegetable is dragged and turned unless it is held next to the cut. When the tip
    reaches the board the weld across the gap under the blade is switched off: that is the cut; which gap
    follows from where the blade is, the piece length from which gap. Pieces stay free bodies.

    Stabilizing. The stabilizer grasps (fingers across the vegetable) 1.4 cm beyond the next cut line on the side
    that remains; after each cut the old hold is on the piece cut next (its pads block the knife there), so it
    must restabilize. The poor point is the far end.

    | | |
    |---|---|
    | observation | ``wrist_rgb``, ``side_rgb`` (policy; the side camera aimed at the board from 35 cm), ``overhead_rgb`` (keypoints), depth, proprio, ee_pose |
    | actor action | Δ knife position (x, y, z) in m, \\|·\\| ≤ 0.05 per step |
    | variants | ``train`` jalapeño 8 cm, ``easy`` zucchini 16.5 cm, ``hard`` celery 9 cm |
    | progress | good cuts / 3 (of the first three cuts) |

    A cut is good when the piece it cuts off is 1–4 cm long and the vegetable next to the cut moved less than
    1.5 mm and turned less than 2.5° while the blade went through (the turn of the vegetable between the cut and
    the hold, along at least 1.5 cm: see :meth:`_disturbance`). Success: three good cuts.
    """

    title = "Cut Vegetable"
    tags = frozenset({"benchmark", "no_restable", "ood"})
    paper = PaperFigures(
        table1={"": {"bc-stabilizer": (15.0, 17), "no-restable": (46.6, 28), "buds": (66.8, 24)}},
        table1_failures={"": (2, 4, 0, 3)},
        table2=((85.0, 13), (26.6, 26), (30.0, 33), (4, 6, 0, 6)),
    )
    num_subtasks = N_CUTS  # two restabilizes between three cuts: restab rollouts delay each (f^r sees both)
    policy_cameras = ("wrist", "side")
    # The paper's 640x480 (1.9 mm per overhead pixel): the hold must land 12.5–26 mm beyond the cut and the oracle's
    # is 1.5 mm inside the near edge (further out the third hold runs off the vegetable's end). 7.6 mm pixels put
    # half of f^k's points out of the region, 3.8 mm ones 17 %, 1.9 mm ones 10 % (30 held-out images each). The
    # camera renders only when f^k looks (buds.runtime.sim_robot.OnDemandObservation).
    keypoint_min_width = 640
    variants = ("train", "easy", "hard")
    max_steps = 330  # 300 for the cuts and holds, 30 for the knife stepping aside during the two restabilizes
    demo_noise = 0.02  # of the 5 cm action scale: 1 mm per step (2 mm spoiled most demos)
    actor_pregrasped = True  # the knife is in the actor's gripper from the start
    # f^r on the scripted rollouts let 17 of 20 BUDS trials through late or early (twenty-fourth pass); with 20
    # rollouts of the kept π^a beside them, by hand, BUDS went from 45.0 to 70.0 (docs/learning.md).
    restab_actor_rollouts = 20

    def __init__(self, variant: str = "train", start: str | None = None):
        super().__init__(variant, start)
        self.spec = VEGETABLES[variant]
        self.tail_length_m = self.spec.length_m - N_FINE * PITCH_M
        self.n_tail = max(1, int(np.ceil(self.tail_length_m / TAIL_SEGMENT_M - 1e-6)))
        self.n_bodies = N_FINE + self.n_tail
        self._cuts: list[tuple[int, bool, float, float]] = []  # (gap, good, motion m, twist rad)

    # --- model -------------------------------------------------------------------------------------------
    def _slice_dims(self, i: int) -> tuple[float, float, float, float]:
        """(centre arc from the actor's end, length, width, height) of body ``i`` (tail segments last)."""
        sp = self.spec
        if i < N_FINE:
            s, length = (i + 0.5) * PITCH_M, PITCH_M
        else:
            length = self.tail_length_m / self.n_tail
            s = N_FINE * PITCH_M + (i - N_FINE + 0.5) * length
        f = _profile(s, sp.length_m)
        return s, length, sp.width_m, sp.height_m * f  # constant width: the pads close on every slice between them

    def xml(self) -> TaskXml:
        sp = self.spec
        bodies = []
        x_right = sp.length_m / 2
        for i in range(self.n_bodies):
            s, length, w, h = self._slice_dims(i)
            m = sp.mass_kg * length / sp.length_m
            if i < N_FINE:
                rr = (PITCH_M - GAP_M) / 2
                collision = (
                    f'<geom name="veg/{i}/box" type="box" size="{_fmt([rr, w / 2, (h - rr) / 2])}" pos="0 0 {(h - rr) / 2:.6g}" '
                    f'{_CONTACT} rgba="0 0 0 0"/>'
                    f'<geom name="veg/{i}/top" type="cylinder" size="{_fmt([rr, w / 2])}" pos="0 0 {h - rr:.6g}" euler="1.5708 0 0" '
                    f'{_CONTACT} rgba="0 0 0 0"/>'
                )
            else:
                collision = (
                    f'<geom name="veg/{i}/box" type="box" size="{_fmt([length / 2 - GAP_M / 2, w / 2, h / 2])}" pos="0 0 {h / 2:.6g}" '
                    f'{_CONTACT} rgba="0 0 0 0"/>'
                )
                if i == self.n_bodies - 1:  # the stem end
                    collision += (
                        f'<geom type="sphere" size="0.004" pos="{-length / 2 - 0.002:.6g} 0 {h * 0.6:.6g}" '
                        'rgba="0.35 0.42 0.15 1" class="visual"/>'
                    )
            visual = (
                f'<geom type="box" size="{_fmt([length / 2, w / 2, h / 2 - 0.0005])}" pos="0 0 {h / 2 - 0.0005:.6g}" '
                f'material="veg/skin" class="visual"/>'
                f'<geom type="box" size="{_fmt([length / 2, w * 0.38, 0.0005])}" pos="0 0 {h - 0.0005:.6g}" '
                f'material="veg/face" class="visual"/>'
            )
            if i < N_FINE:  # the cut across gap i, hidden until it is made (_show_cuts)
                top = max(h, self._slice_dims(i + 1)[3]) + 0.0003
                visual += (
                    f'<geom name="veg/{i}/cut" type="box" size="{_fmt([CUT_LINE_HALF_M, w / 2 + 0.0003, top / 2])}" '
                    f'pos="{-PITCH_M / 2:.6g} 0 {top / 2:.6g}" rgba="{_fmt(CUT_LINE_RGB)} 0" class="visual"/>'
                )
            ixx = m * (w**2 + h**2) / 12
            iyy = m * (length**2 + h**2) / 12
            izz = m * (length**2 + w**2) / 12
            bodies.append(
                f'<body name="veg/{i}" pos="{x_right - s:.6g} {BOARD_CENTRE[1]:.6g} {BOARD_TOP_M:.6g}">'
                f'<freejoint/><inertial pos="0 0 {h / 2:.6g}" mass="{m:.6g}" diaginertia="{_fmt([ixx, iyy, izz])}"/>'
                f"{collision}{visual}</body>"
            )
        board = (
            f'<body name="board" pos="{BOARD_CENTRE[0]} {BOARD_CENTRE[1]} {BOARD_HALF[2]}">'
            f'<geom name="board" type="box" size="{_fmt(BOARD_HALF)}" class="object" material="veg/board" '
            f'priority="2" friction="{sp.friction} 0.005 0.0001" solref="0.004 1" solimp="0.999 0.9999 0.001"/></body>'
        )
        welds = "".join(
            f'<weld name="veg/flesh{i}" body1="veg/{i}" body2="veg/{i + 1}" solref="{_fmt(sp.weld_solref)}" '
            f'solimp="{_fmt(sp.weld_solimp)} 0.001 0.5 2"/>'
            for i in range(self.n_bodies - 1)
        )
        tcp_z = 0.15
        knife = (
            f'<geom type="box" size="0.008 0.05 0.01" pos="0 0.03 {tcp_z:.4f}" rgba="0.12 0.12 0.12 1" class="visual"/>'
            f'<geom type="box" size="0.0005 {BLADE_HALF_M} 0.0215" pos="0 0 {tcp_z + 0.0335:.4f}" '
            'rgba="0.8 0.82 0.85 1" class="visual"/>'
            f'<geom name="knife_edge" type="capsule" size="{EDGE_RADIUS_M}" '
            f'fromto="0 {-BLADE_HALF_M} {tcp_z + KNIFE_REACH_M - EDGE_RADIUS_M:.4f} '
            f'0 {BLADE_HALF_M} {tcp_z + KNIFE_REACH_M - EDGE_RADIUS_M:.4f}" contype="2" conaffinity="1" group="0" '
            'rgba="0 0 0 0"/>'
            f'<site name="knife_tip" pos="0 0 {tcp_z + KNIFE_REACH_M:.4f}" size="0.002" group="4"/>'
        )
        # Neighbouring slices are joined by the flesh welds; their near-hard contacts would fight the welds'
        # compliance when the vegetable bends.
        excludes = "".join(f'<exclude body1="veg/{i}" body2="veg/{i + 1}"/>' for i in range(self.n_bodies - 1))
        assets = (
            f'<material name="veg/skin" rgba="{_fmt(sp.skin_rgba)} 1" specular="0.05" shininess="0.1"/>'
            f'<material name="veg/face" rgba="{_fmt(sp.face_rgba)} 1" specular="0.05" shininess="0.1"/>'
            '<material name="veg/board" rgba="0.42 0.27 0.15 1" specular="0.02" shininess="0.05"/>'
        )
        return TaskXml(
            assets=assets,
            worldbody=board + "".join(bodies),
            equality=welds,
            contact=excludes,
            tools={self.actor_arm: knife},
            graspable=tuple(f"veg/{i}" for i in range(self.n_bodies)),
            side_view=(SIDE_TARGET, SIDE_DISTANCE_M),
        )

    def bind(self, model: mujoco.MjModel) -> None:
        self._body = np.array([model.body(f"veg/{i}").id for i in range(self.n_bodies)])
        self._slice_index = {f"veg/{i}": i for i in range(self.n_bodies)}
        self._qadr = np.array([model.jnt_qposadr[model.body_jntadr[b]] for b in self._body])
        self._flesh = np.array([model.equality(f"veg/flesh{i}").id for i in range(self.n_bodies - 1)])
        self._tip = model.site("knife_tip").id
        self._cut_geom = np.array([model.geom(f"veg/{i}/cut").id for i in range(N_FINE)])
        self._model = model
        self._rest_x = np.array([self.spec.length_m / 2 - self._slice_dims(i)[0] for i in range(self.n_bodies)])
        self._dims = np.array([self._slice_dims(i) for i in range(self.n_bodies)])  # (n, 4)
        self._mass = model.body_mass[self._body].copy()
        self._top_z = BOARD_TOP_M + self.spec.height_m + 0.001
        self._dragging = False
        # A gentle grasp for soft food: the stabilizer squeezes with 20 N (a Robotiq 2F-85's lowest force), not
        # 225 N; a 225 N squeeze on 1 g slices makes the contacts ill-conditioned (the grasp weld holds anyway).
        for f in "ab":
            model.actuator_forcerange[model.actuator(f"{self.stabilizer_arm}/finger_{f}").id] = (
                -GRASP_FORCE_N,
                GRASP_FORCE_N,
            )

    # --- episode -----------------------------------------------------------------------------------------
    def reset(self, env: Scene, rng: np.random.Generator) -> None:
        cx = rng.uniform(*SPAWN_X)
        cy = rng.uniform(*SPAWN_Y)
        for k, adr in enumerate(self._qadr):
            env.data.qpos[adr : adr + 7] = [cx + self._rest_x[k], cy, BOARD_TOP_M, 1.0, 0.0, 0.0, 0.0]
        self._cuts = []
        self._frontier = -1  # last cut gap on the part that remains (-1: none yet)
        self._hold_epoch = 0  # cuts made when the stabilizer last grasped
        self._was_held = False
        self._ref: np.ndarray | None = None  # body positions when the blade entered the flesh
        self._worst = (0.0, 0.0)  # largest motion (m) and twist (rad) of the vegetable during this cut
        self._prev_tip = env.data.site_xpos[self._tip].copy()
        self._dragging = False
        self._held_slices: list[int] = []  # slices in the stabilizer's grasp
        self._show_cuts(env.data)

    def _show_cuts(self, d: mujoco.MjData) -> None:
        """Draw each cut made as a dark line across the vegetable; hide the others.

        A stand-in for what a camera sees of a real cut: a seam between the cut faces. The slices' visuals touch,
        so without it a cut whose piece stayed in place is invisible, and f^k and f^r would have to tell from
        the knife where the vegetable was cut (docs/simulation.md)."""
        self._model.geom_rgba[self._cut_geom, 3] = 1.0 - d.eq_active[self._flesh[:N_FINE]]

    needs_substep = True

    def on_substep(self, env: Scene) -> None:
        """Cutting resistance: the blade moving through the flesh drags it along (viscous, ∝ depth in the flesh).

        The knife does not collide with the vegetable; instead, while its tip is inside a slice pair's flesh,
        the two bodies either side of the blade get ``F = c · depth/height · (v_blade − v_flesh)`` (horizontal);
        how far that moves and turns the vegetable is the welds', the hold's and the board's business.
        """
        d = env.data
        tip = d.site_xpos[self._tip]
        v_tip = (tip - self._prev_tip) / env.model.opt.timestep
        self._prev_tip[:] = tip
        xf = d.xfrc_applied
        if tip[2] > self._top_z:  # the blade is above the vegetable: nothing to do (most substeps)
            if self._dragging:
                xf[self._body] = 0.0
                self._dragging = False
            return
        xf[self._body] = 0.0
        self._dragging = True
        hit = self._blade_in_flesh(d, tip)
        if hit is None:
            return
        gap, depth_frac, point = hit
        pair = self._body[[gap, gap + 1]]
        v_flesh = 0.5 * (d.cvel[pair[0], 3:5] + d.cvel[pair[1], 3:5])
        # Implicit (backward Euler) viscous coupling, with the mass the force acts on: the two slices either side
        # of the blade. The compliant flesh lets them move apart from the rest of the vegetable within one 2 ms
        # step, so taking the whole uncut part's mass here (as before) under-damped the coupling on ~1 g slices:
        # the force flipped sign every few steps, flicked the vegetable off the board and, under MuJoCo 4.1, off
        # the table. With the pair's mass the coupling is stable for any drag coefficient and slice mass.
        c = self.spec.drag_ns_per_m * depth_frac
        m = self._mass[gap] + self._mass[gap + 1]
        f = c * (v_tip[:2] - v_flesh) / (1.0 + c * env.model.opt.timestep / m)
        n = np.linalg.norm(f)
        if n > MAX_DRAG_N:
            f *= MAX_DRAG_N / n
        xf[pair, :2] = 0.5 * f

    def _blade_in_flesh(self, d: mujoco.MjData, tip: np.ndarray) -> tuple[int, float, np.ndarray] | None:
        """(gap the blade is in, depth in the flesh / height, centre-line point) or None when it is not."""
        pos = d.xpos[self._body]
        k = int(np.argmin(np.sum((pos[:, :2] - tip[:2]) ** 2, axis=1)))
        R = d.xmat[self._body[k]].reshape(3, 3)
        local = R.T @ (tip - pos[k])
        s, length, w, h = self._dims[k]
        if abs(local[0]) > length / 2 + GAP_M or abs(local[1]) > BLADE_HALF_M - w / 2 or local[2] > h:
            return None
        gap = int(round((s - local[0]) / PITCH_M)) - 1  # the nearest gap; the tail is cut only at its end
        if gap < 0 or gap >= N_FINE:
            return None
        point = pos[k] + R @ np.array([local[0], 0.0, h / 2])
        return gap, float(np.clip((h - local[2]) / h, 0.0, 1.0)), point

    def on_control_step(self, env: Scene) -> None:
        d = env.data
        held_names = env.grasp.held[self.stabilizer_arm]
        held = bool(held_names)
        if held and not self._was_held:
            self._hold_epoch = len(self._cuts)
        self._was_held = held
        self._held_slices = [self._slice_index[n] for n in held_names if n in self._slice_index]
        tip = d.site_xpos[self._tip]
        hit = self._blade_in_flesh(d, tip)
        if hit is None:
            if tip[2] > BOARD_TOP_M + self.spec.height_m + 0.002:
                self._ref = None
            return
        pos = d.xpos[self._body]
        if self._ref is None:
            self._ref, self._worst = pos.copy(), (0.0, 0.0)
        gap = hit[0]
        motion, twist = self._disturbance(pos, gap)
        self._worst = (max(self._worst[0], motion), max(self._worst[1], twist))
        if tip[2] > BOARD_TOP_M + 0.002 or len(self._cuts) >= N_CUTS or not d.eq_active[self._flesh[gap]]:
            return
        d.eq_active[self._flesh[gap]] = 0  # the blade is through: the flesh across this gap is cut
        self._show_cuts(d)
        motion, twist = self._worst
        if gap > self._frontier:
            length = (gap - self._frontier) * PITCH_M
            self._frontier = gap
        else:
            length = 0.0  # a cut through a piece already cut off
        good = PIECE_RANGE_M[0] - 1e-9 <= length <= PIECE_RANGE_M[1] + 1e-9
        good = good and motion <= MAX_CUT_MOTION_M and twist <= MAX_CUT_TWIST_RAD
        self._cuts.append((gap, bool(good), motion, twist))

    def _disturbance(self, pos: np.ndarray, gap: int) -> tuple[float, float]:
        """How far the remaining vegetable next to ``gap`` moved (m) and turned (rad) since the blade entered.

        The turn is that of the line from 5–10 mm beyond the cut to 3 cm further on, or to the nearest held slice
        when the hold is closer (but at least 1.5 cm on, where the vegetable goes on that far): the vegetable
        between the cut and the hold is what the blade twists. What lies beyond the hold is not part of the cut;
        there a pad's edge slipping off the next 1 g slice can flick the free end by ~2 mm for one step, which
        measured as a 4° "twist" of a cut held 1.4 cm away. A line shorter than 1.5 cm turns several degrees on
        a 0.3 mm wobble of one slice.
        """
        ref = self._ref
        last = self.n_bodies - 1
        near = min(gap + 2, last)  # the remaining side, 5–10 mm from the cut
        far = min(gap + 8, last)
        beyond = [k for k in self._held_slices if k > near]
        if beyond:
            far = min(far, max(min(beyond), near + MIN_TWIST_SLICES))
        motion = float(np.linalg.norm(pos[near, :2] - ref[near, :2]))
        if far <= near:
            return motion, 0.0
        now, before = pos[far, :2] - pos[near, :2], ref[far, :2] - ref[near, :2]
        return motion, float(abs(_wrap(np.arctan2(now[1], now[0]) - np.arctan2(before[1], before[0]))))

    # --- progress and oracles ------------------------------------------------------------------------------
    @property
    def cuts(self) -> list[tuple[int, bool, float, float]]:
        """Cuts so far: (gap index, good, motion of the vegetable next to the cut in m, twist in rad)."""
        return list(self._cuts)

    def progress(self, env: Scene) -> float:
        return sum(good for _, good, _, _ in self._cuts[:N_CUTS]) / N_CUTS

    def next_cut_arc(self) -> float:
        """Arc (m from the actor's end of the vegetable) of the next cut line: a nominal piece beyond the last cut,
        shorter where that would leave no room for the hold behind it (at least the shortest good piece).

        A long second piece (2.5 cm, as π^a cuts at times) put the third hold past the jalapeño's end: the pads
        closed on nothing. As a cook would, the last piece is then cut shorter, so the hold still fits.
        """
        last = (self._frontier + 1) * PITCH_M
        room = PITCH_M * np.floor((self.spec.length_m - END_HOLD_M - HOLD_OFFSET_M) / PITCH_M + 1e-9)
        return float(max(min(last + self.spec.piece_m, room), last + PIECE_RANGE_M[0]))

    def point_at_arc(self, env: Scene, arc_m: float, z_local: float | None = None) -> np.ndarray:
        """World point on the vegetable's centre line at ``arc_m`` from its actor end, on the cut face."""
        if arc_m < N_FINE * PITCH_M:
            k = max(int(arc_m / PITCH_M), 0)
        else:
            k = min(N_FINE + int((arc_m - N_FINE * PITCH_M) / (self.tail_length_m / self.n_tail)), self.n_bodies - 1)
        s, _, _, h = self._dims[k]
        local = np.array([s - arc_m, 0.0, h if z_local is None else z_local])
        b = self._body[k]
        return env.data.xpos[b] + env.data.xmat[b].reshape(3, 3) @ local

    def in_stabilize_region(self, env: Scene, points_world: np.ndarray) -> np.ndarray:
        pts = np.atleast_2d(np.asarray(points_world, float))
        s_cut = self.next_cut_arc()
        lo, hi = s_cut + REGION_M[0], s_cut + REGION_M[1]
        ok = np.zeros(len(pts), dtype=bool)
        for k in range(self.n_bodies):
            s, length, w, h = self._dims[k]
            a0, a1 = max(lo, s - length / 2), min(hi, s + length / 2)
            if a0 >= a1:
                continue
            b = self._body[k]
            local = (pts - env.data.xpos[b]) @ env.data.xmat[b].reshape(3, 3)
            arc = s - local[:, 0]
            ok |= (arc >= a0) & (arc <= a1) & (np.abs(local[:, 1]) <= w / 2) & (local[:, 2] >= -0.005)
        ok &= pts[:, 2] <= BOARD_TOP_M + self.spec.height_m + 0.01
        return ok

    def _overhead_px(self, env: Scene, points: np.ndarray) -> np.ndarray:
        return env.camera(self.keypoint_camera).project(points)[0]

    def oracle(self, env: Scene) -> Oracle:
        hold = self.point_at_arc(env, self.next_cut_arc() + HOLD_OFFSET_M)
        poor = self.point_at_arc(env, self.spec.length_m - POOR_FROM_END_M)
        cut_line = self.point_at_arc(env, self.next_cut_arc())
        tcp = env.tcp_pose(self.stabilizer_arm)[0]
        held = bool(env.grasp.held[self.stabilizer_arm])
        in_region = held and bool(self.in_stabilize_region(env, tcp[None])[0])
        tip = env.data.site_xpos[self._tip]
        blade_clear = tip[2] > BOARD_TOP_M + self.spec.height_m + BLADE_CLEAR_M
        done = len(self._cuts) >= N_CUTS
        px = self._overhead_px(env, np.stack([hold, cut_line]))
        return Oracle(
            stabilize_point_world=hold,
            stabilize_point_px=px[0],
            poor_point_world=poor,
            restabilize_needed=bool(len(self._cuts) > self._hold_epoch and blade_clear and not done and not in_region),
            actor_grasp_world=cut_line,
            actor_grasp_px=px[1],
            actor_grasped=True,
            stabilizer_grasped=held,
            stabilizer_in_region=in_region,
            subtask=min(len(self._cuts), N_CUTS - 1),
        )

    # --- roles -------------------------------------------------------------------------------------------
    def stabilizer_grasp_rot(self) -> np.ndarray:
        return R_STABILIZER.copy()

    def actor_aside_position(self) -> np.ndarray:
        """The knife waits up and to the right while the stabilizer restabilizes: lifted over the cut, its arm
        covered the vegetable from the overhead camera, and f^k learnt to hold beside the arm."""
        return ACTOR_ASIDE.copy()

    def make_actor_expert(self, rng: np.random.Generator, noise: float = 0.0) -> CutExpert:
        return CutExpert(rng, noise)


def _wrap(a: np.ndarray | float) -> np.ndarray | float:
    return (a + np.pi) % (2 * np.pi) - np.pi


class CutExpert(ActorExpert):
    """Scripted knife: above the next cut line, down through the vegetable with a slicing stroke, up again.

    Closed loop on the simulator state: the cut line comes from the vegetable's current pose; the approach
    commands a fixed fraction of the remaining way each step (``APPROACH_GAIN``), so it slows down as it nears
    the point above the line; the descent never commands the blade more than 4 mm below where it is (it does
    not crush what it cannot cut); a stalled blade is lifted and tried again.
    """

    DESCENT_M = 0.003
    STROKE_M = 0.008
    APPROACH_M = 0.02
    RETREAT_M = 0.03
    APPROACH_GAIN = 0.5

    def __init__(self, rng: np.random.Generator, noise: float = 0.0):
        super().__init__(rng, noise)
        self._phase = "approach"
        self._line: np.ndarray | None = None
        self._t = 0
        self._stall = 0
        self._best_z = np.inf
        self._n_cuts = 0
        self._lift_goal: np.ndarray | None = None

    def reset(self, env: Scene) -> None:
        self._phase = "approach"

    def approach_goal(self, env: Scene) -> np.ndarray:
        """Where the approach takes the blade tip: ``APPROACH_M`` above the vegetable, over the next cut line."""
        task: CutVegetable = env.task  # type: ignore[assignment]
        line = task.point_at_arc(env, task.next_cut_arc())
        return np.array([line[0], line[1], BOARD_TOP_M + task.spec.height_m + self.APPROACH_M])

    def action(self, env: Scene) -> np.ndarray:
        task: CutVegetable = env.task  # type: ignore[assignment]
        arm = task.actor_arm
        tip = env.data.site_xpos[task._tip].copy()
        target = env.arms[arm].target_pos
        tcp, _ = env.tcp_pose(arm)
        top = BOARD_TOP_M + task.spec.height_m
        a = np.zeros(3)
        if len(task.cuts) >= N_CUTS:
            self._phase = "done"
        if len(task.cuts) > self._n_cuts and self._phase == "descend":
            self._n_cuts = len(task.cuts)
            self._phase = "lift"
        if self._phase == "approach":
            err = self.approach_goal(env) - tip
            a = self.APPROACH_GAIN * err
            if np.linalg.norm(err) < 0.002:
                self._phase, self._t, self._stall, self._best_z = "descend", 0, 0, np.inf
                self._n_cuts = len(task.cuts)
        elif self._phase == "descend":
            self._t += 1
            stroke = self.STROKE_M if (self._t // 2) % 2 == 0 else -self.STROKE_M
            z_goal = max(tip[2] - self.DESCENT_M, BOARD_TOP_M - 0.001)
            dz_floor = (tcp[2] - 0.004) - target[2]  # never more than 4 mm below the measured TCP
            a = np.array([0.0, stroke, max(z_goal - tip[2], dz_floor)])
            if tip[2] < self._best_z - 5e-4:
                self._best_z, self._stall = tip[2], 0
            else:
                self._stall += 1
            if self._stall > 8:
                self._phase = "lift"
        elif self._phase == "lift":
            # Up and towards the cut pieces, clear of the stabilizer's next grasp.
            if self._lift_goal is None:
                self._lift_goal = np.array([tip[0] + self.RETREAT_M, tip[1], top + BLADE_CLEAR_M + 0.01])
            a = self._lift_goal - tip
            if np.linalg.norm(a) < 0.003:
                self._phase, self._lift_goal = "approach", None
        return self._noisy(a, 0.05)
