"""What ``buds reproduce`` builds per task."""

from buds.pipeline.plan import DATASETS, MODELS, TASKS, datasets_for, models_for


def test_a_task_whose_actor_never_grasps_gets_no_grasp_data_or_model():
    assert "grasp" not in datasets_for("cut_vegetable") and "grasp" not in models_for("cut_vegetable")
    assert set(models_for("cut_vegetable")) == set(MODELS) - {"grasp"}  # everything else, acting included
    for task in set(TASKS) - {"cut_vegetable"}:
        assert datasets_for(task) == DATASETS and models_for(task) == MODELS, task
