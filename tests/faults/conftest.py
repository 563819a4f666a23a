"""Helpers of the fault-injection suite: run ``buds`` as a user would and check it fails cleanly."""

from __future__ import annotations

import pytest

from buds.cli.main import main


@pytest.fixture
def fails_cleanly(capsys):
    """``fails_cleanly(*argv, expect=...)``: run ``buds argv`` in this process; assert exit 2 and one stderr line
    that contains every ``expect`` word and no traceback; return that line."""

    def run(*argv: str, expect: tuple[str, ...] = ()) -> str:
        status = main([str(a) for a in argv])
        captured = capsys.readouterr()
        err = captured.err.strip()
        assert status == 2, (status, captured.out[-2000:], err)
        assert "Traceback" not in err and len(err.splitlines()) == 1, err
        for word in expect:
            assert word in err, (word, err)
        return err

    return run
