"""Shared fixtures of the hiro_kinematics tests."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from hiro_kinematics.hand_model import HandModel, load_hand_model


@pytest.fixture(scope="session")
def hand() -> HandModel:
    return load_hand_model()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture
def random_joints() -> Callable[[HandModel, np.random.Generator, int], np.ndarray]:
    """``random_joints(hand, rng, n)``: ``(n, 15)`` uniform samples inside the joint limits."""

    def sample(hand: HandModel, rng: np.random.Generator, n: int) -> np.ndarray:
        return rng.uniform(hand.lower_limits, hand.upper_limits, size=(n, 15))

    return sample
