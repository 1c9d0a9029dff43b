"""Step- and sine-tracking figures of a joint trajectory (pure).

Shared by the driver's end-to-end tests and the simulator's, so that "the same step-response test"
computes the same numbers against the emulator-backed driver and against the simulator.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt


def step_metrics(
    t: npt.ArrayLike,
    y: npt.ArrayLike,
    y0: float,
    y1: float,
    band_rad: float = math.radians(2.0),
    steady_window_s: float = 1.0,
) -> dict[str, float]:
    """Figures of a step ``y0 -> y1`` (rad) from samples ``y`` at times ``t`` (s, from the step).

    ``steady_error_deg``: mean |y - y1| over the last ``steady_window_s``;
    ``overshoot_pct``: largest excursion beyond ``y1`` in % of the step;
    ``settling_time_s``: time of the last entry into ``y1 +- band_rad`` (inf if never inside).
    """
    t = np.asarray(t, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if t.size == 0 or t.shape != y.shape:
        raise ValueError(f"need equally long, non-empty t and y, got {t.shape} and {y.shape}")
    if y1 == y0:
        raise ValueError("a step needs y1 != y0")
    e = y - y1
    steady = float(np.mean(np.abs(e[t >= t[-1] - steady_window_s])))
    direction = math.copysign(1.0, y1 - y0)
    overshoot = max(0.0, float(np.max(e * direction))) / abs(y1 - y0) * 100.0
    outside = np.flatnonzero(np.abs(e) > band_rad)
    if not outside.size:
        settle = 0.0
    elif outside[-1] + 1 < t.size:
        settle = float(t[outside[-1] + 1] - t[0])
    else:
        settle = math.inf
    return {"steady_error_deg": math.degrees(steady), "overshoot_pct": overshoot, "settling_time_s": settle}


def sine_metrics(
    t: npt.ArrayLike,
    y: npt.ArrayLike,
    offset: float,
    amplitude: float,
    freq_hz: float,
    skip_s: float = 2.0,
    max_lag_s: float = 1.0,
) -> dict[str, float]:
    """RMS error (deg) against ``offset + amplitude sin(2 pi f t)`` after ``skip_s``, and the
    time lag (s) that best explains the response."""
    t = np.asarray(t, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    late = t > skip_s
    if not late.any():
        raise ValueError(f"no samples after skip_s={skip_s}")

    def ref(delay: float) -> np.ndarray:
        return offset + amplitude * np.sin(2 * math.pi * freq_hz * (t[late] - delay))

    rms = math.degrees(float(np.sqrt(np.mean((y[late] - ref(0.0)) ** 2))))
    lags = np.arange(0.0, max_lag_s, 0.005)
    lag = float(min(lags, key=lambda d: float(np.mean((y[late] - ref(d)) ** 2))))
    rms_lagged = math.degrees(float(np.sqrt(np.mean((y[late] - ref(lag)) ** 2))))
    return {"rms_error_deg": rms, "lag_s": lag, "rms_error_after_lag_deg": rms_lagged}
