"""Joint position limits of the 15 actuated joints (pure).

The single source of truth is hiro_kinematics' hand description; this module asks it first and
falls back to the paper's ranges (MCP pitch and PIP 0..90 deg, MCP roll 40 deg in total, i.e.
-20..20 deg) only where hiro_kinematics is not installed, so the driver still runs alone.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import numpy.typing as npt
from hiro_msgs_py.joints import FINGER_JOINT_TYPES, JOINT_NAMES, NUM_JOINTS

from hiro_driver.errors import ConfigError

_PAPER_RANGE_DEG = {"mcp_roll": (-20.0, 20.0), "mcp_pitch": (0.0, 90.0), "pip": (0.0, 90.0)}


@dataclass(frozen=True)
class JointLimits:
    """Lower and upper limit per joint: ``(15,)`` float64 radians, canonical order."""

    lower: np.ndarray
    upper: np.ndarray
    source: str = "arguments"

    def __post_init__(self) -> None:
        lo = np.asarray(self.lower, dtype=np.float64).reshape(-1)
        hi = np.asarray(self.upper, dtype=np.float64).reshape(-1)
        if lo.shape != (NUM_JOINTS,) or hi.shape != (NUM_JOINTS,):
            raise ConfigError(f"joint limits need {NUM_JOINTS} values each, got "
                              f"{lo.shape[0]} lower and {hi.shape[0]} upper")
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            raise ConfigError(f"joint limits must be finite, got {lo.tolist()} / {hi.tolist()}")
        if np.any(lo >= hi):
            bad = [JOINT_NAMES[i] for i in np.flatnonzero(lo >= hi)]
            raise ConfigError(f"lower limit must be below upper limit for {bad}")
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)

    @classmethod
    def from_sequences(cls, lower: Sequence[float], upper: Sequence[float],
                       source: str = "parameters") -> JointLimits:
        return cls(np.asarray(lower, dtype=np.float64), np.asarray(upper, dtype=np.float64), source)

    def contains(self, q: npt.ArrayLike, tol: float = 1e-9) -> np.ndarray:
        """``(15,)`` bool: which joints of ``q`` lie within their limits."""
        q = np.asarray(q, dtype=np.float64)
        return (q >= self.lower - tol) & (q <= self.upper + tol)

    def clip(self, q: npt.ArrayLike) -> np.ndarray:
        return np.clip(np.asarray(q, dtype=np.float64), self.lower, self.upper)


def paper_limits() -> JointLimits:
    """The paper's ranges (used only when the hand description is not available)."""
    lo, hi = [], []
    for name in JOINT_NAMES:
        kind = next(k for k in FINGER_JOINT_TYPES if name.endswith(k))
        a, b = _PAPER_RANGE_DEG[kind]
        lo.append(math.radians(a))
        hi.append(math.radians(b))
    return JointLimits(np.array(lo), np.array(hi), source="paper ranges (fallback)")


def _from_hand_model() -> JointLimits | None:
    """Limits of hiro_kinematics' hand description, or None when it is not installed."""
    try:
        from hiro_kinematics.hand_model import load_hand_model  # type: ignore[import-not-found]
    except ImportError:
        return None
    try:
        model = load_hand_model()
    except (OSError, ValueError) as err:
        raise ConfigError(f"hiro_kinematics hand description unusable: {err}") from err
    return JointLimits(np.asarray(model.lower_limits, dtype=np.float64),
                       np.asarray(model.upper_limits, dtype=np.float64),
                       source="hiro_kinematics hand description")


@lru_cache(maxsize=1)
def default_limits() -> JointLimits:
    """Limits from hiro_kinematics' hand description, else the paper's ranges."""
    return _from_hand_model() or paper_limits()
