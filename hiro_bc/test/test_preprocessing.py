"""Preprocessing against an independent numpy computation of the paper's pipeline."""

from __future__ import annotations

import numpy as np
import pytest

from hiro_bc import preprocessing
from hiro_bc.errors import PreprocessingMismatch
from hiro_msgs_py.errors import ImageFormatError


def reference_preprocess(rgb: np.ndarray) -> tuple[np.ndarray, float]:
    """numpy only: BT.601 YUV with U/V offset 128 (OpenCV's 8-bit definition), the explicit
    3x3 kernel [1,2,1]^T [1,2,1] / 16 with reflect-101 borders, per-image standardisation."""
    x = rgb.astype(np.float64)
    r, g, b = x[..., 0], x[..., 1], x[..., 2]
    y = 0.299 * r + 0.587 * g + 0.114 * b
    u = 0.492 * (b - y) + 128.0
    v = 0.877 * (r - y) + 128.0
    yuv = np.clip(np.rint(np.stack([y, u, v], axis=-1)), 0, 255)
    k = np.outer([1, 2, 1], [1, 2, 1]) / 16.0
    padded = np.pad(yuv, ((1, 1), (1, 1), (0, 0)), mode="reflect")  # reflect == REFLECT_101
    h, w = rgb.shape[:2]
    blurred = sum(k[i, j] * padded[i : i + h, j : j + w] for i in range(3) for j in range(3))
    blurred = np.rint(blurred)
    std = max(blurred.std(), 1.0 / np.sqrt(blurred.size))
    return np.transpose((blurred - blurred.mean()) / std, (2, 0, 1)), float(std)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_matches_independent_computation(seed: int) -> None:
    rng = np.random.default_rng(seed)
    # smooth content plus noise: what a camera gives, and enough to exercise every step
    base = rng.integers(0, 256, size=(20, 40, 3)).astype(np.float64)
    big = np.kron(base, np.ones((8, 8, 1)))
    rgb = np.clip(big + rng.normal(0, 20, big.shape), 0, 255).astype(np.uint8)
    got = preprocessing.preprocess(rgb)
    want, std = reference_preprocess(rgb)
    assert got.shape == (3, 160, 320) and got.dtype == np.float32
    # OpenCV's fixed-point colour conversion and blur may round one grey level differently
    one_level = 1.0 / std
    assert np.abs(got - want).max() <= 2.5 * one_level
    assert np.abs(got - want).mean() <= 0.5 * one_level
    assert abs(float(got.mean())) < 1e-4 and abs(float(got.std()) - 1.0) < 1e-3


def test_constant_image_is_finite_zero() -> None:
    out = preprocessing.preprocess(np.full((160, 320, 3), 128, np.uint8))  # YUV 128,128,128
    assert np.isfinite(out).all() and np.abs(out).max() == 0.0


def test_other_size_is_resized_and_batch_equals_single() -> None:
    rgb = np.random.default_rng(3).integers(0, 256, size=(120, 200, 3), dtype=np.uint8)
    assert preprocessing.preprocess(rgb).shape == (3, 160, 320)
    batch = np.stack([rgb, rgb[::-1].copy()])
    out = preprocessing.preprocess_batch(batch)
    np.testing.assert_array_equal(out[1], preprocessing.preprocess(batch[1]))


def test_rejects_non_rgb() -> None:
    with pytest.raises(ImageFormatError, match=r"\(H, W, 3\) uint8"):
        preprocessing.preprocess(np.zeros((160, 320), np.uint8))
    with pytest.raises(ImageFormatError):
        preprocessing.preprocess(np.zeros((160, 320, 3), np.float32))


def test_brightness_augmentation_range_and_probability() -> None:
    rgb = np.full((4, 160, 320, 3), 200, np.uint8)
    rng = np.random.default_rng(0)
    same = preprocessing.augment_batch(rgb, rng, probability=0.0)
    np.testing.assert_array_equal(same, rgb)
    out = preprocessing.augment_batch(rgb, np.random.default_rng(1), probability=1.0)
    levels = out.reshape(4, -1)[:, 0].astype(float) / 200.0
    low, high = preprocessing.BRIGHTNESS_RANGE
    assert ((levels >= low - 0.01) & (levels <= min(high, 255 / 200) + 0.01)).all()
    assert len(set(levels.tolist())) > 1
    assert preprocessing.adjust_brightness(rgb[0], 1.2).max() == 240
    assert preprocessing.adjust_brightness(np.full((2, 2, 3), 250, np.uint8), 1.2).max() == 255


def test_require_same_names_the_difference() -> None:
    preprocessing.require_same(dict(preprocessing.PREPROCESSING))
    other = {**preprocessing.PREPROCESSING, "blur_ksize": 5}
    with pytest.raises(PreprocessingMismatch, match="blur_ksize: checkpoint 5 != code 3"):
        preprocessing.require_same(other)
    with pytest.raises(PreprocessingMismatch, match="not a mapping"):
        preprocessing.require_same("yuv")
