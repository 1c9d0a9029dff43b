"""Loss injection for ``bench_teach.py``: starve the recorder of CPU (cgroup v1 quota) or stop it
(SIGSTOP) periodically, to find where messages are lost.
"""

from __future__ import annotations

import os
import signal
import threading
import time
from pathlib import Path

CGROUP_CPU = Path("/sys/fs/cgroup/cpu")


def limit_cpu(pid: int, fraction: float, period_ms: int) -> Path:
    """Put process ``pid`` (all its threads) in a cgroup-v1 CPU quota: ``fraction`` of one core
    per ``period_ms`` (needs root).  A throttled process is descheduled for the rest of each
    period, which reproduces a recorder starved of CPU without loading the shared machine."""
    group = CGROUP_CPU / f"bench_teach_{os.getpid()}"
    group.mkdir(exist_ok=True)
    (group / "cpu.cfs_period_us").write_text(str(period_ms * 1000))
    (group / "cpu.cfs_quota_us").write_text(str(int(fraction * period_ms * 1000)))
    (group / "cgroup.procs").write_text(str(pid))
    return group


def cgroup_throttled(group: Path | None) -> str:
    if group is None:
        return ""
    stat = dict(line.split() for line in (group / "cpu.stat").read_text().splitlines() if len(line.split()) == 2)
    return (
        f"throttled in {stat.get('nr_throttled', '?')} of {stat.get('nr_periods', '?')} "
        f"periods, {int(stat.get('throttled_time', 0)) / 1e9:.1f} s in total"
    )


def release_cgroup(group: Path | None) -> None:
    if group is None:
        return
    try:
        for pid in (group / "cgroup.procs").read_text().split():
            try:
                (CGROUP_CPU / "cgroup.procs").write_text(pid)
            except OSError:
                pass
        group.rmdir()
    except OSError:
        pass


class Staller:
    """Stop process ``pid`` (SIGSTOP) for ``stall_s`` every ``every_s``, then SIGCONT: the
    recorder descheduled as a whole (DDS threads included) the way a loaded machine does."""

    def __init__(self, pid: int, stall_s: float, every_s: float) -> None:

        self.pid, self.stall_s, self.every_s, self.count = pid, stall_s, every_s, 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(self.every_s - self.stall_s):
            os.kill(self.pid, signal.SIGSTOP)
            time.sleep(self.stall_s)
            os.kill(self.pid, signal.SIGCONT)
            self.count += 1

    def close(self) -> None:
        self._stop.set()
        self._thread.join()
        os.kill(self.pid, signal.SIGCONT)
