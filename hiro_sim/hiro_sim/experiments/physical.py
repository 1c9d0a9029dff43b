"""``ros2 run hiro_sim physical_experiments``: every physical experiment of the paper in one
run, written to ``docs/results/physical.md`` beside the paper's figures (pure: no ROS).

In order: single-finger repeatability (Table 3, plot as Fig. 6), fingertip force and the 3 kg
three-finger lift (Fig. 5b), the grasp taxonomy (Fig. 7, gallery), teach and replay (Fig. 9,
method 1) and typing "GREAT" (Fig. 9g).  Each experiment writes its CSV, Markdown table and
plots into ``--out`` (default ``docs/results``); this module collects the tables, the paper's
figures and the command that reproduces each into ``physical.md`` there, with the wall time
of each experiment.

    ros2 run hiro_sim physical_experiments [--out docs/results] [--quick] [--only taxonomy fig9]
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Final

from hiro_sim.experiments import (
    bottle_lift,
    fingertip_force,
    grasp_taxonomy,
    repeatability,
    teach_replay,
    typing_great,
)

DEFAULT_OUT: Final[Path] = Path("docs") / "results"
"""Relative to the working directory: run it from the repository root."""


@dataclass(frozen=True)
class Section:
    """One experiment's part of ``physical.md``."""

    key: str
    title: str
    paper: str
    command: str
    body: str
    wall_s: float


def _repeatability(out: Path, quick: bool) -> tuple[str, str]:
    cycles, warmup = (5, 1) if quick else (100, 3)
    result = repeatability.run(cycles=cycles, warmup=warmup)
    result.plot(out / "repeatability.png")
    body = result.markdown() + "\n![Table 3 / Fig. 6](repeatability.png)\n"
    return f"ros2 run hiro_sim repeatability --cycles {cycles} --warmup {warmup}", body


def _force(out: Path, quick: bool) -> tuple[str, str]:
    result = fingertip_force.run(stall=not quick)
    result.plot(out / "fingertip_force.png")
    body = result.markdown() + "\n![fingertip force](fingertip_force.png)\n"
    return "ros2 run hiro_sim fingertip_force --no-bottle" + (" --quick" if quick else ""), body


def _bottle(out: Path, quick: bool) -> tuple[str, str]:
    result = bottle_lift.run()
    result.plot(out / "bottle_lift.png")
    return "ros2 run hiro_sim bottle_lift", result.markdown() + "\n![3 kg lift](bottle_lift.png)\n"


def _taxonomy(out: Path, quick: bool) -> tuple[str, str]:
    args = ["--out", str(out), *(["--quick"] if quick else [])]
    command = "ros2 run hiro_sim grasp_taxonomy " + " ".join(args)
    result = grasp_taxonomy.run(out, quick=quick, command=command)
    body = (
        result.markdown
        + f"\nGoal: >= {grasp_taxonomy.GOAL_COUNT} of 28.  Measured: {result.held} of 28.\n"
        + "\n![moved per type](grasp_taxonomy.png)\n\n![gallery](grasp_taxonomy_gallery.png)\n"
    )
    return command, body


def _fig9(out: Path, quick: bool) -> tuple[str, str]:
    seeds = "1-3" if quick else "1-10"
    args = ["--out", str(out), "--seeds", seeds]
    command = "ros2 run hiro_sim teach_replay " + " ".join(args)
    seed_list = list(range(1, 4 if quick else 11))
    result = teach_replay.run(out, teach_replay.FIG9_TASKS, seed_list, command)
    body = result.markdown + "\n![Fig. 9 success](teach_replay.png)\n"
    return command, body


def _typing(out: Path, quick: bool) -> tuple[str, str]:
    seeds = "1-3" if quick else "1-10"
    args = ["--out", str(out), "--seeds", seeds]
    command = "ros2 run hiro_sim typing_great " + " ".join(args)
    result = typing_great.run(out, list(range(1, 4 if quick else 11)), command)
    return command, result.markdown + "\n![typing GREAT](typing_great.png)\n"


EXPERIMENTS: Final[dict[str, tuple[str, str, Callable[[Path, bool], tuple[str, str]]]]] = {
    "repeatability": (
        "Single-finger repeatability (Table 3, Fig. 6)",
        "Table 3: std 0.14 / 0.09 / 0.08 / 0.11 mm, max 0.36 / 0.16 / 0.21 / 0.26 mm at 600 / 900 / 1200 / 1500 g",
        _repeatability,
    ),
    "force": ("Fingertip force", "15 N at the fingertip", _force),
    "bottle": ("The 3 kg three-finger lift (Fig. 5b)", "3 kg of bottled water lifted with three fingers", _bottle),
    "taxonomy": (
        "Grasp taxonomy (Fig. 7)",
        "21 of the 28 grasp types of Cini et al. (2019), 'nearly 0.80'",
        _taxonomy,
    ),
    "fig9": (
        "Teach and replay (Fig. 9 a-f, method 1)",
        "cup, glue bottle, toy ball, box, tongs and key grasped, a tennis ball rotated: shown, no rate given",
        _fig9,
    ),
    "typing": (
        'Typing "GREAT" (Fig. 9 g)',
        'the word "GREAT" typed on a 433 x 125 x 30 mm keyboard: shown, no rate given',
        _typing,
    ),
}


def render(sections: Sequence[Section], total_s: float, command: str) -> str:
    """The text of ``physical.md``."""
    when = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    lines = [
        "# The paper's physical experiments, in simulation",
        "",
        f"Generated by `{command}` on {when} ({platform.machine()}, {platform.python_version()}); "
        f"{total_s:.0f} s in all.  Every figure below is what this run measured on the simulated hand "
        "(MuJoCo model generated from `hiro_kinematics/config/hand.yaml`, the driver's own PID and "
        "potentiometer model); the paper's figures are from the real hand.",
        "",
        "| experiment | paper | wall time (s) | command |",
        "|---|---|---:|---|",
    ]
    lines += [f"| {s.title} | {s.paper} | {s.wall_s:.0f} | `{s.command}` |" for s in sections]
    for s in sections:
        lines += ["", f"## {s.title}", "", f"Paper: {s.paper}.", "", f"Command: `{s.command}`", "", s.body.strip()]
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"output folder (default {DEFAULT_OUT})")
    parser.add_argument("--quick", action="store_true", help="each experiment's quick form (fewer cycles/seeds)")
    parser.add_argument("--only", nargs="+", choices=sorted(EXPERIMENTS), default=None, help="run only these")
    args = parser.parse_args(argv)
    keys = args.only or list(EXPERIMENTS)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    sections = []
    t_start = time.monotonic()
    for key in keys:
        title, paper, fn = EXPERIMENTS[key]
        print(f"[physical_experiments] {title} ...", flush=True)
        t0 = time.monotonic()
        command, body = fn(out, args.quick)
        sections.append(Section(key, title, paper, command, body, time.monotonic() - t0))
        print(f"[physical_experiments] {title}: {sections[-1].wall_s:.0f} s", flush=True)
    command = "ros2 run hiro_sim physical_experiments " + " ".join(sys.argv[1:] if argv is None else argv)
    path = out / "physical.md"
    path.write_text(render(sections, time.monotonic() - t_start, command.strip()))
    print(f"[physical_experiments] wrote {path} ({time.monotonic() - t_start:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
