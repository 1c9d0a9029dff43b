"""Named PID presets: parameter files of the driver, in the units their reading of the paper
uses, converted to the one PID kernel's SI form (pure).

The paper's Eq. 6-7 (``e = q_m - q_d``, ``q_r = kp e + ki sum(e) + kd (e - pre_e) / dt``,
``kp = 0.5``, ``ki = 0.1``) names neither units nor the form of the sum.  A preset file
(``config/pid_<name>.yaml``, or any path) says which reading it is::

    pid_preset:
      units: si        # error rad, output duty (1 = 100 % PWM), sum = sum(e * dt) (rad s)
      # or
      units: counts    # error in potentiometer ADC counts, output in PWM counts of the board's
                       # timer, sum = plain sum(e) once per loop of ``loop_rate_hz``
      kp: [0.5]        # 1 value (all joints) or 15, in the preset's units
      ki: [0.1]
      kd: [0.0]
      integral_limit: 0.5    # max |ki * sum|, output units (duty or PWM counts)
      loop_rate_hz: 500.0    # counts only: the loop that adds e to the sum
      pwm_full_scale: 799    # counts only: PWM counts at 100 % duty (the timer's TOP)

The kernel (``hiro_driver.pid``) works in rad, duty and ``sum(e * dt)``.  A ``counts`` preset is
the same law with ``c`` counts per radian (the potentiometers', ``calibration.POT_RANGE_RAD`` over
the ADC's range), ``P = pwm_full_scale`` and ``f = loop_rate_hz``::

    kp_si = kp c / P,   ki_si = ki c f / P,   kd_si = kd c / P,   integral_limit_si = integral_limit / P

(``sum(e) = f * sum(e * dt)`` when the sum is taken once per loop of ``f``), so the driver at
any control rate behaves as the board loop the preset describes.  ``DEFAULT_PRESET`` is the
driver's default (``config/driver.yaml`` names it; a unit test keeps the two equal).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np
import yaml

from hiro_driver.errors import ConfigError
from hiro_msgs_py.joints import NUM_JOINTS

PRESETS: Final[tuple[str, ...]] = ("tuned", "paper_si", "paper_counts")
"""The preset files installed with the driver (``config/pid_<name>.yaml``)."""
DEFAULT_PRESET: Final[str] = "tuned"
"""The driver's default preset."""
UNITS: Final[tuple[str, ...]] = ("si", "counts")

ADC_COUNTS: Final[int] = 4096
"""Counts of the potentiometers' 12-bit ADC over their electrical travel."""


def counts_per_rad() -> float:
    """ADC counts per radian of the hand's potentiometers (300 deg over 4096 counts)."""
    from hiro_driver.calibration import POT_RANGE_RAD

    return ADC_COUNTS / POT_RANGE_RAD


def _gains(value: Any, name: str, where: str) -> tuple[float, ...]:
    vals = value if isinstance(value, Sequence) and not isinstance(value, str) else [value]
    try:
        out = tuple(float(v) for v in vals)
    except (TypeError, ValueError):
        raise ConfigError(f"{where}: {name} must be numbers, got {value!r}") from None
    if len(out) not in (1, NUM_JOINTS) or not all(math.isfinite(v) and v >= 0.0 for v in out):
        raise ConfigError(f"{where}: {name} must be 1 or {NUM_JOINTS} finite values >= 0, got {value!r}")
    return out


@dataclass(frozen=True)
class PidPreset:
    """One reading of the paper's PID: gains in ``units`` (see the module docstring)."""

    name: str
    units: str
    kp: tuple[float, ...]
    ki: tuple[float, ...]
    kd: tuple[float, ...]
    integral_limit: float
    loop_rate_hz: float = 0.0
    pwm_full_scale: float = 0.0
    description: str = ""

    def __post_init__(self) -> None:
        where = f"PID preset {self.name!r}"
        if self.units not in UNITS:
            raise ConfigError(f"{where}: units must be one of {UNITS}, got {self.units!r}")
        for name in ("kp", "ki", "kd"):
            _gains(getattr(self, name), name, where)
        if not (math.isfinite(self.integral_limit) and self.integral_limit >= 0.0):
            raise ConfigError(f"{where}: integral_limit must be finite and >= 0, got {self.integral_limit!r}")
        if self.units == "counts":
            for name in ("loop_rate_hz", "pwm_full_scale"):
                value = getattr(self, name)
                if not (math.isfinite(value) and value > 0.0):
                    raise ConfigError(f"{where}: {name} must be > 0 for units 'counts', got {value!r}")

    def si_gains(
        self,
        kp: Sequence[float] | None = None,
        ki: Sequence[float] | None = None,
        kd: Sequence[float] | None = None,
        integral_limit: float | None = None,
    ) -> tuple[list[float], list[float], list[float], float]:
        """``(kp, ki, kd, integral_limit)`` for the kernel (duty/rad, duty/(rad s), duty s/rad,
        duty).  Each argument given (non-empty) replaces the preset's value, in the preset's
        units."""
        where = f"PID preset {self.name!r}"
        p = np.array(_gains(kp, "kp", where) if kp else self.kp)
        i = np.array(_gains(ki, "ki", where) if ki else self.ki)
        d = np.array(_gains(kd, "kd", where) if kd else self.kd)
        limit = self.integral_limit if integral_limit is None else float(integral_limit)
        if not (math.isfinite(limit) and limit >= 0.0):
            raise ConfigError(f"{where}: integral_limit must be finite and >= 0, got {integral_limit!r}")
        if self.units == "si":
            return p.tolist(), i.tolist(), d.tolist(), limit
        c, full, f = counts_per_rad(), self.pwm_full_scale, self.loop_rate_hz
        return (p * c / full).tolist(), (i * c * f / full).tolist(), (d * c / full).tolist(), limit / full


def preset_from_dict(data: Mapping[str, Any], name: str) -> PidPreset:
    """A preset from a parsed preset file (its ``pid_preset:`` mapping); ConfigError if invalid."""
    section = data.get("pid_preset") if isinstance(data, Mapping) else None
    if not isinstance(section, Mapping):
        raise ConfigError(f"PID preset {name!r}: no 'pid_preset:' mapping")
    known = {"units", "kp", "ki", "kd", "integral_limit", "loop_rate_hz", "pwm_full_scale", "description"}
    unknown = sorted(set(section) - known)
    if unknown:
        raise ConfigError(f"PID preset {name!r}: unknown keys {unknown}; expected {sorted(known)}")
    where = f"PID preset {name!r}"
    for key in ("units", "kp", "ki", "integral_limit"):
        if key not in section:
            raise ConfigError(f"{where}: missing {key!r}")
    try:
        return PidPreset(
            name=name,
            units=str(section["units"]),
            kp=_gains(section["kp"], "kp", where),
            ki=_gains(section["ki"], "ki", where),
            kd=_gains(section.get("kd", 0.0), "kd", where),
            integral_limit=float(section["integral_limit"]),
            loop_rate_hz=float(section.get("loop_rate_hz", 0.0)),
            pwm_full_scale=float(section.get("pwm_full_scale", 0.0)),
            description=str(section.get("description", "")),
        )
    except (TypeError, ValueError) as err:
        raise ConfigError(f"{where}: {err}") from err


def preset_path(name: str) -> Path:
    """``config/pid_<name>.yaml`` of the installed driver (else the source tree), or ``name``
    itself when it is a path to a file."""
    if name.endswith((".yaml", ".yml")) or "/" in name:
        return Path(name)
    if name not in PRESETS:
        raise ConfigError(f"unknown PID preset {name!r}; expected one of {PRESETS} or a path to a preset file")
    file_name = f"pid_{name}.yaml"
    try:
        from hiro_msgs_py.node_utils import config_path

        installed = config_path("hiro_driver", file_name)  # LookupError: not installed
        return installed if installed.is_file() else _source_config(file_name)
    except (ImportError, LookupError):
        return _source_config(file_name)


def _source_config(file_name: str) -> Path:
    return Path(__file__).resolve().parent.parent / "config" / file_name


@functools.lru_cache(maxsize=16)
def load_preset(name: str = DEFAULT_PRESET) -> PidPreset:
    """The preset called ``name`` (one of ``PRESETS``) or in the file ``name``."""
    path = preset_path(name)
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as err:
        raise ConfigError(f"cannot read PID preset {path}: {err}") from err
    return preset_from_dict(data, name)
