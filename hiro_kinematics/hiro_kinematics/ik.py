"""Fingertip Jacobians and damped-least-squares position IK (pure numpy; no ROS imports).

Each finger is solved on its own 3 actuated joints (mcp_roll, mcp_pitch, pip) with the DIP
tied to the PIP by lambda (so the Jacobian's PIP column includes d lambda / d theta3).
Joint limits are honoured by projection plus an active set: a joint at a bound whose step would
leave the feasible box is frozen for that step.  A target counts as reached when the remaining
fingertip distance is at most ``tolerance``; otherwise the best configuration found is
returned with its residual (``reached = False``), after restarts from a few fixed seeds.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from hiro_kinematics.coupling import coupling_derivative_unchecked
from hiro_kinematics.errors import TargetError, UnreachableTargetError
from hiro_kinematics.fk import check_joints, finger_positions, finger_row_angles
from hiro_kinematics.hand_model import FingerModel, HandModel, load_hand_model
from hiro_msgs_py.joints import FINGER_NAMES
from hiro_msgs_py.validation import require_positive


@dataclass(frozen=True)
class IKOptions:
    """Solver settings: ``tolerance`` and ``damping`` in metres, ``max_step`` in radians."""

    tolerance: float = 1e-5
    damping: float = 1e-3
    max_iterations: int = 200
    max_step: float = 0.3
    restarts: bool = True

    def __post_init__(self) -> None:
        require_positive("IK tolerance (m)", self.tolerance)
        if not (math.isfinite(self.damping) and self.damping >= 0.0):
            raise ValueError(f"IK damping must be >= 0 m, got {self.damping}")
        if self.max_iterations < 1:
            raise ValueError(f"IK max_iterations must be >= 1, got {self.max_iterations}")
        require_positive("IK max_step (rad)", self.max_step)


@dataclass(frozen=True)
class FingerIKResult:
    """``q``: ``(N, 3)`` rad; ``residual``: ``(N,)`` m; ``reached``: ``(N,)`` bool."""

    q: np.ndarray
    residual: np.ndarray
    reached: np.ndarray
    iterations: int


@dataclass(frozen=True)
class HandIKResult:
    """Whole-hand IK: ``q`` ``(15,)`` rad (unrequested fingers keep the seed), per requested
    finger the residual (m) and whether it was reached."""

    q: np.ndarray
    residuals: dict[str, float]
    reached: dict[str, bool]

    @property
    def success(self) -> bool:
        return all(self.reached.values())


def finger_jacobian(finger: FingerModel, q3: npt.ArrayLike) -> np.ndarray:
    """d(fingertip position in the palm frame) / d(mcp_roll, mcp_pitch, pip): ``(N, 3, 3)`` m/rad.

    ``q3``: ``(N, 3)`` radians (not validated).  The PIP column includes the coupled DIP.
    """
    q3 = np.atleast_2d(np.asarray(q3, dtype=np.float64))
    n = q3.shape[0]
    angles = finger_row_angles(finger, q3) + np.array([row.theta_offset for row in finger.dh])
    phi = np.cumsum(angles[:, 1:], axis=1)  # cumulative flexion of the tail rows
    a_tail = np.array([row.a for row in finger.dh[1:]])
    # d phi_k / d (pitch, pip): pitch moves all; pip moves rows >= pip row, the dip also by lambda'
    dphi = np.zeros((n, phi.shape[1], 2))
    dphi[:, :, 0] = 1.0
    dphi[:, 1:, 1] = 1.0
    if finger.coupling is not None:
        dphi[:, 2, 1] += coupling_derivative_unchecked(finger.coupling, q3[:, 2])
    sin_phi, cos_phi = np.sin(phi), np.cos(phi)
    u = finger.dh[0].a + (a_tail * cos_phi).sum(axis=1)
    v = (a_tail * sin_phi).sum(axis=1)
    du = -np.einsum("nk,nkj->nj", a_tail * sin_phi, dphi)
    dv = np.einsum("nk,nkj->nj", a_tail * cos_phi, dphi)
    c1, s1 = np.cos(angles[:, 0]), np.sin(angles[:, 0])
    ca, sa = math.cos(finger.dh[0].alpha), math.sin(finger.dh[0].alpha)
    local = np.empty((n, 3, 3))
    local[:, 0, 0] = -u * s1 - v * ca * c1
    local[:, 1, 0] = u * c1 - v * ca * s1
    local[:, 2, 0] = 0.0
    local[:, 0, 1:] = du * c1[:, None] - dv * (ca * s1)[:, None]
    local[:, 1, 1:] = du * s1[:, None] + dv * (ca * c1)[:, None]
    local[:, 2, 1:] = dv * sa
    return finger.mount.rotation @ local


def hand_jacobian(model: HandModel | None, q: npt.ArrayLike) -> np.ndarray:
    """Per-finger fingertip Jacobians ``(N, 5, 3, 3)`` (or ``(5, 3, 3)``) from ``(N, 15)`` joints.

    Fingers are independent chains, so the full ``(15, 15)`` Jacobian is block diagonal with
    these blocks.  Validates ``q`` like forward_kinematics.
    """
    hand = load_hand_model() if model is None else model
    arr, single = check_joints(hand, q)
    out = np.stack([finger_jacobian(f, arr[:, 3 * i : 3 * i + 3]) for i, f in enumerate(hand.fingers)], axis=1)
    return out[0] if single else out


_STALL_ITERATIONS = 15
_PROGRESS = 1e-10  # m: less improvement than this counts as no progress


def _restart_seeds(finger: FingerModel) -> list[np.ndarray]:
    lo = np.array([lim.lower for lim in finger.actuated_limits])
    hi = np.array([lim.upper for lim in finger.actuated_limits])
    mid = 0.5 * (lo + hi)
    fractions = [(0.5, 0.5, 0.5), (0.5, 0.15, 0.85), (0.5, 0.85, 0.15), (0.2, 0.6, 0.4), (0.8, 0.6, 0.4)]
    return [np.clip(mid + (np.array(f) - 0.5) * (hi - lo), lo, hi) for f in fractions]


def _dls(
    finger: FingerModel, targets: np.ndarray, seed: np.ndarray, options: IKOptions
) -> tuple[np.ndarray, np.ndarray, int]:
    lo = np.array([lim.lower for lim in finger.actuated_limits])
    hi = np.array([lim.upper for lim in finger.actuated_limits])
    q = np.clip(seed, lo, hi)
    damp2 = options.damping**2
    eye = np.eye(3)
    err = targets - finger_positions(finger, q)
    dist = np.linalg.norm(err, axis=1)
    best_q, best_dist = q.copy(), dist.copy()
    stalled = np.zeros(dist.shape[0], dtype=np.int64)  # iterations without real progress
    it = 0
    while it < options.max_iterations:
        it += 1
        # keep polishing a little below tolerance; give up on samples that stopped improving
        active = (best_dist > options.tolerance * 0.01) & (stalled < _STALL_ITERATIONS)
        if not active.any():
            break
        idx = np.flatnonzero(active)
        qa, ea = q[idx], err[idx]
        jac = finger_jacobian(finger, qa)
        for _ in range(2):  # second pass with joints pinned at their bounds removed
            # damping fades with the error (Levenberg-style): robust far away, quadratic near
            lam2 = np.minimum(damp2, dist[idx] ** 2)[:, None, None]
            jjt = jac @ jac.transpose(0, 2, 1) + lam2 * eye
            dq = np.einsum("nji,nj->ni", jac, np.linalg.solve(jjt, ea[..., None])[..., 0])
            pinned = ((qa <= lo) & (dq < 0.0)) | ((qa >= hi) & (dq > 0.0))
            if not pinned.any():
                break
            jac = jac * ~pinned[:, None, :]
        step = np.linalg.norm(dq, axis=1, keepdims=True)
        dq *= np.minimum(1.0, options.max_step / np.maximum(step, 1e-300))
        q[idx] = np.clip(qa + dq, lo, hi)
        err[idx] = targets[idx] - finger_positions(finger, q[idx])
        dist[idx] = np.linalg.norm(err[idx], axis=1)
        progress = dist < best_dist - _PROGRESS
        stalled[idx] = np.where(progress[idx], 0, stalled[idx] + 1)
        better = dist < best_dist
        best_q[better], best_dist[better] = q[better], dist[better]
    return best_q, best_dist, it


def solve_finger_ik(
    finger: FingerModel, targets: npt.ArrayLike, seed: npt.ArrayLike | None = None, options: IKOptions | None = None
) -> FingerIKResult:
    """Joint angles of ``finger`` that bring its tip to ``targets`` (palm frame, metres).

    ``targets``: ``(3,)`` or ``(N, 3)``; ``seed``: ``(3,)`` or ``(N, 3)`` radians (default:
    mid-range).  Never raises for unreachable targets: check ``reached`` / ``residual``.
    """
    opts = options or IKOptions()
    tgt = np.asarray(targets, dtype=np.float64)
    single = tgt.ndim == 1
    tgt = np.atleast_2d(tgt)
    if tgt.shape[1:] != (3,) or not np.isfinite(tgt).all():
        raise TargetError(f"{finger.name}: targets must be finite (N, 3) metres, got {np.asarray(targets).tolist()}")
    n = tgt.shape[0]
    seeds = _restart_seeds(finger)
    start = np.broadcast_to(seeds[0] if seed is None else np.asarray(seed, dtype=np.float64), (n, 3)).copy()
    q, dist, iterations = _dls(finger, tgt, start, opts)
    if opts.restarts:
        for extra in seeds:
            failed = np.flatnonzero(dist > opts.tolerance)
            if failed.size == 0:
                break
            q2, d2, it2 = _dls(finger, tgt[failed], np.broadcast_to(extra, (failed.size, 3)).copy(), opts)
            better = d2 < dist[failed]
            q[failed[better]], dist[failed[better]] = q2[better], d2[better]
            iterations += it2
    reached = dist <= opts.tolerance
    if single:
        return FingerIKResult(q[0], dist[:1], reached[:1], iterations)
    return FingerIKResult(q, dist, reached, iterations)


def solve_hand_ik(
    model: HandModel | None,
    targets: Mapping[str, npt.ArrayLike],
    seed: npt.ArrayLike | None = None,
    options: IKOptions | None = None,
    *,
    strict: bool = False,
) -> HandIKResult:
    """IK for the named fingertips (palm frame, metres); unnamed fingers keep ``seed``.

    ``seed``: ``(15,)`` radians within the limits (default: the model's home).  Raises
    TargetError for unknown fingers or bad targets, JointInputError / JointLimitError for a
    bad seed, and with ``strict`` UnreachableTargetError when a finger is not reached.
    """
    hand = load_hand_model() if model is None else model
    unknown = [name for name in targets if name not in FINGER_NAMES]
    if unknown:
        raise TargetError(f"unknown fingers {unknown}; expected names from {FINGER_NAMES}")
    q = hand.home.copy() if seed is None else check_joints(hand, seed)[0][0].copy()
    if q.shape != (15,):
        raise TargetError(f"the IK seed must be one (15,) configuration, got shape {q.shape}")
    residuals: dict[str, float] = {}
    reached: dict[str, bool] = {}
    for name, target in targets.items():
        i = FINGER_NAMES.index(name)
        tgt = np.asarray(target, dtype=np.float64)
        if tgt.shape != (3,) or not np.isfinite(tgt).all():
            raise TargetError(f"target of {name} must be 3 finite metres, got {np.asarray(target).tolist()}")
        res = solve_finger_ik(hand.fingers[i], tgt, q[3 * i : 3 * i + 3], options)
        q[3 * i : 3 * i + 3] = res.q
        residuals[name] = float(res.residual[0])
        reached[name] = bool(res.reached[0])
    result = HandIKResult(q, residuals, reached)
    if strict and not result.success:
        failed = {k: v for k, v in residuals.items() if not reached[k]}
        raise UnreachableTargetError(
            "unreachable: " + ", ".join(f"{k} residual {v * 1e3:.3f} mm" for k, v in failed.items()), failed
        )
    return result
