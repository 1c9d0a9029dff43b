"""Fingertip force at full duty (paper: 15 N) and the three-finger 3 kg bottle lift (Fig. 6b).

Part 1, static force: the generated hand, palm down, a fixed force plate under the fingertip
(its top where the fingertip is when the driven joints are at 20-30 deg, see ``VARIANTS``).
The finger is driven in PWM mode at full duty (1.0: the motors' rated 0.784 N*m) on MCP pitch
and PIP, on PIP only, or on MCP pitch only; the reading is the plate's normal contact force
(MuJoCo ``mj_contactForce``), averaged over the last 0.3 s of 1.5 s.

Part 2, bottle lift: the ``bottle_lift`` scene (3 kg bottle) in the pure ``Simulation``; the
thumb, index and middle are closed by the driver's PID (POSITION mode, targets = the bottle
grasp of the virtual wearer pushed ``--squeeze-deg`` further so the PID squeezes) while the
rail follows ``rail_profile`` (descend, dwell, lift 40 mm, hold).  Held = the scene's success
detector (bottle more than 20 mm above its rest for 2 s).

    ros2 run hiro_sim fingertip_force --out results/ [--quick]
"""

from __future__ import annotations

import argparse
import math
import sys
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import mujoco
import numpy as np

from hiro_driver.calibration import nominal_calibration
from hiro_driver.controller import ControllerConfig, HandController, Mode
from hiro_driver.limits import default_limits
from hiro_driver.sensor_model import PotentiometerModel
from hiro_kinematics.fk import fingertip_positions
from hiro_kinematics.hand_model import load_hand_model
from hiro_msgs_py.joints import FINGER_NAMES, JOINT_INDEX, NUM_JOINTS
from hiro_sim.experiments.report import new_figure, save_figure, write_table
from hiro_sim.experiments.rig import HandRig, rig_xml

PAPER_FORCE_N: Final[float] = 15.0
PALM_Z: Final[float] = 0.3
VARIANTS: Final[dict[str, tuple[tuple[str, ...], tuple[float, float]]]] = {
    "mcp_pitch+pip": (("mcp_pitch", "pip"), (20.0, 20.0)),
    "pip": (("pip",), (0.0, 30.0)),
    "mcp_pitch": (("mcp_pitch",), (20.0, 0.0)),
}
"""Driven joints and the (MCP pitch, PIP) pose, deg, at which the plate touches the tip."""


@dataclass(frozen=True)
class ForceResult:
    finger: str
    driven: str
    force_n: float
    trace: np.ndarray  # (K, 2): time s, normal force N


def plate_fixture(finger: str, pose_deg: tuple[float, float]):
    """A fixed plate whose top touches ``finger``'s tip at (MCP pitch, PIP) = ``pose_deg``."""
    hand = load_hand_model()
    q = np.zeros(NUM_JOINTS)
    q[JOINT_INDEX[f"{finger}_mcp_pitch"]] = math.radians(pose_deg[0])
    q[JOINT_INDEX[f"{finger}_pip"]] = math.radians(pose_deg[1])
    tip = fingertip_positions(hand, q)[FINGER_NAMES.index(finger)]
    radius = hand.finger(finger).links[-1].radius
    top_z = PALM_Z + tip[2] - radius

    def add(root: ET.Element, palm: ET.Element) -> None:
        world = root.find("worldbody")
        assert world is not None
        ET.SubElement(
            world,
            "geom",
            name="force_plate",
            type="box",
            size="0.035 0.015 0.005",
            pos=f"{tip[0]:.6g} {tip[1]:.6g} {top_z - 0.005:.6g}",
            rgba="0.2 0.6 0.2 1",
            contype="1",
            conaffinity="3",
            condim="3",
        )

    return add


def plate_force(rig: HandRig, plate_id: int) -> float:
    """Sum of the normal forces on the plate, N."""
    d, m = rig.data, rig.model
    total = 0.0
    f6 = np.zeros(6)
    for i in range(d.ncon):
        c = d.contact[i]
        if plate_id in (c.geom1, c.geom2):
            mujoco.mj_contactForce(m, d, i, f6)
            total += abs(f6[0])
    return total


def static_force(
    finger: str, driven: Sequence[str], pose_deg: tuple[float, float], seconds: float = 1.5
) -> ForceResult:
    rig = HandRig(rig_xml(plate_fixture(finger, pose_deg), palm_pos=(0.0, 0.0, PALM_Z)))
    plate = rig.model.geom("force_plate").id
    duties = np.zeros(NUM_JOINTS)
    for joint in driven:
        duties[JOINT_INDEX[f"{finger}_{joint}"]] = 1.0
    rig.pwm_mode(duties)
    trace: list[tuple[float, float]] = []
    rig.run(seconds, on_tick=lambda r: trace.append((r.time, plate_force(rig, plate))))
    arr = np.array(trace)
    last = arr[arr[:, 0] >= arr[-1, 0] - 0.3, 1]
    return ForceResult(finger, "+".join(driven), float(last.mean()), arr)


@dataclass(frozen=True)
class BottleResult:
    held: bool
    detail: str
    max_lift_mm: float
    trace: np.ndarray  # (K, 3): time s, rail m, bottle height above rest m


def bottle_lift(seed: int = 0, squeeze_deg: float = 25.0, directory: Path | None = None) -> BottleResult:
    """The three-finger 3 kg lift with the motors (PID), the rail on its profile."""
    from hiro_sim.simulation import Simulation  # MuJoCo scene loading only when needed
    from hiro_sim.wearer import VirtualWearer

    sim = Simulation("bottle_lift", seed=seed, directory=directory)
    wearer = VirtualWearer("bottle_lift", seed)
    controller = HandController(ControllerConfig(), default_limits())
    calibration = nominal_calibration()
    pots = PotentiometerModel(calibration, seed=seed)
    lower, upper = controller.limits.lower, controller.limits.upper
    used = np.zeros(NUM_JOINTS, dtype=bool)
    for f in ("thumb", "index", "middle"):
        used[JOINT_INDEX[f"{f}_mcp_pitch"]] = used[JOINT_INDEX[f"{f}_pip"]] = True
    n_steps = max(1, round(0.002 / sim.timestep))
    t0 = sim.time
    z0 = sim.object_pose()[0][2]

    def measured() -> np.ndarray:
        return calibration.to_radians(pots.read(sim.joint_positions()))

    controller.set_mode(Mode.POSITION, 0.0, measured())
    trace = []
    while sim.time - t0 < wearer.duration:
        t = sim.time - t0
        plan = wearer.planned_targets(t)
        squeeze = np.where(used & (wearer.closure(t) > 0), math.radians(squeeze_deg), 0.0)
        controller.set_joint_targets(np.clip(plan + squeeze, lower, upper), t)
        sim.set_rail_target(float(wearer.rail.target(t)))
        sim.step(controller.update(t, measured()), n_steps=n_steps)
        trace.append((t, sim.rail_state().position, sim.object_pose()[0][2] - z0))
    status = sim.task_status()
    arr = np.array(trace)
    return BottleResult(bool(status.success), status.detail, float(arr[:, 2].max() * 1e3), arr)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("results"), help="output folder")
    parser.add_argument("--fingers", nargs="+", default=["index", "middle"], choices=FINGER_NAMES)
    parser.add_argument("--quick", action="store_true", help="middle finger, both joints only")
    parser.add_argument("--no-bottle", action="store_true", help="skip the 3 kg bottle lift")
    parser.add_argument(
        "--squeeze-deg", type=float, default=25.0, help="bottle: how far past the grasp shape the PID targets go, deg"
    )
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    fingers = ["middle"] if args.quick else args.fingers
    variants = {"mcp_pitch+pip": VARIANTS["mcp_pitch+pip"]} if args.quick else VARIANTS
    results = []
    for finger in fingers:
        for joints, pose in variants.values():
            r = static_force(finger, joints, pose)
            print(
                f"[fingertip_force] {finger} full duty on {r.driven}: {r.force_n:.2f} N (paper: {PAPER_FORCE_N:.0f} N)",
                flush=True,
            )
            results.append(r)
    rows: list[list[object]] = [
        [f"static force, {r.finger}, full duty on {r.driven}", round(r.force_n, 2), "N", PAPER_FORCE_N] for r in results
    ]
    bottle = None
    if not args.no_bottle:
        bottle = bottle_lift(args.seed, args.squeeze_deg)
        print(
            f"[fingertip_force] 3 kg bottle, three fingers: {'held' if bottle.held else 'NOT held'} ({bottle.detail})",
            flush=True,
        )
        rows.append(["3 kg bottle, thumb+index+middle, PID", bottle.held, "held", "held (Fig. 6b)"])
        rows.append(["3 kg bottle, max lift", round(bottle.max_lift_mm, 1), "mm", ""])
    notes = (
        "Static force: palm down, fixed plate under the fingertip, PWM duty 1.0 (rated "
        "0.784 N*m per motor), normal force averaged over the last 0.3 s of 1.5 s.  Bottle: "
        "`bottle_lift` scene, driver's PID (kp 0.5, ki 0.1), rail on its profile; held = "
        "the scene's lift detector (> 20 mm for 2 s).  Command: `ros2 run hiro_sim "
        f"fingertip_force {' '.join(sys.argv[1:] if argv is None else argv)}`."
    )
    write_table(
        args.out,
        "fingertip_force",
        ["measurement", "value", "unit", "paper"],
        rows,
        "Fingertip force and the three-finger 3 kg lift",
        notes,
    )
    n_axes = 2 if bottle is not None else 1
    fig, axes = new_figure(n_axes, width=6.0)
    ax1 = axes[0] if n_axes > 1 else axes
    for r in results:
        ax1.plot(r.trace[:, 0], r.trace[:, 1], label=f"{r.finger}: {r.driven}")
    ax1.axhline(PAPER_FORCE_N, color="k", ls="--", label="paper 15 N")
    ax1.set(xlabel="time (s)", ylabel="plate normal force (N)", title="fingertip force, full duty")
    ax1.legend()
    if bottle is not None:
        ax2 = axes[1]
        ax2.plot(bottle.trace[:, 0], bottle.trace[:, 1] * 1e3, label="rail (mm)")
        ax2.plot(bottle.trace[:, 0], bottle.trace[:, 2] * 1e3, label="bottle lift (mm)")
        ax2.set(xlabel="time (s)", ylabel="mm", title=f"3 kg bottle: {'held' if bottle.held else 'not held'}")
        ax2.legend()
    save_figure(fig, args.out, "fingertip_force")
    print(f"[fingertip_force] wrote {args.out}/fingertip_force.csv, .md, .png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
