"""PIP-DIP coupling theta4 = lambda(theta3), paper Eq. (1) (pure, vectorised numpy).

Eq. (1):  theta4 = gamma - arccos((c1 + 2 l1 sqrt(2 r^2 (1 - cos theta3)) + 2 r^2 cos theta3)
                                  / (2 l3 s)),     c1 = l3^2 + s^2 - l1^2 - 2 r^2.

Geometry (Fig. 4a): bending the PIP by theta3 takes up the chord l = |CD| = sqrt(2 r^2 (1 - cos
theta3)) = 2 r sin(theta3 / 2) of wire, so |BA| = l2 = l1 - l; the law of cosines in triangle
B-A-G2 gives beta (angle A-G2-B), and theta4 = gamma - beta.  The chord is evaluated as
``2 r sin(theta3/2)``, identical to Eq. (1)'s square root for theta3 in [0, pi] but without its
cancellation near 0 (so lambda'(0) is exact).

Domain: theta3 in [0, ``pip_domain_max``] (the wire cannot shorten |BA| below |l3 - s|);
outside it the functions raise :class:`CouplingDomainError` naming the offending angles.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from hiro_kinematics.errors import CouplingDomainError
from hiro_kinematics.hand_model import CouplingGeometry

_EPS = 1e-12


def _as_angles(values: npt.ArrayLike, what: str) -> np.ndarray:
    arr = np.asarray(values, dtype=np.float64)
    bad = ~np.isfinite(arr)
    if bad.any():
        raise CouplingDomainError(f"non-finite {what} angles: {arr[bad][:5].tolist()}")
    return arr


def check_pip_domain(geom: CouplingGeometry, theta3: npt.ArrayLike) -> np.ndarray:
    """Return ``theta3`` as float64, or raise CouplingDomainError listing angles outside the domain."""
    arr = _as_angles(theta3, "PIP")
    hi = geom.pip_domain_max
    bad = (arr < -_EPS) | (arr > hi + _EPS)
    if bad.any():
        raise CouplingDomainError(
            f"PIP angles {arr[bad][:5].tolist()} rad outside the coupling domain [0, {hi:.6f}] rad"
        )
    return arr


def coupling_angle_unchecked(geom: CouplingGeometry, theta3: np.ndarray) -> np.ndarray:
    """lambda(theta3) without domain checks (callers have validated theta3). Radians, any shape."""
    chord = (2.0 * geom.r) * np.sin(0.5 * theta3)
    l2 = geom.l1 - chord
    cos_beta = (geom.l3**2 + geom.s**2 - l2 * l2) * (1.0 / (2.0 * geom.l3 * geom.s))
    return geom.gamma - np.arccos(np.clip(cos_beta, -1.0, 1.0))


def coupling_angle(geom: CouplingGeometry, theta3: npt.ArrayLike) -> np.ndarray:
    """DIP angle theta4 = lambda(theta3), radians; ``theta3`` any shape, result same shape."""
    return coupling_angle_unchecked(geom, check_pip_domain(geom, theta3))


def coupling_angle_eq1(geom: CouplingGeometry, theta3: npt.ArrayLike) -> np.ndarray:
    """Eq. (1) literally as printed (with its square root); for comparison and tests."""
    t = check_pip_domain(geom, theta3)
    r, l1, l3, s = geom.r, geom.l1, geom.l3, geom.s
    c1 = l3**2 + s**2 - l1**2 - 2.0 * r**2
    num = c1 + 2.0 * l1 * np.sqrt(np.maximum(2.0 * r**2 * (1.0 - np.cos(t)), 0.0)) + 2.0 * r**2 * np.cos(t)
    out: np.ndarray = geom.gamma - np.arccos(np.clip(num / (2.0 * l3 * s), -1.0, 1.0))
    return out


def coupling_derivative_unchecked(geom: CouplingGeometry, theta3: np.ndarray) -> np.ndarray:
    """d lambda / d theta3 without domain checks (dimensionless)."""
    chord = (2.0 * geom.r) * np.sin(0.5 * theta3)
    l2 = geom.l1 - chord
    cos_beta = (geom.l3**2 + geom.s**2 - l2 * l2) / (2.0 * geom.l3 * geom.s)
    sin_beta = np.sqrt(np.maximum(1.0 - cos_beta * cos_beta, _EPS))
    # d cos(beta)/d theta3 = l2 * dchord/dtheta3 / (l3 s);  theta4 = gamma - arccos(cos beta)
    return l2 * geom.r * np.cos(0.5 * theta3) / (geom.l3 * geom.s * sin_beta)


def coupling_derivative(geom: CouplingGeometry, theta3: npt.ArrayLike) -> np.ndarray:
    """d lambda / d theta3 at ``theta3`` (radians), same shape."""
    return coupling_derivative_unchecked(geom, check_pip_domain(geom, theta3))


def coupling_range(geom: CouplingGeometry) -> tuple[float, float]:
    """The DIP angles lambda maps the whole PIP domain to, radians."""
    return 0.0, float(coupling_angle_unchecked(geom, np.array(geom.pip_domain_max)))


def coupling_inverse(geom: CouplingGeometry, theta4: npt.ArrayLike) -> np.ndarray:
    """theta3 = lambda^-1(theta4), radians; raises CouplingDomainError outside lambda's range."""
    t4 = _as_angles(theta4, "DIP")
    lo, hi = coupling_range(geom)
    bad = (t4 < lo - _EPS) | (t4 > hi + _EPS)
    if bad.any():
        raise CouplingDomainError(f"DIP angles {t4[bad][:5].tolist()} rad outside lambda's range [{lo}, {hi:.6f}] rad")
    beta = geom.gamma - t4
    l2 = np.sqrt(np.maximum(geom.l3**2 + geom.s**2 - 2.0 * geom.l3 * geom.s * np.cos(beta), 0.0))
    chord = geom.l1 - l2
    return 2.0 * np.arcsin(np.clip(chord / (2.0 * geom.r), 0.0, 1.0))


def coupling_table(geom: CouplingGeometry, n: int = 10, upper: float = np.pi / 2) -> np.ndarray:
    """``(n + 1, 2)`` table of (theta3, lambda(theta3)) in degrees over [0, upper] (for docs)."""
    t = np.linspace(0.0, upper, n + 1)
    table: np.ndarray = np.degrees(np.stack([t, coupling_angle(geom, t)], axis=1))
    return table
