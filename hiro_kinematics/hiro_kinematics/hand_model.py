"""The hand description as frozen, validated dataclasses (pure; no ROS imports).

``load_hand_model()`` reads the installed ``share/hiro_kinematics/config/hand.yaml`` (or the
source copy when the package is not installed) into a :class:`HandModel`.  Everything is SI:
metres, kilograms, radians.  The YAML keeps angles in degrees (keys ending in ``_deg``).

Frames (see also README "Hand description"):

* palm frame ``hiro_palm`` (right hand): origin at the centre of the palm box, +x toward the
  fingers, +y toward the thumb side, +z out of the back of the hand; fingers flex toward -z.
* finger base frame = D-H frame 0 at the MCP roll joint: z0 is the roll axis, x0 points along
  the extended finger.  ``FingerModel.mount`` places it in the palm frame.
* standard D-H rows ``T_i = Rz(q_i + theta_offset) Tz(d) Tx(a) Rx(alpha)``, rows in the order
  mcp_roll, mcp_pitch, pip, dip (no dip row for the thumb).  The fingertip is the origin of the
  last D-H frame (x along the distal phalanx).
* zero pose: all joints 0 = fully extended, open hand.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import yaml

from hiro_kinematics.errors import HandModelError
from hiro_msgs_py.joints import FINGER_JOINT_TYPES, FINGER_NAMES, FINGERS_WITH_DIP
from hiro_msgs_py.validation import require_exact_keys

PACKAGE = "hiro_kinematics"
HAND_FILE = "hand.yaml"
SCHEMA_VERSION = 1
_T = TypeVar("_T")
ROW_JOINT_TYPES: tuple[str, ...] = (*FINGER_JOINT_TYPES, "dip")
"""Joint type of each D-H row: mcp_roll, mcp_pitch, pip, dip."""

LINK_TYPES_WITH_DIP: tuple[str, ...] = ("knuckle", "proximal", "intermediate", "distal")
LINK_TYPES_THUMB: tuple[str, ...] = ("knuckle", "proximal", "distal")


def _finite(name: str, value: float) -> float:
    v = float(value)
    if not math.isfinite(v):
        raise HandModelError(f"{name} must be finite, got {value!r}")
    return v


def _positive(name: str, value: float) -> float:
    v = _finite(name, value)
    if v <= 0.0:
        raise HandModelError(f"{name} must be > 0, got {value!r}")
    return v


def rpy_to_matrix(rpy: Sequence[float]) -> np.ndarray:
    """URDF fixed-axis roll-pitch-yaw (radians) -> ``(3, 3)`` rotation ``Rz(y) Ry(p) Rx(r)``."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def matrix_to_rpy(rot: np.ndarray) -> tuple[float, float, float]:
    """Inverse of :func:`rpy_to_matrix` (radians); pitch in [-pi/2, pi/2]."""
    rot = np.asarray(rot, dtype=np.float64)
    sp = -rot[2, 0]
    pitch = math.asin(max(-1.0, min(1.0, sp)))
    if abs(sp) < 1.0 - 1e-12:
        roll = math.atan2(rot[2, 1], rot[2, 2])
        yaw = math.atan2(rot[1, 0], rot[0, 0])
    else:  # gimbal lock: put everything in yaw
        roll = 0.0
        yaw = math.atan2(-rot[0, 1], rot[1, 1])
    return roll, pitch, yaw


@dataclass(frozen=True)
class Pose:
    """A rigid transform: translation ``xyz`` (m) and URDF ``rpy`` (rad) of a child in a parent."""

    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]

    def __post_init__(self) -> None:
        if len(self.xyz) != 3 or len(self.rpy) != 3:
            raise HandModelError(f"pose needs 3 xyz and 3 rpy values, got {self.xyz}, {self.rpy}")
        object.__setattr__(self, "xyz", tuple(_finite("pose xyz", v) for v in self.xyz))
        object.__setattr__(self, "rpy", tuple(_finite("pose rpy", v) for v in self.rpy))

    @property
    def rotation(self) -> np.ndarray:
        """``(3, 3)`` rotation matrix."""
        return rpy_to_matrix(self.rpy)

    @property
    def matrix(self) -> np.ndarray:
        """``(4, 4)`` homogeneous transform."""
        out = np.eye(4)
        out[:3, :3] = self.rotation
        out[:3, 3] = self.xyz
        return out


@dataclass(frozen=True)
class DHRow:
    """One standard Denavit-Hartenberg row: ``Rz(q + theta_offset) Tz(d) Tx(a) Rx(alpha)``.

    ``a`` and ``d`` in metres, ``alpha`` and ``theta_offset`` in radians.
    """

    a: float
    alpha: float
    d: float
    theta_offset: float

    def __post_init__(self) -> None:
        for name in ("a", "alpha", "d", "theta_offset"):
            object.__setattr__(self, name, _finite(f"D-H {name}", getattr(self, name)))
        if self.a <= 0.0:
            raise HandModelError(f"D-H a (link length) must be > 0 m, got {self.a}")

    def matrix(self, q: float) -> np.ndarray:
        """``(4, 4)`` transform of this row at joint angle ``q`` (radians)."""
        th = q + self.theta_offset
        ct, st, ca, sa = math.cos(th), math.sin(th), math.cos(self.alpha), math.sin(self.alpha)
        return np.array(
            [
                [ct, -st * ca, st * sa, self.a * ct],
                [st, ct * ca, -ct * sa, self.a * st],
                [0.0, sa, ca, self.d],
                [0.0, 0.0, 0.0, 1.0],
            ]
        )


@dataclass(frozen=True)
class JointLimit:
    """Position limits of one joint, radians, ``lower < upper``."""

    lower: float
    upper: float

    def __post_init__(self) -> None:
        lo, hi = _finite("joint lower limit", self.lower), _finite("joint upper limit", self.upper)
        if not lo < hi:
            raise HandModelError(f"joint limits need lower < upper, got [{lo}, {hi}] rad")
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)


@dataclass(frozen=True)
class CouplingGeometry:
    """PIP-DIP coupling wire geometry of paper Fig. 4(a), metres.

    ``r`` = |G1 C| (PIP pulley radius), ``l1`` = |B E| (wire from B to the DIP turning point E
    at rest), ``l3`` = |E G2|, ``s`` = |B G2|.  ``gamma`` (angle E-G2-B, radians) is derived so
    that theta4 = lambda(0) = 0: cos(gamma) = (l3^2 + s^2 - l1^2) / (2 l3 s).
    """

    r: float
    l1: float
    l3: float
    s: float

    def __post_init__(self) -> None:
        for name in ("r", "l1", "l3", "s"):
            object.__setattr__(self, name, _positive(f"coupling {name}", getattr(self, name)))
        if not abs(self.l3 - self.s) < self.l1 < self.l3 + self.s:
            raise HandModelError(
                f"coupling triangle B-E-G2 impossible: need |l3 - s| < l1 < l3 + s, got "
                f"l1={self.l1}, l3={self.l3}, s={self.s}"
            )

    @property
    def gamma(self) -> float:
        """Angle between E-G2 and B-G2 at rest, radians."""
        return math.acos((self.l3**2 + self.s**2 - self.l1**2) / (2.0 * self.l3 * self.s))

    @property
    def pip_domain_max(self) -> float:
        """Largest PIP angle (rad) for which Eq. 1 is defined (|BA| shrinks to |l3 - s|)."""
        chord = self.l1 - abs(self.l3 - self.s)  # wire taken up by the PIP, 2 r sin(theta3/2)
        return math.pi if chord >= 2.0 * self.r else 2.0 * math.asin(chord / (2.0 * self.r))


@dataclass(frozen=True)
class LinkGeometry:
    """What a simulator needs of one link (the segment a D-H row moves): capsule radius (m)
    and mass (kg).  Its length is the row's ``a``."""

    name: str
    radius: float
    mass: float

    def __post_init__(self) -> None:
        _positive(f"link {self.name} radius (m)", self.radius)
        _positive(f"link {self.name} mass (kg)", self.mass)


@dataclass(frozen=True, eq=False)
class FingerModel:
    """One finger: D-H chain from its MCP roll frame, limits, mount, coupling and links.

    ``dh``, ``limits``, ``links`` and ``joint_names`` all have one entry per D-H row
    (4 for fingers with a DIP, 3 for the thumb).  ``coupling`` is None exactly when the finger
    has no DIP.
    """

    name: str
    dh: tuple[DHRow, ...]
    limits: tuple[JointLimit, ...]
    mount: Pose
    links: tuple[LinkGeometry, ...]
    coupling: CouplingGeometry | None

    def __post_init__(self) -> None:
        if self.name not in FINGER_NAMES:
            raise HandModelError(f"unknown finger {self.name!r}; expected one of {FINGER_NAMES}")
        n = 4 if self.has_dip else 3
        for what, seq in (("dh rows", self.dh), ("limits", self.limits), ("links", self.links)):
            if len(seq) != n:
                raise HandModelError(f"finger {self.name}: expected {n} {what}, got {len(seq)}")
        if self.has_dip != (self.coupling is not None):
            raise HandModelError(
                f"finger {self.name}: coupling geometry is required exactly for fingers with a "
                f"DIP {FINGERS_WITH_DIP}, got coupling={self.coupling}"
            )
        for row in self.dh[1:]:
            if row.alpha != 0.0 or row.d != 0.0:
                # fk.py's closed form assumes the flexion joints are parallel (as in Table 2)
                raise HandModelError(
                    f"finger {self.name}: rows after mcp_roll must have alpha = d = 0 (parallel "
                    f"flexion axes, paper Table 2), got {row}"
                )
        if self.coupling is not None:
            from hiro_kinematics.coupling import coupling_angle, coupling_derivative

            pip, dip = self.limits[2], self.limits[3]
            if pip.lower < 0.0 or pip.upper > self.coupling.pip_domain_max:
                raise HandModelError(
                    f"finger {self.name}: PIP limits [{pip.lower}, {pip.upper}] rad leave the "
                    f"coupling domain [0, {self.coupling.pip_domain_max}] rad"
                )
            grid = np.linspace(pip.lower, pip.upper, 181)
            lam = coupling_angle(self.coupling, grid)
            if lam.min() < dip.lower - 1e-9 or lam.max() > dip.upper + 1e-9:
                raise HandModelError(
                    f"finger {self.name}: lambda maps the PIP range to [{lam.min()}, {lam.max()}] "
                    f"rad, outside the DIP limits [{dip.lower}, {dip.upper}]"
                )
            if not (coupling_derivative(self.coupling, grid) > 0.0).all():
                raise HandModelError(f"finger {self.name}: coupling is not monotonic over the PIP range")

    @property
    def has_dip(self) -> bool:
        return self.name in FINGERS_WITH_DIP

    @property
    def joint_names(self) -> tuple[str, ...]:
        """One name per D-H row: ``<finger>_mcp_roll``, ``_mcp_pitch``, ``_pip`` (, ``_dip``)."""
        return tuple(f"{self.name}_{t}" for t in ROW_JOINT_TYPES[: len(self.dh)])

    @property
    def link_names(self) -> tuple[str, ...]:
        return tuple(link.name for link in self.links)

    @property
    def actuated_limits(self) -> tuple[JointLimit, JointLimit, JointLimit]:
        """Limits of (mcp_roll, mcp_pitch, pip)."""
        return self.limits[0], self.limits[1], self.limits[2]

    @property
    def length(self) -> float:
        """Sum of the D-H link lengths a, metres."""
        return float(sum(row.a for row in self.dh))


@dataclass(frozen=True)
class PalmModel:
    """The palm: a box of ``size`` (x, y, z extent, m) centred at the palm frame origin."""

    size: tuple[float, float, float]
    mass: float

    def __post_init__(self) -> None:
        if len(self.size) != 3:
            raise HandModelError(f"palm size needs 3 values, got {self.size}")
        object.__setattr__(self, "size", tuple(_positive("palm size (m)", v) for v in self.size))
        _positive("palm mass (kg)", self.mass)


@dataclass(frozen=True, eq=False)
class HandModel:
    """The whole hand: palm plus the five fingers in canonical order (hiro_msgs_py.joints).

    Compared and hashed by identity (``eq=False``), so it is a cheap cache key for the
    precomputed kinematic constants; ``load_hand_model()`` returns one shared instance.
    """

    palm: PalmModel
    fingers: tuple[FingerModel, ...]
    source: str = ""

    def __post_init__(self) -> None:
        names = tuple(f.name for f in self.fingers)
        if names != FINGER_NAMES:
            raise HandModelError(f"fingers must be {FINGER_NAMES} in this order, got {names}")
        from hiro_kinematics.hand_checks import check_rest_clearance

        check_rest_clearance(self)

    def finger(self, name: str) -> FingerModel:
        """The finger called ``name`` (HandModelError if unknown)."""
        for f in self.fingers:
            if f.name == name:
                return f
        raise HandModelError(f"unknown finger {name!r}; expected one of {FINGER_NAMES}")

    @property
    def lower_limits(self) -> np.ndarray:
        """``(15,)`` lower limits of the actuated joints, canonical order, radians."""
        return np.array([lim.lower for f in self.fingers for lim in f.actuated_limits])

    @property
    def upper_limits(self) -> np.ndarray:
        """``(15,)`` upper limits of the actuated joints, canonical order, radians."""
        return np.array([lim.upper for f in self.fingers for lim in f.actuated_limits])

    @property
    def home(self) -> np.ndarray:
        """``(15,)`` home configuration: zero (open hand) clipped into the limits."""
        return np.clip(np.zeros(15), self.lower_limits, self.upper_limits)


# ---------------------------------------------------------------------------------- loading


def _get(mapping: Mapping[str, Any], key: str, where: str) -> Any:
    if not isinstance(mapping, Mapping) or key not in mapping:
        raise HandModelError(f"{where}: missing key {key!r}")
    return mapping[key]


def _numbers(value: Any, n: int, where: str) -> tuple[float, ...]:
    if not isinstance(value, Sequence) or isinstance(value, str) or len(value) != n:
        raise HandModelError(f"{where}: expected a list of {n} numbers, got {value!r}")
    try:
        return tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise HandModelError(f"{where}: expected numbers, got {value!r}") from None


def _finger_from_dict(name: str, data: Mapping[str, Any]) -> FingerModel:
    where = f"fingers.{name}"
    mount = _get(data, "mount", where)
    xyz = _numbers(_get(mount, "xyz", f"{where}.mount"), 3, f"{where}.mount.xyz")
    rpy = _numbers(_get(mount, "rpy_deg", f"{where}.mount"), 3, f"{where}.mount.rpy_deg")
    rows_raw = _get(data, "dh", where)
    limits_raw = _get(data, "limits_deg", where)
    links_raw = _get(data, "links", where)
    for key, seq in (("dh", rows_raw), ("limits_deg", limits_raw), ("links", links_raw)):
        if not isinstance(seq, list):
            raise HandModelError(f"{where}.{key}: expected a list, got {seq!r}")
    rows = []
    for i, row in enumerate(rows_raw):
        a, alpha, d, off = _numbers(row, 4, f"{where}.dh[{i}]")
        rows.append(_at(f"{where}.dh[{i}]", DHRow, a, math.radians(alpha), d, math.radians(off)))
    limits = []
    for i, lim in enumerate(limits_raw):
        lo, hi = _numbers(lim, 2, f"{where}.limits_deg[{i}]")
        limits.append(_at(f"{where}.limits_deg[{i}]", JointLimit, math.radians(lo), math.radians(hi)))
    link_types = LINK_TYPES_WITH_DIP if name in FINGERS_WITH_DIP else LINK_TYPES_THUMB
    links = []
    for i, link in enumerate(links_raw):
        radius, mass = _numbers(link, 2, f"{where}.links[{i}]")
        link_type = link_types[i] if i < len(link_types) else f"link{i}"
        links.append(_at(f"{where}.links[{i}]", LinkGeometry, f"{name}_{link_type}", radius, mass))
    coupling = None
    if "coupling" in data and data["coupling"] is not None:
        c = data["coupling"]
        values = [float(_get(c, k, f"{where}.coupling")) for k in ("r", "l1", "l3", "s")]
        coupling = _at(f"{where}.coupling", CouplingGeometry, *values)
    pose = _at(f"{where}.mount", Pose, xyz, tuple(math.radians(v) for v in rpy))
    return _at(where, FingerModel, name, tuple(rows), tuple(limits), pose, tuple(links), coupling)


def _at(where: str, build: Callable[..., _T], *args: Any) -> _T:
    """``build(*args)``, with the key path ``where`` prefixed to a HandModelError."""
    try:
        return build(*args)
    except HandModelError as err:
        raise HandModelError(f"{where}: {err}") from err


def hand_model_from_dict(data: Mapping[str, Any], source: str = "") -> HandModel:
    """Build and validate a HandModel from the parsed YAML mapping (HandModelError if invalid)."""
    where = source or "hand description"
    if not isinstance(data, Mapping):
        raise HandModelError(f"{where}: top level must be a mapping, got {type(data).__name__}")
    version = data.get("schema_version")
    if version != SCHEMA_VERSION:
        raise HandModelError(f"{where}: schema_version must be {SCHEMA_VERSION}, got {version!r}")
    palm_raw = _get(data, "palm", where)
    size = _numbers(_get(palm_raw, "size", f"{where}: palm"), 3, "palm.size")
    mass = _numbers([_get(palm_raw, "mass", f"{where}: palm")], 1, "palm.mass")[0]
    try:
        palm = PalmModel(size=size, mass=mass)  # type: ignore[arg-type]
    except HandModelError as err:
        raise HandModelError(f"{where}: palm: {err}") from err
    fingers_raw = _get(data, "fingers", where)
    if not isinstance(fingers_raw, Mapping):
        raise HandModelError(f"{where}: fingers must be a mapping, got {fingers_raw!r}")
    require_exact_keys(where, "fingers", fingers_raw, FINGER_NAMES, HandModelError)
    try:
        fingers = tuple(_finger_from_dict(f, fingers_raw[f]) for f in FINGER_NAMES)
    except HandModelError as err:
        raise HandModelError(f"{where}: {err}") from err
    try:
        return HandModel(palm=palm, fingers=fingers, source=source)
    except HandModelError as err:
        raise HandModelError(f"{where}: {err}") from err


def default_hand_path() -> Path:
    """The installed ``share/hiro_kinematics/config/hand.yaml``, else the source copy."""
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        try:
            installed = Path(get_package_share_directory(PACKAGE)) / "config" / HAND_FILE
            if installed.is_file():
                return installed
        except PackageNotFoundError:
            pass
    except ImportError:
        pass
    return Path(__file__).resolve().parent.parent / "config" / HAND_FILE


def load_hand_model(path: str | Path | None = None) -> HandModel:
    """Load and validate the hand description (``None``: :func:`default_hand_path`).

    The default model is cached (it is immutable); an explicit path is always re-read.
    """
    if path is None:
        return _load_default()
    return _load(Path(path))


@functools.lru_cache(maxsize=1)
def _load_default() -> HandModel:
    return _load(default_hand_path())


def _load(path: Path) -> HandModel:
    try:
        text = path.read_text()
    except OSError as err:
        raise HandModelError(f"cannot read hand description {path}: {err}") from err
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise HandModelError(f"{path}: invalid YAML: {err}") from err
    return hand_model_from_dict(data, source=str(path))
