"""Command-line bag tools: ``episodes``, ``recover``, ``export_csv`` (no rclpy).

Every tool prints one line ``<tool>: <file>: <problem>`` and exits with 1 on a bad bag, never
a traceback, and never overwrites a file.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from hiro_msgs_py import topics as T
from hiro_teach import bag_io
from hiro_teach.episode_stats import default_csv_path, export_joint_csv, format_table, summarise
from hiro_teach.errors import BagError, TeachError
from hiro_teach.recovery import recover_episode


def _strip_ros_args(argv: Sequence[str] | None) -> list[str]:
    args = list(sys.argv[1:] if argv is None else argv)
    if "--ros-args" in args:
        args = args[: args.index("--ros-args")]
    return args


def _paths(argv: Sequence[str] | None, prog: str, description: str, what: str) -> list[Path]:
    """The command line of a tool that takes one or more paths (ROS arguments ignored)."""
    parser = argparse.ArgumentParser(prog=prog, description=description)
    parser.add_argument("paths", nargs="+", type=Path, help=what)
    return list(parser.parse_args(_strip_ros_args(argv)).paths)


def episodes_main(argv: Sequence[str] | None = None) -> int:
    given = _paths(
        argv,
        "episodes",
        "List the episodes of session folders or bags: duration, "
        "messages and rate per topic, gaps, camera-to-joint-state skew, task, success.",
        "session folders or episode bags",
    )
    rows, failures = [], 0
    try:
        paths = bag_io.episode_paths(given)
    except BagError as err:
        print(f"episodes: {err}", file=sys.stderr)
        return 1
    for path in paths:
        try:
            with bag_io.open_episode(path) as ep:
                rows.append(summarise(ep))
        except BagError as err:
            failures += 1
            print(f"episodes: {err}", file=sys.stderr)
    if rows:
        print(format_table(rows))
    return 1 if failures else 0


def recover_main(argv: Sequence[str] | None = None) -> int:
    given = _paths(
        argv,
        "recover",
        "Make bags left by a killed recorder readable again (the "
        "killed file is kept as <name>.killed). A session folder recovers each unfinalised bag.",
        "episode bags or session folders",
    )
    failures = done = 0
    for item in given:
        try:
            targets = (
                [p for p in bag_io.list_episodes(item) if bag_io.needs_recovery(p)]
                if item.is_dir() and not bag_io.EPISODE_DIR_RE.match(item.name) and not bag_io.storage_files(item)
                else [item]
            )
        except BagError as err:
            print(f"recover: {err}", file=sys.stderr)
            failures += 1
            continue
        for path in targets:
            try:
                report = recover_episode(path)
            except BagError as err:
                print(f"recover: {err}", file=sys.stderr)
                failures += 1
                continue
            done += 1
            print(report.summary())
    if not done and not failures:
        print("recover: nothing to recover")
    return 1 if failures else 0


def export_csv_main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="export_csv",
        description="Export an episode's joint states to CSV (one row per "
        "message: log_time_ns, stamp_ns, pos_<joint>... radians, canonical joint order).",
    )
    parser.add_argument("bag", type=Path, help="episode bag directory")
    parser.add_argument(
        "-o",
        "--output",
        type=Path,
        default=None,
        help="CSV file (default: <session>/<episode>_<topic>.csv; never overwritten)",
    )
    parser.add_argument("--topic", default=T.JOINT_STATES, help="a sensor_msgs/JointState topic")
    args = parser.parse_args(_strip_ros_args(argv))
    out_path = args.output or default_csv_path(args.bag, args.topic)
    if out_path.exists():
        print(f"export_csv: {out_path}: exists already, not overwriting", file=sys.stderr)
        return 1
    tmp = out_path.with_name(out_path.name + ".tmp")
    try:
        with bag_io.open_episode(args.bag) as ep, tmp.open("x", newline="") as out:
            rows = export_joint_csv(ep, out, args.topic)
        tmp.replace(out_path)
    except (TeachError, OSError) as err:
        tmp.unlink(missing_ok=True)
        text = str(err) if isinstance(err, TeachError) else f"{err.filename}: {err.strerror}"
        print(f"export_csv: {text}", file=sys.stderr)
        return 1
    print(f"{out_path}: {rows} rows of {args.topic}")
    return 0
