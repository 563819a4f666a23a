"""Collection in simulation: every dataset kind from scripted episodes, checked with the data tools."""

import numpy as np
import pytest

from buds.collection import CollectConfig, run
from buds.data.episodes import read_episodes
from buds.data.keypoints import read_keypoint_set
from buds.data.restab import read_restab_set
from buds.data.validate import validate
from buds.errors import ConfigError, UnknownNameError
from buds.sim.workcell import OWN_COLOUR_SHARE, random_table_tint

pytestmark = pytest.mark.slow
TASK = "marker_cap"


def _collect(tmp_path, kind, n):
    out = tmp_path / f"{kind}.hdf5"
    summary = run(CollectConfig(task=TASK, kind=kind, out=out, n=n, progress_bar=False))
    assert summary["items"] == n
    assert validate(out) == [], validate(out)
    return out


def test_keypoint_set_labels_the_oracle_point_inside_its_region(tmp_path):
    ks = read_keypoint_set(_collect(tmp_path, "keypoint", 3))
    assert len(ks) == 3
    for i in range(3):
        u, v = ks.keypoints[i]
        h, w = ks.images[i].shape[:2]
        assert 0 <= u < w and 0 <= v < h
        assert ks.region[i][int(v), int(u)], "the labelled pixel lies in the valid stabilizing region"
        assert 0.0 < ks.region[i].mean() < 0.2, "the region is a small part of the image"
        # Deproject the label with the stored depth and calibration: it is the stored world point.
        z = ks.depth[i][int(v), int(u)]
        x_cam = z * np.linalg.inv(ks.K[i]) @ np.array([u, v, 1.0])
        x_world = ks.T_world_cam[i][:3, :3] @ x_cam + ks.T_world_cam[i][:3, 3]
        assert np.linalg.norm(x_world - ks.point_world[i]) < 0.01


def test_acting_and_bimanual_demos(tmp_path):
    (ep,) = read_episodes(_collect(tmp_path, "acting", 1))
    assert ep.actions.shape[1] == 3 and 20 <= len(ep) <= 250
    assert set(ep.obs) == {"overhead_rgb", "wrist_rgb", "proprio", "ee_pose", "tcp_offset"}
    assert np.abs(ep.actions).max() <= 0.05 + 1e-6
    (bi,) = read_episodes(_collect(tmp_path, "bimanual", 1))
    assert bi.actions.shape[1] == 14 and len(bi) > len(ep)


def test_noisy_acting_demos_record_the_clean_expert_action(tmp_path):
    """DART-style labels: the executed motion carries the noise, the recorded action does not."""
    deviation = {}
    for noise in (0.0, 0.3):
        path = tmp_path / f"acting_{noise}.hdf5"
        run(CollectConfig(task=TASK, kind="acting", out=path, n=1, noise=noise, progress_bar=False))
        (ep,) = read_episodes(path)
        moved = np.diff(ep.obs["ee_pose"][:, 7:10], axis=0)  # the actor's TCP motion per step
        deviation[noise] = float(np.median(np.linalg.norm(moved - ep.actions[:-1], axis=1)))
    assert deviation[0.3] > 2 * deviation[0.0] + 2e-4, deviation


def test_restab_rollout_has_delayed_positives_boundary_and_spread_negatives(tmp_path):
    rs = read_restab_set(_collect(tmp_path, "restab", 1))  # episode 0 delays Marker Cap's first restabilize
    labels, steps = rs.labels, rs.steps
    assert len(labels) == 100 and np.all(np.diff(steps) > 0)  # the paper's 100 frames, in time order
    ones = np.flatnonzero(labels)
    assert len(ones) == 34 and np.all(np.diff(steps[ones]) == 1)  # the delayed restabilize: a run of 1s
    before = np.arange(ones[0] - 22, ones[0])
    assert np.all(labels[before] == 0) and np.all(np.diff(steps[before]) == 1)  # the frames just before, all 0
    assert steps[0] < 5  # spread 0s: the first frames of the first hold
    assert (labels[ones[-1] + 1 :] == 0).sum() > 10  # and the segments after it (the last one included)
    # Each frame's arm poses, and the calibration of the static cameras as the environment renders them, for f^r's
    # crops around the stabilizer's TCP.
    from buds.sim.env import BudsEnv

    assert rs.ee_pose.shape == (100, 14) and rs.stabilizer_arm == "left"
    env = BudsEnv(TASK)
    env.reset(seed=0)
    for camera in ("overhead", "side"):
        stored, rendered = rs.calibration[camera], env.camera(camera).to_dict()
        assert (stored["width"], stored["height"]) == (rendered["width"], rendered["height"])
        np.testing.assert_allclose(stored["T_world_cam"], rendered["T_world_cam"], atol=1e-9)
        np.testing.assert_allclose(stored["K"], rendered["K"])
    env.close()


def test_restab_rollout_keeps_the_first_frames_after_each_hold_as_negatives():
    """Just after a restabilize the scene is the one f^r called 1 a moment before, but for the new hold (a Cut
    Vegetable knife back over the last cut fired it again 10 steps after a good restabilize): the first 0s of every
    acting segment are in the set, beside the 1s, the 0s before them and 0s spread over the rest."""
    from types import SimpleNamespace

    from buds.collection.episode import AFTER_HOLD_FRAMES, RESTAB_FRAMES, _record_restab

    def step(phase, needed=False):
        obs = {"side_rgb": np.zeros(1), "ee_pose": np.zeros(14)}
        return (phase, obs, None, {"oracle": SimpleNamespace(restabilize_needed=needed)})

    # Acting frames 0-99 (40 zeros, then the delayed restabilize's 60 ones), the hold, 100-149, a hold, 150-179.
    steps = [step("act") for _ in range(40)] + [step("act", True) for _ in range(60)]
    steps += [step("stabilize") for _ in range(8)] + [step("act") for _ in range(50)]
    steps += [step("aside") for _ in range(5)] + [step("act") for _ in range(30)]
    kept: list[tuple[int, int]] = []
    tape = SimpleNamespace(
        add_step=lambda images, label, step, ee_pose: kept.append((step, label)), end_episode=lambda s: None
    )
    _record_restab(tape, steps, ("side",), seed=0)
    frames = dict(kept)
    assert len(frames) == RESTAB_FRAMES
    assert sum(frames.values()) == 34 and all(frames[k] for k in range(40, 74))  # the first 34 ones
    assert all(k in frames for k in range(18, 40))  # the 0s just before them
    per_start = -(-AFTER_HOLD_FRAMES // 3)
    for start in (0, 100, 150):  # the first frames of each segment, after each hold
        assert all(frames.get(k) == 0 for k in range(start, start + min(per_start, 3))), start


def test_bad_collection_config_is_refused(tmp_path):
    with pytest.raises(UnknownNameError, match="valid collection kinds"):
        CollectConfig(task=TASK, kind="teleop", out=tmp_path / "x.hdf5")
    with pytest.raises(ConfigError, match="evaluation|training seeds"):
        CollectConfig(task=TASK, kind="acting", out=tmp_path / "x.hdf5", seed=100_000)


def test_grasp_data_of_a_pregrasped_tool_is_refused_at_once(tmp_path):
    out = tmp_path / "grasp.hdf5"
    with pytest.raises(ConfigError, match="holds its tool from the start"):
        run(CollectConfig(task="cut_vegetable", kind="grasp", out=out, n=3, progress_bar=False))
    assert not out.exists()  # refused before any episode or file


def test_restab_rollouts_of_a_continuous_task_delay_each_restabilize_in_turn(tmp_path):
    out = tmp_path / "restab.hdf5"
    run(CollectConfig(task="jacket_zip", kind="restab", out=out, n=2, progress_bar=False))
    rs = read_restab_set(out)
    first_one = [rs.steps[(rs.episodes == e) & (rs.labels == 1)].min() for e in np.unique(rs.episodes)]
    assert first_one[1] >= first_one[0] + 10  # rollout 2 delays the 2nd re-pin (20 steps later), not the 1st


def test_restab_rollouts_of_a_learned_actor_come_from_its_own_actions(tmp_path, monkeypatch):
    """``actor``: a π^a acts in the restab rollouts instead of the scripted actor (DAgger-style frames for f^r),
    the oracle still labelling; the set resumes a scripted one (from its last seed, which a resume redoes). The
    π^a here is a stand-in that acts like the clean expert (an untrained one never reaches a restabilize); the
    loader is tested below."""
    from buds.collection import episode
    from expert_actor import ExpertLike

    acted = []
    monkeypatch.setattr(episode, "_load_actor", lambda path: ExpertLike(acted))
    (tmp_path / "acting").mkdir()
    (tmp_path / "acting" / "config.json").write_text("{}")
    out = _collect(tmp_path, "restab", 2)
    summary = run(CollectConfig(task=TASK, kind="restab", out=out, n=3, actor=str(tmp_path / "acting"), resume=True,
                                progress_bar=False))  # fmt: skip
    assert summary["new_items"] == 1 and summary["redone"] == 1  # a resume redoes the last seed, then one more
    assert validate(out) == []
    assert len(acted) > 100 and "wrist_rgb" in acted[0]  # it acted, from the rendered observation
    assert len(np.unique(read_restab_set(out).episodes)) == 3
    with pytest.raises(ConfigError, match="restab rollouts only"):
        CollectConfig(task=TASK, kind="acting", out=tmp_path / "a.hdf5", actor=str(tmp_path / "acting"))
    with pytest.raises(ConfigError, match="no π\\^a run folder"):
        CollectConfig(task=TASK, kind="restab", out=tmp_path / "r.hdf5", actor=str(tmp_path / "nothing"))


def test_rollouts_of_one_pi_a_are_not_resumed_with_another(tmp_path, monkeypatch):
    """The set records the digest of the π^a that acted (``actor_model``); resuming it with another π^a is refused
    with both digests, the file left as it was."""
    import json

    from buds.collection import episode
    from buds.collection.collect import env_args_of
    from expert_actor import ExpertLike

    monkeypatch.setattr(episode, "_load_actor", lambda path: ExpertLike([]))
    for name, digest in (("one", "1" * 64), ("two", "2" * 64)):
        (tmp_path / name).mkdir()
        (tmp_path / name / "config.json").write_text(json.dumps({"model_sha256": digest}))
    out = tmp_path / "restab_actor.hdf5"
    run(CollectConfig(task=TASK, kind="restab", out=out, n=1, actor=str(tmp_path / "one"), progress_bar=False))
    assert env_args_of(out)["actor_model"] == "1" * 64
    before = out.read_bytes()
    with pytest.raises(ConfigError, match="another π\\^a .*111111111111… in the file, 222222222222… in"):
        run(CollectConfig(task=TASK, kind="restab", out=out, n=2, actor=str(tmp_path / "two"), resume=True,
                          progress_bar=False))  # fmt: skip
    assert out.read_bytes() == before


def test_the_actor_of_restab_rollouts_is_loaded_from_a_pi_a_run_folder(tmp_path):
    from buds.collection.episode import _load_actor
    from buds.data.episodes import read_episodes
    from buds.training import run as train
    from buds.training.config import preset_config

    demos = _collect(tmp_path, "acting", 1)
    folder = tmp_path / "acting"
    train(
        preset_config("acting", "quick", data=str(demos), out=str(folder), epochs=1, steps_per_epoch=2, progress=False)
    )
    policy = _load_actor(str(folder))
    (ep,) = read_episodes(demos)
    policy.reset()
    action = policy.act({k: v[0] for k, v in ep.obs.items()})
    assert action.shape == (3,) and np.all(np.isfinite(action))


def _table_colours(ks) -> dict[int, np.ndarray]:
    corner = (slice(30, 40), slice(150, 170))  # the table's front left, which nothing covers
    colours = ks.images[:, corner[0], corner[1]].reshape(len(ks), -1, 3).mean(1)
    return {int(s): c for s, c in zip(ks.seeds, colours, strict=True)}


def test_random_colours_tint_each_episode_and_change_nothing_else(tmp_path):
    """``random_colours``: the same seeds give the same labels and geometry; with ``"table"`` the table's pixels
    take another colour every episode, never a neutral one; with ``"all"`` a third of the episodes keep its own;
    a resume must keep the setting; other kinds refuse it."""
    plain = read_keypoint_set(_collect(tmp_path, "keypoint", 6))
    plain_colour = np.array(list(_table_colours(plain).values()))
    assert np.allclose(plain_colour, plain_colour[0], atol=2)  # one table colour
    out = tmp_path / "tinted.hdf5"
    run(CollectConfig(task=TASK, kind="keypoint", out=out, n=6, random_colours="table", progress_bar=False))
    assert validate(out) == []
    tinted = read_keypoint_set(out)
    np.testing.assert_array_equal(tinted.keypoints, plain.keypoints)
    np.testing.assert_array_equal(tinted.depth, plain.depth)
    by_seed = _table_colours(tinted)
    assert len(by_seed) >= 2 and len({tuple(np.round(c)) for c in by_seed.values()}) == len(by_seed)
    for c in by_seed.values():
        assert np.abs(c - plain_colour[0]).max() > 5 and c.max() - c.min() > 10, c  # another colour, not grey
    every = tmp_path / "all.hdf5"
    first = 10_003  # seeds 10003 (tinted) and 10004 (its own table) under OWN_COLOUR_SHARE
    run(CollectConfig(task=TASK, kind="keypoint", out=every, n=6, seed=first, random_colours="all", progress_bar=False))
    by_seed = _table_colours(read_keypoint_set(every))
    own = {s for s in by_seed if random_table_tint(s, OWN_COLOUR_SHARE) is None}
    assert own and own < set(by_seed), (own, sorted(by_seed))  # both kinds among these seeds
    for s, c in by_seed.items():
        assert (np.abs(c - plain_colour[0]).max() <= 2) == (s in own), (s, c)
    with pytest.raises(ConfigError, match="random_colours"):
        run(CollectConfig(task=TASK, kind="keypoint", out=out, n=8, resume=True, progress_bar=False))
    with pytest.raises(ConfigError, match="keypoint and grasp"):
        CollectConfig(task=TASK, kind="acting", out=tmp_path / "a.hdf5", random_colours="table")
    with pytest.raises(ConfigError, match="choose one of '', 'table', 'all'"):
        CollectConfig(task=TASK, kind="keypoint", out=tmp_path / "k.hdf5", random_colours="yes")


def test_random_colours_default_is_the_tasks_choice_for_its_keypoint_set(tmp_path):
    """Unset, ``random_colours`` follows ``TaskSpec.point_random_colours`` for keypoint and grasp sets only (Jacket
    Zip ``"table"``, Marker Cap none); a value given wins."""

    def resolved(task, kind, **kw):
        return CollectConfig(task=task, kind=kind, out=tmp_path / "x.hdf5", **kw).random_colours

    assert resolved("jacket_zip", "keypoint") == "table" and resolved("jacket_zip", "grasp") == "table"
    assert resolved("jacket_zip", "acting") == "" and resolved("jacket_zip", "restab") == ""
    assert resolved("marker_cap", "keypoint") == ""
    assert resolved("jacket_zip", "keypoint", random_colours="") == ""
    assert resolved("marker_cap", "grasp", random_colours="all") == "all"


def test_collect_cli_shows_a_bar_unless_no_progress(tmp_path, capsys):
    from buds.cli.main import main

    argv = ["collect", "--task", TASK, "--kind", "grasp", "--n", "1", "--size", "64x48"]
    assert main([*argv, "--out", str(tmp_path / "a.hdf5")]) == 0
    captured = capsys.readouterr()
    assert "collect grasp marker_cap" in captured.err and "wrote 1 new grasp items" in captured.out
    assert main([*argv, "--out", str(tmp_path / "b.hdf5"), "--no-progress"]) == 0
    assert "collect grasp" not in capsys.readouterr().err


def test_a_set_from_before_random_colours_resumes_as_table_tints(tmp_path):
    """A file written before ``random_colours`` stored ``random_table`` (table tints): it resumes with
    ``"table"``, and resuming it with ``"all"`` (part colours too) is refused, the file left as it was."""
    import json

    import h5py

    from buds import keys

    out = tmp_path / "old.hdf5"
    run(CollectConfig(task=TASK, kind="keypoint", out=out, n=2, random_colours="table", progress_bar=False))
    with h5py.File(out, "a") as f:
        meta = json.loads(f[keys.DATA].attrs[keys.ENV_ARGS])
        del meta["random_colours"]
        meta["random_table"] = True
        f[keys.DATA].attrs[keys.ENV_ARGS] = json.dumps(meta)
    before = out.read_bytes()
    with pytest.raises(ConfigError, match="random_colours 'table' in the file, 'all' now"):
        run(
            CollectConfig(
                task=TASK, kind="keypoint", out=out, n=4, random_colours="all", resume=True, progress_bar=False
            )
        )
    assert out.read_bytes() == before
    run(
        CollectConfig(task=TASK, kind="keypoint", out=out, n=4, random_colours="table", resume=True, progress_bar=False)
    )
    assert len(read_keypoint_set(out)) == 4
