"""What ``buds reproduce`` builds per task, derived from the task registry."""

import pytest

from buds.errors import ConfigError, UnknownNameError
from buds.pipeline.plan import DATASETS, MODELS, benchmark_tasks, datasets_for, models_for, rows_for


def test_a_task_whose_actor_never_grasps_gets_no_grasp_data_or_model():
    assert "grasp" not in datasets_for("cut_vegetable") and "grasp" not in models_for("cut_vegetable")
    assert set(models_for("cut_vegetable")) == set(MODELS) - {"grasp"}  # everything else, acting included
    for task in set(benchmark_tasks()) - {"cut_vegetable", "pepper_grinder"}:
        assert datasets_for(task) == DATASETS and models_for(task) == MODELS, task


def test_a_task_without_a_40_demo_row_trains_no_pi_a_on_40_demos():
    from buds.collection import DEFAULT_N

    assert "buds-40demo" not in {r.method for r in rows_for("pepper_grinder")}
    assert set(models_for("pepper_grinder")) == set(MODELS) - {"acting_40"}
    assert datasets_for("pepper_grinder")["acting_40"] == ("acting", 40)  # π^a's 20 demos are its first 20
    assert "acting_40" in models_for("pepper_grinder", demos=(40,))  # the curve's 40-demo row loads it
    # The sizes are the paper's, from the one table buds collect defaults to; acting_40 twice its demos.
    assert {k: n for k, (_, n) in DATASETS.items() if k != "acting_40"} == {
        k: n for k, n in DEFAULT_N.items() if k != "acting"
    }
    assert DATASETS["acting_40"][1] == 2 * DEFAULT_N["acting"] == 40


def test_buds_collect_defaults_to_the_keypoint_set_buds_reproduce_collects():
    from buds.collection import CollectConfig

    def count(task, kind):
        return CollectConfig(task=task, kind=kind, out="x.hdf5").count

    assert count("pepper_grinder", "keypoint") == datasets_for("pepper_grinder")["keypoint"][1] == 60
    assert count("marker_cap", "keypoint") == 30 and count("pepper_grinder", "grasp") == 30
    assert CollectConfig(task="pepper_grinder", kind="keypoint", out="x.hdf5", n=7).count == 7


def test_pepper_grinders_keypoint_set_is_60_images_but_in_the_paper_preset():
    assert datasets_for("pepper_grinder")["keypoint"] == ("keypoint", 60)  # TaskSpec.keypoint_images
    assert datasets_for("pepper_grinder", preset="paper")["keypoint"] == ("keypoint", 30)  # the paper's 30 pairs
    assert datasets_for("marker_cap")["keypoint"] == DATASETS["keypoint"]
    # and f^r on its scripted rollouts and 20 of π^a's (TaskSpec.restab_actor_rollouts)
    assert models_for("pepper_grinder")["restab"] == ("restab", "restab_mixed")
    assert datasets_for("pepper_grinder")["restab_mixed"] == ("union", 40)


def test_the_benchmark_is_the_papers_four_tasks_in_the_papers_order():
    assert benchmark_tasks()[:4] == ("pepper_grinder", "jacket_zip", "marker_cap", "cut_vegetable")


def test_rows_follow_the_tasks_starts_and_tags():
    jacket = {(r.method, r.variant, r.start) for r in rows_for("jacket_zip")}
    assert {("buds", "train", "clean"), ("buds", "train", "occluded"), ("no-restable", "train", "occluded")} <= jacket
    assert {("buds", "easy", "clean"), ("buds-40demo", "hard", "clean")} <= jacket  # Table 2 on the first start
    pepper = {(r.method, r.variant, r.start) for r in rows_for("pepper_grinder")}
    assert ("no-restable", "train", "") not in pepper and all(v == "train" for _, v, _ in pepper)
    marker = {r.method for r in rows_for("marker_cap")}
    assert "no-restable" not in marker and "buds-40demo" in marker
    with pytest.raises(UnknownNameError, match="pepper_grinder"):
        rows_for("workcell")  # registered, but not a benchmark task


def test_chosen_methods_collect_and_train_only_what_they_load():
    assert set(models_for("marker_cap", ("buds",))) == {"keypoint", "grasp", "restab", "acting"}
    assert set(datasets_for("marker_cap", ("buds",))) == {"keypoint", "grasp", "restab", "acting_40"}
    assert set(models_for("cut_vegetable", ("buds-40demo",), rollouts=0)) == {"keypoint", "restab", "acting_40"}
    # Cut Vegetable's f^r trains on rollouts of the 20-demo π^a too (TaskSpec.restab_actor_rollouts).
    assert set(models_for("cut_vegetable", ("buds-40demo",))) == {"keypoint", "restab", "acting", "acting_40"}
    assert models_for("marker_cap", ("oracle",)) == {} and datasets_for("marker_cap", ("oracle",)) == {}
    assert set(models_for("marker_cap", ("monolithic",))) == {"monolithic"}


def test_the_ablation_rows_swap_one_part_each_and_skip_a_pregrasped_tools_grasp():
    marker = {r.method for r in rows_for("marker_cap")}
    assert {"buds+oracle-keypoint", "buds+oracle-grasp", "buds+oracle-restab", "buds+oracle-acting"} <= marker
    cut = {r.method for r in rows_for("cut_vegetable")}
    assert "buds+oracle-grasp" not in cut and "buds+oracle-acting" in cut
    jacket = [r for r in rows_for("jacket_zip") if r.method.startswith("buds+oracle")]
    assert {r.start for r in jacket} == {"clean"} and {r.variant for r in jacket} == {"train"}
    # Each collects and trains only the learned parts it keeps.
    assert set(models_for("marker_cap", ("buds+oracle-keypoint",))) == {"grasp", "restab", "acting"}
    assert set(models_for("marker_cap", ("buds+oracle-grasp",))) == {"keypoint", "restab", "acting"}
    assert set(models_for("marker_cap", ("buds+oracle-acting",))) == {"keypoint", "grasp", "restab"}
    assert set(models_for("marker_cap", ("buds+oracle-restab",))) == {"keypoint", "grasp", "acting"}


def test_the_demos_curve_trains_pi_a_on_the_first_n_demos_and_reuses_the_20_and_40_demo_models():
    from buds.pipeline.items import stage_items
    from buds.pipeline.plan import curve_rows, subsets_for
    from buds.pipeline.reproduce import ReproduceConfig

    demos = (5, 10, 20, 40)
    models = models_for("marker_cap", demos=demos)
    assert {k: v for k, v in models.items() if v[0] == "acting"} == {
        "acting": ("acting", "acting"),
        "acting_40": ("acting", "acting_40"),
        "acting_5": ("acting", "acting_5"),
        "acting_10": ("acting", "acting_10"),
    }  # 20 and 40 are the models the tables already train
    assert subsets_for("marker_cap", demos=demos) == {"acting": 20, "acting_5": 5, "acting_10": 10}
    assert datasets_for("marker_cap", demos=demos) == DATASETS  # cut from acting_40: nothing more is collected
    assert [(r.method, r.variant, r.start) for r in curve_rows("jacket_zip", demos)] == [
        ("buds-5demo", "train", "clean"), ("buds-10demo", "train", "clean"),
        ("buds", "train", "clean"), ("buds-40demo", "train", "clean"),
    ]  # fmt: skip
    # With chosen methods the curve still brings what its rows load; the 20-demo row is BUDS's own.
    config = ReproduceConfig(preset="quick", only_methods=("oracle",), demos=(40, 5, 20, 5))
    assert config.demos == (5, 20, 40)
    names = {stage: [i.name for i in stage_items(config) if i.stage == stage] for stage in ("collect", "train", "eval")}
    assert names["collect"] == ["acting_40", "keypoint", "grasp", "restab", "acting", "acting_5"]
    assert names["train"] == ["keypoint", "grasp", "restab", "acting", "acting_40", "acting_5"]
    assert names["eval"] == ["oracle__train", "buds-5demo__train", "buds__train", "buds-40demo__train"]
    every = [i.name for i in stage_items(ReproduceConfig(preset="quick", demos=demos)) if i.stage == "eval"]
    assert every.count("buds__train") == 1 and every[-3:] == ["buds-5demo__train", "buds-10demo__train",
                                                              "buds-40demo__train"]  # fmt: skip
    assert stage_items(ReproduceConfig(preset="quick")) == stage_items(ReproduceConfig(preset="quick", demos=()))


@pytest.mark.parametrize("demos", [(0,), (41,), (5, 2.5), (True,)])
def test_the_demos_curve_needs_whole_numbers_acting_40_holds(demos):
    from buds.errors import ConfigError
    from buds.pipeline.reproduce import ReproduceConfig

    with pytest.raises(ConfigError, match="from 1 to 40"):
        ReproduceConfig(demos=demos)


def test_a_task_whose_target_is_told_by_colour_trains_its_keypoint_model_without_hue_changes(tmp_path):
    from buds.pipeline.items import train_items
    from buds.pipeline.reproduce import ReproduceConfig, train_job_for
    from buds.training import preset_config

    def job(task, **config):
        c = ReproduceConfig(preset="quick", out=tmp_path, **config)
        item = next(i for i in train_items(c, task) if i.name == "keypoint")
        j = train_job_for(c, item)
        return preset_config(j.kind, j.preset, **j.overrides)

    assert preset_config("keypoint", "quick", data="d", out="o").colour_augment == "strong"
    assert job("pepper_grinder").colour_augment == "paper"  # the plates are ground in order of colour
    assert job("marker_cap").colour_augment == "strong"
    assert job("pepper_grinder", overrides={"keypoint": {"colour_augment": "strong"}}).colour_augment == "strong"


def test_a_tasks_acting_crops_reach_its_quick_bc_rnn_acting_policies_only(tmp_path, monkeypatch):
    from buds.pipeline.items import train_items
    from buds.pipeline.reproduce import ReproduceConfig, train_job_for
    from buds.sim.tasks.marker_cap import MarkerCap
    from buds.training import preset_config

    crop = ("wrist_crop", "wrist", 0.25, 0.25, 0.75, 0.75)
    monkeypatch.setattr(MarkerCap, "acting_crops", (crop,))

    def config(name, preset="quick", **overrides):
        c = ReproduceConfig(preset=preset, out=tmp_path, overrides=overrides)
        item = next(i for i in train_items(c, "marker_cap") if i.name == name)
        j = train_job_for(c, item)
        return preset_config(j.kind, j.preset, **j.overrides)

    assert config("acting").crops == (crop,)
    assert config("acting_40").crops == (crop,)  # every π^a of the task, whatever its demos
    assert config("acting", preset="paper").crops == ()  # the paper's inputs stay the paper's
    assert config("acting", acting={"policy": "chunk"}).crops == ()  # chunk takes none
    assert config("bc_stabilizer").crops == () and config("monolithic").crops == ()


def test_acting_seeds_train_one_pi_a_per_seed_then_select_after_every_training(tmp_path):
    from buds.evaluation.select import SELECTION_FILE
    from buds.pipeline.dryrun import plan_text
    from buds.pipeline.estimate import EVAL_S_PER_TRIAL, TRAIN_S, estimate_items
    from buds.pipeline.items import done_file, train_items
    from buds.pipeline.reproduce import ReproduceConfig, train_job_for
    from buds.training import preset_config

    one = ReproduceConfig(preset="quick", out=tmp_path)
    three = ReproduceConfig(preset="quick", out=tmp_path, acting_seeds=3)
    assert [i.name for i in train_items(one, "marker_cap")] == list(MODELS)  # 1: as before, no selection
    items = train_items(three, "marker_cap")
    names = [i.name for i in items]
    assert names[-1] == "acting" and items[-1].kind == "select"  # after every training of the task
    assert [n for n in names if n.startswith("acting_seed")] == ["acting_seed0", "acting_seed1", "acting_seed2"]
    assert set(names) - {"acting_seed0", "acting_seed1", "acting_seed2"} == set(MODELS)

    def config(c, name):
        j = train_job_for(c, next(i for i in train_items(c, "marker_cap") if i.name == name))
        return preset_config(j.kind, j.preset, **j.overrides)

    plain = config(one, "acting")
    for k in range(3):
        cand = config(three, f"acting_seed{k}")
        assert cand.seed == k and cand.data == plain.data and cand.out.endswith(f"acting_seed{k}")
        assert {f: getattr(cand, f) for f in ("steps_per_epoch", "epochs", "lr")} == {
            f: getattr(plain, f) for f in ("steps_per_epoch", "epochs", "lr")
        }  # the same π^a training, only the seed differs
    assert done_file(tmp_path, items[-1]).name == SELECTION_FILE  # a copied metrics.json does not mark it done
    est = estimate_items(three, items)
    assert est[items[-1].key].seconds == 3 * 20 * EVAL_S_PER_TRIAL["buds"] / 2  # 3 candidates × 20 trials, 2 workers
    assert est[items[names.index("acting_seed2")].key].seconds == TRAIN_S["quick"]["acting"]
    assert "π^a of 3 seeds, 20 trials each" in plan_text(three)
    with pytest.raises(ConfigError, match="acting_seeds=0"):
        ReproduceConfig(acting_seeds=0)
    with pytest.raises(ConfigError, match="selection_trials=0"):
        ReproduceConfig(acting_seeds=2, selection_trials=0)
