"""A harness that attempts the 28 grasp types of Cini et al. (2019) and counts those the model
holds (paper: 21 of 28, "nearly 0.80").

The list: Cini et al. (Science Robotics 2019, "On the choice of grasp type and location when
handing over an object") classify handover grasps into 28 types in three groups (power,
intermediate, precision), adapted from the Feix et al. GRASP taxonomy.  ``GRASP_TYPES`` is our
reconstruction of those 28 from the Feix names (the original figure is not in this
repository); each entry fixes, for the model:

* the fingers that take part and their closed shape (per finger MCP roll / pitch / PIP, deg)
  -- the hand's closing synergy for that grasp;
* an object primitive: ``sphere``, ``cylinder`` (axis across the fingers, palm y),
  ``disk`` (a cylinder with its axis along the palm normal) or ``box``.

Procedure (identical for every type, nothing tuned per grasp):

1. Palm down in the world (the rail's orientation).  Size and place the object from the hand's
   own kinematics (hiro_kinematics FK): at ``CONTACT_FRACTION`` of the closing shape, the
   object is the primitive that touches all the taking-part fingertips (for power grasps also
   the palm's underside) as equally as possible (:func:`fit_object`; a cube of that half size
   for ``box``), shrunk by 1 mm.  A type whose
   object would be under ``MIN_RADIUS_M`` cannot be realised and fails.
2. A weld (the "table") holds the object in place while the driver's PID (POSITION mode)
   closes the hand from open to the closed shape in ``close_s`` and keeps pushing for
   ``settle_s``.
3. The weld is removed (table removed; gravity acts on the object): success = after
   ``hold_s`` (2 s) the object has moved less than
   ``MAX_SLIP_M`` from where it was when gravity came on, and still touches the hand.

Honest counts: the number printed is what this harness measured on this model; the paper's
count came from people arranging objects in the real hand.

    ros2 run hiro_sim grasp_taxonomy --out results/ [--quick] [--types tripod tip_pinch]
"""

from __future__ import annotations

import argparse
import math
import sys
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Final, Literal

import numpy as np

from hiro_driver.controller import ControllerConfig
from hiro_driver.pid import PidConfig
from hiro_kinematics.fk import fingertip_positions
from hiro_kinematics.hand_model import load_hand_model
from hiro_msgs_py.joints import FINGER_NAMES, JOINT_INDEX, NUM_JOINTS
from hiro_sim.experiments.report import new_figure, save_figure, write_table
from hiro_sim.experiments.rig import HandRig, rig_xml

PAPER_COUNT: Final[int] = 21
CONTACT_FRACTION: Final[float] = 0.8
MIN_RADIUS_M: Final[float] = 0.004
MAX_SLIP_M: Final[float] = 0.015
OBJECT_MASS_KG: Final[float] = 0.05
PALM_Z: Final[float] = 0.3

Category = Literal["power", "intermediate", "precision"]
Primitive = Literal["sphere", "cylinder", "disk", "box"]
Shape = tuple[float, float, float]


@dataclass(frozen=True)
class GraspType:
    """One grasp type: number and name (Feix naming), group, the closed shape of the fingers
    that take part (finger -> (roll, pitch, pip) deg) and the object primitive."""

    number: int
    name: str
    category: Category
    primitive: Primitive
    shape: dict[str, Shape] = field(default_factory=dict)

    @property
    def fingers(self) -> tuple[str, ...]:
        return tuple(f for f in FINGER_NAMES if f in self.shape)

    def closed(self) -> np.ndarray:
        """``(15,)`` rad: the closed shape (fingers not taking part stay open)."""
        q = np.zeros(NUM_JOINTS)
        for finger, angles in self.shape.items():
            base = JOINT_INDEX[f"{finger}_mcp_roll"]
            q[base : base + 3] = np.radians(angles)
        return q


def _all(fingers: Shape, thumb: Shape, only: Sequence[str] = FINGER_NAMES[1:]) -> dict[str, Shape]:
    return {"thumb": thumb, **{f: fingers for f in only}}


_FOUR = ("index", "middle", "ring", "little")
GRASP_TYPES: Final[tuple[GraspType, ...]] = (
    # ---- power (palm opposition)
    GraspType(1, "large_diameter", "power", "cylinder", _all((0, 45, 40), (0, 40, 30))),
    GraspType(2, "small_diameter", "power", "cylinder", _all((0, 70, 85), (0, 60, 50))),
    GraspType(3, "medium_wrap", "power", "cylinder", _all((0, 60, 60), (0, 50, 40))),
    GraspType(4, "adducted_thumb", "power", "cylinder", _all((0, 60, 70), (0, 10, 10))),
    GraspType(5, "light_tool", "power", "cylinder", _all((0, 65, 75), (-10, 40, 30))),
    GraspType(
        6,
        "index_finger_extension",
        "power",
        "cylinder",
        {"thumb": (0, 50, 40), "index": (0, 20, 10), "middle": (0, 65, 75), "ring": (0, 65, 75), "little": (0, 65, 75)},
    ),
    GraspType(7, "extension_type", "power", "box", _all((0, 40, 10), (0, 45, 20))),
    GraspType(8, "distal_type", "power", "sphere", _all((0, 30, 70), (0, 50, 50))),
    GraspType(
        9,
        "power_disk",
        "power",
        "disk",
        {
            "thumb": (0, 50, 40),
            "index": (15, 45, 40),
            "middle": (5, 45, 40),
            "ring": (-5, 45, 40),
            "little": (-15, 45, 40),
        },
    ),
    GraspType(
        10,
        "power_sphere",
        "power",
        "sphere",
        {
            "thumb": (0, 50, 40),
            "index": (10, 50, 50),
            "middle": (0, 50, 50),
            "ring": (-5, 50, 50),
            "little": (-10, 50, 50),
        },
    ),
    GraspType(11, "sphere_4_finger", "power", "sphere", _all((0, 50, 50), (0, 50, 40), ("index", "middle", "ring"))),
    GraspType(12, "sphere_3_finger", "power", "sphere", _all((0, 50, 50), (0, 50, 40), ("index", "middle"))),
    GraspType(13, "fixed_hook", "power", "cylinder", {f: (0, 30, 90) for f in _FOUR}),
    # ---- intermediate (side opposition)
    GraspType(14, "lateral", "intermediate", "box", {"thumb": (0, 60, 40), "index": (15, 50, 60)}),
    GraspType(
        15, "stick", "intermediate", "cylinder", {"thumb": (0, 55, 35), "index": (10, 40, 50), "middle": (0, 40, 50)}
    ),
    GraspType(16, "adduction_grip", "intermediate", "disk", {"index": (-20, 20, 10), "middle": (20, 20, 10)}),
    GraspType(
        17, "ventral", "intermediate", "cylinder", {"thumb": (0, 60, 60), "index": (0, 55, 60), "middle": (0, 40, 40)}
    ),
    GraspType(
        18,
        "lateral_tripod",
        "intermediate",
        "cylinder",
        {"thumb": (0, 55, 45), "index": (10, 45, 50), "middle": (0, 55, 60)},
    ),
    # ---- precision (pad opposition)
    GraspType(19, "prismatic_4_finger", "precision", "cylinder", _all((0, 40, 30), (0, 60, 40))),
    GraspType(
        20, "prismatic_3_finger", "precision", "cylinder", _all((0, 40, 30), (0, 60, 40), ("index", "middle", "ring"))
    ),
    GraspType(21, "prismatic_2_finger", "precision", "cylinder", _all((0, 40, 30), (0, 60, 40), ("index", "middle"))),
    GraspType(22, "palmar_pinch", "precision", "box", {"thumb": (0, 45, 35), "index": (0, 45, 35)}),
    GraspType(23, "tip_pinch", "precision", "sphere", {"thumb": (0, 60, 60), "index": (0, 50, 80)}),
    GraspType(24, "tripod", "precision", "sphere", {"thumb": (0, 55, 50), "index": (0, 50, 50), "middle": (0, 50, 50)}),
    GraspType(
        25,
        "writing_tripod",
        "precision",
        "cylinder",
        {"thumb": (0, 50, 50), "index": (0, 40, 60), "middle": (0, 50, 70)},
    ),
    GraspType(26, "quadpod", "precision", "sphere", _all((0, 50, 50), (0, 55, 50), ("index", "middle", "ring"))),
    GraspType(
        27,
        "precision_disk",
        "precision",
        "disk",
        {
            "thumb": (0, 45, 35),
            "index": (15, 40, 30),
            "middle": (5, 40, 30),
            "ring": (-5, 40, 30),
            "little": (-15, 40, 30),
        },
    ),
    GraspType(
        28,
        "precision_sphere",
        "precision",
        "sphere",
        {
            "thumb": (0, 50, 40),
            "index": (10, 45, 35),
            "middle": (0, 45, 35),
            "ring": (-5, 45, 35),
            "little": (-10, 45, 35),
        },
    ),
)
"""The 28 grasp types (our reconstruction of Cini et al. 2019; see the module docstring)."""


@dataclass(frozen=True)
class ObjectPlacement:
    """Palm-frame centre (m), radius (m) and the primitive; ``feasible`` False when too small."""

    centre: np.ndarray
    radius: float
    primitive: Primitive
    feasible: bool


def _distances(delta: np.ndarray, primitive: Primitive) -> np.ndarray:
    if primitive == "cylinder":  # axis along palm y: distance in the x-z plane
        return np.hypot(delta[:, 0], delta[:, 2])
    if primitive == "disk":  # axis along palm z: distance in the x-y plane
        return np.hypot(delta[:, 0], delta[:, 1])
    return np.linalg.norm(delta, axis=1)


def fit_object(
    points: np.ndarray, radii: np.ndarray, primitive: Primitive, palm_z: float | None = None, iterations: int = 400
) -> tuple[np.ndarray, float]:
    """Centre ``(3,)`` and radius of the primitive that touches every contact point (``(K, 3)``
    palm frame, with link ``radii`` (K,)) as equally as possible, by gradient descent on the
    variance of the gaps, pulled weakly toward the points' centroid.  ``palm_z``: the palm's
    underside (power grasps), which the object must touch too."""
    centroid = points.mean(axis=0)
    c = centroid.copy()
    if palm_z is not None:
        c[2] = (centroid[2] + palm_z) / 2.0
    step, reg = 0.2, 0.02
    for _ in range(iterations):
        delta = c - points
        dist = np.maximum(_distances(delta, primitive), 1e-9)
        gaps = dist - radii
        grads = []
        for k in range(len(points)):
            g = np.zeros(3)
            if primitive == "cylinder":
                g[[0, 2]] = delta[k, [0, 2]] / dist[k]
            elif primitive == "disk":
                g[[0, 1]] = delta[k, [0, 1]] / dist[k]
            else:
                g = delta[k] / dist[k]
            grads.append(g)
        grads_arr = np.array(grads)
        if palm_z is not None:
            gaps = np.append(gaps, palm_z - c[2])
            grads_arr = np.vstack([grads_arr, [0.0, 0.0, -1.0]])
        resid = gaps - gaps.mean()
        grad = 2.0 * (resid[:, None] * (grads_arr - grads_arr.mean(axis=0))).mean(axis=0)
        grad += 2.0 * reg * (c - centroid)
        c = c - step * grad
    delta = c - points
    gaps = _distances(delta, primitive) - radii
    if palm_z is not None:
        gaps = np.append(gaps, palm_z - c[2])
    return c, float(gaps.min())


def place_object(grasp: GraspType) -> ObjectPlacement:
    """Size and place the grasp's object from FK (see the module docstring, step 1)."""
    hand = load_hand_model()
    tips = fingertip_positions(hand, CONTACT_FRACTION * grasp.closed())
    idx = [FINGER_NAMES.index(f) for f in grasp.fingers]
    radii = np.array([hand.finger(f).links[-1].radius for f in grasp.fingers])
    palm_z = -hand.palm.size[2] / 2.0 if grasp.category == "power" else None
    centre, radius = fit_object(tips[idx], radii, grasp.primitive, palm_z)
    radius -= 0.001
    return ObjectPlacement(centre, radius, grasp.primitive, radius >= MIN_RADIUS_M)


def object_fixture(grasp: GraspType, placement: ObjectPlacement):
    hand = load_hand_model()
    ys = [p[1] for p in fingertip_positions(hand, grasp.closed())[[FINGER_NAMES.index(f) for f in grasp.fingers]]]
    half_len = max(0.01, (max(ys) - min(ys)) / 2.0 + 0.008)

    def add(root: ET.Element, palm: ET.Element) -> None:
        world = root.find("worldbody")
        assert world is not None
        c = placement.centre + np.array([0.0, 0.0, PALM_Z])
        body = ET.SubElement(world, "body", name="grasp_object", pos=" ".join(f"{v:.6g}" for v in c))
        ET.SubElement(body, "freejoint", name="grasp_object_free")
        r = placement.radius
        attrs = {
            "name": "grasp_object_geom",
            "mass": f"{OBJECT_MASS_KG}",
            "friction": "1.0 0.01 0.001",
            "condim": "4",
            "contype": "1",
            "conaffinity": "3",
            "rgba": "0.9 0.5 0.2 1",
        }
        if placement.primitive == "sphere":
            attrs.update(type="sphere", size=f"{r:.6g}")
        elif placement.primitive == "cylinder":
            attrs.update(type="cylinder", size=f"{r:.6g} {half_len:.6g}", euler="1.5707963 0 0")
        elif placement.primitive == "disk":
            attrs.update(type="cylinder", size=f"{r:.6g} {min(r, 0.01):.6g}")
        else:
            attrs.update(type="box", size=f"{r:.6g} {r:.6g} {r:.6g}")
        ET.SubElement(body, "geom", attrib=attrs)
        # The "table": a weld that holds the object while the hand closes, removed later.
        equality = root.find("equality")
        if equality is None:
            equality = ET.SubElement(root, "equality")
        ET.SubElement(equality, "weld", name="support", body1="grasp_object")

    return add


@dataclass(frozen=True)
class GraspResult:
    grasp: GraspType
    radius_mm: float
    success: bool
    slip_mm: float
    reason: str


def attempt(
    grasp: GraspType, close_s: float = 3.0, hold_s: float = 2.0, pid: PidConfig | None = None, settle_s: float = 1.0
) -> GraspResult:
    placement = place_object(grasp)
    if not placement.feasible:
        return GraspResult(
            grasp, placement.radius * 1e3, False, math.nan, f"no object fits (radius {placement.radius * 1e3:.1f} mm)"
        )
    rig = HandRig(
        rig_xml(object_fixture(grasp, placement), palm_pos=(0.0, 0.0, PALM_Z)),
        controller=ControllerConfig(pid=pid or PidConfig()),
    )
    m, d = rig.model, rig.data
    obj = m.body("grasp_object").id
    obj_geom = m.geom("grasp_object_geom").id
    support = m.equality("support").id
    closed = rig.controller.limits.clip(grasp.closed())
    rig.position_mode(np.zeros(NUM_JOINTS))
    n = max(1, round(close_s / rig.dt))
    for k in range(n):
        rig.set_targets(closed * (k + 1) / n)
        rig.run(rig.dt, keep_commanding=False)
    rig.run(settle_s)
    d.eq_active[support] = 0  # table removed
    start = d.xpos[obj].copy()
    rig.run(hold_s)
    slip = float(np.linalg.norm(d.xpos[obj] - start))
    touching = any(obj_geom in (d.contact[i].geom1, d.contact[i].geom2) for i in range(d.ncon))
    ok = slip < MAX_SLIP_M and touching
    reason = "held" if ok else ("dropped" if not touching else f"slipped {slip * 1e3:.0f} mm")
    return GraspResult(grasp, placement.radius * 1e3, ok, slip * 1e3, reason)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("results"), help="output folder")
    parser.add_argument("--types", nargs="+", default=None, help="only these grasp type names")
    parser.add_argument("--quick", action="store_true", help="shorter close/hold (1.5 s / 1 s)")
    parser.add_argument("--kp", type=float, default=None, help="PID kp (default: driver's)")
    parser.add_argument("--ki", type=float, default=None, help="PID ki (default: driver's)")
    parser.add_argument("--integral-limit", type=float, default=None)
    parser.add_argument("--tag", default="", help="suffix of the output files")
    args = parser.parse_args(argv)
    known = {g.name: g for g in GRASP_TYPES}
    if args.types:
        unknown = sorted(set(args.types) - set(known))
        if unknown:
            parser.error(f"unknown grasp types {unknown}; known: {sorted(known)}")
    grasps = [known[n] for n in args.types] if args.types else list(GRASP_TYPES)
    base = PidConfig()
    pid = PidConfig(
        kp=base.kp if args.kp is None else args.kp,
        ki=base.ki if args.ki is None else args.ki,
        integral_limit=base.integral_limit if args.integral_limit is None else args.integral_limit,
    )
    close_s, hold_s = (1.5, 1.0) if args.quick else (3.0, 2.0)
    results = []
    for g in grasps:
        r = attempt(g, close_s, hold_s, pid)
        print(
            f"[grasp_taxonomy] {g.number:2d} {g.name:24s} {g.primitive:8s} r={r.radius_mm:5.1f} mm "
            f"-> {'held' if r.success else 'FAILED'} ({r.reason})",
            flush=True,
        )
        results.append(r)
    count = sum(r.success for r in results)
    print(f"[grasp_taxonomy] {count} of {len(results)} grasp types held (paper: {PAPER_COUNT} of 28)")
    name = "grasp_taxonomy" + (f"_{args.tag}" if args.tag else "")
    rows = [
        [
            r.grasp.number,
            r.grasp.name,
            r.grasp.category,
            r.grasp.primitive,
            "+".join(r.grasp.fingers),
            round(r.radius_mm, 1),
            r.success,
            "" if math.isnan(r.slip_mm) else round(r.slip_mm, 1),
            r.reason,
        ]
        for r in results
    ]
    rows.append(["", "total", "", "", "", "", f"{count}/{len(results)}", "", f"paper: {PAPER_COUNT}/28"])
    notes = (
        f"Palm down; object sized from FK at {CONTACT_FRACTION:.0%} closure and held by "
        f"a weld (the table) while the driver's PID (kp {pid.kp}, ki {pid.ki}) closes in {close_s} s (+1 s), then "
        f"the weld is removed for {hold_s} s; held = moved < {MAX_SLIP_M * 1e3:.0f} mm and still "
        f"touching.  Command: `ros2 run hiro_sim grasp_taxonomy "
        f"{' '.join(sys.argv[1:] if argv is None else argv)}`."
    )
    write_table(
        args.out,
        name,
        ["#", "grasp", "group", "object", "fingers", "radius_mm", "held", "slip_mm", "result"],
        rows,
        f"Grasp taxonomy harness: {count} of {len(results)} held (paper: {PAPER_COUNT} of 28)",
        notes,
    )
    fig, ax = new_figure(1, width=10.0)
    colours = ["tab:green" if r.success else "tab:red" for r in results]
    slips = [0.0 if math.isnan(r.slip_mm) else min(r.slip_mm, 60.0) for r in results]
    ax.bar(range(len(results)), slips, color=colours)
    ax.axhline(MAX_SLIP_M * 1e3, color="k", ls="--", label="slip limit")
    ax.set_xticks(range(len(results)), [r.grasp.name for r in results], rotation=80, fontsize=7)
    ax.set(
        ylabel="object slip after gravity on (mm, capped at 60)",
        title=f"{count}/{len(results)} held (green) - paper {PAPER_COUNT}/28",
    )
    ax.legend()
    save_figure(fig, args.out, name)
    print(f"[grasp_taxonomy] wrote {args.out}/{name}.csv, .md, .png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
