"""Cut Vegetable: the stabilizer matters, cuts follow the blade, episodes are deterministic and well behaved."""

from __future__ import annotations

import numpy as np
import pytest

from buds.runtime.scripted import run_scripted_episode
from buds.runtime.sim_robot import SimRobot
from buds.sim.env import BudsEnv
from buds.sim.tasks.cut_vegetable import VEGETABLES, CutVegetable
from buds.sim.workcell import SIDE_POS

MAX_STEP_DISPLACEMENT_M = 0.03  # per control step: pieces slide, nothing jumps
# Without a hold, the knife leaving the flesh can flick a cut-off piece (up to ~8 cm in one step was seen).
MAX_STEP_DISPLACEMENT_UNHELD_M = 0.1


def _episode(condition: str, seed: int, variant: str = "train"):
    env = BudsEnv("cut_vegetable", variant=variant, cameras=(), depth=False)
    env.reset(seed=seed)
    task: CutVegetable = env.task
    trace = {"prev": env.data.xpos[task._body].copy(), "max_step": 0.0, "max_progress": 0.0}

    def observe(obs, action, info):
        cur = env.data.xpos[task._body]
        trace["max_step"] = max(trace["max_step"], float(np.linalg.norm(cur - trace["prev"], axis=1).max()))
        trace["prev"] = cur.copy()
        trace["max_progress"] = max(trace["max_progress"], info["progress"])

    expert = task.make_actor_expert(np.random.default_rng(seed + 7919))
    result = run_scripted_episode(env, condition, expert, observers=[observe])
    cuts = task.cuts
    env.close()
    return result, trace, cuts


@pytest.mark.parametrize("seed", [0, 1])
def test_oracle_makes_three_good_cuts_without_teleporting(seed):
    result, trace, cuts = _episode("oracle", seed)
    assert result.progress >= 0.95, (result, cuts)
    assert result.restabilizations == 2
    # Restab rollouts delay each of the task's restabilizes in turn: a count below the scripted one left f^r
    # without a single positive frame of the second (Marker Cap: every third-cap grasp under the old hold).
    assert CutVegetable().restabilizations == result.restabilizations
    assert trace["max_progress"] <= 1.0
    assert trace["max_step"] < MAX_STEP_DISPLACEMENT_M


def test_after_a_long_second_piece_the_last_cut_leaves_room_for_the_hold():
    """π^a sometimes cuts its second piece 2.5 cm long. A third piece of the nominal 2 cm put the hold past the
    jalapeño's end (the pads closed on nothing); the next cut line now stops short of that, so the oracle still
    makes three good cuts, the last one shorter."""
    env = BudsEnv("cut_vegetable", cameras=(), depth=False)
    env.reset(seed=0)
    task: CutVegetable = env.task
    nominal = task.next_cut_arc
    task.next_cut_arc = lambda: nominal() + (0.008 if len(task.cuts) == 1 else 0.0)  # the knife aims 8 mm long
    result = run_scripted_episode(env, "oracle", task.make_actor_expert(np.random.default_rng(0)))
    cuts = task.cuts
    env.close()
    gaps = [gap for gap, _, _, _ in cuts]
    assert result.progress >= 0.95, (result, cuts)
    assert gaps[1] - gaps[0] >= 5 and gaps[2] - gaps[1] < 4, gaps  # 2.5 cm or more, then less than the nominal 2 cm


def test_the_knife_slows_down_as_it_nears_the_cut_line():
    """The expert's approach commands half the remaining way each step, not all of it. With the whole way a step
    (5 cm at most), the demos went from full speed to a stop in one step above the vegetable, and π^a, a step
    late, drove the blade through the vegetable at full speed onto the board (docs/learning.md)."""
    env = BudsEnv("cut_vegetable", cameras=(), depth=False)
    env.reset(seed=0)
    task: CutVegetable = env.task
    expert = task.make_actor_expert(np.random.default_rng(0))
    act, steps = expert.action, []  # (remaining way to the point above the line, commanded step), approaching

    def action(env_):
        if expert._phase == "approach":
            remaining = float(np.linalg.norm(expert.approach_goal(env_) - env_.data.site_xpos[task._tip]))
            a = act(env_)
            steps.append((remaining, float(np.linalg.norm(expert.clean_action))))
            return a
        return act(env_)

    expert.action = action
    result = run_scripted_episode(env, "oracle", expert)
    env.close()
    assert result.progress >= 0.95
    way, step = np.array(steps).T
    near = way < 0.05  # below the 5 cm clip of a step
    assert near.sum() > 10
    assert np.all(step[near] <= 0.5 * way[near] + 1e-6), np.c_[way, step][near]
    assert np.any(step[near] > 0.4 * way[near])  # and not much less: the approach still arrives


def test_next_cut_line_is_a_nominal_piece_on_unless_the_hold_would_not_fit():
    task = CutVegetable()
    task._frontier = 3  # a first piece of 2 cm
    assert task.next_cut_arc() == pytest.approx(0.02 + task.spec.piece_m)
    task._frontier = 8  # 4.5 cm cut off: a 2 cm piece would put the hold 1 mm from the far end
    room = task.spec.length_m - 0.011 - 0.014  # the hold's pads (11 mm half-wide) wholly on the vegetable
    assert task.next_cut_arc() == pytest.approx(room) and task.next_cut_arc() - 0.045 >= 0.01 - 1e-9
    task._frontier = 7  # the nominal 2 + 2 cm: the third piece is 1.5 cm, so the third hold's pads fit
    assert task.next_cut_arc() == pytest.approx(0.055)


@pytest.mark.slow
@pytest.mark.parametrize("condition", ["none", "poor"])
@pytest.mark.parametrize("seed", [0, 1])
def test_without_a_good_hold_the_cuts_fail(condition, seed):
    result, trace, cuts = _episode(condition, seed)
    assert result.progress <= 1 / 3 + 1e-9, (condition, result, cuts)
    assert trace["max_step"] < MAX_STEP_DISPLACEMENT_UNHELD_M


def test_cut_switches_off_the_flesh_only_where_the_blade_went_through():
    env = BudsEnv("cut_vegetable", cameras=(), depth=False)
    env.reset(seed=3)
    task: CutVegetable = env.task
    run_scripted_episode(env, "oracle", task.make_actor_expert(np.random.default_rng(0)), max_steps=80)
    active = env.data.eq_active[task._flesh].astype(bool)
    cut_gaps = [gap for gap, *_ in task.cuts]
    assert cut_gaps, "no cut in 80 steps"
    assert not active[cut_gaps].any()
    assert active[[g for g in range(len(active)) if g not in cut_gaps]].all()
    # The piece cut off is 1–4 cm long.
    assert 0.01 <= (cut_gaps[0] + 1) * 0.005 <= 0.04
    # Each cut made shows as a dark line, the others are hidden; a reset hides them all again.
    alpha = env.model.geom_rgba[task._cut_geom, 3]
    assert np.all(alpha[cut_gaps] == 1.0) and np.all(np.delete(alpha, cut_gaps) == 0.0)
    env.reset(seed=4)
    assert np.all(env.model.geom_rgba[task._cut_geom, 3] == 0.0)
    env.close()


def test_the_knife_waits_out_of_view_while_the_stabilizer_restabilizes_then_comes_back():
    """Lifted over the cut, the knife's arm covered the vegetable from the overhead camera just when f^k looked
    for the next hold. It now steps aside (its arm clear of the vegetable in the keypoint image) and returns to
    the same pose before it cuts again."""
    env = BudsEnv("cut_vegetable", cameras=(), depth=False)
    env.reset(seed=0)
    task: CutVegetable = env.task
    robot = SimRobot(env, {})
    arm = task.actor_arm
    changes: list[tuple[str, np.ndarray, np.ndarray]] = []  # (phase, knife TCP, TCP target) before its first step
    targets = robot.roles.arms.target_pose
    seen_in_front: list[float] = []  # per hold: how far in front of the vegetable the overhead camera's depth is

    def listen(phase):
        changes.append((phase, env.tcp_pose(arm)[0].copy(), targets(arm)[0].copy()))
        if phase == "stabilize":  # what f^k sees: nothing between the overhead camera and the remaining vegetable
            cam = env.camera(task.keypoint_camera)
            pts = np.stack(
                [task.point_at_arc(env, a) for a in np.arange(task.next_cut_arc(), task.spec.length_m, 0.005)]
            )
            px = np.round(cam.project(pts)[0]).astype(int)
            _, depth = env.render_camera(task.keypoint_camera, depth=True)
            dist = (np.c_[pts, np.ones(len(pts))] @ np.linalg.inv(cam.T_world_cam).T)[:, 2]
            seen_in_front.append(float(np.max(dist - depth[px[:, 1], px[:, 0]])))

    robot.roles.phase_listeners.append(listen)
    expert = task.make_actor_expert(np.random.default_rng(0))
    result = run_scripted_episode(env, "oracle", expert, robot=robot)
    assert result.progress >= 0.95 and result.restabilizations == 2
    aside = task.actor_aside_position()
    first, *later = [tcp for phase, tcp, _ in changes if phase == "stabilize"]
    assert np.linalg.norm(first - aside) > 0.05  # the first hold: the knife at its start pose
    assert len(later) == 2 and all(np.linalg.norm(p - aside) < 0.01 for p in later)
    phases = [phase for phase, *_ in changes]
    leaves = [i for i in range(1, len(phases)) if phases[i] == "aside" and phases[i - 1] == "act"]
    assert len(leaves) == 2, phases
    for k in leaves:
        back = next(j for j in range(k + 2, len(phases)) if phases[j] == "act")  # after stepping aside and back
        assert np.linalg.norm(changes[back][1] - changes[k][2]) < 0.003  # the pose it was commanded to
    assert len(seen_in_front) == 3 and max(seen_in_front) < 0.005, seen_in_front  # no arm over the vegetable
    env.close()


def test_variants_differ_in_dynamics_and_appearance():
    specs = [VEGETABLES[v] for v in CutVegetable.variants]
    for field in ("length_m", "mass_kg", "friction", "drag_ns_per_m", "skin_rgba"):
        assert len({getattr(s, field) for s in specs}) == len(specs), field
    masses = []
    for v in CutVegetable.variants:
        env = BudsEnv("cut_vegetable", variant=v, cameras=(), depth=False)
        env.reset(seed=0)
        masses.append(float(env.model.body_mass[env.task._body].sum()))
        assert env.task.oracle(env).stabilizer_in_region is False
        env.close()
    np.testing.assert_allclose(masses, [s.mass_kg for s in specs], rtol=1e-4)


def test_oracle_points_and_region():
    env = BudsEnv("cut_vegetable", cameras=(), depth=False)
    env.reset(seed=2)
    task: CutVegetable = env.task
    o = task.oracle(env)
    inside = task.in_stabilize_region(env, np.stack([o.stabilize_point_world, o.poor_point_world]))
    assert inside.tolist() == [True, False]
    assert o.restabilize_needed is False and o.actor_grasped is True and o.subtask == 0
    u, v = o.stabilize_point_px
    cam = env.camera(task.keypoint_camera)  # the keypoint camera's own pixels (Task.keypoint_min_width)
    assert (cam.width, cam.height) == (640, 480)
    assert 0 <= u < cam.width and 0 <= v < cam.height
    env.close()


def test_twist_is_measured_between_the_cut_and_the_hold():
    """The free end beyond the hold flicking sideways (a pad's edge slipping off a slice) is not a twist of the cut."""
    env = BudsEnv("cut_vegetable", cameras=(), depth=False)
    env.reset(seed=1)
    task: CutVegetable = env.task
    ref = env.data.xpos[task._body].copy()
    task._ref = ref
    gap = 7
    flicked = ref.copy()
    flicked[13:, 1] -= 0.0018  # what seed 1 showed for one control step: slices 13.. moved 1.8 mm, 9..12 stayed
    task._held_slices = [12]
    motion, twist = task._disturbance(flicked, gap)
    assert motion < 1e-9 and twist < 1e-9
    task._held_slices = []  # no hold: the same vegetable did turn next to the cut
    _, twist = task._disturbance(flicked, gap)
    assert twist > np.deg2rad(2.5)
    # A hold right next to the cut still measures along 1.5 cm: a 0.3 mm wobble of one slice is not a 3° twist.
    task._held_slices = [10]
    wobbled = ref.copy()
    wobbled[10, 1] += 0.0003
    _, twist = task._disturbance(wobbled, gap)
    assert twist < np.deg2rad(1.5)
    env.close()


def test_the_side_camera_sees_the_vegetable_large_enough_to_tell_a_cut():
    """π^a and f^r read the wrist and side cameras (the paper's choice for this task). From the workcell's whole-table
    view the vegetable was 10 of 160 pixels wide; aimed at the board from 35 cm it is over 20, and a 5 mm piece
    spans more than a pixel."""
    env = BudsEnv("cut_vegetable", cameras=("side",), depth=False, width=160, height=120)
    env.reset(seed=0)
    task: CutVegetable = env.task
    ends = np.stack([task.point_at_arc(env, 0.0), task.point_at_arc(env, task.spec.length_m - 1e-3)])
    px = env.camera("side").project(ends)[0]
    assert np.all((px >= 0) & (px < [160, 120]))
    assert abs(px[1, 0] - px[0, 0]) > 20
    env.close()
    other = BudsEnv("marker_cap", cameras=("side",), depth=False, width=160, height=120)
    other.reset(seed=0)
    np.testing.assert_allclose(other.camera("side").T_world_cam[:3, 3], SIDE_POS, atol=1e-6)
    other.close()
