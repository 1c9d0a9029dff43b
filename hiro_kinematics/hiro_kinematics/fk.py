"""Forward kinematics of the whole hand (pure, batched numpy; no ROS imports).

Input: the 15 actuated joints ``(15,)`` or ``(N, 15)`` in canonical order (hiro_msgs_py.joints),
radians; each DIP is derived as lambda(PIP) (coupling.py).  Output in the palm frame, metres.

* :func:`forward_kinematics` -> :class:`FingertipPoses` (positions ``(N, 5, 3)``, rotations
  ``(N, 5, 3, 3)``), a closed form of the D-H product (Eqs. 3-4) that exploits the parallel
  flexion axes of Table 2 (rows after the roll have alpha = d = 0), so it is pure array
  arithmetic: 1e6 configurations take about a second.
* :func:`fingertip_positions`: positions only (faster).
* :func:`link_frames`: every D-H frame of every finger as ``(N, rows + 1, 4, 4)`` homogeneous
  transforms by the literal matrix product (for simulators and the URDF check).
* :func:`fk_reference`: one configuration by a pure-Python 4x4 product (math module only): the
  per-sample baseline of the benchmark and an independent oracle for tests.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import numpy.typing as npt

from hiro_kinematics.coupling import check_pip_domain, coupling_angle_unchecked
from hiro_kinematics.errors import JointInputError, JointLimitError
from hiro_kinematics.hand_model import FingerModel, HandModel, Pose, load_hand_model
from hiro_msgs_py.joints import JOINT_NAMES, NUM_FINGERS, NUM_JOINTS

LIMIT_TOLERANCE = 1e-9
"""Radians by which an angle may exceed a limit (float round-off) before it is rejected."""

_CHUNK = 16384  # rows per block: keeps the temporaries in cache
_HALF_ANGLE_LIMIT = 2.0 * math.pi / 3.0


@dataclass(frozen=True)
class FingertipPoses:
    """Fingertip poses in the palm frame.

    ``positions``: ``(N, 5, 3)`` metres; ``rotations``: ``(N, 5, 3, 3)`` (columns = fingertip
    frame axes; x along the distal phalanx, z along the last flexion axis), or ``(5, 3)`` /
    ``(5, 3, 3)`` for a single ``(15,)`` configuration.  Finger order = FINGER_NAMES.
    Batched results are transposed views of joint-major storage (not C-contiguous; use
    ``np.ascontiguousarray`` where a consumer needs that).
    """

    positions: np.ndarray
    rotations: np.ndarray


@dataclass(frozen=True)
class _FingerConstants:
    rot_mount_terms: tuple[tuple[tuple[int, float], ...], ...]  # per row: its non-zero (j, R_ij)
    pos_offset: tuple[float, float, float]  # mount position + d1 along the mount's z
    cos_gamma: float
    sin_gamma: float
    inv_2l3s: float
    a1: float
    d1: float
    cos_alpha1: float
    sin_alpha1: float
    offsets: tuple[float, ...]
    tail_a: tuple[float, ...]  # a of the rows after the roll
    finger: FingerModel


@functools.lru_cache(maxsize=32)
def _finger_constants(f: FingerModel) -> _FingerConstants:
    return _FingerConstants(
        rot_mount_terms=tuple(
            tuple((j, float(v)) for j, v in enumerate(row) if abs(v) >= 1e-15) for row in f.mount.rotation
        ),
        pos_offset=tuple(  # type: ignore[arg-type]
            float(v) for v in np.asarray(f.mount.xyz) + f.dh[0].d * f.mount.rotation[:, 2]
        ),
        cos_gamma=math.cos(f.coupling.gamma) if f.coupling else 1.0,
        sin_gamma=math.sin(f.coupling.gamma) if f.coupling else 0.0,
        inv_2l3s=1.0 / (2.0 * f.coupling.l3 * f.coupling.s) if f.coupling else 0.0,
        a1=f.dh[0].a,
        d1=f.dh[0].d,
        cos_alpha1=math.cos(f.dh[0].alpha),
        sin_alpha1=math.sin(f.dh[0].alpha),
        offsets=tuple(row.theta_offset for row in f.dh),
        tail_a=tuple(row.a for row in f.dh[1:]),
        finger=f,
    )


@functools.lru_cache(maxsize=8)
def _constants(model: HandModel) -> tuple[_FingerConstants, ...]:
    return tuple(_finger_constants(f) for f in model.fingers)


def _model(model: HandModel | None) -> HandModel:
    return load_hand_model() if model is None else model


def check_joints(model: HandModel, q: npt.ArrayLike, *, check_limits: bool = True) -> tuple[np.ndarray, bool]:
    """Validate joint angles; return ``((N, 15) float64, was_single)``.

    Raises JointInputError (wrong shape, NaN/inf), JointLimitError (outside the limits, when
    ``check_limits``) and CouplingDomainError (a PIP outside the coupling's domain), each naming
    the joint and value.
    """
    try:
        arr = np.asarray(q, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise JointInputError(f"joint angles are not numbers: {err}") from err
    single = arr.ndim == 1
    if single:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != NUM_JOINTS:
        raise JointInputError(f"joint angles must have shape (15,) or (N, 15), got {np.shape(q)}")
    finite = np.isfinite(arr)
    if not finite.all():
        row, col = np.argwhere(~finite)[0]
        raise JointInputError(f"non-finite joint angle {JOINT_NAMES[col]} = {arr[row, col]} (sample {row})")
    if check_limits:
        lo, hi = model.lower_limits, model.upper_limits
        bad = (arr < lo - LIMIT_TOLERANCE) | (arr > hi + LIMIT_TOLERANCE)
        if bad.any():
            row, col = np.argwhere(bad)[0]
            raise JointLimitError(
                f"joint {JOINT_NAMES[col]} = {arr[row, col]:.6g} rad "
                f"({math.degrees(arr[row, col]):.3f} deg, sample {row}) outside its limits "
                f"[{lo[col]:.6g}, {hi[col]:.6g}] rad; {int(bad.sum())} value(s) out of range"
            )
    else:
        for i, f in enumerate(model.fingers):
            if f.coupling is not None:
                check_pip_domain(f.coupling, arr[:, 3 * i + 2])
    return arr, single


def clamp_measured(model: HandModel, q: npt.ArrayLike, margin_rad: float) -> np.ndarray:
    """Measured joint angles (``(15,)`` or ``(N, 15)``, radians) with every value that lies
    outside the hand's limits by at most ``margin_rad`` moved onto the limit it passed.

    A potentiometer reads a joint resting on its end stop a little beyond it (sensor noise,
    calibration); such a reading is a valid state at the limit, not a bad message.  Values
    further out, NaN and inf are returned unchanged, so ``check_joints`` still rejects them."""
    if not (math.isfinite(margin_rad) and margin_rad >= 0.0):
        raise ValueError(f"the measured-limit margin must be a finite angle >= 0 rad, got {margin_rad}")
    arr = np.array(q, dtype=np.float64)
    lo, hi = model.lower_limits, model.upper_limits
    below = (arr < lo) & (arr >= lo - margin_rad)
    above = (arr > hi) & (arr <= hi + margin_rad)
    return np.where(below, lo, np.where(above, hi, arr))


def finger_row_angles(finger: FingerModel, q3: np.ndarray) -> np.ndarray:
    """D-H joint variables (before theta offsets) of ``finger`` from its ``(N, 3)`` actuated
    joints: ``(N, rows)`` = roll, pitch, pip (, lambda(pip))."""
    if finger.coupling is None:
        return q3.copy()
    return np.concatenate([q3, coupling_angle_unchecked(finger.coupling, q3[:, 2])[:, None]], axis=1)


class _ArrayMath:
    """Elementwise functions over numpy arrays (the batched path)."""

    cos = staticmethod(np.cos)
    sin = staticmethod(np.sin)

    @staticmethod
    def sqrt(x: Any) -> Any:
        return np.sqrt(np.maximum(x, 0.0))

    @staticmethod
    def clip1(x: Any) -> Any:
        return np.clip(x, -1.0, 1.0)

    @staticmethod
    def cos_sin(x: Any) -> tuple[Any, Any]:
        """(cos x, sin x) from one sine of the half angle where that is well conditioned.

        For |x| <= 2 pi / 3, cos(x / 2) >= 1/2, so cos = 1 - 2 sin^2(x/2), sin = 2 sin(x/2)
        cos(x/2) are exact to round-off at a third of the cost of np.cos + np.sin.
        """
        if x.size and float(np.abs(x).max()) <= _HALF_ANGLE_LIMIT:
            sh = np.sin(0.5 * x)
            sh2 = sh * sh
            return 1.0 - 2.0 * sh2, 2.0 * sh * np.sqrt(1.0 - sh2)
        return np.cos(x), np.sin(x)


class _ScalarMath:
    """The same functions over Python floats (the single-configuration path: no numpy overhead)."""

    cos = staticmethod(math.cos)
    sin = staticmethod(math.sin)

    @staticmethod
    def sqrt(x: Any) -> Any:
        return math.sqrt(max(x, 0.0))

    @staticmethod
    def clip1(x: Any) -> Any:
        return min(1.0, max(-1.0, x))

    @staticmethod
    def cos_sin(x: Any) -> tuple[Any, Any]:
        return math.cos(x), math.sin(x)


def _rotate(cos_sin: tuple[Any, Any], angle: float) -> tuple[Any, Any]:
    """(cos, sin) of (x + angle) from (cos x, sin x); identity when angle == 0."""
    c, s = cos_sin
    if angle == 0.0:
        return c, s
    ca, sa = math.cos(angle), math.sin(angle)
    return c * ca - s * sa, s * ca + c * sa


def _add(c1: Any, s1: Any, c2: Any, s2: Any) -> tuple[Any, Any]:
    """(cos, sin) of a sum of two angles from theirs."""
    return c1 * c2 - s1 * s2, s1 * c2 + c1 * s2


def _combine(terms: tuple[tuple[int, float], ...], vec: Sequence[Any], start: Any) -> Any:
    """``start + sum(coeff * vec[j] for j, coeff in terms)`` (a row of the mount rotation)."""
    acc = start
    for j, coeff in terms:
        acc = acc + coeff * vec[j]
    return acc


def _closed_form(
    c: _FingerConstants, roll: Any, pitch: Any, pip: Any, xp: Any, rotations: bool
) -> tuple[tuple[Any, Any, Any], tuple[tuple[Any, Any, Any], ...] | None]:
    """Closed-form D-H product of one finger: fingertip position and rotation in the palm frame.

    Works on floats (``xp = _ScalarMath``) and on arrays (``xp = _ArrayMath``).  Returns
    ``((px, py, pz), rot)`` with ``rot[i][k]`` the palm-frame entry (i, k), or None.  Uses
    angle-addition identities so that a finger costs at most five transcendental calls (cos/sin
    of roll and pitch, sin(pip/2)), on arrays within +-120 deg just three half-angle sines plus
    square roots; lambda's cos/sin follow from Eq. 1's cos(beta) without an arccos.
    """
    c1, s1 = _rotate(xp.cos_sin(roll), c.offsets[0])
    cp, sp = _rotate(xp.cos_sin(pitch), c.offsets[1])
    u = c.tail_a[0] * cp
    v = c.tail_a[0] * sp
    coupling = c.finger.coupling
    if coupling is None:
        c3, s3 = xp.cos_sin(pip)
    else:
        sh = xp.sin(0.5 * pip)  # pip in [0, pi] (coupling domain), so cos(pip/2) >= 0
        ch = xp.sqrt(1.0 - sh * sh)
        c3, s3 = 1.0 - 2.0 * sh * sh, 2.0 * sh * ch
    cp, sp = _add(cp, sp, *_rotate((c3, s3), c.offsets[2]))
    if coupling is not None:
        u = u + c.tail_a[1] * cp
        v = v + c.tail_a[1] * sp
        l2 = coupling.l1 - (2.0 * coupling.r) * sh
        cb = xp.clip1((coupling.l3**2 + coupling.s**2 - l2 * l2) * c.inv_2l3s)
        sb = xp.sqrt(1.0 - cb * cb)
        c4, s4 = c.cos_gamma * cb + c.sin_gamma * sb, c.sin_gamma * cb - c.cos_gamma * sb
        cp, sp = _add(cp, sp, *_rotate((c4, s4), c.offsets[3]))  # theta4 = gamma - beta
    u = u + c.tail_a[-1] * cp + c.a1
    v = v + c.tail_a[-1] * sp
    # tip in the finger base frame: Rz(th1) Tx(a1) Rx(alpha1) applied to (u, v, 0) ...
    vc = v * c.cos_alpha1
    local = (u * c1 - vc * s1, u * s1 + vc * c1, v * c.sin_alpha1)
    # ... then into the palm frame, skipping the mount rotation's zero entries
    terms = c.rot_mount_terms
    pos = (
        _combine(terms[0], local, c.pos_offset[0]),
        _combine(terms[1], local, c.pos_offset[1]),
        _combine(terms[2], local, c.pos_offset[2]),
    )
    if not rotations:
        return pos, None
    # R_local = Rz(th1) Rx(alpha1) Rz(phi), columns x_t, y_t, z_t; R_palm = R_mount @ R_local
    ca, sa = c.cos_alpha1, c.sin_alpha1
    s1ca, c1ca = s1 * ca, c1 * ca
    cols = (
        (cp * c1 - sp * s1ca, cp * s1 + sp * c1ca, sp * sa),
        (-sp * c1 - cp * s1ca, -sp * s1 + cp * c1ca, cp * sa),
        (s1 * sa, -c1 * sa, ca),
    )
    rot = tuple(tuple(_combine(terms[i], cols[k], 0.0) for k in range(3)) for i in range(3))
    return pos, rot


def _finger_block(c: _FingerConstants, q3: np.ndarray, pos_out: np.ndarray, rot_out: np.ndarray | None) -> None:
    """The closed form for a block of samples, joint-major: ``q3`` ``(3, n)`` (roll, pitch, pip),
    written into ``pos_out`` ``(3, n)`` and ``rot_out`` ``(3, 3, n)`` (contiguous rows: fast)."""
    pos, rot = _closed_form(c, q3[0], q3[1], q3[2], _ArrayMath, rot_out is not None)
    for i in range(3):
        pos_out[i] = pos[i]
    if rot_out is not None and rot is not None:
        for i in range(3):
            for k in range(3):
                rot_out[i, k] = rot[i][k]


def forward_kinematics(
    model: HandModel | None, q: npt.ArrayLike, *, check_limits: bool = True, rotations: bool = True
) -> FingertipPoses:
    """Fingertip poses of the five fingers in the palm frame.

    ``q``: ``(15,)`` or ``(N, 15)`` radians, canonical order.  With ``rotations=False`` the
    ``rotations`` field is an empty array (saves ~60 % of the time).  ``check_limits=False``
    allows angles outside the joint limits (workspace studies) but still rejects NaN and PIP
    angles outside the coupling domain.
    """
    hand = _model(model)
    arr, single = check_joints(hand, q, check_limits=check_limits)
    consts = _constants(hand)
    if single:
        row = arr[0].tolist()
        pos_list, rot_list = [], []
        for i, c in enumerate(consts):
            p, r = _closed_form(c, row[3 * i], row[3 * i + 1], row[3 * i + 2], _ScalarMath, rotations)
            pos_list.append(p)
            rot_list.append(r)
        return FingertipPoses(np.array(pos_list), np.array(rot_list) if rotations else np.empty((0, NUM_FINGERS, 3, 3)))
    # joint-major working layout: every array the closed form touches is a contiguous row
    n = arr.shape[0]
    q_t = np.ascontiguousarray(arr.T)
    positions = np.empty((NUM_FINGERS, 3, n))
    rots = np.empty((NUM_FINGERS, 3, 3, n)) if rotations else None
    for start in range(0, n, _CHUNK):
        stop = min(start + _CHUNK, n)
        for i, c in enumerate(consts):
            _finger_block(
                c,
                q_t[3 * i : 3 * i + 3, start:stop],
                positions[i, :, start:stop],
                rots[i, :, :, start:stop] if rots is not None else None,
            )
    return FingertipPoses(
        positions.transpose(2, 0, 1),
        rots.transpose(3, 0, 1, 2) if rots is not None else np.empty((0, NUM_FINGERS, 3, 3)),
    )


def fingertip_positions(model: HandModel | None, q: npt.ArrayLike, *, check_limits: bool = True) -> np.ndarray:
    """Fingertip positions ``(N, 5, 3)`` (or ``(5, 3)``), palm frame, metres."""
    return forward_kinematics(model, q, check_limits=check_limits, rotations=False).positions


def finger_positions(finger: FingerModel, q3: npt.ArrayLike, *, mount: bool = True) -> np.ndarray:
    """Fingertip positions ``(N, 3)`` of one finger from its ``(N, 3)`` actuated joints, metres
    (not validated; callers check).  ``mount=False``: in the finger base (MCP roll) frame."""
    q_t = np.ascontiguousarray(np.asarray(q3, dtype=np.float64).T)
    out = np.empty((3, q_t.shape[1]))
    _finger_block(_finger_constants(finger if mount else _unmounted(finger)), q_t, out, None)
    return out.T


@functools.lru_cache(maxsize=16)
def _unmounted(finger: FingerModel) -> FingerModel:
    return replace(finger, mount=Pose((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)))


# ------------------------------------------------------------------ literal D-H products


def _dh_matrices(a: float, alpha: float, d: float, theta: np.ndarray) -> np.ndarray:
    """``(N, 4, 4)`` standard D-H transforms Rz(theta) Tz(d) Tx(a) Rx(alpha)."""
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = math.cos(alpha), math.sin(alpha)
    out = np.zeros((theta.shape[0], 4, 4))
    out[:, 0, 0], out[:, 0, 1], out[:, 0, 2], out[:, 0, 3] = ct, -st * ca, st * sa, a * ct
    out[:, 1, 0], out[:, 1, 1], out[:, 1, 2], out[:, 1, 3] = st, ct * ca, -ct * sa, a * st
    out[:, 2, 1], out[:, 2, 2], out[:, 2, 3] = sa, ca, d
    out[:, 3, 3] = 1.0
    return out


def link_frames(model: HandModel | None, q: npt.ArrayLike, *, check_limits: bool = True) -> dict[str, np.ndarray]:
    """Every D-H frame of every finger in the palm frame, by the literal matrix product.

    Returns finger name -> ``(N, rows + 1, 4, 4)``: index 0 is the finger base (MCP roll) frame
    = the mount, index k the frame after D-H row k; the last is the fingertip frame.  For a
    single ``(15,)`` configuration the leading N axis is dropped.
    """
    hand = _model(model)
    arr, single = check_joints(hand, q, check_limits=check_limits)
    out: dict[str, np.ndarray] = {}
    for i, f in enumerate(hand.fingers):
        frames = finger_frames(f, arr[:, 3 * i : 3 * i + 3])
        out[f.name] = frames[0] if single else frames
    return out


def finger_frames(finger: FingerModel, q3: npt.ArrayLike) -> np.ndarray:
    """Every D-H frame of one finger in the palm frame, ``(N, rows + 1, 4, 4)``, from its
    ``(N, 3)`` actuated joints (not validated; callers check): index 0 is the mount, the last
    the fingertip frame (as :func:`link_frames`)."""
    q = np.asarray(q3, dtype=np.float64).reshape(-1, 3)
    angles = finger_row_angles(finger, q)
    frames = np.empty((q.shape[0], len(finger.dh) + 1, 4, 4))
    frames[:, 0] = finger.mount.matrix
    for k, row in enumerate(finger.dh):
        step = _dh_matrices(row.a, row.alpha, row.d, angles[:, k] + row.theta_offset)
        frames[:, k + 1] = frames[:, k] @ step
    return frames


def fk_reference(model: HandModel, q: Sequence[float]) -> list[tuple[list[float], list[list[float]]]]:
    """One configuration by a pure-Python D-H product (no numpy in the loop).

    ``q``: 15 floats, canonical order, radians (not validated).  Returns, per finger in
    FINGER_NAMES order, ``(position [3], rotation [3][3])`` in the palm frame.
    """

    def matmul(x: list[list[float]], y: list[list[float]]) -> list[list[float]]:
        return [[sum(x[i][k] * y[k][j] for k in range(4)) for j in range(4)] for i in range(4)]

    result = []
    for i, f in enumerate(model.fingers):
        qs = [float(v) for v in q[3 * i : 3 * i + 3]]
        if f.coupling is not None:
            g = f.coupling
            chord = 2.0 * g.r * math.sin(0.5 * qs[2])
            l2 = g.l1 - chord
            cb = (g.l3**2 + g.s**2 - l2 * l2) / (2.0 * g.l3 * g.s)
            qs.append(g.gamma - math.acos(max(-1.0, min(1.0, cb))))
        t = [list(map(float, r)) for r in f.mount.matrix]
        for row, qk in zip(f.dh, qs, strict=True):
            th = qk + row.theta_offset
            ct, st, ca, sa = math.cos(th), math.sin(th), math.cos(row.alpha), math.sin(row.alpha)
            t = matmul(
                t,
                [
                    [ct, -st * ca, st * sa, row.a * ct],
                    [st, ct * ca, -ct * sa, row.a * st],
                    [0.0, sa, ca, row.d],
                    [0.0, 0.0, 0.0, 1.0],
                ],
            )
        result.append(([t[0][3], t[1][3], t[2][3]], [r[:3] for r in t[:3]]))
    return result
