"""The HIRO Hand's MJCF, generated from hiro_kinematics' hand description (pure).

Nothing about the hand's geometry is written here: D-H rows, joint limits, finger mounts,
link radii and masses and the PIP-DIP coupling come from ``hiro_kinematics.hand_model``; the
motors' torque-speed line, the tendon radii and the return springs from
``hiro_kinematics.actuator_params`` (the numbers the MCU emulator's plant integrates).  This
module only decides how to express them in MJCF:

* each D-H row ``Rz(q + theta_offset) Tz(d) Tx(a) Rx(alpha)`` becomes a body whose hinge turns
  about its local z; the link is a capsule from the body origin to ``(a, 0, d)`` and the next
  body sits there, rotated by ``Rx(alpha) Rz(theta_offset_next)``; the fingertip site is the
  origin of the last D-H frame, as in ``hiro_kinematics.fk``;
* DIP = lambda(PIP) is a joint equality with a polynomial fit of lambda
  (``hiro_sim.coupling_fit``);
* every wire is a fixed tendon whose length is its motor's angle (``<finger>_mcp_left``,
  ``_mcp_right``, ``_pip_wire``; coefficients pulley / spool radius, ``hiro_sim.actuation``)
  with the motor's reflected rotor inertia as armature;
* each motor is a ``general`` actuator on its tendon that is the torque-speed line itself:
  force ``stall_torque * u - (stall_torque / no_load_speed) * omega`` (gain ``stall_torque``,
  affine bias ``-damping * velocity``; the actuator's velocity is the motor's speed), so the
  torque falls to zero at the no-load speed and the back-EMF brakes a moving joint at duty 0;
  the return springs are joint stiffness.  The joint then obeys the emulator's equation up to
  the links' own (small) inertia and gravity.  The motors are actuator group ``MOTOR_GROUP``
  (the simulator disables it in TEACH, when the board's H-bridges are in standby);
* TEACH: a stiff position actuator per actuated joint (the wearer's finger in the glove),
  in actuator group ``GLOVE_GROUP``, which the model disables by default.

The hand is written once, as two fragments (``hand_fragments``: its bodies; its tendons,
equalities and actuators) that ``hiro_hand.xml`` (``build_hand_xml``: palm fixed in the
world, ``home`` keyframe) and every scene (``hiro_sim.scene_mjcf``: palm on the rail
carriage) ``<include>``.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from typing import Final

import numpy as np

from hiro_driver.plant import PlantParams
from hiro_kinematics.actuator_params import ActuatorParams, load_actuator_params
from hiro_kinematics.hand_model import FingerModel, HandModel, load_hand_model
from hiro_msgs_py.joints import FINGER_NAMES, JOINT_NAMES
from hiro_msgs_py.topics import CAMERA_FRAME, PALM_FRAME
from hiro_sim.actuation import MOTOR_NAMES, tendon_coefficients
from hiro_sim.coupling_fit import coupling_fit
from hiro_sim.errors import ModelBuildError
from hiro_sim.mjcf import AttrValue, mat_to_quat, rx, rz, sub, to_text

GLOVE_GROUP: Final[int] = 3
"""Actuator group of the glove (wearer) actuators; disabled outside TEACH."""
MOTOR_GROUP: Final[int] = 0
RAIL_GROUP: Final[int] = 1

HAND_COLLISION = {"contype": "2", "conaffinity": "3"}
WORLD_COLLISION = {"contype": "1", "conaffinity": "3"}
"""The hand touches the world, the objects and itself: finger against finger (and thumb)
contacts are on; MuJoCo excludes each body's contacts with its parent, so a finger's own
consecutive links and the knuckles on the palm do not collide."""

CAMERA_POS_PALM: Final[tuple[float, float, float]] = (-0.06, 0.0, -0.02)
CAMERA_PITCH_DOWN_RAD: Final[float] = math.radians(45.0)
CAMERA_FOVY_DEG: Final[float] = 60.0
"""The hand camera: at the wrist end on the palmar side, looking along the fingers (+x of the
palm frame) and 45 deg toward the palmar side where the object is; image up = palm +y."""

CAMERA_NAME: Final[str] = "hand_camera"
FINGERTIP_SITE: Final[str] = "{finger}_tip"


@dataclass(frozen=True)
class SimPhysics:
    """The simulator's physics settings that are not hand geometry.

    ``plant``: the wearer's time constant shared with the MCU emulator; ``actuators``: the
    hand description's motors, tendons and springs.  ``timestep`` in s.
    ``glove_kp`` (N*m/rad) / ``glove_kv`` (N*m*s/rad): the wearer's finger; the default pulls
    with the emulator's ``wearer_tau`` (kp/kv = 1/wearer_tau).  ``rail_kp`` (N/m), ``rail_kv``
    (N*s/m): the stepper-driven carriage.  ``finger_friction``: sliding friction of the
    finger pads.  ``joint_frictionloss`` N*m.  ``dip_armature`` kg*m^2 (the DIP has no motor).
    """

    plant: PlantParams = field(default_factory=PlantParams)
    actuators: ActuatorParams = field(default_factory=load_actuator_params)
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
        for name in ("timestep", "glove_kv", "rail_kp", "rail_kv", "carriage_mass", "finger_friction", "dip_armature"):
            if not getattr(self, name) > 0:
                raise ModelBuildError(f"{name} must be > 0, got {getattr(self, name)}")

    @property
    def glove_kp(self) -> float:
        return self.glove_kv / self.plant.wearer_tau

    @property
    def motor_damping(self) -> float:
        """Back-EMF damping at a motor's output, N*m*s/rad (the torque-speed line's slope)."""
        return self.actuators.motor.damping

    @property
    def motor_armature(self) -> float:
        """Rotor inertia reflected to a motor's output, kg*m^2 (tau_m = J / b)."""
        return self.actuators.motor.inertia

    @property
    def spring_stiffness(self) -> float:
        """Return-spring stiffness at each actuated joint, N*m/rad."""
        return self.actuators.return_spring_stiffness

    @property
    def pip_damping(self) -> float:
        """The PIP motor's back-EMF damping reflected to the PIP joint, N*m*s/rad."""
        return self.motor_damping * tendon_coefficients(self.actuators)["pip"] ** 2


_CHECKER_MATERIALS: tuple[tuple[str, str, int, tuple[float, ...], tuple[float, ...], int], ...] = (
    ("floor", "grid", 256, (0.2, 0.3, 0.4), (0.1, 0.2, 0.3), 8),
    ("foam", "egg_crate", 64, (0.95, 0.87, 0.58), (0.80, 0.70, 0.42), 6),
    ("wire", "wire", 32, (0.75, 0.75, 0.8), (0.15, 0.15, 0.18), 10),
)
"""Materials with a checker texture: material, texture, texture size (px), the two colours,
repeats across a surface."""


def _assets(root: ET.Element) -> None:
    asset = sub(root, "asset")
    for material, texture, size, rgb1, rgb2, repeat in _CHECKER_MATERIALS:
        sub(
            asset,
            "texture",
            name=texture,
            type="2d",
            builtin="checker",
            rgb1=rgb1,
            rgb2=rgb2,
            width=str(size),
            height=str(size),
        )
        sub(asset, "material", name=material, texture=texture, texrepeat=(repeat, repeat), reflectance=0)
    sub(asset, "material", name="printed", rgba=(0.92, 0.92, 0.9, 1), reflectance=0)
    sub(asset, "material", name="palm", rgba=(0.25, 0.27, 0.3, 1), reflectance=0)
    sub(asset, "material", name="table", rgba=(0.55, 0.42, 0.3, 1), reflectance=0)
    sub(asset, "material", name="rail", rgba=(0.6, 0.62, 0.65, 1), reflectance=0)


RENDER_SLICES, RENDER_STACKS = 12, 6
"""``<visual><quality numslices numstacks>`` of every scene (MuJoCo's defaults: 28, 16)."""


def header(name: str, physics: SimPhysics) -> ET.Element:
    root = ET.Element("mujoco", model=name)
    sub(root, "compiler", angle="radian", autolimits="true")
    sub(
        root,
        "option",
        timestep=physics.timestep,
        integrator="implicitfast",
        cone="elliptic",
        actuatorgroupdisable=str(GLOVE_GROUP),
    )
    visual = sub(root, "visual")
    # No shadows, no multisampling, and capsules/cylinders/spheres tessellated 12 x 6 instead of
    # MuJoCo's 28 x 16: at 160 x 320 pixels the facets are not visible, and the software
    # renderer (llvmpipe, no GPU here) spends most of a frame on vertices (5.5 -> 2.6 ms).
    sub(visual, "quality", shadowsize="0", offsamples="0", numslices=str(RENDER_SLICES), numstacks=str(RENDER_STACKS))
    sub(visual, "global", offwidth="640", offheight="480")
    sub(visual, "headlight", ambient=(0.4, 0.4, 0.4), diffuse=(0.6, 0.6, 0.6), specular=(0, 0, 0))
    sub(visual, "map", znear="0.01")
    default = sub(root, "default")
    hand = sub(default, "default", class_="hand")
    sub(hand, "geom", friction=(physics.finger_friction, 0.01, 0.001), condim="4", material="printed", **HAND_COLLISION)
    sub(hand, "joint", frictionloss=physics.joint_frictionloss)
    world = sub(default, "default", class_="world")
    sub(world, "geom", condim="4", **WORLD_COLLISION)
    _assets(root)
    return root


def _finger(parent: ET.Element, finger: FingerModel, physics: SimPhysics) -> None:
    """Nest the bodies of ``finger`` under ``parent`` (the palm body)."""
    mount = finger.mount
    rot = mount.rotation @ rz(finger.dh[0].theta_offset)
    body = sub(parent, "body", name=finger.links[0].name, pos=mount.xyz, quat=mat_to_quat(rot), childclass="hand")
    limits = finger.limits
    n = len(finger.dh)
    for i, (row, joint_name, link) in enumerate(zip(finger.dh, finger.joint_names, finger.links, strict=True)):
        if i > 0:
            rot_i = rx(finger.dh[i - 1].alpha) @ rz(row.theta_offset)
            prev = finger.dh[i - 1]
            body = sub(body, "body", name=link.name, pos=(prev.a, 0.0, prev.d), quat=mat_to_quat(rot_i))
        is_dip = joint_name.endswith("_dip")
        attrs: dict[str, AttrValue] = {
            "name": joint_name,
            "type": "hinge",
            "axis": (0, 0, 1),
            "range": (limits[i].lower, limits[i].upper),
        }
        if is_dip:
            attrs.update(armature=physics.dip_armature, damping=0.01 * physics.pip_damping)
        else:
            attrs.update(stiffness=physics.spring_stiffness, springref=0.0)
        sub(body, "joint", **attrs)
        end = (row.a, 0.0, row.d)
        sub(
            body,
            "geom",
            name=f"{link.name}_geom",
            type="capsule",
            size=(link.radius,),
            fromto=(0, 0, 0, *end),
            mass=link.mass,
        )
        if i == n - 1:
            sub(
                body,
                "site",
                name=FINGERTIP_SITE.format(finger=finger.name),
                pos=end,
                size=(0.002,),
                rgba=(1, 0.2, 0.2, 1),
                group="4",
            )


def palm(parent: ET.Element, hand: HandModel, physics: SimPhysics) -> ET.Element:
    """The palm body (origin and axes = its parent frame's) with the camera and the fingers."""
    palm = sub(parent, "body", name=PALM_FRAME, childclass="hand")
    size = np.asarray(hand.palm.size) / 2.0
    sub(palm, "geom", name="palm_geom", type="box", size=size, mass=hand.palm.mass, material="palm")
    fwd = np.array([math.cos(CAMERA_PITCH_DOWN_RAD), 0.0, -math.sin(CAMERA_PITCH_DOWN_RAD)])
    up = np.array([0.0, 1.0, 0.0])
    right = np.cross(fwd, up)
    sub(palm, "camera", name=CAMERA_NAME, pos=CAMERA_POS_PALM, xyaxes=(*right, *up), fovy=CAMERA_FOVY_DEG)
    sub(palm, "site", name=CAMERA_FRAME, pos=CAMERA_POS_PALM, size=(0.004,), group="4")
    for finger in hand.fingers:
        _finger(palm, finger, physics)
    return palm


def hand_actuation(root: ET.Element, hand: HandModel, physics: SimPhysics) -> list[str]:
    """Tendons, coupling equalities and the hand's actuators; returns the actuator names."""
    tendon = sub(root, "tendon")
    k = tendon_coefficients(physics.actuators)
    for f in FINGER_NAMES:
        for side, sign in (("left", 1.0), ("right", -1.0)):
            t = sub(tendon, "fixed", name=f"{f}_mcp_{side}", armature=physics.motor_armature)
            sub(t, "joint", joint=f"{f}_mcp_pitch", coef=k["mcp_pitch"])
            sub(t, "joint", joint=f"{f}_mcp_roll", coef=sign * k["mcp_roll"])
        t = sub(tendon, "fixed", name=f"{f}_pip_wire", armature=physics.motor_armature)
        sub(t, "joint", joint=f"{f}_pip", coef=k["pip"])
    equality = sub(root, "equality")
    for finger in hand.fingers:
        if finger.coupling is None:
            continue
        pip = finger.limits[2]
        fit = coupling_fit(finger.coupling, pip.lower, pip.upper)
        sub(
            equality,
            "joint",
            name=f"{finger.name}_coupling",
            joint1=f"{finger.name}_dip",
            joint2=f"{finger.name}_pip",
            polycoef=fit.coefs,
            solref=physics.coupling_solref,
        )
    actuator = sub(root, "actuator")
    names = []
    motor = physics.actuators.motor
    for name in MOTOR_NAMES:
        finger_name, kind = name.split("_", 1)
        kind = kind.removesuffix("_motor")
        wire = f"{finger_name}_{kind}" if kind.startswith("mcp") else f"{finger_name}_pip_wire"
        sub(
            actuator,
            "general",
            name=name,
            tendon=wire,
            gaintype="fixed",
            gainprm=(motor.stall_torque,),
            biastype="affine",
            biasprm=(0.0, 0.0, -motor.damping),
            ctrllimited="true",
            ctrlrange=(-1, 1),
            group=str(MOTOR_GROUP),
        )
        names.append(name)
    lower, upper = hand.lower_limits, hand.upper_limits
    rated = physics.actuators.joint_rated_torque()
    for j, joint in enumerate(JOINT_NAMES):
        # The wearer's finger is force-limited to the joint's rated torque (its motors at
        # their rated torque), so whatever the glove demonstrates the motors can hold.
        sub(
            actuator,
            "position",
            name=f"{joint}_glove",
            joint=joint,
            kp=physics.glove_kp,
            kv=physics.glove_kv,
            ctrlrange=(lower[j], upper[j]),
            forcelimited="true",
            forcerange=(-rated[j], rated[j]),
            group=str(GLOVE_GROUP),
        )
        names.append(f"{joint}_glove")
    return names


HAND_BODY_FILE: Final[str] = "hiro_hand_body.xml"
HAND_ACTUATION_FILE: Final[str] = "hiro_hand_actuation.xml"
"""The hand's two model fragments: its bodies (the palm and the fingers) and its tendons,
coupling equalities and actuators.  ``hiro_hand.xml`` and every scene ``<include>`` them (the
scenes put the bodies on the rail carriage), so the hand is written once."""


def hand_fragments(hand: HandModel | None = None, physics: SimPhysics | None = None) -> dict[str, str]:
    """File name -> text of the hand's two fragments (``HAND_BODY_FILE``,
    ``HAND_ACTUATION_FILE``), each an MJCF ``<mujoco>`` whose children the include inserts."""
    hand = hand or load_hand_model()
    physics = physics or SimPhysics()
    bodies, actuation = ET.Element("mujoco"), ET.Element("mujoco")
    palm(bodies, hand, physics)
    hand_actuation(actuation, hand, physics)
    return {HAND_BODY_FILE: to_text(bodies), HAND_ACTUATION_FILE: to_text(actuation)}


def add_hand(
    world_parent: ET.Element, root: ET.Element, hand: HandModel, physics: SimPhysics, *, include: bool
) -> None:
    """The hand's bodies under ``world_parent`` and its actuation under ``root``: as
    ``<include>`` of the fragments (``include=True``, a model file beside them) or inline
    (a self-contained model, e.g. compiled from a string)."""
    if include:
        sub(world_parent, "include", file=HAND_BODY_FILE)
        sub(root, "include", file=HAND_ACTUATION_FILE)
    else:
        palm(world_parent, hand, physics)
        hand_actuation(root, hand, physics)


def build_hand_xml(hand: HandModel | None = None, physics: SimPhysics | None = None, *, include: bool = False) -> str:
    """``hiro_hand.xml``: the hand with its palm fixed in the world at the origin, ``home``
    keyframe (open hand).  ``include``: include the fragments (the committed file) instead of
    writing the hand inline (a self-contained text, as the measurement rigs use)."""
    hand = hand or load_hand_model()
    physics = physics or SimPhysics()
    root = header("hiro_hand", physics)
    world = sub(root, "worldbody")
    sub(world, "light", name="top", pos=(0, 0, 1.0), dir=(0, 0, -1), castshadow="false")
    add_hand(world, root, hand, physics, include=include)
    # MuJoCo's parent filter does not apply to a body welded to the world, as this palm is:
    # exclude the knuckles (the MCP housings seated on the palm) here; in the scenes the palm
    # rides the rail carriage and the filter excludes them.
    contact = sub(root, "contact")
    for finger in hand.fingers:
        sub(contact, "exclude", body1=PALM_FRAME, body2=finger.links[0].name)
    keyframe = sub(root, "keyframe")
    sub(keyframe, "key", name="home", qpos=np.zeros(hand_nq(hand)))
    return to_text(root)


def hand_nq(hand: HandModel) -> int:
    """Number of the hand's joints (qpos entries)."""
    return sum(len(f.dh) for f in hand.fingers)
