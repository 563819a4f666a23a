"""``buds data validate`` names each problem with its location; ``buds data view`` writes images and video."""

import h5py
import numpy as np

from buds.cli.main import main
from buds.data import validate
from buds.data.synthetic import write_episodes, write_keypoint_set, write_restab_set


def _messages(path):
    return [str(p) for p in validate(path)]


def test_truncated_file(tmp_path):
    path = write_episodes(tmp_path / "ep.hdf5", episodes=2, steps=3, size=(32, 24))
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    problems = _messages(path)
    assert len(problems) == 1 and "truncated" in problems[0]
    assert main(["data", "validate", str(path)]) == 1


def test_wrong_dtype_and_nan_actions(tmp_path, capsys):
    path = write_episodes(tmp_path / "ep.hdf5", episodes=3, steps=3, size=(32, 24))
    with h5py.File(path, "a") as f:
        rgb = f["data/demo_1/obs/overhead_rgb"][()]
        del f["data/demo_1/obs/overhead_rgb"]
        f["data/demo_1/obs/overhead_rgb"] = rgb.astype(np.float32)
        f["data/demo_2/actions"][1, 0] = np.nan
    problems = _messages(path)
    assert any(p.startswith("data/demo_1/obs/overhead_rgb") and "float32" in p for p in problems), problems
    assert any(p.startswith("data/demo_2/actions") and "non-finite" in p for p in problems), problems
    assert main(["data", "validate", str(path)]) == 1
    out = capsys.readouterr().out
    assert "data/demo_2/actions" in out and "data/demo_1/obs/overhead_rgb" in out


def test_out_of_range_keypoint_and_labels(tmp_path):
    kp = write_keypoint_set(tmp_path / "kp.hdf5", n=4, size=(32, 24))
    with h5py.File(kp, "a") as f:
        f["data/sample_2/keypoint"][...] = [40.0, 5.0]
    problems = _messages(kp)
    assert len(problems) == 1 and problems[0].startswith("data/sample_2/keypoint") and "outside" in problems[0]
    rs = write_restab_set(tmp_path / "rs.hdf5", episodes=2, steps=3, size=(32, 24))
    with h5py.File(rs, "a") as f:
        f["data/episode_1/label"][0] = 3
    problems = _messages(rs)
    assert len(problems) == 1 and problems[0].startswith("data/episode_1/label")


def test_valid_files_pass(tmp_path):
    for path in (
        write_episodes(tmp_path / "ep.hdf5", episodes=2, steps=3, size=(32, 24)),
        write_keypoint_set(tmp_path / "kp.hdf5", n=4, size=(32, 24)),
        write_restab_set(tmp_path / "rs.hdf5", episodes=2, steps=3, size=(32, 24)),
    ):
        assert validate(path) == [], path
        assert main(["data", "validate", str(path)]) == 0


def test_view_writes_sheets_and_video(tmp_path):
    ep = write_episodes(tmp_path / "ep.hdf5", episodes=2, steps=5, size=(32, 24))
    kp = write_keypoint_set(tmp_path / "kp.hdf5", n=4, size=(32, 24))
    rs = write_restab_set(tmp_path / "rs.hdf5", episodes=2, steps=3, size=(32, 24))
    for path in (ep, kp, rs):
        assert main(["data", "view", str(path), "--out", str(tmp_path / "view")]) == 0
    names = sorted(p.name for p in (tmp_path / "view").iterdir())
    assert "keypoints.png" in names and "demo_0.mp4" in names and "restab_side.png" in names
    assert (tmp_path / "view" / "demo_0.mp4").stat().st_size > 0
