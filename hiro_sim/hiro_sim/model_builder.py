"""Generate the MuJoCo model of the HIRO Hand from hiro_kinematics' hand description (pure).

Nothing about the hand's geometry is written here: D-H rows, joint limits, finger mounts,
link radii and masses and the PIP-DIP coupling come from ``hiro_kinematics.hand_model``; the
motor, gear and spring constants come from ``hiro_driver.plant.PlantParams`` (the same plant
the MCU emulator integrates).  This module only decides how to express them in MJCF:

* each D-H row ``Rz(q + theta_offset) Tz(d) Tx(a) Rx(alpha)`` becomes a body whose hinge turns
  about its local z; the link is a capsule from the body origin to ``(a, 0, d)`` and the next
  body sits there, rotated by ``Rx(alpha) Rz(theta_offset_next)``; the fingertip site is the
  origin of the last D-H frame, as in ``hiro_kinematics.fk``;
* DIP = lambda(PIP) is a joint equality with a polynomial fit of lambda (degree
  ``COUPLING_DEGREE``, least squares over the PIP range; its worst error is reported by
  :func:`coupling_fit`);
* the first-order motor of the plant (no-load speed ``v_max`` at full duty, time constant
  ``tau_m``, spring ``k_spring`` in duty/rad) becomes torque ``RATED_TORQUE_NM * u``,
  back-EMF damping ``RATED_TORQUE_NM / v_max``, reflected rotor inertia
  ``tau_m * RATED_TORQUE_NM / v_max`` and joint stiffness ``RATED_TORQUE_NM * k_spring``,
  so the joint obeys the emulator's equation up to the links' own (small) inertia and gravity;
* the PIP motor acts on the PIP joint; the two MCP motors act on the fixed tendons
  ``<finger>_mcp_left`` / ``_mcp_right`` (see ``hiro_sim.actuation``);
* TEACH: a stiff position actuator per actuated joint (the wearer's finger in the glove),
  in actuator group ``GLOVE_GROUP``, which the model disables by default.

Files (MuJoCo Menagerie layout, written by :func:`write_model_folder`):
``hiro_hand.xml`` (the hand, palm fixed in the world, with a ``home`` keyframe) and
``scene_<task>.xml`` (rail + hand + camera + table + the task's object, ``home`` keyframe).
Run ``ros2 run hiro_sim generate_model [--check]`` to regenerate (or check) the folder.
"""

from __future__ import annotations

import argparse
import math
import sys
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Final

import numpy as np
from hiro_driver.plant import PlantParams
from hiro_kinematics.coupling import coupling_angle
from hiro_kinematics.hand_model import CouplingGeometry, FingerModel, HandModel, load_hand_model
from hiro_msgs_py.joints import FINGER_NAMES, JOINT_NAMES
from hiro_msgs_py.topics import CAMERA_FRAME, PALM_FRAME, RAIL_JOINT_NAME

from hiro_sim.actuation import MOTOR_NAMES, RATED_TORQUE_NM, TENDON_COEF
from hiro_sim.errors import ModelBuildError
from hiro_sim.task_scenes import (
    FAUCET_DAMPING,
    FAUCET_FRICTIONLOSS,
    FAUCET_HANDLE_HEIGHT,
    RAIL_TRAVEL_M,
    TABLE_HALF_SIZE,
    TABLE_TOP_Z,
    TASKS,
    EggCrate,
    ObjectSpec,
    TaskSpec,
    task_spec,
)

COUPLING_DEGREE: Final[int] = 4
"""Degree of the polynomial that approximates lambda (MuJoCo allows up to 4)."""

GLOVE_GROUP: Final[int] = 3
"""Actuator group of the glove (wearer) actuators; disabled outside TEACH."""
MOTOR_GROUP: Final[int] = 0
RAIL_GROUP: Final[int] = 1

HAND_COLLISION = {"contype": "2", "conaffinity": "3"}
WORLD_COLLISION = {"contype": "1", "conaffinity": "3"}
"""The hand touches the world, the objects and itself: finger against finger (and thumb)
contacts are on; MuJoCo excludes each body's contacts with its parent, so a finger's own
consecutive links and the knuckles on the palm do not collide."""

PALM_BELOW_CARRIAGE: Final[float] = 0.04
"""Length of the base connector between the rail carriage and the back of the palm, m."""

CAMERA_POS_PALM: Final[tuple[float, float, float]] = (-0.06, 0.0, -0.02)
CAMERA_PITCH_DOWN_RAD: Final[float] = math.radians(45.0)
CAMERA_FOVY_DEG: Final[float] = 60.0
"""The hand camera: at the wrist end on the palmar side, looking along the fingers (+x of the
palm frame) and 45 deg toward the palmar side where the object is; image up = palm +y."""

PALM_MOUNT_ROT: Final[np.ndarray] = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
"""Orientation of the palm frame in the carriage (= world) frame: fingers point along world
+x (horizontal), the thumb side (+y palm) up, the palmar surface (-z palm) faces world +y.
The pitch axes are vertical, so the fingers close around upright objects (cup, bottle)
standing beside the palm as the hand comes down the rail."""

MUG_ARM_Z: Final[float] = 0.9
"""Height of the mug handle's two arms above / below the mug's centre, as a fraction of its
half height: 0.9 puts them (4 mm and 76 mm above the table for the 80 mm mug) outside the
three lower fingers, so the curling fingers close inside the handle and the lower arm catches
the little finger as the rail lifts (at 0.6 the upper arm met the middle finger, which tipped
the mug off the hook in 1 of 10 seeds)."""

OBJECT_PALM_GAP: Final[float] = 0.003
"""Gap between the palmar surface and the object's nearest side at the nominal pose, m."""

CAMERA_NAME: Final[str] = "hand_camera"
FINGERTIP_SITE: Final[str] = "{finger}_tip"


@dataclass(frozen=True)
class SimPhysics:
    """The simulator's physics settings that are not hand geometry.

    ``plant``: the motor/spring constants shared with the MCU emulator.  ``timestep`` in s.
    ``glove_kp`` (N*m/rad) / ``glove_kv`` (N*m*s/rad): the wearer's finger; the default pulls
    with the emulator's ``wearer_tau`` (kp/kv = 1/wearer_tau).  ``rail_kp`` (N/m), ``rail_kv``
    (N*s/m): the stepper-driven carriage.  ``finger_friction``: sliding friction of the
    finger pads.  ``joint_frictionloss`` N*m.  ``dip_armature`` kg*m^2 (the DIP has no motor).
    """

    plant: PlantParams = field(default_factory=PlantParams)
    timestep: float = 0.002
    glove_kv: float = 0.5
    rail_kp: float = 30000.0
    rail_kv: float = 600.0
    carriage_mass: float = 0.5
    finger_friction: float = 1.2
    joint_frictionloss: float = 0.001
    dip_armature: float = 1e-5
    coupling_solref: tuple[float, float] = (0.005, 1.0)

    def __post_init__(self) -> None:
        for name in ("timestep", "glove_kv", "rail_kp", "rail_kv", "carriage_mass",
                     "finger_friction", "dip_armature"):
            if not getattr(self, name) > 0:
                raise ModelBuildError(f"{name} must be > 0, got {getattr(self, name)}")

    @property
    def glove_kp(self) -> float:
        return self.glove_kv / self.plant.wearer_tau

    @property
    def motor_damping(self) -> float:
        """Back-EMF damping reflected to the joint, N*m*s/rad."""
        return RATED_TORQUE_NM / self.plant.v_max

    @property
    def motor_armature(self) -> float:
        """Rotor inertia reflected to the joint, kg*m^2 (tau_m = J / b)."""
        return self.plant.tau_m * self.motor_damping

    @property
    def spring_stiffness(self) -> float:
        """Return-spring stiffness, N*m/rad."""
        return RATED_TORQUE_NM * self.plant.k_spring


# ----------------------------------------------------------------------------- formatting


def fmt(values: float | Sequence[float] | np.ndarray) -> str:
    """Numbers as MJCF text: 8 significant digits, no '-0', space separated."""
    arr = np.atleast_1d(np.asarray(values, dtype=np.float64))
    out = []
    for v in arr:
        s = f"{float(v):.8g}"
        out.append("0" if s in ("-0", "0") else s)
    return " ".join(out)


AttrValue = str | float | Sequence[float] | np.ndarray
"""An MJCF attribute value: text, or numbers written by ``fmt``."""


def _sub(parent: ET.Element, tag: str, **attrs: AttrValue) -> ET.Element:
    el = ET.SubElement(parent, tag)
    for key, value in attrs.items():
        el.set(key.rstrip("_"), value if isinstance(value, str) else fmt(value))
    return el


def mat_to_quat(rot: np.ndarray) -> np.ndarray:
    """``(3, 3)`` rotation -> unit quaternion (w, x, y, z), w >= 0."""
    r = np.asarray(rot, dtype=np.float64)
    w = math.sqrt(max(0.0, 1.0 + r[0, 0] + r[1, 1] + r[2, 2])) / 2.0
    x = math.sqrt(max(0.0, 1.0 + r[0, 0] - r[1, 1] - r[2, 2])) / 2.0
    y = math.sqrt(max(0.0, 1.0 - r[0, 0] + r[1, 1] - r[2, 2])) / 2.0
    z = math.sqrt(max(0.0, 1.0 - r[0, 0] - r[1, 1] + r[2, 2])) / 2.0
    x = math.copysign(x, r[2, 1] - r[1, 2])
    y = math.copysign(y, r[0, 2] - r[2, 0])
    z = math.copysign(z, r[1, 0] - r[0, 1])
    q = np.array([w, x, y, z])
    return q / np.linalg.norm(q)


def _rx(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def _rz(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


# ------------------------------------------------------------------------------ coupling


@dataclass(frozen=True)
class CouplingFit:
    """Polynomial fit of lambda: ``coefs`` (5,) for MuJoCo's polycoef (ascending powers),
    worst absolute error over the PIP range (radians) and the PIP range fitted."""

    coefs: np.ndarray
    max_error_rad: float
    pip_range: tuple[float, float]


def coupling_fit(coupling: CouplingGeometry, pip_lower: float, pip_upper: float,
                 degree: int = COUPLING_DEGREE) -> CouplingFit:
    """Least-squares fit of lambda over ``[pip_lower, pip_upper]`` (radians)."""
    if not 1 <= degree <= 4:
        raise ModelBuildError(f"MuJoCo polycoef allows degree 1..4, got {degree}")
    grid = np.linspace(pip_lower, pip_upper, 721)
    lam = coupling_angle(coupling, grid)
    # No constant term: lambda(0) = 0 holds exactly, so the open hand satisfies the equality.
    powers = np.stack([grid**k for k in range(1, degree + 1)], axis=1)
    coefs = np.linalg.lstsq(powers, lam, rcond=None)[0]
    full = np.zeros(5)
    full[1: degree + 1] = coefs
    err = np.abs(np.polynomial.polynomial.polyval(grid, full) - lam)
    return CouplingFit(full, float(err.max()), (pip_lower, pip_upper))


# ---------------------------------------------------------------------------------- hand


def _assets(root: ET.Element) -> None:
    asset = _sub(root, "asset")
    _sub(asset, "texture", name="grid", type="2d", builtin="checker", rgb1=(0.2, 0.3, 0.4),
         rgb2=(0.1, 0.2, 0.3), width="256", height="256")
    _sub(asset, "material", name="floor", texture="grid", texrepeat=(8, 8), reflectance=0)
    _sub(asset, "texture", name="egg_crate", type="2d", builtin="checker",
         rgb1=(0.95, 0.87, 0.58), rgb2=(0.80, 0.70, 0.42), width="64", height="64")
    _sub(asset, "material", name="foam", texture="egg_crate", texrepeat=(6, 6), reflectance=0)
    _sub(asset, "texture", name="wire", type="2d", builtin="checker", rgb1=(0.75, 0.75, 0.8),
         rgb2=(0.15, 0.15, 0.18), width="32", height="32")
    _sub(asset, "material", name="wire", texture="wire", texrepeat=(10, 10), reflectance=0)
    _sub(asset, "material", name="printed", rgba=(0.92, 0.92, 0.9, 1), reflectance=0)
    _sub(asset, "material", name="palm", rgba=(0.25, 0.27, 0.3, 1), reflectance=0)
    _sub(asset, "material", name="table", rgba=(0.55, 0.42, 0.3, 1), reflectance=0)
    _sub(asset, "material", name="rail", rgba=(0.6, 0.62, 0.65, 1), reflectance=0)


RENDER_SLICES, RENDER_STACKS = 12, 6
"""``<visual><quality numslices numstacks>`` of every scene (MuJoCo's defaults: 28, 16)."""


def _header(name: str, physics: SimPhysics) -> ET.Element:
    root = ET.Element("mujoco", model=name)
    _sub(root, "compiler", angle="radian", autolimits="true")
    _sub(root, "option", timestep=physics.timestep, integrator="implicitfast",
         cone="elliptic", actuatorgroupdisable=str(GLOVE_GROUP))
    visual = _sub(root, "visual")
    # No shadows, no multisampling, and capsules/cylinders/spheres tessellated 12 x 6 instead of
    # MuJoCo's 28 x 16: at 160 x 320 pixels the facets are not visible, and the software
    # renderer (llvmpipe, no GPU here) spends most of a frame on vertices (5.5 -> 2.6 ms).
    _sub(visual, "quality", shadowsize="0", offsamples="0", numslices=str(RENDER_SLICES),
         numstacks=str(RENDER_STACKS))
    _sub(visual, "global", offwidth="640", offheight="480")
    _sub(visual, "headlight", ambient=(0.4, 0.4, 0.4), diffuse=(0.6, 0.6, 0.6),
         specular=(0, 0, 0))
    _sub(visual, "map", znear="0.01")
    default = _sub(root, "default")
    hand = _sub(default, "default", class_="hand")
    _sub(hand, "geom", friction=(physics.finger_friction, 0.01, 0.001), condim="4",
         material="printed", **HAND_COLLISION)
    _sub(hand, "joint", frictionloss=physics.joint_frictionloss)
    world = _sub(default, "default", class_="world")
    _sub(world, "geom", condim="4", **WORLD_COLLISION)
    _assets(root)
    return root


def _finger(parent: ET.Element, finger: FingerModel, physics: SimPhysics) -> None:
    """Nest the bodies of ``finger`` under ``parent`` (the palm body)."""
    mount = finger.mount
    rot = mount.rotation @ _rz(finger.dh[0].theta_offset)
    body = _sub(parent, "body", name=finger.links[0].name, pos=mount.xyz, quat=mat_to_quat(rot), childclass="hand")
    limits = finger.limits
    n = len(finger.dh)
    for i, (row, joint_name, link) in enumerate(zip(finger.dh, finger.joint_names, finger.links,
                                                     strict=True)):
        if i > 0:
            rot_i = _rx(finger.dh[i - 1].alpha) @ _rz(row.theta_offset)
            prev = finger.dh[i - 1]
            body = _sub(body, "body", name=link.name, pos=(prev.a, 0.0, prev.d),
                        quat=mat_to_quat(rot_i))
        is_dip = joint_name.endswith("_dip")
        attrs: dict[str, AttrValue] = {
            "name": joint_name, "type": "hinge", "axis": (0, 0, 1),
            "range": (limits[i].lower, limits[i].upper),
        }
        if is_dip:
            attrs.update(armature=physics.dip_armature, damping=0.01 * physics.motor_damping)
        else:
            attrs.update(stiffness=physics.spring_stiffness, springref=0.0)
            if joint_name.endswith("_pip"):
                attrs.update(damping=physics.motor_damping, armature=physics.motor_armature)
        _sub(body, "joint", **attrs)
        end = (row.a, 0.0, row.d)
        _sub(body, "geom", name=f"{link.name}_geom", type="capsule", size=(link.radius,),
             fromto=(0, 0, 0, *end), mass=link.mass)
        if i == n - 1:
            _sub(body, "site", name=FINGERTIP_SITE.format(finger=finger.name), pos=end,
                 size=(0.002,), rgba=(1, 0.2, 0.2, 1), group="4")


def _palm(parent: ET.Element, hand: HandModel, physics: SimPhysics, pos: Sequence[float],
          rot: np.ndarray | None = None) -> ET.Element:
    palm = _sub(parent, "body", name=PALM_FRAME, pos=pos, childclass="hand")
    if rot is not None:
        palm.set("quat", fmt(mat_to_quat(rot)))
    size = np.asarray(hand.palm.size) / 2.0
    _sub(palm, "geom", name="palm_geom", type="box", size=size, mass=hand.palm.mass,
         material="palm")
    fwd = np.array([math.cos(CAMERA_PITCH_DOWN_RAD), 0.0, -math.sin(CAMERA_PITCH_DOWN_RAD)])
    up = np.array([0.0, 1.0, 0.0])
    right = np.cross(fwd, up)
    _sub(palm, "camera", name=CAMERA_NAME, pos=CAMERA_POS_PALM, xyaxes=(*right, *up),
         fovy=CAMERA_FOVY_DEG)
    _sub(palm, "site", name=CAMERA_FRAME, pos=CAMERA_POS_PALM, size=(0.004,), group="4")
    for finger in hand.fingers:
        _finger(palm, finger, physics)
    return palm


def _hand_actuation(root: ET.Element, hand: HandModel, physics: SimPhysics) -> list[str]:
    """Tendons, coupling equalities and the hand's actuators; returns the actuator names."""
    tendon = _sub(root, "tendon")
    for f in FINGER_NAMES:
        for side, sign in (("left", 1.0), ("right", -1.0)):
            t = _sub(tendon, "fixed", name=f"{f}_mcp_{side}",
                     damping=2.0 * physics.motor_damping, armature=2.0 * physics.motor_armature)
            _sub(t, "joint", joint=f"{f}_mcp_pitch", coef=TENDON_COEF)
            _sub(t, "joint", joint=f"{f}_mcp_roll", coef=sign * TENDON_COEF)
    equality = _sub(root, "equality")
    for finger in hand.fingers:
        if finger.coupling is None:
            continue
        pip = finger.limits[2]
        fit = coupling_fit(finger.coupling, pip.lower, pip.upper)
        _sub(equality, "joint", name=f"{finger.name}_coupling", joint1=f"{finger.name}_dip",
             joint2=f"{finger.name}_pip", polycoef=fit.coefs, solref=physics.coupling_solref)
    actuator = _sub(root, "actuator")
    names = []
    for motor in MOTOR_NAMES:
        finger_name, kind = motor.split("_", 1)
        kind = kind.removesuffix("_motor")
        target = ({"tendon": f"{finger_name}_{kind}"} if kind.startswith("mcp")
                  else {"joint": f"{finger_name}_pip"})
        _sub(actuator, "motor", name=motor, gear=(RATED_TORQUE_NM,), ctrlrange=(-1, 1),
             group=str(MOTOR_GROUP), **target)
        names.append(motor)
    lower, upper = hand.lower_limits, hand.upper_limits
    for j, joint in enumerate(JOINT_NAMES):
        # The wearer's finger is force-limited to the motors' rated torque, so whatever the
        # glove demonstrates the motors can reproduce (0.784 N*m per joint).
        _sub(actuator, "position", name=f"{joint}_glove", joint=joint, kp=physics.glove_kp,
             kv=physics.glove_kv, ctrlrange=(lower[j], upper[j]), forcelimited="true",
             forcerange=(-RATED_TORQUE_NM, RATED_TORQUE_NM), group=str(GLOVE_GROUP))
        names.append(f"{joint}_glove")
    return names


def hand_points(hand: HandModel, q15: Sequence[float] | np.ndarray) -> np.ndarray:
    """``(K, 4)`` joint origins and fingertips (palm frame, m) with the link radius, at ``q15``.

    DIP angles follow lambda exactly.  Used to place the hand above the objects.
    """
    q15 = np.asarray(q15, dtype=np.float64)
    out = []
    for fi, finger in enumerate(hand.fingers):
        q = list(q15[3 * fi: 3 * fi + 3])
        if finger.coupling is not None:
            q.append(float(coupling_angle(finger.coupling, np.array([q[2]]))[0]))
        t = finger.mount.matrix
        for row, link, qi in zip(finger.dh, finger.links, q, strict=True):
            out.append([*t[:3, 3], link.radius])
            t = t @ row.matrix(qi)
            out.append([*t[:3, 3], link.radius])
    return np.array(out)


def hand_lowest_z(hand: HandModel) -> float:
    """Lowest point of the open hand (home pose) below the palm origin in the WORLD frame of a
    scene (the palm mounted with ``PALM_MOUNT_ROT``), m (negative: below)."""
    pts = hand_points(hand, hand.home)
    z = pts[:, :3] @ PALM_MOUNT_ROT[2] - pts[:, 3]
    half = np.asarray(hand.palm.size) / 2.0
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
    return float(min(z.min(), (corners @ PALM_MOUNT_ROT[2]).min()))


def grasp_point(hand: HandModel, reach: float) -> np.ndarray:
    """``(3,)`` palm-frame point where an object of half-size ``reach`` (m, toward the palm)
    is centred: halfway along the proximal phalanges (x: mean over the four fingers at the
    open pose), on the palm's centre line (y), just off the fingers' palmar side (z), so that
    the flexing fingers close on it."""
    xs, zs, radii = [], [], []
    for finger in hand.fingers:
        radii.append(max(link.radius for link in finger.links))
        if finger.coupling is None:
            continue
        t = finger.mount.matrix @ finger.dh[0].matrix(0.0)
        half = t @ np.array([finger.dh[1].a / 2.0, 0.0, 0.0, 1.0])
        xs.append(half[0])
        zs.append(half[2])
    z = min(zs) - (max(radii) + reach + OBJECT_PALM_GAP)
    return np.array([float(np.mean(xs)), 0.0, float(z)])


def build_hand_xml(hand: HandModel | None = None, physics: SimPhysics | None = None) -> str:
    """``hiro_hand.xml``: the hand with its palm fixed in the world at the origin."""
    hand = hand or load_hand_model()
    physics = physics or SimPhysics()
    root = _header("hiro_hand", physics)
    world = _sub(root, "worldbody")
    _sub(world, "light", name="top", pos=(0, 0, 1.0), dir=(0, 0, -1), castshadow="false")
    _palm(world, hand, physics, (0, 0, 0))
    _hand_actuation(root, hand, physics)
    keyframe = _sub(root, "keyframe")
    _sub(keyframe, "key", name="home", qpos=np.zeros(_hand_nq(hand)))
    return _to_text(root)


def _hand_nq(hand: HandModel) -> int:
    return sum(len(f.dh) for f in hand.fingers)


# --------------------------------------------------------------------------------- scene


@dataclass(frozen=True)
class SceneLayout:
    """Where things sit in a scene (world frame, m): derived from the hand and the task."""

    rail_base_z: float
    table_xy: tuple[float, float]
    object_pos: tuple[float, float, float]
    rail_start: float

    @staticmethod
    def for_task(hand: HandModel, task: TaskSpec) -> SceneLayout:
        # rail = 0 puts the open hand's lowest point on the table top: the rail coordinate is
        # the gap between the open hand and the table.
        palm_z_at_zero = TABLE_TOP_Z - hand_lowest_z(hand)
        rail_base_z = palm_z_at_zero + PALM_BELOW_CARRIAGE
        g = PALM_MOUNT_ROT @ grasp_point(hand, _object_reach(task.obj))
        ox, oy = task.obj.offset_xy
        # The grasped feature (offset_xy places it) relative to the body origin, turned by yaw.
        fx, fy = _grasped_feature(task.obj)
        c, s = math.cos(task.obj.yaw), math.sin(task.obj.yaw)
        ox, oy = ox - (c * fx - s * fy), oy - (s * fx + c * fy)
        z = TABLE_TOP_Z + _object_rest_z(task.obj)
        rail_start = task.obj.height + task.start_height
        if not 0.0 <= rail_start <= RAIL_TRAVEL_M:
            raise ModelBuildError(f"task {task.name}: start rail position {rail_start} m is "
                                  f"outside the travel [0, {RAIL_TRAVEL_M}]")
        return SceneLayout(rail_base_z, (float(g[0]), float(g[1])),
                           (float(g[0] + ox), float(g[1] + oy), z), rail_start)


def _object_reach(obj: ObjectSpec) -> float:
    """Half-size of the object toward the palm (world y), m."""
    if obj.shape == "box":
        return obj.size[1]
    if obj.shape == "faucet":
        return obj.size[0]
    if obj.shape == "mug":
        return obj.size[2]  # the handle bar is what the fingers close on
    if obj.shape == "cage":
        return obj.size[1]  # the wire nearest the palm is what the fingers close on
    if obj.shape == "egg_crate":
        return EggCrate(*obj.size).base / 2.0  # the lip (bare base) is what they close on
    return obj.size[0]


def _grasped_feature(obj: ObjectSpec) -> tuple[float, float]:
    """Where the part the fingers close on lies in the object's body frame (x, y), m: the
    body origin for most objects; an egg-crate piece's origin is the centre of its base slab
    (what the lift detector follows) and its hooked end (the lip's edge) is ``length / 2``
    along +x."""
    if obj.shape == "egg_crate":
        return EggCrate(*obj.size).length / 2.0, 0.0
    return 0.0, 0.0


def _object_rest_z(obj: ObjectSpec) -> float:
    """Height of the object body's origin above the table top when it rests there."""
    if obj.shape == "box":
        return obj.size[2]
    if obj.shape in ("cylinder", "mug"):
        return obj.size[1]
    if obj.shape == "sphere":
        return obj.size[0]
    if obj.shape == "cage":  # the bottom wires (chords, see _cage) rest on the table
        return obj.size[0] * math.cos(math.pi / CAGE_SEGMENTS) + obj.size[1]
    if obj.shape == "egg_crate":
        return EggCrate(*obj.size).height / 2.0
    return 0.0  # the faucet's origin is on the table


def _object(world: ET.Element, obj: ObjectSpec, pos: Sequence[float],
            asset: ET.Element | None = None) -> None:
    geom_common: dict[str, AttrValue] = {"friction": (obj.friction, 0.01, 0.001), "solref": obj.solref,
                   "class_": "world"}
    if obj.shape == "faucet":
        lever_half, lever_w, base_r, base_half_h, hub_r = obj.size
        base = _sub(world, "body", name=f"{obj.name}_base", pos=pos)
        _sub(base, "geom", name=f"{obj.name}_base_geom", type="cylinder",
             size=(base_r, base_half_h), pos=(0, 0, base_half_h), rgba=obj.rgba, **geom_common)
        handle = _sub(base, "body", name=obj.name, pos=(0, 0, 2 * base_half_h))
        _sub(handle, "joint", name=f"{obj.name}_handle", type="hinge", axis=(0, 0, 1),
             damping=FAUCET_DAMPING, frictionloss=FAUCET_FRICTIONLOSS)
        # The spindle ends below the levers: a finger at the levers' height meets only them.
        hub_h = FAUCET_HANDLE_HEIGHT / 2.0 - lever_w
        _sub(handle, "geom", name=f"{obj.name}_hub", type="cylinder", size=(hub_r, hub_h),
             pos=(0, 0, hub_h), rgba=obj.rgba, mass=obj.mass / 3, **geom_common)
        for k, yaw in enumerate((0.0, math.pi / 2)):
            _sub(handle, "geom", name=f"{obj.name}_lever{k}", type="box",
                 size=(lever_half, lever_w, lever_w), pos=(0, 0, FAUCET_HANDLE_HEIGHT - lever_w),
                 euler=(0, 0, yaw), rgba=(0.85, 0.2, 0.2, 1), mass=obj.mass / 3, **geom_common)
        return
    body = _sub(world, "body", name=obj.name, pos=pos, euler=(0.0, 0.0, obj.yaw))
    _sub(body, "freejoint", name=f"{obj.name}_free")
    if obj.shape == "mug":
        # body origin = the handle bar's axis (what the fingers grasp); the cup stands beyond
        # it, away from the palm (+y world).
        radius, half_h, bar_r, gap = obj.size
        cy = bar_r + gap + radius
        _sub(body, "geom", name=f"{obj.name}_geom", type="cylinder", size=(radius, half_h),
             pos=(0, cy, 0), mass=0.8 * obj.mass, rgba=obj.rgba, **geom_common)
        _sub(body, "geom", name=f"{obj.name}_handle", type="capsule", size=(bar_r,),
             fromto=(0, 0, -MUG_ARM_Z * half_h, 0, 0, MUG_ARM_Z * half_h), mass=0.1 * obj.mass,
             rgba=obj.rgba, **geom_common)
        for k, z in enumerate((-MUG_ARM_Z * half_h, MUG_ARM_Z * half_h)):
            _sub(body, "geom", name=f"{obj.name}_handle_arm{k}", type="box",
                 size=(bar_r, (gap + bar_r) / 2 + 0.002, bar_r), pos=(0, (gap + bar_r) / 2, z),
                 mass=0.05 * obj.mass, rgba=obj.rgba, **geom_common)
        return
    if obj.shape == "cage":
        _cage(body, obj, geom_common)
        return
    if obj.shape == "egg_crate":
        if asset is None:
            raise ModelBuildError(f"{obj.name}: an egg-crate piece needs the model's <asset>")
        _egg_crate(asset, body, obj, geom_common)
        return
    attrs: dict[str, AttrValue] = {"name": f"{obj.name}_geom",
                                                        "type": obj.shape, "size": obj.size,
                                                        "mass": obj.mass, **geom_common}
    if obj.name == "foam":
        attrs["material"] = "foam"
    elif obj.name == "wire_ball":
        attrs["material"] = "wire"
    else:
        attrs["rgba"] = obj.rgba
    _sub(body, "geom", **attrs)


CAGE_SEGMENTS: Final[int] = 24
"""Straight capsules per meridian circle of a wire cage (15 degrees each)."""


def _cage(body: ET.Element, obj: ObjectSpec, geom_common: dict[str, AttrValue]) -> None:
    """A wire ball: ``n`` meridian circles of wire (capsules) through the poles of a sphere.

    The body origin is on the wire nearest the palm at the equator (what the curled fingers
    hook, like the mug's handle bar); the ball's centre lies ``radius`` beyond it (+y, away
    from the palm).  One meridian lies in the plane facing the palm, so that wire is vertical
    where the fingers close."""
    radius, wire_r, n = obj.size[0], obj.size[1], int(obj.size[2])
    # Vertices half a segment off the poles and the equator: a straight, vertical wire where
    # the fingers close, and a star of level wires at the bottom that the ball rests on.
    centre = np.array([0.0, radius * math.cos(math.pi / CAGE_SEGMENTS), 0.0])
    mass = obj.mass / (n * CAGE_SEGMENTS)
    for k in range(n):
        phi = math.pi / 2 + k * math.pi / n  # meridian plane azimuth (k = 0: the x = 0 plane)
        u = np.array([math.cos(phi), math.sin(phi), 0.0])
        for i in range(CAGE_SEGMENTS):
            a0, a1 = (2 * math.pi * (j + 0.5) / CAGE_SEGMENTS for j in (i, i + 1))
            p0 = centre + radius * (math.cos(a0) * u + math.sin(a0) * np.array([0, 0, 1.0]))
            p1 = centre + radius * (math.cos(a1) * u + math.sin(a1) * np.array([0, 0, 1.0]))
            _sub(body, "geom", name=f"{obj.name}_wire{k}_{i}", type="capsule", size=(wire_r,),
                 fromto=(*p0, *p1), mass=mass, material="wire", **geom_common)


EGG_CRATE_RINGS: Final[int] = 4
EGG_CRATE_SIDES: Final[int] = 16
"""Resolution of an egg-crate bump's mesh: rings from the foot to the peak, points per full
circle."""


def egg_crate_bump_vertices(crate: EggCrate, cut_x: int = 0, cut_z: int = 0) -> np.ndarray:
    """``(K, 3)`` vertices of one bump in its own frame (m): a dome of the egg-crate profile
    (``EggCrate``) rising along +y from a foot 0.5 mm inside the base (so it joins the base
    without a seam), the foot circle in the x-z plane.  ``cut_x`` / ``cut_z`` (+1 / -1) keep
    only the half with x (z) >= 0 / <= 0 (a bump on a cut edge).  MuJoCo collides with the
    convex hull."""
    foot = crate.pitch / 2.0
    sink = min(0.0005, crate.base / 2.0)
    # The sector of the foot circle that is kept (angle a: x = r cos a, z = r sin a).
    lo, hi = 0.0, 2.0 * math.pi
    if cut_x and cut_z:
        start = {(1, 1): 0.0, (-1, 1): 0.5, (-1, -1): 1.0, (1, -1): 1.5}[(cut_x, cut_z)]
        lo, hi = start * math.pi, (start + 0.5) * math.pi
    elif cut_z:
        lo, hi = (0.0, math.pi) if cut_z > 0 else (math.pi, 2.0 * math.pi)
    elif cut_x:
        lo, hi = (-0.5 * math.pi, 0.5 * math.pi) if cut_x > 0 else (0.5 * math.pi, 1.5 * math.pi)
    full = (lo, hi) == (0.0, 2.0 * math.pi)
    n = max(2, round(EGG_CRATE_SIDES * (hi - lo) / (2.0 * math.pi)))
    points = []
    for k in range(EGG_CRATE_RINGS):
        r = foot * (1.0 - k / EGG_CRATE_RINGS)
        y = crate.bump_height * (1.0 + math.cos(math.pi * r / foot)) / 2.0 if k else -sink
        for j in range(n if full else n + 1):
            a = lo + (hi - lo) * j / n
            points.append((r * math.cos(a), y, r * math.sin(a)))
    points.append((0.0, crate.bump_height, 0.0))
    if not full:  # the cut faces: the axis down to the foot
        points.append((0.0, -sink, 0.0))
    return np.array(points)


def _bump_volume(crate: EggCrate) -> float:
    """Volume of one whole bump above the base, m^3 (the profile integrated over its foot)."""
    return math.pi * (crate.pitch / 2.0) ** 2 * crate.bump_height * (0.5 - 2.0 / math.pi**2)


def _egg_crate(asset: ET.Element, body: ET.Element, obj: ObjectSpec, geom_common: dict[str, AttrValue]) -> None:
    """An egg-crate foam piece (``task_scenes.EggCrate``): the base slab and its bumps, geoms
    of one body, the mass shared by volume.  Body origin: the centre of the base slab; the
    hooked end is at +x, the bumps on the +y face (away from the palm)."""
    crate = EggCrate(*obj.size)
    centres = crate.bump_centres()
    meshes: dict[tuple[int, int], str] = {}
    for _, _, cut_x, cut_z in centres:
        if (cut_x, cut_z) not in meshes:
            name = f"{obj.name}_bump" + "".join(
                f"_{axis}{'+' if c > 0 else '-'}" for axis, c in (("x", cut_x), ("z", cut_z)) if c)
            meshes[(cut_x, cut_z)] = name
            _sub(asset, "mesh", name=name,
                 vertex=egg_crate_bump_vertices(crate, cut_x, cut_z).ravel().tolist())
    base_volume = crate.length * crate.height * crate.base
    bump_volumes = [_bump_volume(crate) * (0.5 if cx else 1.0) * (0.5 if cz else 1.0)
                    for _, _, cx, cz in centres]
    density = obj.mass / (base_volume + sum(bump_volumes))
    _sub(body, "geom", name=f"{obj.name}_geom", type="box",
         size=(crate.length / 2.0, crate.base / 2.0, crate.height / 2.0),
         mass=density * base_volume, material="foam", **geom_common)
    for k, ((x, z, cut_x, cut_z), volume) in enumerate(zip(centres, bump_volumes, strict=True)):
        _sub(body, "geom", name=f"{obj.name}_bump{k}", type="mesh", mesh=meshes[(cut_x, cut_z)],
             pos=(x, crate.base / 2.0, z), mass=density * volume, material="foam",
             **geom_common)


def _friction_pairs(root: ET.Element, world: ET.Element, obj: ObjectSpec,
                    hand_mu: float) -> None:
    """Explicit contact pairs between every geom of ``obj`` and every finger link, so that
    their friction can use ``obj.solref_friction`` while the normal direction keeps
    ``obj.solref`` (a ``<pair>`` replaces the automatic contact of the same two geoms).
    Friction, condim and solref are what the automatic contact would have used."""
    object_geoms = [g.get("name", "") for g in world.iter("geom")
                    if g.get("name", "").startswith(f"{obj.name}_")]
    hand_geoms = [g.get("name", "") for g in world.iter("geom")
                  if g.get("name", "").split("_")[0] in FINGER_NAMES]
    if obj.solref_friction is None:
        raise ModelBuildError(f"{obj.name}: friction pairs need solref_friction")
    solref_friction = obj.solref_friction
    mu = max(obj.friction, hand_mu)
    contact = _sub(root, "contact")
    for og in object_geoms:
        for hg in hand_geoms:
            _sub(contact, "pair", geom1=og, geom2=hg, condim="4",
                 friction=(mu, mu, 0.01, 0.001, 0.001), solref=obj.solref,
                 solreffriction=solref_friction)


def build_scene_xml(task: str | TaskSpec, hand: HandModel | None = None,
                    physics: SimPhysics | None = None) -> str:
    """``scene_<task>.xml``: rail, hand, camera, table and the task's object."""
    spec = task_spec(task) if isinstance(task, str) else task
    hand = hand or load_hand_model()
    physics = physics or SimPhysics()
    layout = SceneLayout.for_task(hand, spec)
    root = _header(f"hiro_scene_{spec.name}", physics)
    world = _sub(root, "worldbody")
    _sub(world, "light", name="top", pos=(0.3, -0.3, 1.6), dir=(-0.2, 0.2, -1),
         castshadow="false", diffuse=(0.6, 0.6, 0.6))
    _sub(world, "geom", name="floor", type="plane", size=(2, 2, 0.05), material="floor",
         class_="world")
    tx, ty = layout.table_xy
    hx, hy, hz = TABLE_HALF_SIZE
    _sub(world, "geom", name="table", type="box", size=(hx, hy, hz),
         pos=(tx, ty, TABLE_TOP_Z - hz), material="table", class_="world")
    # The steel frame and the linear guide (visual only, no collision).
    guide_top = layout.rail_base_z + RAIL_TRAVEL_M + 0.1
    _sub(world, "geom", name="linear_guide", type="box", size=(0.02, 0.03, (guide_top - TABLE_TOP_Z) / 2),
         pos=(-0.09, 0, (guide_top + TABLE_TOP_Z) / 2), material="rail", contype="0",
         conaffinity="0", group="1")
    carriage = _sub(world, "body", name="rail_carriage", pos=(0, 0, layout.rail_base_z))
    _sub(carriage, "joint", name=RAIL_JOINT_NAME, type="slide", axis=(0, 0, 1),
         range=(0, RAIL_TRAVEL_M), damping=1.0)
    _sub(carriage, "geom", name="carriage_geom", type="box", size=(0.03, 0.04, 0.015),
         pos=(-0.06, 0, 0), mass=physics.carriage_mass, material="rail", contype="0",
         conaffinity="0")
    _sub(carriage, "geom", name="base_connector", type="box",
         size=(0.03, 0.02, PALM_BELOW_CARRIAGE / 2), pos=(-0.02, 0, -PALM_BELOW_CARRIAGE / 2),
         mass=0.05, material="rail", contype="0", conaffinity="0")
    _palm(carriage, hand, physics, (0, 0, -PALM_BELOW_CARRIAGE), PALM_MOUNT_ROT)
    _object(world, spec.obj, layout.object_pos, root.find("asset"))
    if spec.obj.solref_friction is not None:
        _friction_pairs(root, world, spec.obj, physics.finger_friction)
    _hand_actuation(root, hand, physics)
    actuator = root.find("actuator")
    assert actuator is not None
    _sub(actuator, "position", name=f"{RAIL_JOINT_NAME}_stepper", joint=RAIL_JOINT_NAME,
         kp=physics.rail_kp, kv=physics.rail_kv, ctrlrange=(0, RAIL_TRAVEL_M),
         group=str(RAIL_GROUP))
    qpos = [layout.rail_start, *np.zeros(_hand_nq(hand))]
    if spec.obj.shape == "faucet":
        qpos.append(spec.obj.yaw)
    else:
        yaw = spec.obj.yaw
        qpos.extend([*layout.object_pos, math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)])
    ctrl = np.zeros(len(MOTOR_NAMES) + len(JOINT_NAMES) + 1)
    ctrl[-1] = layout.rail_start
    keyframe = _sub(root, "keyframe")
    _sub(keyframe, "key", name="home", qpos=qpos, ctrl=ctrl)
    return _to_text(root)


def _to_text(root: ET.Element) -> str:
    ET.indent(root, space="  ")
    header = ("<!-- Generated by hiro_sim.model_builder from hiro_kinematics' hand description "
              "and hiro_driver's plant constants. Do not edit: run `ros2 run hiro_sim "
              "generate_model`. -->\n")
    return header + ET.tostring(root, encoding="unicode") + "\n"


# -------------------------------------------------------------------------------- folder


def model_files(hand: HandModel | None = None, physics: SimPhysics | None = None) -> dict[str, str]:
    """File name -> text of every generated model file."""
    hand = hand or load_hand_model()
    files = {"hiro_hand.xml": build_hand_xml(hand, physics)}
    for name in TASKS:
        files[f"scene_{name}.xml"] = build_scene_xml(name, hand, physics)
    return files


def write_model_folder(out_dir: Path, hand: HandModel | None = None,
                       physics: SimPhysics | None = None) -> list[Path]:
    """Write the generated files into ``out_dir`` (created if needed); returns their paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, text in model_files(hand, physics).items():
        path = out_dir / name
        path.write_text(text)
        paths.append(path)
    return paths


def stale_files(model_dir: Path, hand: HandModel | None = None,
                physics: SimPhysics | None = None) -> list[str]:
    """Names of generated files that are missing in ``model_dir`` or differ from a fresh build."""
    stale = []
    for name, text in model_files(hand, physics).items():
        path = model_dir / name
        if not path.is_file() or path.read_text() != text:
            stale.append(name)
    return stale


def source_model_dir() -> Path:
    """``hiro_sim/models/hiro_hand`` of the source tree (where the committed files live)."""
    return Path(__file__).resolve().parent.parent / "models" / "hiro_hand"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=source_model_dir(),
                        help="model folder (default: the package's models/hiro_hand)")
    parser.add_argument("--check", action="store_true",
                        help="only report files that differ from a fresh generation (exit 1)")
    args = parser.parse_args(argv)
    if args.check:
        stale = stale_files(args.out)
        for name in stale:
            print(f"stale: {args.out / name}")
        return 1 if stale else 0
    for path in write_model_folder(args.out):
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
