"""The image pipeline of the paper, in one place: training, evaluation and the policy node use it.

Paper (Sec. "Visual Imitation Learning") and the authors' published code: the camera image
(160 rows x 320 columns, RGB) is converted to YUV, blurred with a 3x3 Gaussian, brought to
160x320, and standardised per image; training (only) multiplies the RGB image's brightness by
a random factor in [0.2, 1.2] before that.

    rgb (H, W, 3) uint8
      -> cv2.cvtColor(COLOR_RGB2YUV)           uint8, OpenCV's 8-bit YUV (U, V offset by 128)
      -> cv2.GaussianBlur((3, 3), sigma=0)     uint8; sigma 0 means OpenCV's fixed 3-tap kernel
                                               [1/4, 1/2, 1/4] per axis, border REFLECT_101
      -> cv2.resize((320, 160), INTER_LINEAR)  only when the input is not already 160x320
      -> (x - mean) / max(std, 1/sqrt(n))      float32 over all H*W*3 values (what TensorFlow's
                                               per_image_standardization computes)
      -> (3, 160, 320) float32, channels first (PyTorch layout)

``PREPROCESSING`` lists these constants; checkpoints carry it and ``require_same`` refuses a
checkpoint whose constants differ.
"""

from __future__ import annotations

from typing import Any, Final

import cv2
import numpy as np

from hiro_bc.errors import PreprocessingMismatch
from hiro_msgs_py.errors import ImageFormatError
from hiro_msgs_py.tasks import CAMERA_HEIGHT_PX, CAMERA_WIDTH_PX

INPUT_HEIGHT: Final[int] = CAMERA_HEIGHT_PX
INPUT_WIDTH: Final[int] = CAMERA_WIDTH_PX
BLUR_KSIZE: Final[int] = 3
BLUR_SIGMA: Final[float] = 0.0
BRIGHTNESS_RANGE: Final[tuple[float, float]] = (0.2, 1.2)
"""Training-only augmentation: RGB multiplied by U(0.2, 1.2), clipped to [0, 255]."""

PREPROCESSING: Final[dict[str, Any]] = {
    "version": 1,
    "input_height": INPUT_HEIGHT,
    "input_width": INPUT_WIDTH,
    "input_encoding": "rgb8",
    "color": "cv2.COLOR_RGB2YUV uint8",
    "blur_ksize": BLUR_KSIZE,
    "blur_sigma": BLUR_SIGMA,
    "blur_border": "reflect101",
    "resize": "cv2.INTER_LINEAR if size differs",
    "standardisation": "per_image (x - mean) / max(std, 1/sqrt(n)) float32",
    "layout": "CHW",
}
"""The constants a model was trained with (JSON-able; stored in every checkpoint)."""


def _check_rgb(rgb: np.ndarray) -> None:
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ImageFormatError(f"expected an (H, W, 3) uint8 RGB image, got {rgb.dtype} {rgb.shape}")


def to_model_size(rgb: np.ndarray) -> np.ndarray:
    """``(H, W, 3)`` uint8 -> ``(160, 320, 3)`` uint8 (a no-op at the camera's own size)."""
    _check_rgb(rgb)
    if rgb.shape[:2] == (INPUT_HEIGHT, INPUT_WIDTH):
        return rgb
    return cv2.resize(rgb, (INPUT_WIDTH, INPUT_HEIGHT), interpolation=cv2.INTER_LINEAR)


def yuv_blur(rgb: np.ndarray) -> np.ndarray:
    """RGB -> YUV -> 3x3 Gaussian blur -> model size; ``(160, 320, 3)`` uint8."""
    _check_rgb(rgb)
    yuv = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2YUV)
    yuv = cv2.GaussianBlur(yuv, (BLUR_KSIZE, BLUR_KSIZE), BLUR_SIGMA)
    if yuv.shape[:2] != (INPUT_HEIGHT, INPUT_WIDTH):
        yuv = cv2.resize(yuv, (INPUT_WIDTH, INPUT_HEIGHT), interpolation=cv2.INTER_LINEAR)
    return yuv


def standardise(image: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Per-image standardisation of ``(H, W, C)`` -> ``(C, H, W)`` float32, zero mean, unit std."""
    x = image.astype(np.float32)
    n = x.size
    mean = float(x.mean(dtype=np.float64))
    std = max(float(x.std(dtype=np.float64)), 1.0 / np.sqrt(n))
    chw = np.transpose(x, (2, 0, 1))
    if out is None:
        out = np.empty(chw.shape, dtype=np.float32)
    np.subtract(chw, np.float32(mean), out=out)
    out *= np.float32(1.0 / std)
    return out


def preprocess(rgb: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """One RGB camera image ``(H, W, 3)`` uint8 -> model input ``(3, 160, 320)`` float32."""
    return standardise(yuv_blur(rgb), out)


def preprocess_batch(rgb: np.ndarray) -> np.ndarray:
    """``(N, H, W, 3)`` uint8 -> ``(N, 3, 160, 320)`` float32, each image as ``preprocess``."""
    if rgb.ndim != 4:
        raise ImageFormatError(f"expected an (N, H, W, 3) batch, got shape {rgb.shape}")
    out = np.empty((rgb.shape[0], 3, INPUT_HEIGHT, INPUT_WIDTH), dtype=np.float32)
    for i in range(rgb.shape[0]):
        preprocess(rgb[i], out[i])
    return out


def adjust_brightness(rgb: np.ndarray, factor: float) -> np.ndarray:
    """RGB uint8 times ``factor``, rounded and clipped to [0, 255] (imgaug's Multiply)."""
    _check_rgb(rgb)
    out: np.ndarray = np.clip(np.rint(rgb.astype(np.float32) * np.float32(factor)), 0, 255).astype(np.uint8)
    return out


def augment_batch(rgb: np.ndarray, rng: np.random.Generator, probability: float = 0.5) -> np.ndarray:
    """Training augmentation: each image, with ``probability``, gets a brightness factor drawn
    from U(BRIGHTNESS_RANGE) (the authors' code applies it to half the images).  Returns a copy."""
    out = rgb.copy()
    low, high = BRIGHTNESS_RANGE
    for i in range(out.shape[0]):
        if rng.random() < probability:
            out[i] = adjust_brightness(out[i], float(rng.uniform(low, high)))
    return out


def require_same(constants: Any) -> None:
    """Raise PreprocessingMismatch naming every constant that differs from ``PREPROCESSING``."""
    if not isinstance(constants, dict):
        raise PreprocessingMismatch(f"checkpoint preprocessing is not a mapping: {constants!r}")
    keys = sorted(set(constants) | set(PREPROCESSING))
    diffs = [
        f"{k}: checkpoint {constants.get(k, '<missing>')!r} != code {PREPROCESSING.get(k, '<missing>')!r}"
        for k in keys
        if constants.get(k) != PREPROCESSING.get(k)
    ]
    if diffs:
        raise PreprocessingMismatch("checkpoint preprocessing differs: " + "; ".join(diffs))
