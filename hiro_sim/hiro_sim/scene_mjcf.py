"""A task's scene MJCF (pure): the rail, the hand on its carriage, the camera, the table and
the task's object (whose geometry writes its own bodies, ``hiro_sim.objects``).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from hiro_kinematics.hand_model import HandModel, load_hand_model
from hiro_msgs_py.joints import JOINT_NAMES
from hiro_msgs_py.topics import RAIL_JOINT_NAME
from hiro_sim.actuation import MOTOR_NAMES
from hiro_sim.errors import ModelBuildError
from hiro_sim.hand_mjcf import RAIL_GROUP, SimPhysics, add_hand, hand_nq, header
from hiro_sim.mjcf import mat_to_quat, sub, to_text
from hiro_sim.objects import ObjectSpec, geom_common
from hiro_sim.rig_setup import RAIL_TRAVEL_M, TABLE_HALF_SIZE, TABLE_TOP_Z
from hiro_sim.scene_layout import PALM_BELOW_CARRIAGE, PALM_MOUNT_ROT, SceneLayout
from hiro_sim.tasks import TaskSpec, task_spec


def _friction_pairs(root: ET.Element, world: ET.Element, obj: ObjectSpec, hand: HandModel, hand_mu: float) -> None:
    """Explicit contact pairs between every geom of ``obj`` and every finger link, so that
    their friction can use ``obj.solref_friction`` while the normal direction keeps
    ``obj.solref`` (a ``<pair>`` replaces the automatic contact of the same two geoms).
    Friction, condim and solref are what the automatic contact would have used."""
    object_geoms = [g.get("name", "") for g in world.iter("geom") if g.get("name", "").startswith(f"{obj.name}_")]
    hand_geoms = [f"{link.name}_geom" for finger in hand.fingers for link in finger.links]
    if obj.solref_friction is None:
        raise ModelBuildError(f"{obj.name}: friction pairs need solref_friction")
    solref_friction = obj.solref_friction
    mu = max(obj.friction, hand_mu)
    contact = sub(root, "contact")
    for og in object_geoms:
        for hg in hand_geoms:
            sub(
                contact,
                "pair",
                geom1=og,
                geom2=hg,
                condim="4",
                friction=(mu, mu, 0.01, 0.001, 0.001),
                solref=obj.solref,
                solreffriction=solref_friction,
            )


def build_scene_xml(
    task: str | TaskSpec, hand: HandModel | None = None, physics: SimPhysics | None = None, *, include: bool = True
) -> str:
    """``scene_<task>.xml``: rail, hand, camera, table and the task's object, ``home``
    keyframe.  ``include``: the hand is the ``<include>`` of its fragments (the committed
    file, beside them); False: written inline (a self-contained text)."""
    spec = task_spec(task) if isinstance(task, str) else task
    hand = hand or load_hand_model()
    physics = physics or SimPhysics()
    layout = SceneLayout.for_task(hand, spec)
    root = header(f"hiro_scene_{spec.name}", physics)
    world = sub(root, "worldbody")
    sub(
        world,
        "light",
        name="top",
        pos=(0.3, -0.3, 1.6),
        dir=(-0.2, 0.2, -1),
        castshadow="false",
        diffuse=(0.6, 0.6, 0.6),
    )
    sub(world, "geom", name="floor", type="plane", size=(2, 2, 0.05), material="floor", class_="world")
    tx, ty = layout.table_xy
    hx, hy, hz = TABLE_HALF_SIZE
    sub(
        world,
        "geom",
        name="table",
        type="box",
        size=(hx, hy, hz),
        pos=(tx, ty, TABLE_TOP_Z - hz),
        material="table",
        class_="world",
    )
    # The steel frame and the linear guide (visual only, no collision).
    guide_top = layout.rail_base_z + RAIL_TRAVEL_M + 0.1
    sub(
        world,
        "geom",
        name="linear_guide",
        type="box",
        size=(0.02, 0.03, (guide_top - TABLE_TOP_Z) / 2),
        pos=(-0.09, 0, (guide_top + TABLE_TOP_Z) / 2),
        material="rail",
        contype="0",
        conaffinity="0",
        group="1",
    )
    carriage = sub(world, "body", name="rail_carriage", pos=(0, 0, layout.rail_base_z))
    sub(carriage, "joint", name=RAIL_JOINT_NAME, type="slide", axis=(0, 0, 1), range=(0, RAIL_TRAVEL_M), damping=1.0)
    sub(
        carriage,
        "geom",
        name="carriage_geom",
        type="box",
        size=(0.03, 0.04, 0.015),
        pos=(-0.06, 0, 0),
        mass=physics.carriage_mass,
        material="rail",
        contype="0",
        conaffinity="0",
    )
    sub(
        carriage,
        "geom",
        name="base_connector",
        type="box",
        size=(0.03, 0.02, PALM_BELOW_CARRIAGE / 2),
        pos=(-0.02, 0, -PALM_BELOW_CARRIAGE / 2),
        mass=0.05,
        material="rail",
        contype="0",
        conaffinity="0",
    )
    mount = sub(carriage, "frame", pos=(0, 0, -PALM_BELOW_CARRIAGE), quat=mat_to_quat(PALM_MOUNT_ROT))
    asset = root.find("asset")
    assert asset is not None
    spec.obj.geometry.add_mjcf(world, asset, spec.obj, layout.object_pos, geom_common(spec.obj))
    if spec.obj.solref_friction is not None:
        _friction_pairs(root, world, spec.obj, hand, physics.finger_friction)
    add_hand(mount, root, hand, physics, include=include)
    actuator = sub(root, "actuator")
    sub(
        actuator,
        "position",
        name=f"{RAIL_JOINT_NAME}_stepper",
        joint=RAIL_JOINT_NAME,
        kp=physics.rail_kp,
        kv=physics.rail_kv,
        ctrlrange=(0, RAIL_TRAVEL_M),
        group=str(RAIL_GROUP),
    )
    qpos = [layout.rail_start, *np.zeros(hand_nq(hand))]
    qpos.extend(spec.obj.geometry.home_qpos(layout.object_pos, spec.obj.yaw))
    ctrl = np.zeros(len(MOTOR_NAMES) + len(JOINT_NAMES) + 1)
    ctrl[-1] = layout.rail_start
    keyframe = sub(root, "keyframe")
    sub(keyframe, "key", name="home", qpos=qpos, ctrl=ctrl)
    return to_text(root)
