"""The PIP-DIP coupling as MuJoCo can express it (pure): a polynomial fit of lambda.

MuJoCo's joint equality ``polycoef`` holds a polynomial of degree <= 4 in the PIP angle; the
hand description's lambda (``hiro_kinematics.coupling``) is a four-bar linkage, so the model
carries a least-squares fit of it, whose worst error :func:`coupling_fit` reports.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np

from hiro_kinematics.coupling import coupling_angle
from hiro_kinematics.hand_model import CouplingGeometry
from hiro_sim.errors import ModelBuildError

COUPLING_DEGREE: Final[int] = 4
"""Degree of the polynomial that approximates lambda (MuJoCo allows up to 4)."""


@dataclass(frozen=True)
class CouplingFit:
    """Polynomial fit of lambda: ``coefs`` (5,) for MuJoCo's polycoef (ascending powers),
    worst absolute error over the PIP range (radians) and the PIP range fitted."""

    coefs: np.ndarray
    max_error_rad: float
    pip_range: tuple[float, float]


def coupling_fit(
    coupling: CouplingGeometry, pip_lower: float, pip_upper: float, degree: int = COUPLING_DEGREE
) -> CouplingFit:
    """Least-squares fit of lambda over ``[pip_lower, pip_upper]`` (radians)."""
    if not 1 <= degree <= 4:
        raise ModelBuildError(f"MuJoCo polycoef allows degree 1..4, got {degree}")
    grid = np.linspace(pip_lower, pip_upper, 721)
    lam = coupling_angle(coupling, grid)
    # No constant term: lambda(0) = 0 holds exactly, so the open hand satisfies the equality.
    powers = np.stack([grid**k for k in range(1, degree + 1)], axis=1)
    coefs = np.linalg.lstsq(powers, lam, rcond=None)[0]
    full = np.zeros(5)
    full[1 : degree + 1] = coefs
    err = np.abs(np.polynomial.polynomial.polyval(grid, full) - lam)
    return CouplingFit(full, float(err.max()), (pip_lower, pip_upper))
