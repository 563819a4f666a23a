"""The real-robot path imports its vendor SDKs only when it connects to hardware: ``import buds`` and every
``buds.real`` module work without the ``[real]`` extra, and ``buds.real`` never imports the simulator itself."""

from __future__ import annotations

import ast
import pkgutil
import subprocess
import sys
from pathlib import Path

import buds.real

VENDOR = ("rtde_control", "rtde_receive", "pyrealsense2", "pyspacemouse", "cv2")


def test_importing_every_real_module_loads_no_vendor_sdk():
    modules = [f"buds.real.{m.name}" for m in pkgutil.iter_modules(buds.real.__path__)]
    code = "import sys, importlib\n" + "".join(f"importlib.import_module({m!r})\n" for m in modules)
    code += f"print(sorted(m for m in {VENDOR!r} if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
    assert len(modules) > 20


def test_buds_real_does_not_import_the_simulator():
    for path in Path(buds.real.__path__[0]).glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            assert not [n for n in names if n == "buds.sim" or n.startswith("buds.sim.")], path.name
