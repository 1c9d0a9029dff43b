"""The joint potentiometers and the board's ADC (pure; the emulator and hiro_sim share it).

A potentiometer turns the joint angle into a voltage that the ADC samples to ``adc_bits`` bits.
The reading of joint ``i``::

    adc = round(offset[i] + sign[i] * q / scale[i] + noise_counts * N(0, 1)), clipped to the ADC

so the true mounting is exactly what a ``Calibration`` inverts (offset in counts, scale in
rad/count, sign +-1).  Noise is white, in ADC counts (default 1.0 count RMS of a 12-bit ADC,
about 0.07 deg with the default 300 deg pots).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from hiro_driver.calibration import Calibration
from hiro_driver.errors import ConfigError
from hiro_driver.pid import clip_ufunc


@dataclass(frozen=True)
class SensorParams:
    noise_counts: float = 1.0
    adc_bits: int = 12

    def __post_init__(self) -> None:
        if not self.noise_counts >= 0.0:
            raise ConfigError(f"noise_counts must be >= 0, got {self.noise_counts}")
        if not 8 <= self.adc_bits <= 16:
            raise ConfigError(f"adc_bits must be in 8..16, got {self.adc_bits}")

    @property
    def adc_max(self) -> int:
        return (1 << self.adc_bits) - 1


class PotentiometerModel:
    """Angles (15,) rad -> raw ADC counts (15,) uint16, with noise and quantisation."""

    def __init__(self, mounting: Calibration, params: SensorParams | None = None,
                 seed: int | None = None) -> None:
        self.mounting = mounting
        self.params = params or SensorParams()
        self.rng = np.random.default_rng(seed)
        self._counts = np.empty(len(np.atleast_1d(mounting.offset)))
        self._noise = np.empty_like(self._counts)
        self._adc_lo = np.zeros_like(self._counts)
        self._adc_hi = np.full_like(self._counts, self.params.adc_max)

    def ideal_counts(self, q: npt.ArrayLike) -> np.ndarray:
        """Noise-free, unquantised counts (float)."""
        m = self.mounting
        return m.offset + m.sign * np.asarray(q, dtype=np.float64) / m.scale

    def read(self, q: npt.ArrayLike) -> np.ndarray:
        """Raw counts for ``q`` (rad, ``(15,)`` or ``(..., 15)``): uint16, same shape."""
        return self.read_float(q).astype(np.uint16)

    def read_float(self, q: npt.ArrayLike) -> np.ndarray:
        """``read(q)`` as float64 (the same whole numbers, no uint16 round trip): what
        ``Calibration.to_radians`` takes.  For one ``(15,)`` reading (the per-control-period
        call) it returns an internal buffer, valid until the next call; the arithmetic and
        the random stream are the same for every shape."""
        q = np.asarray(q, dtype=np.float64)
        counts = self._counts
        if q.shape != counts.shape:
            counts = self.ideal_counts(q)
            if self.params.noise_counts > 0:
                counts = counts + self.params.noise_counts * self.rng.standard_normal(counts.shape)
            return np.clip(np.rint(counts), 0, self.params.adc_max)
        m = self.mounting
        np.multiply(m.sign, q, counts)
        np.divide(counts, m.scale, counts)
        np.add(m.offset, counts, counts)
        noise = self.params.noise_counts
        if noise > 0:
            n = self.rng.standard_normal(out=self._noise)
            if noise != 1.0:
                np.multiply(noise, n, n)
            np.add(counts, n, counts)
        np.rint(counts, counts)
        return clip_ufunc(counts, self._adc_lo, self._adc_hi, counts)
