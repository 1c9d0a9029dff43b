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

    def ideal_counts(self, q: npt.ArrayLike) -> np.ndarray:
        """Noise-free, unquantised counts (float)."""
        m = self.mounting
        return m.offset + m.sign * np.asarray(q, dtype=np.float64) / m.scale

    def read(self, q: npt.ArrayLike) -> np.ndarray:
        counts = self.ideal_counts(q)
        if self.params.noise_counts > 0:
            counts = counts + self.params.noise_counts * self.rng.standard_normal(counts.shape)
        return np.clip(np.rint(counts), 0, self.params.adc_max).astype(np.uint16)
