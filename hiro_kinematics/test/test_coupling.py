"""PIP-DIP coupling lambda (Eq. 1): zero, monotonic, equal to a construction from Fig. 4(a)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hiro_kinematics.coupling import (
    coupling_angle,
    coupling_angle_eq1,
    coupling_derivative,
    coupling_inverse,
    coupling_range,
    coupling_table,
)
from hiro_kinematics.errors import CouplingDomainError, HandModelError
from hiro_kinematics.hand_model import CouplingGeometry, load_hand_model

GEOM = load_hand_model().finger("middle").coupling
assert GEOM is not None
GEOMETRIES = [
    GEOM,
    CouplingGeometry(r=0.004, l1=0.012, l3=0.005, s=0.009),
    CouplingGeometry(r=0.003, l1=0.009, l3=0.006, s=0.007),
]


def construct_theta4(geom: CouplingGeometry, theta3: float) -> float:
    """Fig. 4(a) built from points, independently of Eq. 1.

    PIP: centre G1 at the origin, C on the proximal side at distance r, D the point of the
    intermediate phalanx that coincides with C when extended; rotating the PIP by theta3 moves
    D and takes up |CD| of wire.  DIP: centre G2 at the origin, B at (s, 0), E the wire's
    turning point at rest (|EG2| = l3, |BE| = l1); after bending, A is E rotated about G2 so that
    |BA| = l1 - |CD|.  theta4 is the signed angle from G2E to G2A.
    """
    g1 = np.zeros(2)
    c = g1 + np.array([0.0, geom.r])
    rot = np.array([[math.cos(theta3), -math.sin(theta3)], [math.sin(theta3), math.cos(theta3)]])
    d = g1 + rot @ (c - g1)
    taken_up = float(np.hypot(*(c - d)))

    def on_circles(rho: float) -> np.ndarray:
        # the point at distance l3 from G2 = (0, 0) and rho from B = (s, 0), above the x axis
        x = (geom.l3**2 - rho**2 + geom.s**2) / (2.0 * geom.s)
        return np.array([x, math.sqrt(max(geom.l3**2 - x * x, 0.0))])

    e = on_circles(geom.l1)
    a = on_circles(geom.l1 - taken_up)
    assert abs(np.hypot(*a) - geom.l3) < 1e-15 and abs(np.hypot(*(a - [geom.s, 0])) - (geom.l1 - taken_up)) < 1e-12
    return math.atan2(e[1], e[0]) - math.atan2(a[1], a[0])


@pytest.mark.parametrize("geom", GEOMETRIES)
def test_lambda_matches_the_geometric_construction(geom) -> None:
    for theta3 in np.linspace(0.0, math.pi / 2, 37):
        assert coupling_angle(geom, theta3) == pytest.approx(construct_theta4(geom, theta3), abs=1e-9)


@pytest.mark.parametrize("geom", GEOMETRIES)
def test_lambda_zero_monotonic_and_eq1_literal(geom) -> None:
    t = np.linspace(0.0, math.pi / 2, 901)
    lam = coupling_angle(geom, t)
    assert coupling_angle(geom, 0.0) == 0.0
    assert (np.diff(lam) > 0).all()
    assert coupling_angle_eq1(geom, t) == pytest.approx(lam, abs=1e-7)  # sqrt form loses digits near 0


def test_default_coupling_is_human_like() -> None:
    table = coupling_table(GEOM, 6)
    dip_at_90 = table[-1, 1]
    assert 60.0 < dip_at_90 < 90.0  # DIP follows the PIP at roughly 0.7-1 of its angle
    assert np.all(table[1:, 1] < table[1:, 0] * 1.1)


@pytest.mark.parametrize("geom", GEOMETRIES)
def test_derivative_matches_finite_differences(geom) -> None:
    t = np.linspace(0.01, math.pi / 2 - 0.01, 50)
    h = 1e-6
    fd = (coupling_angle(geom, t + h) - coupling_angle(geom, t - h)) / (2 * h)
    assert coupling_derivative(geom, t) == pytest.approx(fd, rel=1e-6)
    assert coupling_derivative(geom, 0.0) > 0.0


@settings(max_examples=200, deadline=None)
@given(st.floats(0.0, math.pi / 2, allow_nan=False))
def test_inverse_round_trip(theta3) -> None:
    theta4 = coupling_angle(GEOM, theta3)
    assert coupling_inverse(GEOM, theta4) == pytest.approx(theta3, abs=1e-8)


def test_vectorised_shapes() -> None:
    t = np.linspace(0, 1.0, 12).reshape(3, 4)
    assert coupling_angle(GEOM, t).shape == (3, 4)
    assert coupling_angle(GEOM, t)[1, 2] == coupling_angle(GEOM, t[1, 2])


@pytest.mark.parametrize("bad", [-0.1, 3.5, float("nan"), float("inf")])
def test_domain_errors_show_the_angle(bad) -> None:
    with pytest.raises(CouplingDomainError) as info:
        coupling_angle(GEOM, [0.2, bad])
    assert str(bad) in str(info.value)
    with pytest.raises(CouplingDomainError):
        coupling_derivative(GEOM, bad)


def test_inverse_domain() -> None:
    lo, hi = coupling_range(GEOM)
    with pytest.raises(CouplingDomainError, match="outside lambda's range"):
        coupling_inverse(GEOM, hi + 0.1)
    with pytest.raises(CouplingDomainError):
        coupling_inverse(GEOM, -0.2)


def test_impossible_geometry_is_rejected() -> None:
    with pytest.raises(HandModelError, match="l1=0.02"):
        CouplingGeometry(r=0.003, l1=0.02, l3=0.004, s=0.008)
    with pytest.raises(HandModelError, match="-0.003"):
        CouplingGeometry(r=-0.003, l1=0.01, l3=0.004, s=0.008)
