"""The robot-independent runtime (Algorithm 1, the robot interface, role motions, command checks, monitoring) needs
nothing of the simulator, so a real-robot backend can use it as is; only the simulator adapters import ``sim``."""

from __future__ import annotations

import ast
from pathlib import Path

import buds.runtime

ROBOT_INDEPENDENT = ("arms", "roles", "interface", "loop", "guard", "monitor", "direct")


def _runtime_imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):  # imports only for type checkers do not run
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            node.body = []
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            found.add(node.module)
        elif isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
    return found


def test_the_robot_independent_runtime_imports_no_simulator():
    folder = Path(buds.runtime.__file__).parent
    for name in ROBOT_INDEPENDENT:
        imported = _runtime_imports(folder / f"{name}.py")
        assert not [m for m in imported if m == "buds.sim" or m.startswith(("buds.sim.", "mujoco"))], (name, imported)
