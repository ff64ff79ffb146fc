"""Scheduling of a paced loop's process: waiting, SCHED_FIFO (Linux), the garbage collector.

A loop that sleeps in ``select`` waits for the kernel and, on a virtual machine, for the
hypervisor to wake its CPU up: 40-300 µs typically and milliseconds now and then on the
machine of docs/results.md. ``wait_readable(..., spin=True)`` polls instead and keeps one
CPU busy for it (the ``--busy-poll`` of both commands).

On a loaded machine the normal scheduler can wake a paced loop milliseconds late now and
then; a SCHED_FIFO task preempts every normal one. Needs root or CAP_SYS_NICE.

Python's cyclic garbage collector runs whenever enough objects have been allocated, in
the middle of whatever the loop is doing. In a process that has imported numpy, numba and
pymavlink a full collection takes 30-70 ms (those came at start-up) and a young one
0.05-2 ms: a 20 s real-time flight of the companion had 14 young collections of about
0.07 ms and 2 of generation 1 (0.8 and 1.6 ms) inside its loop. ``PacedCollector`` keeps
the collections but moves them to where the loop has time to spare.
"""

from __future__ import annotations

import argparse
import gc
import os
import select
import time
from collections.abc import Sequence
from typing import Any

#: Between polls a spinning wait lets any other runnable task on its CPU go first, so that on
#: a single CPU it does not hold up the peer it waits for.
_yield = getattr(os, "sched_yield", lambda: None)


def wait_readable(fds: Sequence[Any], timeout: float, spin: bool = False) -> list[Any]:
    """Those of ``fds`` (sockets or descriptors) readable within ``timeout`` s: ``select``
    asleep, or with ``spin`` non-blocking ``select`` calls (yielding the CPU in between)
    until one is readable or the time is up. An error (a closed descriptor) reads as
    nothing readable."""
    timeout = max(timeout, 0.0)
    try:
        if not spin:
            return select.select(fds, [], [], timeout)[0]
        end = time.monotonic() + timeout
        while True:
            readable = select.select(fds, [], [], 0.0)[0]
            if readable or time.monotonic() >= end:
                return readable
            _yield()
    except (OSError, ValueError):
        return []


def use_rt_priority(priority: int) -> str | None:
    """Run this process under SCHED_FIFO ``priority`` (1..99; 0 leaves the normal scheduler):
    None, or the message to show when the kernel refused it."""
    if not priority:
        return None
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (AttributeError, OSError) as exc:
        why = getattr(exc, "strerror", None) or str(exc)
        return f"no SCHED_FIFO priority {priority} ({why}): normal scheduling"
    return None


def add_loop_arguments(parser: argparse.ArgumentParser, waits_for: str) -> None:
    """``--rt-priority N`` and ``--busy-poll``, as both commands take them."""
    parser.add_argument("--rt-priority", type=int, default=0, metavar="N",
                        help="run the loop under SCHED_FIFO priority N (1..99; needs root or "
                             "CAP_SYS_NICE; default 0: the normal scheduler)")  # fmt: skip
    parser.add_argument("--busy-poll", action="store_true",
                        help=f"wait for {waits_for} spinning, not asleep: one CPU busy, the "
                             "wake-up no longer waits for the scheduler")  # fmt: skip


class PacedCollector:
    """The garbage collector off a paced loop's hot path (a context manager).

    On entry: one full collection, then ``gc.freeze()`` (everything alive now - modules,
    compiled code, configuration - is never scanned again) and automatic collection off.
    The loop calls ``idle()`` where it has slack (just after it answered a sample): it runs
    the collection automatic collection would have run by now, of the objects made since.
    On exit the heap is unfrozen and automatic collection restored as it was.
    """

    def __enter__(self) -> PacedCollector:
        self._was_enabled = gc.isenabled()
        gc.collect()
        gc.freeze()
        gc.disable()
        return self

    def __exit__(self, *_exc: object) -> None:
        gc.unfreeze()
        if self._was_enabled:
            gc.enable()

    @staticmethod
    def idle() -> None:
        """Collect what automatic collection would have collected by now (CPython's rule:
        the oldest generation whose count is past its threshold, once gen0's is)."""
        counts, limits = gc.get_count(), gc.get_threshold()
        if counts[0] <= limits[0]:
            return
        gc.collect(2 if counts[2] > limits[2] else 1 if counts[1] > limits[1] else 0)
