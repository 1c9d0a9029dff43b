"""The grasp taxonomy by the paper's protocol: the 28 grasp types of Cini et al. (2019), each
formed by the wearer through the glove and then held by the hand alone under the driver's PID
(paper: 21 of 28, "nearly 0.80").

The types, their objects and closing shapes: ``hiro_sim.experiments.grasp_types``.  Protocol,
the same for every type (nothing tuned per grasp):

1. The hand fixed as the rail carries it (fingers horizontal, thumb up).  The object (a primitive sized from the hand's
   kinematics, ``grasp_types.place_object``) is held still by the wearer's other hand (its
   pose is kept, velocity zero, every control tick) in front of the open hand.
2. TEACH: the motors are passive and the wearer's fingers in the glove (the model's glove
   actuators) close from open to the grasp's closing shape in ``close_s``, beyond the
   contact (the object touches at 80 % of the shape: the rest is the wearer's squeeze), and
   keep squeezing for ``settle_s``.
3. The hand is switched to POSITION: the driver's PID holds the pose the potentiometers read
   (what a recording of the grasp holds), and the glove is released (the wearer slips out).
   After ``release_s`` the wearer's other hand lets go of the object (it is free; gravity acts).
4. Held = the object moved less than ``MAX_SLIP_M`` (5 mm) in ``hold_s`` (3 s) and still
   touches the hand.

A gallery (``<name>_gallery.png``) shows every type at the end of its hold, held or not.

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
from typing import Final

import mujoco
import numpy as np

from hiro_driver.controller import ControllerConfig, Mode
from hiro_driver.pid import PidConfig
from hiro_kinematics.fk import fingertip_positions
from hiro_kinematics.hand_model import load_hand_model
from hiro_msgs_py.joints import FINGER_NAMES, JOINT_NAMES
from hiro_sim.experiments.grasp_types import GRASP_TYPES, GraspType, ObjectPlacement, place_object
from hiro_sim.experiments.report import new_figure, save_figure, write_table
from hiro_sim.experiments.rig import HandRig, rig_xml
from hiro_sim.hand_mjcf import GLOVE_GROUP
from hiro_sim.mjcf import mat_to_quat
from hiro_sim.scene_layout import PALM_MOUNT_ROT

PAPER_COUNT: Final[int] = 21
GOAL_COUNT: Final[int] = 21
MAX_SLIP_M: Final[float] = 0.005
"""Held = the object moved less than this in ``hold_s`` (the protocol: < 5 mm in 3 s)."""
HOLD_S: Final[float] = 3.0
OBJECT_MASS_KG: Final[float] = 0.05
OBJECT_SOLREF: Final[str] = "-20000 -50"
"""The object's contact as a spring (N/m) and damper (N s/m), not MuJoCo's default time
constant: that one scales the stiffness with the light finger links' mass (a 5 g phalanx
pushed by the glove's 0.784 N*m sank ~10 mm into the object)."""
PALM_POS: Final[tuple[float, float, float]] = (0.0, 0.0, 0.3)
PALM_ROT: Final[np.ndarray] = PALM_MOUNT_ROT
"""The hand as the rig's rail carries it (``scene_layout.PALM_MOUNT_ROT``): fingers
horizontal, thumb up, palm facing sideways, as a hand holds an object it hands over."""
CLEARANCE_M: Final[float] = 0.001
"""The object starts this far clear of the open hand (moved away from the palm if needed)."""
GALLERY_PX: Final[tuple[int, int]] = (240, 320)


def object_fixture(grasp: GraspType, placement: ObjectPlacement):
    """Adds the grasp's object (a free body)."""
    hand = load_hand_model()
    tips = fingertip_positions(hand, grasp.closed())[[FINGER_NAMES.index(f) for f in grasp.fingers]]
    half_len = max(0.01, (float(tips[:, 1].max()) - float(tips[:, 1].min())) / 2.0 + 0.008)

    def add(root: ET.Element, palm: ET.Element) -> None:
        world = root.find("worldbody")
        assert world is not None
        c = np.asarray(PALM_POS) + PALM_ROT @ placement.centre
        body = ET.SubElement(
            world,
            "body",
            name="grasp_object",
            pos=" ".join(f"{v:.6g}" for v in c),
            quat=" ".join(f"{v:.8g}" for v in mat_to_quat(PALM_ROT)),
        )
        ET.SubElement(body, "freejoint", name="grasp_object_free")
        r = placement.radius
        attrs = {
            "name": "grasp_object_geom",
            "mass": f"{OBJECT_MASS_KG}",
            "friction": "1.0 0.01 0.001",
            "condim": "4",
            "solref": OBJECT_SOLREF,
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

    return add


@dataclass(frozen=True)
class ProtocolTiming:
    """Phase durations of the protocol, s."""

    close_s: float = 2.0
    settle_s: float = 0.8
    release_s: float = 0.7
    hold_s: float = HOLD_S


@dataclass
class GraspResult:
    grasp: GraspType
    radius_mm: float
    success: bool
    slip_mm: float
    reason: str
    image: np.ndarray | None = field(default=None, repr=False)


class GloveRig:
    """``HandRig`` plus the wearer's glove (the model's glove actuators, ``GLOVE_GROUP``)."""

    def __init__(self, rig: HandRig) -> None:
        self.rig = rig
        m = rig.model
        self._glove = np.array([m.actuator(f"{j}_glove").id for j in JOINT_NAMES])

    def wear(self, targets: np.ndarray) -> None:
        """Glove on (motors passive in TEACH), pulling the joints to ``targets`` (15,) rad."""
        self.rig.model.opt.disableactuator &= ~(1 << GLOVE_GROUP)
        self.rig.data.ctrl[self._glove] = targets

    def release(self) -> None:
        self.rig.model.opt.disableactuator |= 1 << GLOVE_GROUP


def _touching(data: mujoco.MjData, geom: int) -> bool:
    return any(geom in (data.contact[i].geom1, data.contact[i].geom2) for i in range(data.ncon))


def _rig_xml(grasp: GraspType, placement: ObjectPlacement) -> str:
    return rig_xml(object_fixture(grasp, placement), palm_quat=tuple(mat_to_quat(PALM_ROT)), palm_pos=PALM_POS)


def open_hand_gap(rig: HandRig) -> float:
    """Smallest distance between the object and the hand's geoms at the rig's start (open
    hand), m (negative: they overlap)."""
    m, d = rig.model, rig.data
    obj = m.geom("grasp_object_geom").id
    body = m.geom_bodyid[obj]
    from_to = np.zeros(6)
    gaps = [
        mujoco.mj_geomDistance(m, d, obj, i, 0.05, from_to) for i in range(m.ngeom) if m.geom_bodyid[i] not in (body, 0)
    ]
    return float(min(gaps, default=0.05))


def render_view(model: mujoco.MjModel, data: mujoco.MjData, renderer: mujoco.Renderer) -> np.ndarray:
    """The hand and its object seen from the front-left, slightly below, ``GALLERY_PX`` rgb."""
    cam = mujoco.MjvCamera()
    cam.lookat[:] = np.asarray(PALM_POS) + PALM_ROT @ np.array([0.05, 0.0, -0.02])
    cam.distance, cam.azimuth, cam.elevation = 0.25, 240.0, -15.0
    renderer.update_scene(data, camera=cam)
    return renderer.render().copy()


def attempt(
    grasp: GraspType, timing: ProtocolTiming | None = None, pid: PidConfig | None = None, renderer_factory=None
) -> GraspResult:
    """One grasp type by the protocol (module docstring); ``renderer_factory(model)`` gives a
    renderer for the gallery image (None: no image)."""
    timing = timing or ProtocolTiming()
    placement = place_object(grasp)
    if not placement.feasible:
        return GraspResult(
            grasp, placement.radius * 1e3, False, math.nan, f"no object fits (radius {placement.radius * 1e3:.1f} mm)"
        )
    config = ControllerConfig(pid=pid or PidConfig())
    rig = HandRig(_rig_xml(grasp, placement), controller=config)
    gap = open_hand_gap(rig)
    if gap < CLEARANCE_M:  # the open hand would cut into it: the wearer holds it lower
        centre = placement.centre - np.array([0.0, 0.0, CLEARANCE_M - gap])  # palm frame
        placement = ObjectPlacement(centre, placement.radius, placement.primitive, placement.feasible)
        rig = HandRig(_rig_xml(grasp, placement), controller=config)
    glove = GloveRig(rig)
    m, d = rig.model, rig.data
    obj, obj_geom = m.body("grasp_object").id, m.geom("grasp_object_geom").id
    joint = m.joint("grasp_object_free").id
    qadr, vadr = m.jnt_qposadr[joint], m.jnt_dofadr[joint]
    held_at = d.qpos[qadr : qadr + 7].copy()

    def other_hand(_reading: object) -> None:  # holds the object still
        d.qpos[qadr : qadr + 7] = held_at
        d.qvel[vadr : vadr + 6] = 0.0

    closed = rig.controller.limits.clip(grasp.closed())
    rig.controller.set_mode(Mode.TEACH, rig.time)
    n = max(1, round(timing.close_s / rig.dt))
    for k in range(n):  # the wearer closes the glove
        glove.wear(closed * 0.5 * (1.0 - math.cos(math.pi * (k + 1) / n)))
        rig.run(rig.dt, on_tick=other_hand, keep_commanding=False)
    rig.run(timing.settle_s, on_tick=other_hand, keep_commanding=False)
    rig.position_mode()  # the PID holds what the potentiometers read
    glove.release()
    rig.run(timing.release_s, on_tick=other_hand)
    start = d.xpos[obj].copy()
    rig.run(timing.hold_s)
    slip = float(np.linalg.norm(d.xpos[obj] - start))
    touching = _touching(d, obj_geom)
    ok = slip < MAX_SLIP_M and touching
    reason = "held" if ok else ("dropped" if not touching else f"slipped {slip * 1e3:.0f} mm")
    image = None
    if renderer_factory is not None:
        renderer = renderer_factory(m)
        try:
            image = render_view(m, d, renderer)
        finally:
            renderer.close()
    return GraspResult(grasp, placement.radius * 1e3, ok, slip * 1e3, reason, image)


def write_gallery(results: Sequence[GraspResult], out: Path, name: str) -> Path:
    """A grid of every attempt's final image, titled with the type and the outcome."""
    cols = 7
    rows = max(1, math.ceil(len(results) / cols))
    fig, axes = new_figure(1, width=2.6 * cols, height=2.3 * rows)
    fig.clf()
    for i, r in enumerate(results):
        ax = fig.add_subplot(rows, cols, i + 1)
        if r.image is not None:
            ax.imshow(r.image)
        ax.set_axis_off()
        colour = "tab:green" if r.success else "tab:red"
        ax.set_title(f"{r.grasp.number} {r.grasp.name}\n{r.grasp.obj}: {r.reason}", fontsize=7, color=colour)
    return save_figure(fig, out, f"{name}_gallery")


@dataclass(frozen=True)
class TaxonomyResult:
    results: list[GraspResult]
    markdown: str
    files: list[Path]

    @property
    def held(self) -> int:
        return sum(r.success for r in self.results)


def run(
    out: Path,
    names: Sequence[str] | None = None,
    quick: bool = False,
    pid: PidConfig | None = None,
    gallery: bool = True,
    tag: str = "",
    command: str = "ros2 run hiro_sim grasp_taxonomy",
) -> TaxonomyResult:
    """Attempt the named types (all 28 by default); write ``<name>.csv/.md/.png`` and the
    gallery into ``out``."""
    known = {g.name: g for g in GRASP_TYPES}
    unknown = sorted(set(names or ()) - set(known))
    if unknown:
        raise ValueError(f"unknown grasp types {unknown}; known: {sorted(known)}")
    grasps = [known[n] for n in names] if names else list(GRASP_TYPES)
    timing = ProtocolTiming(close_s=1.2, settle_s=0.5, release_s=0.5) if quick else ProtocolTiming()
    pid = pid or PidConfig()
    factory = None
    if gallery:
        from hiro_sim.camera import make_renderer  # GL only when a gallery is asked for

        def factory(model: mujoco.MjModel) -> mujoco.Renderer:
            return make_renderer(model, GALLERY_PX)

    results = []
    for g in grasps:
        r = attempt(g, timing, pid, factory)
        print(
            f"[grasp_taxonomy] {g.number:2d} {g.name:24s} {g.primitive:8s} r={r.radius_mm:5.1f} mm "
            f"-> {'held' if r.success else 'FAILED'} ({r.reason})",
            flush=True,
        )
        results.append(r)
    count = sum(r.success for r in results)
    name = "grasp_taxonomy" + (f"_{tag}" if tag else "")
    rows: list[list[object]] = [
        [
            r.grasp.number,
            r.grasp.name,
            r.grasp.category,
            r.grasp.obj,
            r.grasp.primitive,
            "+".join(r.grasp.fingers),
            round(r.radius_mm, 1),
            r.success,
            "" if math.isnan(r.slip_mm) else round(r.slip_mm, 2),
            r.reason,
        ]
        for r in results
    ]
    rows.append(["", "total", "", "", "", "", "", f"{count}/{len(results)}", "", f"paper: {PAPER_COUNT}/28"])
    notes = (
        f"Protocol: fingers horizontal, thumb up; the wearer closes the glove in {timing.close_s} s "
        f"on the object (held by the other hand) and squeezes {timing.settle_s} s; the hand switches "
        f"to POSITION (the driver's PID, kp {pid.kp}, ki {pid.ki}) on the pose its potentiometers "
        f"read and the glove is released; {timing.release_s} s later the object is let go; held = "
        f"moved < {MAX_SLIP_M * 1e3:.0f} mm in {timing.hold_s} s and still touching.  Gallery: "
        f"`{name}_gallery.png`.  Command: `{command}`."
    )
    header = ["#", "grasp", "group", "object", "model", "fingers", "radius_mm", "held", "moved_mm", "result"]
    title = f"Grasp taxonomy: {count} of {len(results)} held (paper: {PAPER_COUNT} of 28)"
    csv_path, md_path = write_table(out, name, header, rows, title, notes)
    fig, ax = new_figure(1, width=10.0)
    colours = ["tab:green" if r.success else "tab:red" for r in results]
    moved = [0.0 if math.isnan(r.slip_mm) else min(r.slip_mm, 30.0) for r in results]
    ax.bar(range(len(results)), moved, color=colours)
    ax.axhline(MAX_SLIP_M * 1e3, color="k", ls="--", label="held limit (5 mm)")
    ax.set_xticks(range(len(results)), [r.grasp.name for r in results], rotation=80, fontsize=7)
    ax.set(
        ylabel=f"object moved in {timing.hold_s} s (mm, capped at 30)",
        title=f"{count}/{len(results)} held (green) - paper {PAPER_COUNT}/28",
    )
    ax.legend()
    files = [csv_path, md_path, save_figure(fig, out, name)]
    if gallery:
        files.append(write_gallery(results, out, name))
    return TaxonomyResult(results, md_path.read_text(), files)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("results"), help="output folder")
    parser.add_argument("--types", nargs="+", default=None, help="only these grasp type names")
    parser.add_argument("--quick", action="store_true", help="shorter close/squeeze/release (1.2/0.5/0.5 s)")
    parser.add_argument("--no-gallery", action="store_true", help="skip the rendered gallery")
    parser.add_argument("--kp", type=float, default=None, help="PID kp (default: driver's)")
    parser.add_argument("--ki", type=float, default=None, help="PID ki (default: driver's)")
    parser.add_argument("--tag", default="", help="suffix of the output files")
    args = parser.parse_args(argv)
    known = {g.name for g in GRASP_TYPES}
    if args.types and set(args.types) - known:
        parser.error(f"unknown grasp types {sorted(set(args.types) - known)}; known: {sorted(known)}")
    base = PidConfig()
    pid = PidConfig(
        kp=base.kp if args.kp is None else args.kp,
        ki=base.ki if args.ki is None else args.ki,
        integral_limit=base.integral_limit,
    )
    command = "ros2 run hiro_sim grasp_taxonomy " + " ".join(sys.argv[1:] if argv is None else argv)
    result = run(args.out, args.types, args.quick, pid, not args.no_gallery, args.tag, command.strip())
    print(f"[grasp_taxonomy] {result.held} of {len(result.results)} grasp types held (paper: {PAPER_COUNT} of 28)")
    print(f"[grasp_taxonomy] wrote {', '.join(str(p) for p in result.files)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
