"""URDF export of the hand description, for RViz / robot_state_publisher (pure).

    ros2 run hiro_kinematics export_urdf --output hiro_hand.urdf

Each D-H row becomes a revolute joint about its z axis; the row's fixed part
``Tz(d) Tx(a) Rx(alpha)`` (and the next row's theta offset) becomes the next joint's origin, and
a fixed ``<finger>_tip_joint`` ends the chain at the fingertip (the last D-H frame).  The
passive DIP joints are URDF mimic joints of their PIP: ``dip = multiplier * pip`` (offset 0, so
the open hand is exact), the multiplier fitted by least squares to lambda over the PIP range.
URDF cannot express lambda's curvature, so the DIP of the URDF is off by up to
``MimicFit.max_angle_error`` and the fingertip by up to ``MimicFit.max_tip_error``; both are
written into the file's header comment and printed by the CLI.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import escape

import numpy as np

from hiro_kinematics.actuator_params import load_actuator_params
from hiro_kinematics.coupling import coupling_angle
from hiro_kinematics.errors import KinematicsError
from hiro_kinematics.fk import finger_positions
from hiro_kinematics.hand_model import FingerModel, HandModel, load_hand_model, matrix_to_rpy
from hiro_msgs_py.topics import PALM_FRAME


@dataclass(frozen=True)
class MimicFit:
    """Linear approximation ``dip ~ multiplier * pip`` of lambda over the PIP limits.

    ``max_angle_error`` rad over the PIP range; ``max_tip_error`` m of the fingertip over a
    grid of (mcp_pitch, pip) at zero roll (roll does not change the in-plane error).
    """

    finger: str
    multiplier: float
    max_angle_error: float
    max_tip_error: float


def fit_mimic(finger: FingerModel, samples: int = 91) -> MimicFit:
    """Least-squares multiplier (through the origin) of lambda over the finger's PIP limits."""
    if finger.coupling is None:
        raise KinematicsError(f"finger {finger.name} has no DIP to mimic")
    pip = finger.limits[2]
    t = np.linspace(pip.lower, pip.upper, samples)
    lam = coupling_angle(finger.coupling, t)
    mult = float(np.dot(t, lam) / np.dot(t, t))
    angle_err = float(np.abs(lam - mult * t).max())
    pitch = np.linspace(finger.limits[1].lower, finger.limits[1].upper, 19)
    pp, tt = np.meshgrid(pitch, t)
    q = np.stack([np.zeros(pp.size), pp.ravel(), tt.ravel()], axis=1)
    exact = finger_positions(finger, q, mount=False)
    # the same chain with DIP = mult * pip: move the distal tip by the angle difference
    approx = _positions_with_dip(finger, q, mult * q[:, 2])
    tip_err = float(np.linalg.norm(exact - approx, axis=1).max())
    return MimicFit(finger.name, mult, angle_err, tip_err)


def _positions_with_dip(finger: FingerModel, q3: np.ndarray, dip: np.ndarray) -> np.ndarray:
    """Fingertip in the finger base frame with an explicit DIP angle (literal D-H product)."""
    angles = np.concatenate([q3, dip[:, None]], axis=1)
    frames = np.broadcast_to(np.eye(4), (q3.shape[0], 4, 4)).copy()
    for k, row in enumerate(finger.dh):
        th = angles[:, k] + row.theta_offset
        ct, st, ca, sa = np.cos(th), np.sin(th), math.cos(row.alpha), math.sin(row.alpha)
        step = np.zeros_like(frames)
        step[:, 0, 0], step[:, 0, 1], step[:, 0, 2], step[:, 0, 3] = ct, -st * ca, st * sa, row.a * ct
        step[:, 1, 0], step[:, 1, 1], step[:, 1, 2], step[:, 1, 3] = st, ct * ca, -ct * sa, row.a * st
        step[:, 2, 1], step[:, 2, 2], step[:, 2, 3] = sa, ca, row.d
        step[:, 3, 3] = 1.0
        frames = frames @ step
    return frames[:, :3, 3]


def _rz(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rx(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _fmt(values: Sequence[float]) -> str:
    return " ".join(f"{0.0 if abs(v) < 1e-15 else v:.9g}" for v in values)


def _origin(xyz: Sequence[float], rot: np.ndarray) -> str:
    return f'<origin xyz="{_fmt(xyz)}" rpy="{_fmt(matrix_to_rpy(rot))}"/>'


def _inertial(mass: float, length: float, radius: float, along_x: bool = True) -> str:
    # solid cylinder along x of the link frame, centred at length / 2
    ixx = 0.5 * mass * radius**2
    iyy = mass * (3.0 * radius**2 + length**2) / 12.0
    return (
        f'<inertial><origin xyz="{_fmt((length / 2, 0.0, 0.0))}" rpy="0 0 0"/>'
        f'<mass value="{mass:.9g}"/>'
        f'<inertia ixx="{ixx:.9g}" ixy="0" ixz="0" iyy="{iyy:.9g}" iyz="0" izz="{iyy:.9g}"/>'
        f"</inertial>"
    )


def _cylinder(length: float, radius: float) -> str:
    geom = f'<geometry><cylinder length="{length:.9g}" radius="{radius:.9g}"/></geometry>'
    origin = f'<origin xyz="{_fmt((length / 2, 0.0, 0.0))}" rpy="0 1.5707963267949 0"/>'
    return f'<visual>{origin}{geom}<material name="hiro_white"/></visual><collision>{origin}{geom}</collision>'


def hand_to_urdf(hand: HandModel, name: str = "hiro_hand") -> tuple[str, list[MimicFit]]:
    """The URDF XML of ``hand`` and the mimic fits of its DIP joints."""
    fits: list[MimicFit] = []
    body: list[str] = []
    sx, sy, sz = hand.palm.size
    m = hand.palm.mass
    body.append(
        f'<link name="{PALM_FRAME}">'
        f'<visual><geometry><box size="{_fmt(hand.palm.size)}"/></geometry>'
        f'<material name="hiro_white"/></visual>'
        f'<collision><geometry><box size="{_fmt(hand.palm.size)}"/></geometry></collision>'
        f'<inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="{m:.9g}"/>'
        f'<inertia ixx="{m * (sy**2 + sz**2) / 12:.9g}" ixy="0" ixz="0" '
        f'iyy="{m * (sx**2 + sz**2) / 12:.9g}" iyz="0" izz="{m * (sx**2 + sy**2) / 12:.9g}"/>'
        f"</inertial></link>"
    )
    for f in hand.fingers:
        fit = fit_mimic(f) if f.coupling is not None else None
        if fit is not None:
            fits.append(fit)
        parent = PALM_FRAME
        xyz: Sequence[float] = f.mount.xyz
        rot = f.mount.rotation
        effort = load_actuator_params().motor.rated_torque  # N*m, the hand description's actuation
        for k, (row, joint, limit, link) in enumerate(zip(f.dh, f.joint_names, f.limits, f.links, strict=True)):
            rot_k = rot @ _rz(row.theta_offset)
            mimic = ""
            if k == 3 and fit is not None:
                mimic = f'<mimic joint="{f.joint_names[2]}" multiplier="{fit.multiplier:.9g}" offset="0"/>'
            body.append(
                f'<joint name="{joint}" type="revolute"><parent link="{parent}"/>'
                f'<child link="{link.name}"/>{_origin(xyz, rot_k)}<axis xyz="0 0 1"/>'
                f'<limit lower="{limit.lower:.9g}" upper="{limit.upper:.9g}" effort="{effort:.9g}" '
                f'velocity="6.0"/>{mimic}</joint>'
            )
            length = max(row.a, 1e-4)
            body.append(
                f'<link name="{link.name}">{_cylinder(length, link.radius)}'
                f"{_inertial(link.mass, length, link.radius)}</link>"
            )
            parent = link.name
            xyz = (row.a, 0.0, row.d)  # Tz(d) Tx(a) in the link frame
            rot = _rx(row.alpha)
        body.append(
            f'<joint name="{f.name}_tip_joint" type="fixed"><parent link="{parent}"/>'
            f'<child link="{f.name}_tip"/>{_origin(xyz, rot)}</joint><link name="{f.name}_tip"/>'
        )
    header = [
        "Generated by hiro_kinematics export_urdf from the hand description "
        f"{escape(hand.source or '(in memory)')}. Do not edit: regenerate.",
        "DIP joints mimic their PIP linearly (dip = multiplier * pip); the true coupling is "
        "lambda(pip), paper Eq. 1. Approximation error over the PIP limits:",
        *(
            f"  {fit.finger}: multiplier {fit.multiplier:.6f}, DIP error <= "
            f"{math.degrees(fit.max_angle_error):.3f} deg, fingertip error <= "
            f"{fit.max_tip_error * 1e3:.3f} mm"
            for fit in fits
        ),
    ]
    xml = (
        '<?xml version="1.0"?>\n<!--\n'
        + "\n".join(header)
        + f'\n-->\n<robot name="{name}">\n<material name="hiro_white"><color rgba="0.9 0.9 0.9 1"/></material>\n'
        + "\n".join(body)
        + "\n</robot>\n"
    )
    return xml, fits


def main(argv: Sequence[str] | None = None) -> int:
    """CLI: write the URDF to ``--output`` (or stdout) and the approximation errors to stderr."""
    parser = argparse.ArgumentParser(prog="export_urdf", description="Export the HIRO Hand as URDF.")
    parser.add_argument("--hand", default=None, help="hand description YAML (default: installed)")
    parser.add_argument("--output", "-o", default=None, help="URDF file to write (default: stdout)")
    parser.add_argument("--name", default="hiro_hand", help="robot name")
    args = parser.parse_args(argv)
    try:
        xml, fits = hand_to_urdf(load_hand_model(args.hand), args.name)
        if args.output:
            Path(args.output).write_text(xml)
        else:
            sys.stdout.write(xml)
    except (KinematicsError, ValueError, OSError) as err:
        print(f"export_urdf: {err}", file=sys.stderr)
        return 2
    for fit in fits:
        print(
            f"{fit.finger}: dip = {fit.multiplier:.6f} * pip; DIP error <= "
            f"{math.degrees(fit.max_angle_error):.3f} deg, fingertip error <= "
            f"{fit.max_tip_error * 1e3:.3f} mm",
            file=sys.stderr,
        )
    if args.output:
        print(f"wrote {args.output}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
