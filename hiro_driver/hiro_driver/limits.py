"""Joint position limits of the 15 actuated joints (pure).

The single source of truth is hiro_kinematics' hand description (the paper's ranges: MCP pitch
and PIP 0..90 deg, MCP roll -20..20 deg); ``default_limits`` reads them from there.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import numpy.typing as npt

from hiro_driver.errors import ConfigError
from hiro_kinematics.hand_model import load_hand_model
from hiro_msgs_py.joints import JOINT_NAMES, NUM_JOINTS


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
            raise ConfigError(
                f"joint limits need {NUM_JOINTS} values each, got {lo.shape[0]} lower and {hi.shape[0]} upper"
            )
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            raise ConfigError(f"joint limits must be finite, got {lo.tolist()} / {hi.tolist()}")
        if np.any(lo >= hi):
            bad = [JOINT_NAMES[i] for i in np.flatnonzero(lo >= hi)]
            raise ConfigError(f"lower limit must be below upper limit for {bad}")
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)

    @classmethod
    def from_sequences(cls, lower: Sequence[float], upper: Sequence[float], source: str = "parameters") -> JointLimits:
        return cls(np.asarray(lower, dtype=np.float64), np.asarray(upper, dtype=np.float64), source)

    def contains(self, q: npt.ArrayLike, tol: float = 1e-9) -> np.ndarray:
        """``(15,)`` bool: which joints of ``q`` lie within their limits."""
        q = np.asarray(q, dtype=np.float64)
        return (q >= self.lower - tol) & (q <= self.upper + tol)

    def clip(self, q: npt.ArrayLike) -> np.ndarray:
        return np.clip(np.asarray(q, dtype=np.float64), self.lower, self.upper)


@lru_cache(maxsize=1)
def default_limits() -> JointLimits:
    """The limits of hiro_kinematics' hand description (ConfigError when it is unusable)."""
    try:
        model = load_hand_model()
    except (OSError, ValueError) as err:
        raise ConfigError(f"hiro_kinematics hand description unusable: {err}") from err
    return JointLimits(
        np.asarray(model.lower_limits, dtype=np.float64),
        np.asarray(model.upper_limits, dtype=np.float64),
        source="hiro_kinematics hand description",
    )
