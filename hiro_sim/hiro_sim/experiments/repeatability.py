"""Single-finger repeatability with a payload at the fingertip (paper Sec. IV-A, Table 3).

Rig: the generated hand, palm up (back of the hand down) so that flexing lifts the fingertip;
a point payload (600/900/1200/1500 g) rigidly attached at the middle fingertip.  The middle
finger's MCP pitch is commanded through the driver's PID (``HandController``, POSITION mode,
the driver's default gains kp = 0.5, ki = 0.1, measured joints through the potentiometer model)
between 0 and the angle that raises the unloaded fingertip by 30 mm (hiro_kinematics FK),
``--cycles`` times (paper: 100).  Each cycle: ramp up, hold, ramp down, rest.  At the end of
each hold the "micrometer" (MuJoCo's true fingertip position) reads the fingertip height.

Reported per payload (as Table 3): standard deviation and maximum deviation of the fingertip
height at the top of the cycles about their mean, mm; plus the mean height actually reached
above the start (a PID with kp = 0.5 sags under load) and the paper's values beside.

    ros2 run hiro_sim repeatability --out results/ [--cycles 100] [--quick]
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

import numpy as np

from hiro_driver.controller import ControllerConfig
from hiro_driver.pid import PidConfig
from hiro_kinematics.fk import fingertip_positions
from hiro_kinematics.hand_model import load_hand_model
from hiro_msgs_py.joints import FINGER_NAMES, JOINT_INDEX
from hiro_sim.experiments.report import new_figure, save_figure, write_table
from hiro_sim.experiments.rig import PALM_UP_QUAT, HandRig, find_body, rig_xml

PAYLOADS_G: Final[tuple[int, ...]] = (600, 900, 1200, 1500)
PAPER_TABLE3: Final[dict[int, tuple[int, float, float]]] = {
    600: (108, 0.14, 0.32),
    900: (117, 0.08, 0.16),
    1200: (110, 0.13, 0.36),
    1500: (100, 0.11, 0.26),
}
"""Paper Table 3: payload (g) -> (cycles, std deviation mm, max deviation mm)."""

FINGER: Final[str] = "middle"
LIFT_M: Final[float] = 0.030


@dataclass(frozen=True)
class CycleTiming:
    """One lift cycle, s: ramp up, hold at the top (reading at its end), ramp down, rest."""

    up_s: float = 0.8
    hold_s: float = 1.2
    down_s: float = 0.8
    rest_s: float = 0.4


@dataclass(frozen=True)
class PayloadResult:
    payload_g: int
    cycles: int
    std_mm: float
    max_mm: float
    mean_lift_mm: float
    max_all_mm: float  # max deviation over every cycle, warm-up included
    tops_mm: np.ndarray  # (cycles,) fingertip height at the top, relative to the start, mm
    trace: np.ndarray  # (K, 3): time s, measured MCP pitch rad, target rad (first cycles)


def lift_angle(lift_m: float = LIFT_M) -> float:
    """MCP pitch (rad) that raises the unloaded, extended middle fingertip by ``lift_m``."""
    hand = load_hand_model()
    i = FINGER_NAMES.index(FINGER)
    pitch = JOINT_INDEX[f"{FINGER}_mcp_pitch"]
    lo, hi = 0.0, math.pi / 2
    z0 = fingertip_positions(hand, np.zeros(15))[i, 2]
    for _ in range(60):
        mid = (lo + hi) / 2
        q = np.zeros(15)
        q[pitch] = mid
        # palm frame: flexion goes to -z; with the palm up that is world +z.
        rise = z0 - fingertip_positions(hand, q)[i, 2]
        lo, hi = (mid, hi) if rise < lift_m else (lo, mid)
    return (lo + hi) / 2


def payload_fixture(mass_kg: float):
    def add(root: ET.Element, palm: ET.Element) -> None:
        distal = find_body(root, f"{FINGER}_distal")
        site = distal.find(f"site[@name='{FINGER}_tip']")
        pos = (site.get("pos") if site is not None else None) or "0 0 0"
        ET.SubElement(
            distal,
            "geom",
            name="payload",
            type="sphere",
            size="0.006",
            pos=pos,
            mass=f"{mass_kg:.6g}",
            contype="0",
            conaffinity="0",
            rgba="0.3 0.3 0.8 1",
        )

    return add


def run_payload(
    payload_g: int,
    cycles: int,
    timing: CycleTiming | None = None,
    seed: int = 0,
    trace_cycles: int = 3,
    pid: PidConfig | None = None,
    warmup: int = 0,
) -> PayloadResult:
    """``cycles`` lift cycles with ``payload_g`` grams at the middle fingertip; ``pid``:
    the controller's gains (default: the driver's, i.e. the paper's kp = 0.5, ki = 0.1).
    Deviations are taken over the cycles after the first ``warmup`` (the PID's integrator
    settling); ``max_all_mm`` includes them."""
    timing = timing or CycleTiming()
    config = ControllerConfig(pid=pid or PidConfig())
    rig = HandRig(rig_xml(payload_fixture(payload_g / 1000.0), palm_quat=PALM_UP_QUAT), seed=seed, controller=config)
    pitch = JOINT_INDEX[f"{FINGER}_mcp_pitch"]
    top = lift_angle()
    targets = np.zeros(15)
    rig.position_mode(targets)
    rig.run(1.0)  # settle at the start (the payload rests the finger on its 0 stop)
    z_start = rig.tip(FINGER)[2]
    tops: list[float] = []
    trace: list[tuple[float, float, float]] = []

    def record(reading) -> None:  # noqa: ANN001 - RigReading
        if len(tops) < trace_cycles:
            trace.append((reading.time, float(reading.measured[pitch]), float(targets[pitch])))

    for _ in range(cycles + warmup):
        for phase_s, a, b in (
            (timing.up_s, 0.0, top),
            (timing.hold_s, top, top),
            (timing.down_s, top, 0.0),
            (timing.rest_s, 0.0, 0.0),
        ):
            n = max(1, round(phase_s / rig.dt))
            for k in range(n):
                targets[pitch] = a + (b - a) * (k + 1) / n
                rig.set_targets(targets)
                rig.run(rig.dt, on_tick=record, keep_commanding=False)
            if a == top and b == top:
                tops.append(rig.tip(FINGER)[2])
    all_mm = (np.array(tops) - z_start) * 1e3
    tops_mm = all_mm[warmup:]
    dev = tops_mm - tops_mm.mean()
    return PayloadResult(
        payload_g,
        cycles,
        float(np.std(dev)),
        float(np.max(np.abs(dev))),
        float(tops_mm.mean()),
        float(np.max(np.abs(all_mm - tops_mm.mean()))),
        tops_mm,
        np.array(trace),
    )


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("results"), help="output folder")
    parser.add_argument("--cycles", type=int, default=100, help="lift cycles per payload")
    parser.add_argument("--payloads", type=int, nargs="+", default=list(PAYLOADS_G), help="payloads in grams")
    parser.add_argument("--quick", action="store_true", help="3 cycles per payload, 1 warm-up")
    parser.add_argument(
        "--warmup", type=int, default=5, help="cycles run before the measured ones (integrator settling)"
    )
    parser.add_argument("--seed", type=int, default=0, help="sensor noise seed")
    parser.add_argument("--kp", type=float, default=None, help="PID kp, duty/rad (default: driver's)")
    parser.add_argument("--ki", type=float, default=None, help="PID ki, duty/(rad s)")
    parser.add_argument("--integral-limit", type=float, default=None, help="max |ki I|, duty")
    parser.add_argument("--tag", default="", help="suffix of the output files")
    args = parser.parse_args(argv)
    base = PidConfig()
    pid = PidConfig(
        kp=base.kp if args.kp is None else args.kp,
        ki=base.ki if args.ki is None else args.ki,
        integral_limit=base.integral_limit if args.integral_limit is None else args.integral_limit,
    )
    name = "repeatability" + (f"_{args.tag}" if args.tag else "")
    cycles = 3 if args.quick else args.cycles
    warmup = 1 if args.quick else args.warmup
    if warmup < 0:
        parser.error(f"--warmup must be >= 0, got {warmup}")
    if cycles < 2 or any(p <= 0 for p in args.payloads):
        parser.error(f"need --cycles >= 2 and positive payloads, got {cycles}, {args.payloads}")
    results = []
    for g in args.payloads:
        r = run_payload(g, cycles, seed=args.seed, pid=pid, warmup=warmup)
        paper = PAPER_TABLE3.get(g)
        print(
            f"[repeatability] {g} g: {cycles} cycles, std {r.std_mm:.3f} mm, max "
            f"{r.max_mm:.3f} mm, lift reached {r.mean_lift_mm:.1f} of {LIFT_M * 1e3:.0f} mm"
            + (f" (paper: std {paper[1]}, max {paper[2]})" if paper else ""),
            flush=True,
        )
        results.append(r)
    header = [
        "payload_g",
        "cycles",
        "lifted",
        "std_dev_mm",
        "max_dev_mm",
        "lift_reached_mm",
        "max_dev_incl_warmup_mm",
        "paper_cycles",
        "paper_std_dev_mm",
        "paper_max_dev_mm",
    ]
    rows = []
    for r in results:
        p = PAPER_TABLE3.get(r.payload_g, ("", "", ""))
        lifted = r.mean_lift_mm >= 0.9 * LIFT_M * 1e3
        rows.append(
            [
                r.payload_g,
                r.cycles,
                lifted,
                round(r.std_mm, 4),
                round(r.max_mm, 4),
                round(r.mean_lift_mm, 2),
                round(r.max_all_mm, 3),
                *p,
            ]
        )
    notes = (
        f"Middle finger, palm up, payload rigidly at the fingertip; MCP pitch commanded "
        f"0 -> {math.degrees(lift_angle()):.1f} deg (30 mm unloaded lift) through the "
        f"driver's PID (kp {pid.kp}, ki {pid.ki}, integral limit {pid.integral_limit} "
        f"duty) with potentiometer noise and quantisation.  Deviation = fingertip height "
        f"at the top of each of the {cycles} cycles after {warmup} warm-up cycles, about "
        f"their mean (MuJoCo ground truth); 'lifted' = mean "
        f"top at least 90 % of the 30 mm (otherwise the finger never leaves its stop and "
        f"the deviations only measure the rest position).  Command: `ros2 run hiro_sim "
        f"repeatability {' '.join(sys.argv[1:] if argv is None else argv)}`."
    )
    write_table(args.out, name, header, rows, "Single-finger repeatability with payload (paper Table 3)", notes)
    fig, (ax1, ax2) = new_figure(2, width=6.0)
    for r in results:
        ax1.plot(np.arange(1, r.cycles + 1), r.tops_mm - r.tops_mm.mean(), ".-", label=f"{r.payload_g} g")
        if len(r.trace):
            ax2.plot(r.trace[:, 0] - r.trace[0, 0], np.degrees(r.trace[:, 1]), label=f"{r.payload_g} g")
    if results and len(results[0].trace):
        ax2.plot(
            results[0].trace[:, 0] - results[0].trace[0, 0], np.degrees(results[0].trace[:, 2]), "k--", label="target"
        )
    ax1.set(xlabel="cycle", ylabel="top height - mean (mm)", title="fingertip at the top")
    ax2.set(xlabel="time (s)", ylabel="measured MCP pitch (deg)", title="potentiometer (first cycles)")
    ax1.legend()
    ax2.legend()
    save_figure(fig, args.out, name)
    print(f"[repeatability] wrote {args.out}/{name}.csv, .md, .png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
