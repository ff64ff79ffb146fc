"""``OutputReader``: a child's lines, none lost in a burst, and a chatty child never blocks."""

from __future__ import annotations

import subprocess
import sys

from sitl_mock.process import OutputReader


def child(code: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def test_lines_written_in_one_burst_are_all_handed_out():
    # One write of three lines, then silence: a select + readline loop sees only the first.
    proc = child("import sys, time; sys.stdout.write('a\\nb\\nflying: x\\n'); "
                 "sys.stdout.flush(); time.sleep(3)")  # fmt: skip
    try:
        out = OutputReader(proc.stdout)
        assert [out.next_line(2.0) for _ in range(3)] == ["a", "b", "flying: x"]
        assert out.next_line(0.1) is None  # nothing more yet: a timeout, not an end
        assert not out.closed
    finally:
        proc.kill()
        proc.wait(10)


def test_a_child_writing_more_than_a_pipe_holds_is_not_blocked():
    proc = child("import sys; [print('x' * 99, file=sys.stderr) for _ in range(5000)]")
    err = OutputReader(proc.stderr)
    try:
        assert proc.wait(20) == 0  # 500 kB of stderr: blocks for ever if nobody reads it
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
    err.join(5.0)
    assert err.closed and len(err.lines) == 5000
    assert err.text().count("\n") == 5000
    assert err.next_line(0.0) == "x" * 99
