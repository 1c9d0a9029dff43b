"""Per-episode statistics for the ``episodes`` table and CSV export (pure, no rclpy)."""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

import numpy as np

from hiro_msgs_py import topics as T
from hiro_msgs_py.joints import JOINT_NAMES
from hiro_teach.bag_io import Episode

GAP_FACTOR = 3.0
"""A gap is an interval longer than GAP_FACTOR times the topic's median interval."""


@dataclass(frozen=True)
class TopicStats:
    """Receive-time statistics of one topic: count, mean rate (Hz), longest gap (s), gaps."""

    topic: str
    count: int
    rate_hz: float
    max_gap_s: float
    gaps: int


def topic_stats(topic: str, log_times_ns: np.ndarray) -> TopicStats:
    n = int(log_times_ns.shape[0])
    if n < 2:
        return TopicStats(topic, n, 0.0, 0.0, 0)
    dt = np.diff(np.sort(log_times_ns)) / 1e9
    span = float(dt.sum())
    median = float(np.median(dt))
    gaps = int(np.count_nonzero(dt > GAP_FACTOR * median)) if median > 0 else 0
    return TopicStats(topic, n, (n - 1) / span if span > 0 else 0.0, float(dt.max()), gaps)


def nearest_skew_s(a_ns: np.ndarray, b_ns: np.ndarray) -> np.ndarray:
    """For each time in ``a_ns`` the signed offset (s) to the nearest time in ``b_ns``."""
    if a_ns.size == 0 or b_ns.size == 0:
        return np.zeros(0)
    b = np.sort(b_ns)
    idx = np.clip(np.searchsorted(b, a_ns), 1, b.size - 1) if b.size > 1 else np.zeros(a_ns.size, dtype=int)
    if b.size == 1:
        gaps: np.ndarray = (a_ns - b[0]) / 1e9
        return gaps
    left, right = b[idx - 1], b[idx]
    nearest = np.where(np.abs(a_ns - left) <= np.abs(right - a_ns), left, right)
    offsets: np.ndarray = (a_ns - nearest) / 1e9
    return offsets


@dataclass(frozen=True)
class EpisodeSummary:
    """One row of the ``episodes`` table.

    ``skew_median_ms``/``skew_max_ms``: for each camera frame, the offset between its header
    stamp and the nearest joint state's header stamp (NaN without both topics).
    """

    name: str
    duration_s: float
    task: str
    success: str
    recovered: bool
    topics: list[TopicStats]
    skew_median_ms: float
    skew_max_ms: float


def summarise(ep: Episode, camera: str = T.CAMERA_IMAGE, joints: str = T.JOINT_STATES) -> EpisodeSummary:
    stats = [topic_stats(name, ep.log_times(name)) for name in sorted(ep.topics)]
    skew_med = skew_max = float("nan")
    cam, js = ep.topic_info(camera), ep.topic_info(joints)
    if cam and js and cam.count and js.count:
        skew = np.abs(nearest_skew_s(ep.header_stamps(camera), ep.header_stamps(joints))) * 1e3
        skew_med, skew_max = float(np.median(skew)), float(skew.max())
    return EpisodeSummary(
        ep.path.name, ep.duration_s, ep.metadata.task, ep.metadata.success, ep.recovered, stats, skew_med, skew_max
    )


def format_table(rows: list[EpisodeSummary]) -> str:
    """A plain-text table: one line per episode, then one indented line per topic."""
    lines = [f"{'episode':<14}{'duration':>10}  {'task':<14}{'success':<9}{'skew cam-js (median/max ms)':<28}"]
    for row in rows:
        skew = "-" if np.isnan(row.skew_median_ms) else f"{row.skew_median_ms:.1f}/{row.skew_max_ms:.1f}"
        flag = " (recovered)" if row.recovered else ""
        lines.append(f"{row.name:<14}{row.duration_s:>9.2f}s  {row.task or '-':<14}{row.success:<9}{skew:<28}{flag}")
        for t in row.topics:
            lines.append(
                f"    {t.topic:<26}{t.count:>8} msgs {t.rate_hz:>8.1f} Hz  "
                f"max gap {t.max_gap_s * 1e3:>7.1f} ms  gaps {t.gaps}"
            )
    return "\n".join(lines)


def export_joint_csv(ep: Episode, out: TextIO, topic: str = T.JOINT_STATES) -> int:
    """Write ``topic``'s joint states as CSV; return the number of rows.

    Columns: ``log_time_ns, stamp_ns``, then ``pos_<joint>`` (rad) for the 15 joints in
    canonical order, then ``vel_<joint>`` (rad/s) and ``eff_<joint>`` when recorded.
    """
    traj = ep.joint_trajectory(topic)
    header = ["log_time_ns", "stamp_ns", *(f"pos_{j}" for j in JOINT_NAMES)]
    blocks = [traj.position]
    if traj.velocity is not None:
        header += [f"vel_{j}" for j in JOINT_NAMES]
        blocks.append(traj.velocity)
    if traj.effort is not None:
        header += [f"eff_{j}" for j in JOINT_NAMES]
        blocks.append(traj.effort)
    writer = csv.writer(out)
    writer.writerow(header)
    values = np.hstack(blocks) if blocks else np.zeros((len(traj), 0))
    for i in range(len(traj)):
        writer.writerow([int(traj.log_time_ns[i]), int(traj.stamp_ns[i]), *(repr(float(v)) for v in values[i])])
    return len(traj)


def default_csv_path(bag_dir: Path, topic: str) -> Path:
    return bag_dir.parent / f"{bag_dir.name}_{topic.strip('/').replace('/', '_')}.csv"
