"""/proc sampling of process groups (pure stdlib, Linux): what ``soak.py`` and ``bench_teach.py``
read of the nodes they launch.

``Usage`` / ``sample_group``: resident memory, open fds, threads and processes of a group (the
soak's growth figures); ``group_cpu_s``: the CPU seconds of a group (the recorder's CPU use).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Usage:
    """One sample of a process group: resident memory (bytes), open fds, threads, processes."""

    rss: int
    fds: int
    threads: int
    processes: int


def sample_group(pgid: int) -> Usage:
    """Sum of VmRSS, open fds and threads over the processes of group ``pgid`` (a launched node
    and any interpreter it re-ran), from /proc."""
    rss = fds = threads = n = 0
    for entry in filter(str.isdigit, os.listdir("/proc")):
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
            if int(stat[stat.rindex(")") + 2 :].split()[2]) != pgid:  # pgrp, after "pid (comm) "
                continue
            status = Path(f"/proc/{entry}/status").read_text()
            n_fds = len(os.listdir(f"/proc/{entry}/fd"))
        except OSError:  # exited between listing and reading
            continue
        values = dict(line.split(":", 1) for line in status.splitlines() if ":" in line)
        rss += int(values.get("VmRSS", "0 kB").split()[0]) * 1024
        threads += int(values["Threads"])
        fds += n_fds
        n += 1
    return Usage(rss, fds, threads, n)


def group_cpu_s(pgid: int) -> float:
    """utime + stime (s) of every live process in process group ``pgid``."""
    tick = os.sysconf("SC_CLK_TCK")
    total = 0.0
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            fields = Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == pgid:
            total += (int(fields[11]) + int(fields[12])) / tick
    return total
