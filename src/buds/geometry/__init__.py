"""Geometry shared by the simulator and the real robot: pinhole cameras (project, deproject) and rotations."""
