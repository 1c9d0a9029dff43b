"""Optional real-time scheduling of the calling thread (pure, Linux)."""

from __future__ import annotations

import os


def set_thread_priority(priority: int) -> str | None:
    """Give the calling thread SCHED_FIFO ``priority`` (1..99); 0 leaves it alone.

    Returns None on success (or for 0), else why it was not possible (no CAP_SYS_NICE /
    rtprio limit, or not Linux) -- the caller logs it and runs on normally.
    """
    if priority <= 0:
        return None
    if not hasattr(os, "sched_setscheduler"):
        return "real-time scheduling is not available on this platform"
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(min(int(priority), 99)))
    except OSError as err:
        return f"cannot set SCHED_FIFO priority {priority}: {err}"
    return None
