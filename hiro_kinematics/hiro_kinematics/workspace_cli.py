"""``workspace``: Monte Carlo fingertip workspace of one finger -> PNG + volume (paper Fig. 5b).

    ros2 run hiro_kinematics workspace --finger middle --samples 200000 --output ws.png
    ros2 run hiro_kinematics workspace --roll-limits        # the mechanism's +-20 deg roll
    ros2 run hiro_kinematics workspace --opposition --output opposition.png

``--opposition``: the thumb's and the index/middle/ring fingers' reachable pad clouds (palm
frame) and the closest thumb-to-finger pad contact found for each (hiro_kinematics.opposition).

Prints the volume estimate (cm^3) and writes the PNG; ``--points file.npy`` also saves the
``(N, 3)`` point cloud in metres.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence

import numpy as np

from hiro_kinematics.errors import KinematicsError
from hiro_kinematics.hand_model import load_hand_model
from hiro_kinematics.opposition import OPPOSED_FINGERS, opposition
from hiro_kinematics.workspace import compute_workspace, plot_opposition, plot_workspace
from hiro_msgs_py.joints import FINGER_NAMES


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="workspace", description=__doc__.splitlines()[0])
    p.add_argument("--finger", choices=FINGER_NAMES, default="middle")
    p.add_argument("--samples", type=int, default=200_000, help="Monte Carlo samples")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--roll-deg",
        type=float,
        nargs=2,
        default=(-90.0, 90.0),
        metavar=("LO", "HI"),
        help="MCP roll range in degrees (default: the paper's +-90)",
    )
    p.add_argument(
        "--roll-limits", action="store_true", help="use the hand description's MCP roll limits instead of --roll-deg"
    )
    p.add_argument("--voxel-mm", type=float, default=2.0, help="voxel edge (mm) of the volume estimate")
    p.add_argument("--palm-frame", action="store_true", help="points in the palm frame")
    p.add_argument("--hand", default=None, help="hand description YAML (default: installed)")
    p.add_argument("--output", default="workspace.png", help="PNG to write")
    p.add_argument("--points", default=None, help="optional .npy file for the point cloud")
    p.add_argument(
        "--opposition",
        action="store_true",
        help="plot the thumb's pad cloud against the index/middle/ring pads and print each contact",
    )
    return p


def opposition_main(args: argparse.Namespace) -> int:
    try:
        hand = load_hand_model(args.hand)
        results = [opposition(hand, f) for f in OPPOSED_FINGERS]
        out = plot_opposition(hand, results, args.output, n=min(args.samples, 50_000), seed=args.seed)
    except (KinematicsError, ValueError, OSError) as err:
        print(f"workspace: {err}", file=sys.stderr)
        return 2
    for r in results:
        print(
            f"thumb-{r.finger}: pad distance {r.distance * 1e3:.3f} mm, pad normals {r.pad_angle_deg:.1f} deg "
            f"from opposed; thumb (roll, pitch, pip) {np.round(np.degrees(r.thumb_q), 1).tolist()} deg, "
            f"{r.finger} {np.round(np.degrees(r.finger_q), 1).tolist()} deg"
        )
    print(f"wrote {out}")
    return 0 if all(r.distance <= 1e-3 for r in results) else 1


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.opposition:
        return opposition_main(args)
    try:
        hand = load_hand_model(args.hand)
        finger = hand.finger(args.finger)
        if args.roll_limits:
            roll = (finger.limits[0].lower, finger.limits[0].upper)
        else:
            roll = (math.radians(args.roll_deg[0]), math.radians(args.roll_deg[1]))
        flex = (finger.limits[1].lower, finger.limits[1].upper)
        ws = compute_workspace(
            finger,
            args.samples,
            seed=args.seed,
            roll_range=roll,
            flex_range=flex,
            voxel=args.voxel_mm * 1e-3,
            in_palm_frame=args.palm_frame,
        )
        out = plot_workspace(ws, args.output)
        if args.points:
            np.save(args.points, ws.points)
    except (KinematicsError, ValueError, OSError) as err:
        print(f"workspace: {err}", file=sys.stderr)
        return 2
    lo, hi = ws.points.min(axis=0) * 1e3, ws.points.max(axis=0) * 1e3
    print(f"finger: {ws.finger}  samples: {len(ws.points)}  frame: {ws.frame}")
    print(
        f"roll: [{math.degrees(roll[0]):.1f}, {math.degrees(roll[1]):.1f}] deg  "
        f"pitch/pip: [{math.degrees(flex[0]):.1f}, {math.degrees(flex[1]):.1f}] deg (dip = lambda(pip))"
    )
    print(
        f"bounding box (mm): x [{lo[0]:.1f}, {hi[0]:.1f}]  y [{lo[1]:.1f}, {hi[1]:.1f}]  z [{lo[2]:.1f}, {hi[2]:.1f}]"
    )
    print(
        f"volume: {ws.volume * 1e6:.2f} cm^3 ({args.voxel_mm:g} mm voxels; "
        f"{ws.volume_half_samples * 1e6:.2f} cm^3 from half the samples)"
    )
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
