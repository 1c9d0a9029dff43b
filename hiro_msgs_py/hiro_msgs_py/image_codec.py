"""Raw image buffers <-> numpy arrays, as sensor_msgs/Image lays them out (pure, no ROS imports).

This replaces cv_bridge for the encodings the project uses.  Arrays are ``(H, W, 3)`` uint8
for ``rgb8``/``bgr8`` and ``(H, W)`` uint8 for ``mono8``; rows may be padded (``step`` bytes
per row, ``step >= W * channels``).
"""

from __future__ import annotations

from typing import Final

import numpy as np

from hiro_msgs_py.errors import ImageFormatError

CHANNELS: Final[dict[str, int]] = {"rgb8": 3, "bgr8": 3, "mono8": 1}
"""Supported encodings and their channel counts (all 8-bit)."""


def channels_of(encoding: str) -> int:
    """Channel count of ``encoding`` or ImageFormatError for unsupported ones."""
    try:
        return CHANNELS[encoding]
    except KeyError:
        raise ImageFormatError(f"unsupported image encoding {encoding!r}; supported: {sorted(CHANNELS)}") from None


def decode(
    data: bytes | bytearray | memoryview | np.ndarray,
    height: int,
    width: int,
    encoding: str,
    step: int,
    *,
    is_bigendian: int = 0,
) -> np.ndarray:
    """View a raw buffer as an image array (a copy-free view where the rows are unpadded).

    Raises ImageFormatError for an unsupported encoding, a non-positive size, a stride shorter
    than a row, or a buffer whose length is not ``height * step``.
    """
    ch = channels_of(encoding)
    del is_bigendian  # 8-bit encodings have no byte order
    if height <= 0 or width <= 0:
        raise ImageFormatError(f"image size must be positive, got {height}x{width}")
    row = width * ch
    if step < row:
        raise ImageFormatError(f"step {step} is shorter than a row of {row} bytes ({width}x{encoding})")
    buf = np.frombuffer(data, dtype=np.uint8) if not isinstance(data, np.ndarray) else data.view(np.uint8).reshape(-1)
    if buf.size != height * step:
        raise ImageFormatError(
            f"image buffer has {buf.size} bytes, expected height*step = {height}*{step} = {height * step}"
        )
    rows = buf.reshape(height, step)[:, :row]
    return rows.reshape(height, width, ch) if ch > 1 else rows.reshape(height, width)


def encode(image: np.ndarray, encoding: str) -> tuple[bytes, int, int, int]:
    """Pack an image array as ``(data, height, width, step)`` with unpadded rows.

    Raises ImageFormatError when the array's dtype or shape does not fit ``encoding``.
    """
    ch = channels_of(encoding)
    if image.dtype != np.uint8:
        raise ImageFormatError(f"{encoding} images must be uint8, got {image.dtype}")
    if ch == 1 and image.ndim == 3 and image.shape[2] == 1:
        image = image[:, :, 0]
    expected_ndim = 3 if ch > 1 else 2
    if image.ndim != expected_ndim or (ch > 1 and image.shape[2] != ch):
        want = f"(H, W, {ch})" if ch > 1 else "(H, W)"
        raise ImageFormatError(f"{encoding} needs an array of shape {want}, got {image.shape}")
    height, width = int(image.shape[0]), int(image.shape[1])
    if height == 0 or width == 0:
        raise ImageFormatError(f"image size must be positive, got {height}x{width}")
    return np.ascontiguousarray(image).tobytes(), height, width, width * ch
