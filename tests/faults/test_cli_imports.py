"""The command line builds its parser, and prints every command's help, without importing torch: a model loads
only in a command that trains or evaluates (``buds --help`` took 2.3 s of CPU when it imported torch)."""

from __future__ import annotations

import subprocess
import sys


def _modules_after(code: str) -> set[str]:
    code += "\nimport sys\nprint(' '.join(m for m in ('torch', 'ray') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    return set(out.split())


def test_the_parser_and_the_configs_load_without_torch():
    code = "from buds.cli.main import build_parser\nbuild_parser()\nimport buds.training, buds.evaluation.methods"
    assert _modules_after(code) == set()


def test_a_training_name_imports_torch_when_it_is_used():
    assert _modules_after("import buds.training\nbuds.training.load_model") == {"torch"}
