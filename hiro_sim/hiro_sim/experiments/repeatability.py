"""Single-finger repeatability with a payload at the fingertip (paper Sec. IV-A, Table 3).

Rig: the generated hand, palm up (back of the hand down) so that flexing lifts the fingertip;
a point payload (600/900/1200/1500 g) rigidly attached at the middle fingertip.  The middle
finger's MCP pitch is commanded through the driver's PID (``HandController``, POSITION mode, a
PID preset of the driver, default the driver's; measured joints through the potentiometer
model) between 0 and the angle that raises the unloaded fingertip by 30 mm (hiro_kinematics
FK), ``cycles`` times (paper: 100 periods).  Each period: ramp up, hold, ramp down, rest.

The micrometer: the paper puts "a micrometer positioned beyond" the weight.  Here it is a dial
gauge on the vertical through the fingertip at the top of the lift: at the end of each hold it
reads the fingertip's height (MuJoCo's true position of the fingertip site), rounded to its
0.01 mm graduation (``MICROMETER_RESOLUTION_MM``).  Reported per payload (as Table 3): the
standard deviation and the maximum deviation of those readings about their mean, mm, after
``warmup`` periods (the integrator settling); the height actually reached above the start; and
the paper's values beside.  The plot is the paper's Fig. 6: the MCP pitch potentiometer's raw
value (ADC counts) over time.

    ros2 run hiro_sim repeatability --out results/ [--cycles 100] [--quick]

``run(...)`` is the pure entry point (``RepeatabilityResult.markdown()``, ``.plot(path)``).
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

import numpy as np

from hiro_driver.driver_config import DriverConfig
from hiro_driver.pid_presets import DEFAULT_PRESET
from hiro_kinematics.fk import fingertip_positions
from hiro_kinematics.hand_model import load_hand_model
from hiro_msgs_py.joints import FINGER_NAMES, JOINT_INDEX
from hiro_sim.experiments.report import TableResult, new_figure, save_figure
from hiro_sim.experiments.rig import PALM_UP_QUAT, HandRig, RigReading, find_body, rig_xml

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
MICROMETER_RESOLUTION_MM: Final[float] = 0.01
"""Graduation of the dial gauge that reads the fingertip at the top of each period."""
GOAL_STD_MM: Final[float] = 0.14
GOAL_MAX_MM: Final[float] = 0.36
"""The goal at every payload: the paper's worst standard and maximum deviation (Table 3)."""


@dataclass(frozen=True)
class CycleTiming:
    """One lift cycle, s: ramp up, hold at the top (reading at its end), ramp down, rest."""

    up_s: float = 0.6
    hold_s: float = 0.8
    down_s: float = 0.6
    rest_s: float = 0.3


@dataclass(frozen=True)
class PayloadResult:
    payload_g: int
    cycles: int
    std_mm: float
    max_mm: float
    mean_lift_mm: float
    max_all_mm: float  # max deviation over every cycle, warm-up included
    tops_mm: np.ndarray  # (cycles,) micrometer readings at the top, relative to the start, mm
    trace: np.ndarray  # (K, 3): time s, MCP pitch potentiometer (ADC counts), target (counts)

    @property
    def lifted(self) -> bool:
        """The mean top reached at least 90 % of the 30 mm (else the deviations only measure
        a finger that never left its stop)."""
        return self.mean_lift_mm >= 0.9 * LIFT_M * 1e3

    @property
    def meets_goal(self) -> bool:
        return self.lifted and self.std_mm <= GOAL_STD_MM and self.max_mm <= GOAL_MAX_MM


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


def micrometer_mm(height_m: float) -> float:
    """A dial gauge's reading of a height (m): mm, rounded to its graduation."""
    return round(height_m * 1e3 / MICROMETER_RESOLUTION_MM) * MICROMETER_RESOLUTION_MM


def run_payload(
    payload_g: int,
    cycles: int,
    timing: CycleTiming | None = None,
    seed: int = 0,
    trace_cycles: int = 5,
    pid_preset: str = DEFAULT_PRESET,
    warmup: int = 0,
) -> PayloadResult:
    """``cycles`` lift periods with ``payload_g`` grams at the middle fingertip through the
    driver's PID with ``pid_preset``.  Deviations are taken over the periods after the first
    ``warmup``; ``max_all_mm`` includes them."""
    if cycles < 2 or warmup < 0 or payload_g <= 0:
        raise ValueError(f"need cycles >= 2, warmup >= 0 and a payload > 0 g, got {cycles}, {warmup}, {payload_g}")
    timing = timing or CycleTiming()
    config = DriverConfig(pid_preset=pid_preset).controller_config()
    rig = HandRig(rig_xml(payload_fixture(payload_g / 1000.0), palm_quat=PALM_UP_QUAT), seed=seed, controller=config)
    pitch = JOINT_INDEX[f"{FINGER}_mcp_pitch"]
    cal = rig.calibration

    def counts(q: float) -> float:  # the potentiometer's raw value of an angle (ADC counts)
        return float(cal.offset[pitch] + cal.sign[pitch] * q / cal.scale[pitch])

    top = lift_angle()
    targets = np.zeros(15)
    rig.position_mode(targets)
    rig.run(1.0)  # settle at the start (the payload rests the finger on its 0 stop)
    z_start = rig.tip(FINGER)[2]
    tops: list[float] = []
    trace: list[tuple[float, float, float]] = []

    def record(reading: RigReading) -> None:
        if len(tops) < trace_cycles:
            trace.append((reading.time, counts(float(reading.measured[pitch])), counts(float(targets[pitch]))))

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
                tops.append(micrometer_mm(rig.tip(FINGER)[2] - z_start))
    all_mm = np.array(tops)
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


TITLE: Final[str] = "Single-finger repeatability with payload (paper Table 3)"
TABLE_HEADER: Final[tuple[str, ...]] = (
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
)


@dataclass(frozen=True)
class RepeatabilityResult(TableResult):
    TITLE: ClassVar[str] = TITLE
    HEADER: ClassVar[tuple[str, ...]] = TABLE_HEADER

    """Table 3 measured: one ``PayloadResult`` per payload, and how it was measured."""

    payloads: tuple[PayloadResult, ...]
    warmup: int
    pid_preset: str
    timing: CycleTiming

    @property
    def meets_goal(self) -> bool:
        """Every payload lifted with std <= 0.14 mm and max <= 0.36 mm."""
        return all(r.meets_goal for r in self.payloads)

    def rows(self) -> list[list[object]]:
        rows: list[list[object]] = []
        for r in self.payloads:
            p = PAPER_TABLE3.get(r.payload_g, ("", "", ""))
            rows.append(
                [
                    r.payload_g,
                    r.cycles,
                    r.lifted,
                    round(r.std_mm, 4),
                    round(r.max_mm, 4),
                    round(r.mean_lift_mm, 2),
                    round(r.max_all_mm, 3),
                    *p,
                ]
            )
        return rows

    def notes(self) -> str:
        t = self.timing
        return (
            f"Middle finger, palm up, payload rigidly at the fingertip; MCP pitch commanded 0 -> "
            f"{math.degrees(lift_angle()):.1f} deg (30 mm unloaded lift) and back, one period = "
            f"{t.up_s} s up, {t.hold_s} s hold, {t.down_s} s down, {t.rest_s} s rest, through the "
            f"driver's PID (preset `{self.pid_preset}`) with potentiometer noise and quantisation.  "
            f"Micrometer: a dial gauge (graduation {MICROMETER_RESOLUTION_MM} mm) reads the fingertip "
            f"height at the end of each hold; deviation = reading about the mean of the periods after "
            f"{self.warmup} warm-up periods.  'lifted' = mean top at least 90 % of the 30 mm.  Goal: "
            f"std <= {GOAL_STD_MM} mm and max <= {GOAL_MAX_MM} mm at every payload."
        )

    def plot(self, path: Path) -> Path:
        """The paper's Fig. 6 (the potentiometer's value over time, first periods) and the
        micrometer's readings per period; written to ``path`` (a .png)."""
        fig, (ax1, ax2) = new_figure(2, width=6.0)
        for r in self.payloads:
            if len(r.trace):
                ax1.plot(r.trace[:, 0] - r.trace[0, 0], r.trace[:, 1], label=f"{r.payload_g} g")
        first = self.payloads[0] if self.payloads else None
        if first is not None and len(first.trace):
            ax1.plot(first.trace[:, 0] - first.trace[0, 0], first.trace[:, 2], "k--", lw=0.8, label="target")
        ax1.set(xlabel="time (s)", ylabel="MCP pitch potentiometer (ADC counts)", title="Fig. 6: potentiometer value")
        for r in self.payloads:
            ax2.plot(np.arange(1, r.cycles + 1), r.tops_mm - r.tops_mm.mean(), ".-", label=f"{r.payload_g} g")
        ax2.set(xlabel="period", ylabel="micrometer reading - mean (mm)", title="fingertip at the top")
        ax1.legend()
        ax2.legend()
        return save_figure(fig, path.parent, path.stem)


def run(
    *,
    payloads: Sequence[int] = PAYLOADS_G,
    cycles: int = 100,
    warmup: int = 3,
    seed: int = 0,
    pid_preset: str = DEFAULT_PRESET,
    timing: CycleTiming | None = None,
) -> RepeatabilityResult:
    """Table 3 by the paper's method: ``cycles`` lift periods per payload (grams)."""
    timing = timing or CycleTiming()
    results = tuple(
        run_payload(g, cycles, timing=timing, seed=seed, pid_preset=pid_preset, warmup=warmup) for g in payloads
    )
    return RepeatabilityResult(results, warmup, pid_preset, timing)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("results"), help="output folder")
    parser.add_argument("--cycles", type=int, default=100, help="lift periods per payload")
    parser.add_argument("--payloads", type=int, nargs="+", default=list(PAYLOADS_G), help="payloads in grams")
    parser.add_argument("--quick", action="store_true", help="5 periods per payload, 1 warm-up")
    parser.add_argument("--warmup", type=int, default=3, help="periods run before the measured ones")
    parser.add_argument("--seed", type=int, default=0, help="sensor noise seed")
    parser.add_argument("--pid-preset", default=DEFAULT_PRESET, help="the driver's PID preset (name or file)")
    parser.add_argument("--tag", default="", help="suffix of the output files")
    args = parser.parse_args(argv)
    name = "repeatability" + (f"_{args.tag}" if args.tag else "")
    cycles = 5 if args.quick else args.cycles
    warmup = 1 if args.quick else args.warmup
    if warmup < 0:
        parser.error(f"--warmup must be >= 0, got {warmup}")
    if cycles < 2 or any(p <= 0 for p in args.payloads):
        parser.error(f"need --cycles >= 2 and positive payloads, got {cycles}, {args.payloads}")
    result = run(payloads=args.payloads, cycles=cycles, warmup=warmup, seed=args.seed, pid_preset=args.pid_preset)
    for r in result.payloads:
        paper = PAPER_TABLE3.get(r.payload_g)
        print(
            f"[repeatability] {r.payload_g} g: {r.cycles} periods, std {r.std_mm:.3f} mm, max "
            f"{r.max_mm:.3f} mm, lift reached {r.mean_lift_mm:.1f} of {LIFT_M * 1e3:.0f} mm"
            + (f" (paper: std {paper[1]}, max {paper[2]})" if paper else ""),
            flush=True,
        )
    result.write(args.out, name, f"ros2 run hiro_sim repeatability {' '.join(sys.argv[1:] if argv is None else argv)}")
    result.plot(args.out / f"{name}.png")
    print(f"[repeatability] wrote {args.out}/{name}.csv, .md, .png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
