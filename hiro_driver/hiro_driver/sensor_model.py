"""The joint potentiometers and the board's ADC (pure; the emulator and the simulator share it).

A potentiometer turns the joint angle into a voltage that the ADC samples to ``adc_bits`` bits.
The reading of joint ``i``::

    adc = round(offset[i] + sign[i] * q / scale[i] + noise_counts * N(0, 1)), clipped to the ADC

so the true mounting is exactly what a ``Calibration`` inverts (offset in counts, scale in
rad/count, sign +-1).  Noise is white, in ADC counts (default 1.0 count RMS of a 12-bit ADC,
about 0.07 deg with the default 300 deg pots).

The arithmetic is ``kernels.pot_counts`` (compiled; the simulator fuses it into its tick).  The
noise is drawn from ``numpy.random.default_rng(seed)`` in blocks of ``NOISE_BLOCK_READINGS``
readings and handed out in order, so the values each reading gets are the ones a
``standard_normal`` draw per reading would give (the stream of standard normals is the same
sequence however it is cut into draws; a test checks it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from hiro_driver.calibration import Calibration
from hiro_driver.errors import ConfigError
from hiro_driver.kernels import pot_counts

NOISE_BLOCK_READINGS = 64
"""Readings' worth of noise drawn from the generator at a time."""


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

    def __init__(self, mounting: Calibration, params: SensorParams | None = None, seed: int | None = None) -> None:
        self.mounting = mounting
        self.params = params or SensorParams()
        self.rng = np.random.default_rng(seed)
        """The noise generator; consumed in blocks through ``take_noise`` (use that)."""
        self.n = len(np.atleast_1d(mounting.offset))
        self.mount_block = mounting.block  # (a copy of the calibration's)
        """``(3, n)`` offset, sign, scale (``kernels.MOUNT_*`` rows): the kernel's operand."""
        self.noise_counts = float(self.params.noise_counts)
        self.adc_max = float(self.params.adc_max)
        self._counts = np.empty(self.n)
        self._noise = np.empty(0)
        self._noise_pos = 0

    def take_noise(self, count: int) -> tuple[np.ndarray, int]:
        """The next ``count`` standard normals of the stream: ``(buffer, start)``, the values
        being ``buffer[start:start + count]`` (valid until the next call)."""
        buf, pos = self._noise, self._noise_pos
        if pos + count > buf.shape[0]:
            fresh = self.rng.standard_normal(max(count, NOISE_BLOCK_READINGS * self.n))
            buf = self._noise = np.concatenate((buf[pos:], fresh))  # the rest comes first
            pos = 0
        self._noise_pos = pos + count
        return buf, pos

    def untake_noise(self, count: int) -> None:
        """Give back the last ``count`` normals of the latest ``take_noise`` (unused), so the
        next call hands them out again."""
        if not 0 <= count <= self._noise_pos:
            raise ValueError(f"cannot give back {count} normals, {self._noise_pos} taken")
        self._noise_pos -= count

    def ideal_counts(self, q: npt.ArrayLike) -> np.ndarray:
        """Noise-free, unquantised counts (float)."""
        m = self.mounting
        return m.offset + m.sign * np.asarray(q, dtype=np.float64) / m.scale

    def read(self, q: npt.ArrayLike) -> np.ndarray:
        """Raw counts for ``q`` (rad, ``(15,)`` or ``(..., 15)``): uint16, same shape."""
        return self.read_float(q).astype(np.uint16)

    def read_float(self, q: npt.ArrayLike) -> np.ndarray:
        """``read(q)`` as float64 (the same whole numbers, no uint16 round trip): what
        ``Calibration.to_radians`` takes.  For one ``(15,)`` reading it returns an internal
        buffer, valid until the next call; the arithmetic and the random stream are the same
        for every shape (readings in C order)."""
        q = np.ascontiguousarray(q, dtype=np.float64)
        if q.shape[-1:] != (self.n,):
            raise ValueError(f"angles must have shape (..., {self.n}), got {q.shape}")
        noise, k = self.take_noise(q.size) if self.noise_counts > 0 else (self._noise, 0)
        out = self._counts if q.shape == (self.n,) else np.empty(q.shape)
        pot_counts(q.reshape(-1), self.mount_block, noise, k, self.noise_counts, self.adc_max, out.reshape(-1))
        return out
