"""Real-time scheduling of this process (Linux SCHED_FIFO), for paced loops.

On a loaded machine the normal scheduler can wake a paced loop milliseconds late now and
then; a SCHED_FIFO task preempts every normal one. Needs root or CAP_SYS_NICE.
"""

from __future__ import annotations

import os


def use_rt_priority(priority: int) -> str | None:
    """Run this process under SCHED_FIFO ``priority`` (1..99): None, or why it was refused."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (AttributeError, OSError) as exc:
        return getattr(exc, "strerror", None) or str(exc)
    return None
