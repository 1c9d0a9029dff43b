"""Fingertip force (paper: "The developed finger can exert 15N fingertip force").

Method: the generated hand, palm down, a fixed force plate under the middle fingertip, its top
where the tip is with MCP pitch at 20 deg and the PIP (and DIP) extended.  MCP pitch is driven
in PWM mode at the duty at which its stalled motors give their **rated** torque
(``duty = deadband + (1 - deadband) * rated / stall``: the continuous force the motors'
datasheet rating allows; the paper's 15 N equals the 0.784 N*m rating over the 53.5 mm finger,
0.784 / 0.0535 = 14.7 N).  The reading is the plate's normal contact force (MuJoCo
``mj_contactForce``), averaged over the last 0.3 s of 1.5 s.  Goal: 15 N +- 20 %.  Beside it,
the stall force at full duty (duty 1) for MCP pitch, PIP, and both: a peak the gearhead allows
only momentarily (``hiro_kinematics`` config/hand.yaml, actuation: stall = 3 x rated).

The three-finger 3 kg lift is ``hiro_sim.experiments.bottle_lift`` (this CLI runs it too
unless ``--no-bottle``).

    ros2 run hiro_sim fingertip_force --out results/ [--quick] [--no-bottle]

``run(...)`` is the pure entry point (``ForceExperiment.markdown()``, ``.plot(path)``).
"""

from __future__ import annotations

import argparse
import math
import sys
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar, Final

import mujoco
import numpy as np

from hiro_kinematics.actuator_params import load_actuator_params
from hiro_kinematics.fk import fingertip_positions
from hiro_kinematics.hand_model import load_hand_model
from hiro_msgs_py.joints import FINGER_NAMES, JOINT_INDEX, NUM_JOINTS
from hiro_sim.experiments.report import TableResult, new_figure, save_figure
from hiro_sim.experiments.rig import HandRig, rig_xml

PAPER_FORCE_N: Final[float] = 15.0
TITLE: Final[str] = "Fingertip force (paper: 15 N)"
MEASUREMENT_HEADER: Final[tuple[str, ...]] = ("measurement", "value", "unit", "paper")
"""The columns of a table of single measurements beside the paper's."""
GOAL_TOLERANCE: Final[float] = 0.20
"""The goal: the rated fingertip force within +-20 % of the paper's 15 N."""
PALM_Z: Final[float] = 0.3
RATED_POSE_DEG: Final[tuple[float, float]] = (20.0, 0.0)
"""(MCP pitch, PIP) at which the plate touches the tip in the rated measurement, deg."""
VARIANTS: Final[dict[str, tuple[tuple[str, ...], tuple[float, float]]]] = {
    "mcp_pitch+pip": (("mcp_pitch", "pip"), (20.0, 20.0)),
    "pip": (("pip",), (0.0, 30.0)),
    "mcp_pitch": (("mcp_pitch",), (20.0, 0.0)),
}
"""Stall (full duty) variants: driven joints and the (MCP pitch, PIP) pose, deg, at which the
plate touches the tip."""


def rated_duty() -> float:
    """The PWM duty at which a stalled motor gives its rated torque (past the deadband)."""
    motor = load_actuator_params().motor
    return motor.deadband + (1.0 - motor.deadband) * motor.rated_torque / motor.stall_torque


@dataclass(frozen=True)
class ForceResult:
    finger: str
    driven: str
    force_n: float
    trace: np.ndarray  # (K, 2): time s, normal force N
    duty: float = 1.0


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
    finger: str, driven: Sequence[str], pose_deg: tuple[float, float], seconds: float = 1.5, duty: float = 1.0
) -> ForceResult:
    """The plate's force with ``duty`` on the ``driven`` joints of ``finger`` (PWM mode)."""
    rig = HandRig(rig_xml(plate_fixture(finger, pose_deg), palm_pos=(0.0, 0.0, PALM_Z)))
    plate = rig.model.geom("force_plate").id
    duties = np.zeros(NUM_JOINTS)
    for joint in driven:
        duties[JOINT_INDEX[f"{finger}_{joint}"]] = duty
    rig.pwm_mode(duties)
    trace: list[tuple[float, float]] = []
    rig.run(seconds, on_tick=lambda r: trace.append((r.time, plate_force(rig, plate))))
    arr = np.array(trace)
    last = arr[arr[:, 0] >= arr[-1, 0] - 0.3, 1]
    return ForceResult(finger, "+".join(driven), float(last.mean()), arr, duty)


@dataclass(frozen=True)
class ForceExperiment(TableResult):
    TITLE: ClassVar[str] = TITLE
    HEADER: ClassVar[tuple[str, ...]] = MEASUREMENT_HEADER

    """The rated fingertip force (the asserted figure) and the stall forces beside it."""

    rated: ForceResult
    stall: tuple[ForceResult, ...]

    @property
    def meets_goal(self) -> bool:
        return abs(self.rated.force_n - PAPER_FORCE_N) <= GOAL_TOLERANCE * PAPER_FORCE_N

    def rows(self) -> list[list[object]]:
        rows: list[list[object]] = [
            [
                f"rated force, {self.rated.finger}, {self.rated.driven} at duty {self.rated.duty:.3f}",
                round(self.rated.force_n, 2),
                "N",
                PAPER_FORCE_N,
            ]
        ]
        rows += [
            [f"stall force, {r.finger}, full duty on {r.driven}", round(r.force_n, 2), "N", ""] for r in self.stall
        ]
        return rows

    def notes(self) -> str:
        motor = load_actuator_params().motor
        return (
            f"Palm down, fixed plate under the fingertip.  Rated: MCP pitch at {RATED_POSE_DEG[0]:.0f} deg, PIP "
            f"extended, PWM duty {self.rated.duty:.3f} (the stalled motors at their rated {motor.rated_torque} N*m, "
            f"stall {motor.stall_torque} N*m); normal force averaged over the last 0.3 s of 1.5 s.  Goal: "
            f"{PAPER_FORCE_N:.0f} N +- {GOAL_TOLERANCE:.0%}.  Stall rows: duty 1.0, a momentary peak."
        )

    def plot(self, path: Path) -> Path:
        fig, ax = new_figure(1, width=6.0)
        r = self.rated
        ax.plot(r.trace[:, 0], r.trace[:, 1], lw=2, label=f"rated: {r.driven} at duty {r.duty:.2f}")
        for s in self.stall:
            ax.plot(s.trace[:, 0], s.trace[:, 1], lw=0.8, label=f"stall: {s.driven}")
        ax.axhline(PAPER_FORCE_N, color="k", ls="--", label="paper 15 N")
        ax.set(xlabel="time (s)", ylabel="plate normal force (N)", title="fingertip force")
        ax.legend()
        return save_figure(fig, path.parent, path.stem)


def run(*, finger: str = "middle", stall: bool = True, seconds: float = 1.5) -> ForceExperiment:
    """The fingertip force by the method of the module docstring; ``stall``: the full-duty
    variants too."""
    if finger not in FINGER_NAMES or finger == "thumb":
        raise ValueError(f"finger must be one of {FINGER_NAMES[1:]}, got {finger!r}")
    rated = static_force(finger, ("mcp_pitch",), RATED_POSE_DEG, seconds, duty=rated_duty())
    stalls = tuple(static_force(finger, j, pose, seconds) for j, pose in VARIANTS.values()) if stall else ()
    return ForceExperiment(rated, stalls)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("results"), help="output folder")
    parser.add_argument("--finger", default="middle", choices=FINGER_NAMES[1:])
    parser.add_argument("--quick", action="store_true", help="the rated force only (no stall variants)")
    parser.add_argument("--no-bottle", action="store_true", help="skip the 3 kg bottle lift")
    parser.add_argument("--seed", type=int, default=0, help="bottle lift: sensor noise seed")
    args = parser.parse_args(argv)
    result = run(finger=args.finger, stall=not args.quick)
    for row in result.rows():
        print(f"[fingertip_force] {row[0]}: {row[1]} N (paper: {PAPER_FORCE_N:.0f} N)", flush=True)
    result.write(
        args.out,
        "fingertip_force",
        f"ros2 run hiro_sim fingertip_force {' '.join(sys.argv[1:] if argv is None else argv)}",
    )
    result.plot(args.out / "fingertip_force.png")
    print(f"[fingertip_force] wrote {args.out}/fingertip_force.csv, .md, .png")
    if not args.no_bottle:
        from hiro_sim.experiments import bottle_lift

        return bottle_lift.main(["--out", str(args.out), "--seed", str(args.seed)])
    return 0


if __name__ == "__main__":
    sys.exit(main())
