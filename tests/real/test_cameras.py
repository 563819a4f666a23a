"""The camera backends: RealSense (against a stand-in for ``pyrealsense2``'s API) and recorded frames."""

from __future__ import annotations

import sys
import types

import numpy as np
import pytest

from buds.errors import BudsError, ConfigError
from buds.real.clock import SimulatedClock
from buds.real.config import CameraConfig
from buds.real.recorded import RecordedCamera, write_camera_json, write_frame


def fake_pyrealsense2(frames: list):
    """A module with the parts of pyrealsense2 the backend uses; ``frames`` are (rgb, depth_uint16) or None."""
    rs = types.ModuleType("pyrealsense2")
    rs.stream = types.SimpleNamespace(color="color", depth="depth")
    rs.format = types.SimpleNamespace(rgb8="rgb8", z16="z16")
    rs.calls = []

    class config:
        def enable_device(self, serial):
            rs.calls.append(("device", serial))

        def enable_stream(self, *args):
            rs.calls.append(("stream", *args))

    class Data:
        def __init__(self, a):
            self.a = a

        def get_data(self):
            return self.a

    class FrameSet:
        def __init__(self, rgb, depth):
            self.rgb, self.depth = rgb, depth

    class align:
        def __init__(self, to):
            rs.calls.append(("align", to))

        def process(self, fs):
            return types.SimpleNamespace(get_color_frame=lambda: Data(fs.rgb), get_depth_frame=lambda: Data(fs.depth))

    intr = types.SimpleNamespace(fx=600.0, fy=601.0, ppx=319.2, ppy=241.7)
    profile = types.SimpleNamespace(
        get_device=lambda: types.SimpleNamespace(
            first_depth_sensor=lambda: types.SimpleNamespace(get_depth_scale=lambda: 0.00025)
        ),
        get_stream=lambda s: types.SimpleNamespace(
            as_video_stream_profile=lambda: types.SimpleNamespace(get_intrinsics=lambda: intr)
        ),
    )

    class pipeline:
        def start(self, cfg):
            return profile

        def poll_for_frames(self):
            f = frames.pop(0) if frames else None
            return None if f is None else FrameSet(*f)

        def stop(self):
            rs.calls.append(("stop",))

    rs.config, rs.align, rs.pipeline = config, align, pipeline
    return rs


def test_realsense_aligns_depth_scales_it_and_shifts_the_principal_point(monkeypatch):
    from buds.real.realsense import RealSenseCamera

    rgb = np.full((480, 640, 3), 7, np.uint8)
    depth = np.full((480, 640), 4000, np.uint16)  # 4000 * 0.25 mm = 1 m
    rs = fake_pyrealsense2([(rgb, depth), None, None])
    monkeypatch.setitem(sys.modules, "pyrealsense2", rs)
    clock = SimulatedClock()
    cam = RealSenseCamera("overhead", CameraConfig(serial="123"), clock)
    cam.start()
    assert ("device", "123") in rs.calls and ("align", "color") in rs.calls
    K, w, h = cam.intrinsics()
    np.testing.assert_allclose(K, [[600.0, 0, 319.7], [0, 601.0, 242.2], [0, 0, 1]])
    frame = cam.latest()
    assert frame.depth_m.dtype == np.float32 and float(frame.depth_m[0, 0]) == pytest.approx(1.0)
    assert frame.stamp_s == clock.now() and (frame.rgb == 7).all()
    clock.advance(0.5)
    again = cam.latest()  # nothing new: the same frame, which now ages
    assert again.stamp_s == frame.stamp_s and again.index == frame.index


def test_realsense_without_the_sdk_says_how_to_install(monkeypatch):
    from buds.real.realsense import RealSenseCamera

    monkeypatch.setitem(sys.modules, "pyrealsense2", None)
    with pytest.raises(BudsError, match=r"pip install 'buds\[real\]'"):
        RealSenseCamera("overhead", CameraConfig(), SimulatedClock()).start()


def test_recorded_frames_replay_in_time_and_then_go_silent(tmp_path):
    write_camera_json(tmp_path, "cam", np.eye(3), 8, 6, fps=10.0)
    for i in range(3):
        write_frame(tmp_path, "cam", i, np.full((6, 8, 3), i, np.uint8), np.full((6, 8), 0.5, np.float32))
    clock = SimulatedClock()
    cam = RecordedCamera(tmp_path, "cam", clock, loop=False)
    assert cam.latest() is None
    cam.start()
    t0 = clock.now()
    seen = []
    for _ in range(6):
        f = cam.latest()
        seen.append((int(f.rgb[0, 0, 0]), round(f.stamp_s - t0, 3)))
        clock.advance(0.1)
    assert seen[:3] == [(0, 0.0), (1, 0.1), (2, 0.2)]
    assert seen[3:] == [(2, 0.2)] * 3  # the last frame, ageing
    with pytest.raises(ConfigError, match="camera.json"):
        RecordedCamera(tmp_path, "nothing", clock)


def test_run_real_without_ur_rtde_says_how_to_install(tmp_path, monkeypatch, capsys):
    """A real (not dry) run on a machine without the ``[real]`` extra fails with the install command."""
    import json

    from buds.cli.main import main
    from buds.real.calibration_file import CameraCalibration, now_iso, write_calibration
    from buds.real.config import RealConfig

    from .cell import overhead_T

    monkeypatch.setitem(sys.modules, "rtde_control", None)
    monkeypatch.setattr("buds.real.run.load_components", lambda config: None)  # no models needed to fail here
    write_calibration(
        tmp_path / "calibration.json", "overhead", CameraCalibration(overhead_T(), overhead_T(), "left", "t", now_iso())
    )
    (tmp_path / "real.json").write_text(json.dumps(RealConfig().to_dict()))
    rc = main(["run-real", "--config", str(tmp_path / "real.json"), "--yes", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and "ur-rtde is not installed" in err and "buds[real]" in err
