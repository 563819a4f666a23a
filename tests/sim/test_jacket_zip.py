"""Jacket Zip: the slider zips only while the cloth next to it is pinned; a far pin stretches the tape and jams."""

import numpy as np
import pytest

import buds  # noqa: F401  (registers the environments)
from buds.errors import ConfigError
from buds.runtime.roles import Roles
from buds.runtime.scripted import run_scripted_episode
from buds.sim.arms import SimArms
from buds.sim.env import BudsEnv
from buds.sim.tasks.jacket_zip import JACKETS, PIN_INSET_M, JacketZip

MAX_STEP_DISPLACEMENT_M = 0.08  # per control step: the arm's 0.05 m limit plus margin; a teleport is far more


def _env(variant: str = "train", start: str = "clean") -> BudsEnv:
    return BudsEnv("jacket_zip", variant=variant, start=start, cameras=(), depth=False)


def _episode(condition: str, seed: int, variant: str = "train", start: str = "clean", observers=None):
    env = _env(variant, start)
    try:
        env.reset(seed=seed)
        expert = env.task.make_actor_expert(np.random.default_rng(seed + 7919))
        return run_scripted_episode(env, condition, expert, observers=observers)
    finally:
        env.close()


def _pull(env: BudsEnv, roles: Roles, steps: int) -> None:
    expert = env.task.make_actor_expert(np.random.default_rng(0))
    expert.reset(env)
    for _ in range(steps):
        roles.act(expert.action(env))


def test_unpinned_jacket_drags_with_the_slider():
    """No hold: the zipper's resistance exceeds the cloth's friction, so the whole jacket slides and nothing zips."""
    env = _env()
    env.reset(seed=0)
    task: JacketZip = env.task
    roles = Roles(SimArms(env))
    roles.park(roles.stabilizer)
    assert roles.actor_grasp(task.oracle(env).actor_grasp_world).success
    hem0 = env.data.xpos[task._track[0]].copy()
    _pull(env, roles, 30)
    drag = np.linalg.norm(env.data.xpos[task._track[0]] - hem0)
    env.close()
    assert drag > 0.04, drag
    assert task.progress(env) < 0.05


def test_pinned_next_to_the_slider_it_zips():
    env = _env()
    env.reset(seed=0)
    task: JacketZip = env.task
    roles = Roles(SimArms(env))
    assert roles.hold(task.oracle(env).stabilize_point_world).success
    assert task.oracle(env).stabilizer_in_region
    assert roles.actor_grasp(task.oracle(env).actor_grasp_world).success
    hem0 = env.data.xpos[task._track[0]].copy()
    _pull(env, roles, 30)
    drag = np.linalg.norm(env.data.xpos[task._track[0]] - hem0)
    env.close()
    assert task.progress(env) > 0.15
    assert drag < 0.01, drag


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1])
def test_oracle_zips_to_the_collar(seed):
    result = _episode("oracle", seed)
    assert result.progress >= 0.95, result
    assert result.restabilizations >= 1


@pytest.mark.slow
def test_oracle_zips_under_the_fold():
    """Issue 10: seed 0's fourth pin lands on the fold. The pads used to sweep it, crumple it and, lifting off,
    fling it onto the tape, which buckled into the table: the zipper jammed at 71 %."""
    result = _episode("oracle", 0, start="occluded")
    assert result.progress >= 0.95, result


def test_a_pin_on_the_fold_leaves_it_in_place():
    """The closing pads pass over the fold as over the jacket (no sweep); the pin presses it, releasing leaves it."""
    env = _env(start="occluded")
    env.reset(seed=0)
    task: JacketZip = env.task
    roles = Roles(SimArms(env))
    fold0 = env.data.xpos[task._flap_body].copy()
    s_fold = task._track_coords(env, fold0.mean(0)[None])[0][0]
    assert roles.hold(task._inset_point(env, task._track, float(s_fold), PIN_INSET_M)).success
    assert any(b.startswith("jzflap_") for b in env.grasp.held[task.stabilizer_arm])
    moved = [np.linalg.norm(env.data.xpos[task._flap_body][:, :2] - fold0[:, :2], axis=1).max()]
    lifted = [env.data.xpos[task._flap_body][:, 2].max()]
    roles.release()
    moved.append(np.linalg.norm(env.data.xpos[task._flap_body][:, :2] - fold0[:, :2], axis=1).max())
    lifted.append(env.data.xpos[task._flap_body][:, 2].max())
    tape_z = env.data.xpos[task._track][:, 2]
    env.close()
    assert max(moved) < 0.005, moved  # before the fix: 45 mm held, 53 cm after the release
    assert max(lifted) < 0.015, lifted
    assert tape_z.min() > 0.0 and tape_z.max() < 0.006, tape_z


@pytest.mark.slow
@pytest.mark.parametrize("condition", ["none", "poor"])
@pytest.mark.parametrize("seed", [0, 1])
def test_without_a_good_pin_it_fails(condition, seed):
    assert _episode(condition, seed).progress <= 0.40


@pytest.mark.slow
def test_one_pin_at_the_hem_jams_part_way():
    assert _episode("no_restab", 0).progress <= 0.60


@pytest.mark.parametrize("variant", list(JACKETS))
def test_every_variant_builds_and_resets(variant):
    env = _env(variant, start="occluded" if variant == "hard" else "clean")
    env.reset(seed=0)
    o = env.task.oracle(env)
    assert o.subtask == 0 and not o.restabilize_needed
    assert env.task.in_stabilize_region(env, o.stabilize_point_world[None])[0]
    assert not env.task.in_stabilize_region(env, o.poor_point_world[None])[0]
    env.close()


def test_variants_differ_in_dynamics_and_appearance():
    dyn = {v: (s.spacing_m, s.mass_kg, s.friction, s.edge_solref, s.zip_force_n) for v, s in JACKETS.items()}
    assert len(set(dyn.values())) == len(dyn)
    assert len({s.rgba for s in JACKETS.values()}) == len(JACKETS)
    easy, hard, train = JACKETS["easy"], JACKETS["hard"], JACKETS["train"]
    assert hard.friction < train.friction and hard.edge_solref > train.edge_solref  # softer, more slippery
    assert hard.zip_force_n > train.zip_force_n  # stiffer zipper
    assert easy.edge_solref != train.edge_solref and easy.friction != train.friction


def test_region_mask_is_vectorised():
    env = _env()
    env.reset(seed=2)
    xs, ys = np.meshgrid(np.linspace(-0.3, 0.3, 31), np.linspace(0.35, 0.75, 21))
    pts = np.stack([xs.ravel(), ys.ravel(), np.full(xs.size, 0.01)], 1)
    mask = env.task.in_stabilize_region(env, pts)
    env.close()
    assert mask.shape == (len(pts),) and mask.dtype == bool
    assert 0 < mask.sum() < 0.1 * len(pts)


def test_progress_bounded_and_nothing_teleports():
    env = _env(start="occluded")
    env.reset(seed=1)
    task: JacketZip = env.task
    prev = {"cloth": env.data.xpos[task._vert_body].copy(), "slider": env.data.xpos[task._slider].copy()}
    worst = [0.0]

    def watch(obs, action, info):
        assert 0.0 <= info["progress"] <= 1.0
        cloth, slider = env.data.xpos[task._vert_body], env.data.xpos[task._slider]
        worst[0] = max(
            worst[0], np.linalg.norm(cloth - prev["cloth"], axis=1).max(), np.linalg.norm(slider - prev["slider"])
        )
        prev["cloth"], prev["slider"] = cloth.copy(), slider.copy()

    expert = task.make_actor_expert(np.random.default_rng(1))
    run_scripted_episode(env, "oracle", expert, observers=[watch], max_steps=90)
    env.close()
    assert worst[0] < MAX_STEP_DISPLACEMENT_M, worst[0]


def test_unknown_start_lists_the_valid_ones():
    with pytest.raises(Exception, match="occluded"):
        JacketZip(start="folded")


@pytest.mark.slow
def test_keypoints_seen_through_an_arm_are_moved_down_to_the_cloth():
    """Mid-zip the actor's forearm covers the next pin point from the overhead camera: depth there is the arm's.
    The robot moves such a point along the camera ray to the cloth; points on the cloth pass unchanged."""
    from buds.runtime.sim_robot import SimRobot

    env = BudsEnv("jacket_zip", cameras=(), width=160, height=120)
    obs, _ = env.reset(seed=10000)
    robot, seen = SimRobot(env, obs), []

    def listen(phase):
        if phase == "stabilize" and len(seen) < 3:
            cam, oracle = env.camera("overhead"), env.task.oracle(env)
            _, depth = env.render_camera("overhead", depth=True)
            u, v = (int(x) for x in oracle.stabilize_point_px)
            seen.append((cam.deproject(np.array([[u + 0.5, v + 0.5]]), depth[v, u : u + 1])[0], oracle))

    robot.roles.phase_listeners.append(listen)
    run_scripted_episode(
        env, "oracle", env.task.make_actor_expert(np.random.default_rng(1)), robot=robot, max_steps=120
    )
    (clean, first), *restabs = seen
    assert restabs, "the episode restabilized"
    for point, oracle in restabs:
        assert point[2] > 0.1  # the depth image saw the arm, far above the cloth
        fixed = robot._seen_point(point, "stabilizer")
        assert np.linalg.norm(fixed[:2] - oracle.stabilize_point_world[:2]) < 0.006  # from 1-4 cm
    np.testing.assert_array_equal(robot._seen_point(clean, "stabilizer"), clean)  # the first, clear view
    target = first.stabilize_point_world
    np.testing.assert_array_equal(robot._seen_point(target, "stabilizer"), target)  # oracle points pass
    grasp = first.actor_grasp_world
    np.testing.assert_allclose(env.task.grasp_point_from_surface(grasp, "actor"), grasp, atol=1e-3)


def test_part_tints_keep_away_from_the_unseen_jackets_and_from_each_other():
    """Point sets recolour the slider and the cloth (``tinted_parts``), each group a draw of its own: a third keep
    their own colour, the rest are never grey, white or black, never near an unseen jacket's cloth or slider nor
    near the other group's tint, and the draw is the seed's."""
    from buds.sim.workcell import PART_TINT_MIN_DISTANCE, random_part_tints, random_table_tint

    task = JacketZip("train")
    unseen = np.array(task.unseen_colours())
    assert {tuple(c) for c in unseen} == {JACKETS[v].rgba for v in ("easy", "hard")} | {
        JACKETS[v].slider_rgba for v in ("easy", "hard")
    }
    draws = [random_part_tints(seed, len(task.tinted_parts), unseen) for seed in range(300)]
    for group in range(len(task.tinted_parts)):
        own = sum(d[group] is None for d in draws)
        assert 70 <= own <= 130, own  # a third of 300
        tints = np.array([d[group] for d in draws if d[group] is not None])
        assert np.linalg.norm(unseen[None] - tints[:, None], axis=2).min() >= PART_TINT_MIN_DISTANCE
        assert (tints.max(1) - tints.min(1) > 0.1).all()  # saturated: no grey, white or black
        assert len({tuple(np.round(t, 3)) for t in tints}) == len(tints)
    both = [(a, b) for a, b in draws if a is not None and b is not None]
    assert both and min(np.linalg.norm(a - b) for a, b in both) >= PART_TINT_MIN_DISTANCE
    for seed in (2, 17):  # the seed's draw, again
        again = random_part_tints(seed, 2, unseen)
        for a, b in zip(draws[seed], again, strict=True):
            assert (a is None and b is None) or np.array_equal(a, b)
    tables = [random_table_tint(seed, own_share=1 / 3) for seed in range(300)]
    assert 70 <= sum(t is None for t in tables) <= 130  # "all": the table of the trials in a third
    assert all(random_table_tint(seed) is not None for seed in range(300))  # "table": always tinted


def test_part_tints_give_up_with_a_clear_error_when_every_colour_is_excluded():
    from buds.sim.workcell import random_part_tints

    grid = np.stack(np.meshgrid(*[np.linspace(0, 1, 5)] * 3), -1).reshape(-1, 3)  # 0.25 apart: nothing is 0.4 away
    seed = next(s for s in range(10) if random_part_tints(s, 1)[0] is not None)
    with pytest.raises(ConfigError, match="no colour"):
        random_part_tints(seed, 1, grid)


def test_tint_parts_recolours_slider_and_cloth_only_and_restores_them():
    env = _env()
    try:
        slider = [env.model.geom(g).id for g in JacketZip.tinted_parts[0]]
        before, cloth_before = env.model.geom_rgba.copy(), env.model.flex_rgba.copy()
        env.tint_parts([np.array([0.1, 0.9, 0.3]), np.array([0.9, 0.2, 0.8])])
        np.testing.assert_allclose(env.model.geom_rgba[slider, :3], [[0.1, 0.9, 0.3]] * 2)
        np.testing.assert_allclose(env.model.flex_rgba[0, :3], [0.9, 0.2, 0.8])
        others = np.setdiff1d(np.arange(env.model.ngeom), slider)
        np.testing.assert_array_equal(env.model.geom_rgba[others], before[others])
        env.tint_parts([None, np.array([0.2, 0.2, 0.9])])
        np.testing.assert_array_equal(env.model.geom_rgba, before)
        env.tint_parts(None)
        np.testing.assert_array_equal(env.model.flex_rgba, cloth_before)
        np.testing.assert_allclose(before[slider, :3], [JACKETS["train"].slider_rgba] * 2, atol=1e-6)
        np.testing.assert_allclose(cloth_before[0, :3], JACKETS["train"].rgba, atol=1e-6)
        with pytest.raises(ConfigError, match="1 tints for 2 groups"):
            env.tint_parts([None])
    finally:
        env.close()
