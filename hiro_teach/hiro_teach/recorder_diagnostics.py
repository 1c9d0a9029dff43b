"""The recorder's health for ``/diagnostics``: a stats snapshot and its OK/WARN/ERROR (pure)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class RecorderStats:
    """A snapshot of the recorder for its ``/diagnostics`` (see :meth:`Recorder.stats`).

    Counts are of the open episode (or the last one when idle); ``received`` counts every
    message offered while recording (written + dropped + still queued).
    """

    state: str  # "idle" | "recording"
    episode: int | None
    queue_depth: int
    queue_capacity: int
    received: dict[str, int]
    written: dict[str, int]
    dropped: dict[str, int]
    lost: dict[str, int]
    bytes_written: int
    write_rate_msg_s: float  # messages written per second since the previous snapshot
    write_rate_bytes_s: float
    last_flush_age_s: float | None  # None when no episode is open
    flush_period_s: float
    error: str  # the last write error ("" = none)
    disk_full: bool
    max_wakeup_delay_s: float = 0.0
    """The longest the writer thread woke up late from a short sleep in this episode (s): how
    long this process was descheduled.  A stall longer than a publisher's history (depth /
    rate) loses reliable messages in DDS; see ``messages_lost_dds``."""


OK, WARN, ERROR = 0, 1, 2
"""``diagnostic_msgs/DiagnosticStatus`` levels (bytes 0/1/2), without importing the message."""


def diagnostic_values(stats: RecorderStats, cpu_fraction: float | None) -> tuple[int, str, dict[str, str]]:
    """The recorder's health as ``(level, message, key/values)`` for ``/diagnostics``.

    ERROR: a write error or a full disk (the episode was aborted).  WARN: any message dropped
    by the recorder's queue or reported lost by DDS, or (while recording) a flush older than
    2 x ``flush_period_s`` (the writer thread is stuck or the disk is slow).  ``cpu_fraction``:
    the process's CPU use since the previous report, in cores (1.0 = one core busy).
    """
    dropped, lost = sum(stats.dropped.values()), sum(stats.lost.values())
    episode = "-" if stats.episode is None else str(stats.episode)
    values: dict[str, str] = {
        "state": stats.state,
        "episode": episode,
        "queue_depth": str(stats.queue_depth),
        "queue_capacity": str(stats.queue_capacity),
        "messages_received": str(sum(stats.received.values())),
        "messages_written": str(sum(stats.written.values())),
        "messages_dropped": str(dropped),
        "messages_lost_dds": str(lost),
        "bytes_written": str(stats.bytes_written),
        "write_rate_msg_s": f"{stats.write_rate_msg_s:.1f}",
        "write_rate_mb_s": f"{stats.write_rate_bytes_s / 1e6:.3f}",
        "last_flush_age_s": "-" if stats.last_flush_age_s is None else f"{stats.last_flush_age_s:.3f}",
        "flush_period_s": f"{stats.flush_period_s:g}",
        "cpu_percent": "-" if cpu_fraction is None else f"{cpu_fraction * 100:.1f}",
        "max_wakeup_delay_s": f"{stats.max_wakeup_delay_s:.3f}",
        "error": stats.error or "none",
    }
    for topic in sorted(set(stats.received) | set(stats.written) | set(stats.dropped) | set(stats.lost)):
        values[f"written {topic}"] = str(stats.written.get(topic, 0))
        values[f"dropped {topic}"] = str(stats.dropped.get(topic, 0))
        values[f"lost_dds {topic}"] = str(stats.lost.get(topic, 0))
    stale = (
        stats.state == "recording"
        and stats.last_flush_age_s is not None
        and stats.last_flush_age_s > 2 * stats.flush_period_s
    )
    if stats.error:
        level = ERROR
        message = ("disk full: " if stats.disk_full else "write error: ") + stats.error
    elif dropped or lost or stale:
        level = WARN
        parts = []
        if dropped:
            parts.append(f"{dropped} dropped (queue full)")
        if lost:
            parts.append(f"{lost} lost in DDS")
        if stale:
            parts.append(f"last flush {stats.last_flush_age_s:.2f} s ago (> 2 x {stats.flush_period_s:g} s)")
        message = f"{stats.state} episode {episode}: " + ", ".join(parts)
    else:
        level = OK
        message = f"recording episode {episode}" if stats.state == "recording" else "idle"
    return level, message, values
