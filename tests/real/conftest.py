import pytest

from .cell import Cell


@pytest.fixture
def cell(tmp_path):
    """A connected fake cell (two fake URs, recorded frames, calibration)."""
    return Cell(tmp_path)
