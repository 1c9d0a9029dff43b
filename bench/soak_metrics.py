"""The pure parts of ``soak.py``'s figures: the growth of a sampled value from minute 1 to the end
(``growth``), and what the recorder and the policy report on ``/diagnostics`` (``DiagnosticsLog``,
per episode and topic).  Pure stdlib; no ROS import.
"""

from __future__ import annotations

import statistics
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

WARMUP_S = 60.0
WINDOW = 3
"""Samples whose median is compared at each end of the measured span."""
RECORDER_STATUS = "recorder: recording"
POLICY_STATUS = "policy: behaviour-cloning policy"


def growth(
    times: Sequence[float],
    values: Sequence[float],
    start_s: float = WARMUP_S,
    window: int = WINDOW,
    summary: Callable[[list[float]], float] = statistics.median,
) -> float:
    """Relative growth of ``values`` from ``start_s`` on: ``summary`` (the median; the max for
    counts that step by one, such as the recorder's open bag file) of the last ``window``
    samples over that of the first ``window`` samples at or after ``start_s``, minus 1.
    ValueError when fewer than ``2 * window`` samples lie at or after ``start_s``."""
    kept = [v for t, v in zip(times, values, strict=True) if t >= start_s]
    if len(kept) < 2 * window:
        raise ValueError(f"{len(kept)} samples from {start_s:.0f} s on; growth needs {2 * window}")
    first, last = summary(kept[:window]), summary(kept[-window:])
    if first <= 0:
        raise ValueError(f"the value at {start_s:.0f} s is {first}: growth is undefined")
    return last / first - 1.0


# -- what the recorder and the policy report on /diagnostics ------------------------------------


@dataclass
class DiagnosticsLog:
    """Per episode and topic, the largest dropped / lost counts the recorder reported (they only
    grow within an episode and restart at 0 with the next), and the policy's counters."""

    recorder_reports: int = 0
    policy_reports: int = 0
    dropped: dict[tuple[str, str], int] = field(default_factory=dict)
    lost: dict[tuple[str, str], int] = field(default_factory=dict)
    written: dict[tuple[str, str], int] = field(default_factory=dict)
    policy: dict[str, str] = field(default_factory=dict)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def note(self, name: str, level: int, values: dict[str, str]) -> None:
        with self.lock:
            if name == RECORDER_STATUS:
                self.recorder_reports += 1
                episode = values.get("episode", "-")
                if episode == "-":
                    return
                for key, value in values.items():
                    kind, _, topic = key.partition(" ")
                    table = {"dropped": self.dropped, "lost_dds": self.lost, "written": self.written}.get(kind)
                    if table is not None and topic:
                        k = (episode, topic)
                        table[k] = max(table.get(k, 0), int(value))
            elif name == POLICY_STATUS:
                self.policy_reports += 1
                self.policy = dict(values)

    def per_topic(self, table: dict[tuple[str, str], int]) -> dict[str, int]:
        with self.lock:
            out: dict[str, int] = {}
            for (_, topic), n in table.items():
                out[topic] = out.get(topic, 0) + n
            return out
