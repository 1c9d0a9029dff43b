"""Is an episode's camera stream fit to train on?  Dropped frames and timing skew (pure numpy).

Two bounds, checked per episode before its frames enter a dataset:

``MAX_DROPPED_FRACTION`` (5 %) and ``MAX_FRAME_GAP_S`` (0.5 s)
    The camera runs at ``CAMERA_RATE_HZ``; a gap between consecutive frame stamps of more than
    1.5 periods counts ``round(gap / period) - 1`` dropped frames.  More than 5 % dropped, or a
    single gap over 0.5 s (the policy node's stale timeout: the policy would have stopped), and
    the episode is refused: its labels step over motion the model never sees.
``MAX_SKEW_S`` (0.25 s, about 4 camera periods)
    For each camera frame, its delay (receive time - header stamp) minus the joint states'
    delay at the same stamp (interpolated); the skew is the median over the frames.  A camera
    whose stamps run behind or ahead of the joint clock (or whose images arrive consistently
    later than the joint states they are paired with) shows as that offset; a clock that
    drifts against the receiver (the simulator's ``fast`` mode) cancels out, and the median
    ignores transient queueing.  Frames are paired with the joint positions at their header
    stamps, so a camera on another clock pairs images with another moment's pose: refused.  The
    bound leaves twice the largest skew measured on good recordings of the loaded 2-core
    machine (118 ms, rendering latency) and still catches a camera whose stamps are off by more
    than about 4 frames.

``check`` returns a ``Quality`` whose ``problems`` is empty when the episode passes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hiro_msgs_py.tasks import CAMERA_RATE_HZ

MAX_DROPPED_FRACTION = 0.05
MAX_FRAME_GAP_S = 0.5
MAX_SKEW_S = 0.25


@dataclass(frozen=True)
class Quality:
    frames: int
    dropped: int
    max_gap_s: float
    skew_s: float
    problems: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, object]:
        return {
            "frames": self.frames,
            "dropped": self.dropped,
            "max_gap_s": round(self.max_gap_s, 4),
            "skew_s": round(self.skew_s, 4),
            "problems": list(self.problems),
        }


def dropped_frames(frame_stamp_ns: np.ndarray, rate_hz: float = CAMERA_RATE_HZ) -> tuple[int, float]:
    """``(dropped frames, largest gap s)`` of frame stamps ``(F,)`` at ``rate_hz``."""
    stamps = np.sort(np.asarray(frame_stamp_ns, dtype=np.int64))
    if stamps.size < 2:
        return 0, 0.0
    gaps = np.diff(stamps) * 1e-9
    period = 1.0 / rate_hz
    missing = np.where(gaps > 1.5 * period, np.rint(gaps / period) - 1, 0)
    return int(missing.sum()), float(gaps.max())


def skew_s(
    frame_stamp_ns: np.ndarray, frame_log_ns: np.ndarray, joint_stamp_ns: np.ndarray, joint_log_ns: np.ndarray
) -> float:
    """Median over camera frames of (frame delay - joint-state delay at the frame's stamp), s;
    0 without stamped frames and joint states."""
    fs, fl = np.asarray(frame_stamp_ns, dtype=np.int64), np.asarray(frame_log_ns, dtype=np.int64)
    js, jl = np.asarray(joint_stamp_ns, dtype=np.int64), np.asarray(joint_log_ns, dtype=np.int64)
    fk, jk = fs > 0, js > 0
    if not fk.any() or not jk.any():
        return 0.0
    order = np.argsort(js[jk], kind="stable")
    j_stamp, j_delay = js[jk][order], (jl[jk] - js[jk])[order]
    delay = (fl[fk] - fs[fk]) - np.interp(fs[fk], j_stamp, j_delay.astype(np.float64))
    return float(np.median(delay) * 1e-9)


def check(
    frame_stamp_ns: np.ndarray,
    frame_log_ns: np.ndarray,
    joint_stamp_ns: np.ndarray,
    joint_log_ns: np.ndarray,
    rate_hz: float = CAMERA_RATE_HZ,
) -> Quality:
    """The episode's dropped frames, largest gap and camera-vs-joint skew, with the bounds
    it breaks (each as a sentence with the measured value and the bound)."""
    dropped, max_gap = dropped_frames(frame_stamp_ns, rate_hz)
    frames = int(np.asarray(frame_stamp_ns).size)
    skew = skew_s(frame_stamp_ns, frame_log_ns, joint_stamp_ns, joint_log_ns)
    problems = []
    expected = frames + dropped
    if expected and dropped / expected > MAX_DROPPED_FRACTION:
        problems.append(
            f"{dropped} of {expected} camera frames dropped ({dropped / expected:.1%} > {MAX_DROPPED_FRACTION:.0%})"
        )
    if max_gap > MAX_FRAME_GAP_S:
        problems.append(f"a {max_gap:.2f} s gap between camera frames (> {MAX_FRAME_GAP_S} s)")
    if abs(skew) > MAX_SKEW_S:
        problems.append(
            f"camera stamps skewed {skew * 1e3:+.0f} ms against joint_states (bound {MAX_SKEW_S * 1e3:.0f} ms)"
        )
    return Quality(frames, dropped, max_gap, skew, problems)
