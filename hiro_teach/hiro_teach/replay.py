"""Replay's pure part: the command schedule and the tracking error (no rclpy)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hiro_msgs_py.joints import JOINT_NAMES, NUM_JOINTS


def schedule_s(log_time_ns: np.ndarray, rate: float) -> np.ndarray:
    """``(N,)`` send times (s, from the first sample) for ``rate`` x the original speed."""
    if not rate > 0:
        raise ValueError(f"rate must be > 0, got {rate}")
    t = np.asarray(log_time_ns, dtype=np.int64)
    return (t - t[0]) / 1e9 / rate if t.size else np.zeros(0)


@dataclass(frozen=True)
class TrackingError:
    """Per-joint tracking error (degrees) between recorded and replayed positions.

    ``rms_deg``/``max_deg``: ``(15,)`` canonical order.  ``lag_s``: the delay of the replayed
    motion that minimises the overall RMS (searched in [0, max_lag_s]); ``rms_lag_deg`` is the
    per-joint RMS at that lag.  ``samples``: the recorded samples compared.
    """

    rms_deg: np.ndarray
    max_deg: np.ndarray
    lag_s: float
    rms_lag_deg: np.ndarray
    samples: int

    def table(self) -> str:
        lines = [f"{'joint':<20}{'rms deg':>9}{'max deg':>9}{'rms@lag':>9}"]
        for i, name in enumerate(JOINT_NAMES):
            lines.append(f"{name:<20}{self.rms_deg[i]:>9.2f}{self.max_deg[i]:>9.2f}{self.rms_lag_deg[i]:>9.2f}")
        lines.append(
            f"{'all':<20}{float(np.sqrt(np.nanmean(self.rms_deg**2))):>9.2f}"
            f"{float(np.nanmax(self.max_deg)):>9.2f}"
            f"{float(np.sqrt(np.nanmean(self.rms_lag_deg**2))):>9.2f}"
            f"   (lag {self.lag_s * 1e3:.0f} ms, {self.samples} samples)"
        )
        return "\n".join(lines)

    def as_dict(self) -> dict[str, object]:
        return {
            "samples": self.samples,
            "lag_s": self.lag_s,
            "joints": {
                name: {
                    "rms_deg": float(self.rms_deg[i]),
                    "max_deg": float(self.max_deg[i]),
                    "rms_at_lag_deg": float(self.rms_lag_deg[i]),
                }
                for i, name in enumerate(JOINT_NAMES)
            },
        }


def _interp(t_src: np.ndarray, q_src: np.ndarray, t: np.ndarray) -> np.ndarray:
    out = np.empty((t.size, NUM_JOINTS))
    for j in range(NUM_JOINTS):
        out[:, j] = np.interp(t, t_src, q_src[:, j])
    return out


def tracking_error(
    rec_t_s: np.ndarray, rec_q: np.ndarray, rep_t_s: np.ndarray, rep_q: np.ndarray, *, max_lag_s: float = 0.5
) -> TrackingError:
    """Compare recorded ``(N, 15)`` radians at ``rec_t_s`` with replayed ``(M, 15)`` at
    ``rep_t_s`` (both s on the replay's time axis: sample i was commanded at ``rec_t_s[i]``).

    Raises ValueError when the replayed motion does not cover the recording.
    """
    if rep_t_s.size < 2:
        raise ValueError("no replayed joint states received")
    inside = (rec_t_s >= rep_t_s[0]) & (rec_t_s <= rep_t_s[-1] - max_lag_s)
    if inside.sum() < 2:
        inside = (rec_t_s >= rep_t_s[0]) & (rec_t_s <= rep_t_s[-1])
    if inside.sum() < 2:
        raise ValueError("replayed joint states do not overlap the recording")
    t, q = rec_t_s[inside], rec_q[inside]
    err = np.degrees(_interp(rep_t_s, rep_q, t) - q)
    rms = np.sqrt(np.nanmean(err**2, axis=0))
    best_lag, best_rms, best_all = 0.0, rms, float(np.sqrt(np.nanmean(err**2)))
    for lag in np.arange(0.01, max_lag_s + 1e-9, 0.01):
        e = np.degrees(_interp(rep_t_s, rep_q, t + lag) - q)
        total = float(np.sqrt(np.nanmean(e**2)))
        if total < best_all:
            best_lag, best_rms, best_all = float(lag), np.sqrt(np.nanmean(e**2, axis=0)), total
    return TrackingError(rms, np.nanmax(np.abs(err), axis=0), best_lag, best_rms, int(t.size))
