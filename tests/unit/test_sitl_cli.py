"""Command-line errors exit 2 with a message, never a traceback."""

from __future__ import annotations

import pytest

from sitl_mock.cli import main
from sitl_mock.process import MockProcess


def test_bad_period_and_links_exit_2(capsys):
    assert main(["--period", "0.0015"]) == 2
    assert main(["--api", "bogus:1:2"]) == 2
    assert main(["--config", "/nonexistent/world.yaml"]) == 2
    err = capsys.readouterr().err
    assert "period" in err and "bad connection string" in err and "cannot read config" in err


def test_bad_rt_priority_exits_2(capsys):
    assert main(["--rt-priority", "100"]) == 2
    assert "--rt-priority" in capsys.readouterr().err


def test_a_mock_child_that_exits_is_reported_with_its_message():
    """``MockProcess`` sees a child that exits at once, with its exit code and stderr,
    rather than waiting out the ready timeout (long: a first start compiles the plant)."""
    with pytest.raises(RuntimeError, match=r"sitl-mock exited \(2\): .*--rt-priority"):
        MockProcess("--rt-priority", "100", gcs=False)
