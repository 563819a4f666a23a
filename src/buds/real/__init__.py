"""The real-robot path: two UR arms (ur-rtde) with Robotiq grippers and RealSense cameras behind the runtime's
``BimanualRobot`` interface, safety on by default; see docs/real.md.

Modules import no vendor SDK until they connect to hardware. The pieces: :mod:`~buds.real.config` and
:mod:`~buds.real.limits` (the one config file), :mod:`~buds.real.safety` and :mod:`~buds.real.gate` (the checks),
:mod:`~buds.real.ur_arm` and :mod:`~buds.real.robot` (the backend), :mod:`~buds.real.fake_rtde` (the fake
controller), :mod:`~buds.real.cameras`, :mod:`~buds.real.realsense`, :mod:`~buds.real.recorded`,
:mod:`~buds.real.session` and :mod:`~buds.real.run` (``buds run-real``), :mod:`~buds.real.calibration` and
:mod:`~buds.real.calibrate_run` (``buds calibrate``), :mod:`~buds.real.annotation_store` and
:mod:`~buds.real.annotation_server` (``buds annotate``), :mod:`~buds.real.spacemouse` (``buds teleop``).
"""
