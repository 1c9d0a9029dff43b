"""ADC counts <-> joint angles, per joint, from a YAML file (pure).

    q = sign * (adc - offset) * scale          # rad;  offset in counts, scale in rad/count

File format (``config/calibration.yaml`` is the installed default, which matches the emulator)::

    hiro_calibration:
      version: 1
      adc_bits: 12
      joints:
        thumb_mcp_roll: {offset: 2048.0, scale: 0.0012783, sign: 1}
        ...   # all 15 joints of hiro_msgs_py.joints.JOINT_NAMES
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import yaml

from hiro_driver.errors import ConfigError
from hiro_driver.kernels import counts_to_radians, warm_up
from hiro_msgs_py.joints import JOINT_NAMES, NUM_JOINTS
from hiro_msgs_py.validation import require_exact_keys

CALIBRATION_VERSION = 1
POT_RANGE_RAD = math.radians(300.0)
"""Electrical travel of the default potentiometers (single-turn, 300 deg)."""


@dataclass(frozen=True)
class Calibration:
    """Per-joint ``offset`` (counts), ``scale`` (rad/count, > 0) and ``sign`` (+-1): ``(15,)``."""

    offset: np.ndarray
    scale: np.ndarray
    sign: np.ndarray
    adc_bits: int = 12
    _block: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        arrays = {}
        for name in ("offset", "scale", "sign"):
            arr = np.asarray(getattr(self, name), dtype=np.float64).reshape(-1)
            if arr.shape != (NUM_JOINTS,):
                raise ConfigError(f"calibration {name} needs {NUM_JOINTS} values, got {arr.shape[0]}")
            if not np.all(np.isfinite(arr)):
                raise ConfigError(f"calibration {name} must be finite, got {arr.tolist()}")
            arrays[name] = arr
        if np.any(arrays["scale"] <= 0):
            raise ConfigError(f"calibration scale must be > 0, got {arrays['scale'].tolist()}")
        if not np.all(np.isin(arrays["sign"], (-1.0, 1.0))):
            raise ConfigError(f"calibration sign must be +1 or -1, got {arrays['sign'].tolist()}")
        for name, arr in arrays.items():
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "_block", np.stack((arrays["offset"], arrays["sign"], arrays["scale"])))
        warm_up()  # load the kernels now, not inside the first reading (once per process)

    @property
    def block(self) -> np.ndarray:
        """``(3, 15)`` offset, sign, scale (rows ``kernels.MOUNT_*``): the kernels' operand
        (a copy)."""
        return self._block.copy()

    def to_radians(self, adc: npt.ArrayLike) -> np.ndarray:
        """Raw counts ``(..., 15)`` -> angles ``(..., 15)`` rad.

        ``sign * (adc - offset) * scale`` (``kernels.counts_to_radians``)."""
        a = np.ascontiguousarray(adc, dtype=np.float64)
        if a.shape[-1:] != (NUM_JOINTS,):
            raise ValueError(f"ADC counts must have shape (..., {NUM_JOINTS}), got {a.shape}")
        out = np.empty(a.shape)
        counts_to_radians(a.reshape(-1), self._block, out.reshape(-1))
        return out

    def to_counts(self, q: npt.ArrayLike) -> np.ndarray:
        """Angles ``(..., 15)`` rad -> counts (float, unquantised)."""
        return self.offset + self.sign * np.asarray(q, dtype=np.float64) / self.scale

    # ------------------------------------------------------------------ I/O
    def to_dict(self) -> dict[str, Any]:
        return {
            "hiro_calibration": {
                "version": CALIBRATION_VERSION,
                "adc_bits": int(self.adc_bits),
                "joints": {
                    n: {"offset": float(self.offset[i]), "scale": float(self.scale[i]), "sign": int(self.sign[i])}
                    for i, n in enumerate(JOINT_NAMES)
                },
            }
        }

    def save(self, path: str | Path) -> None:
        Path(path).write_text(yaml.safe_dump(self.to_dict(), sort_keys=False))

    @classmethod
    def from_dict(cls, data: Any, where: str = "calibration") -> Calibration:
        try:
            body = data["hiro_calibration"]
            joints = body["joints"]
        except (KeyError, TypeError):
            raise ConfigError(f"{where}: expected a 'hiro_calibration: joints:' mapping") from None
        if body.get("version") != CALIBRATION_VERSION:
            raise ConfigError(f"{where}: calibration version {body.get('version')!r}, expected {CALIBRATION_VERSION}")
        require_exact_keys(where, "joints", joints, JOINT_NAMES, ConfigError)
        try:
            cols = {k: [float(joints[n][k]) for n in JOINT_NAMES] for k in ("offset", "scale", "sign")}
        except (KeyError, TypeError, ValueError) as err:
            raise ConfigError(f"{where}: each joint needs numeric offset, scale, sign ({err})") from err
        bits = body.get("adc_bits", 12)
        if isinstance(bits, bool) or not isinstance(bits, int) or not 1 <= bits <= 24:
            raise ConfigError(f"{where}: adc_bits must be an integer in [1, 24], got {bits!r}")
        try:
            return cls(np.array(cols["offset"]), np.array(cols["scale"]), np.array(cols["sign"]), bits)
        except ConfigError as err:
            raise ConfigError(f"{where}: {err}") from err

    @classmethod
    def load(cls, path: str | Path) -> Calibration:
        p = Path(path)
        try:
            data = yaml.safe_load(p.read_text())
        except (OSError, yaml.YAMLError) as err:
            raise ConfigError(f"cannot read calibration {p}: {err}") from err
        return cls.from_dict(data, str(p))


def default_calibration_path() -> Path:
    """The installed ``share/hiro_driver/config/calibration.yaml``."""
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory("hiro_driver")) / "config" / "calibration.yaml"


def nominal_calibration(adc_bits: int = 12) -> Calibration:
    """The mounting written to the installed default file: 300 deg pots, varied offsets, some
    pots mounted reversed (as on a real hand)."""
    counts = 1 << adc_bits
    scale = np.full(NUM_JOINTS, POT_RANGE_RAD / counts)
    rng = np.random.default_rng(2024)
    offset = np.round(counts * 0.5 + rng.uniform(-0.15, 0.15, NUM_JOINTS) * counts)
    sign = np.where(np.arange(NUM_JOINTS) % 4 == 3, -1.0, 1.0)
    return Calibration(offset, scale, sign, adc_bits)
