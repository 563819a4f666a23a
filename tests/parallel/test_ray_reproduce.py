"""A tiny ``buds reproduce`` on the Ray cluster of this machine (conftest.py) equals the same run on this machine:
the same datasets bit for bit and the same evaluation trials, with learned models in the loop."""

from __future__ import annotations

import pytest
from h5same import assert_same_dataset

from buds.pipeline.reproduce import ReproduceConfig, run

pytestmark = pytest.mark.slow


def test_a_tiny_reproduce_on_ray_equals_the_local_run(ray_cluster, tmp_path):
    base = dict(tasks=("marker_cap",), preset="tiny", workers=1, videos=False, only_methods=("buds",), progress=False)
    local = run(ReproduceConfig(out=tmp_path / "local", **base))
    on_ray = run(ReproduceConfig(out=tmp_path / "ray", ray=ray_cluster.address, **base))
    files = sorted(p.relative_to(tmp_path / "local") for p in (tmp_path / "local" / "data").rglob("*.hdf5"))
    assert files == sorted(p.relative_to(tmp_path / "ray") for p in (tmp_path / "ray" / "data").rglob("*.hdf5"))
    assert len(files) >= 4  # keypoint, grasp, restab and acting demonstrations at least
    for name in files:
        assert_same_dataset(tmp_path / "local" / name, tmp_path / "ray" / name)
    rows = lambda results: {(r["method"], r["variant"]): r["trials"] for r in results["rows"]}  # noqa: E731
    assert rows(on_ray).keys() == rows(local).keys() and ("buds", "train") in rows(local)
    for key, trials in rows(local).items():
        assert rows(on_ray)[key] == trials, key
