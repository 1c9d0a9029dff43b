"""Monte Carlo workspace of a finger (paper Fig. 5b): point cloud, volume, plot (pure).

Joint space is sampled uniformly: MCP roll over ``roll_range`` (the paper's Fig. 5b uses
+-90 deg, beyond the mechanism's +-20 deg; the default follows the paper), MCP pitch and PIP over
0-90 deg, and the DIP follows lambda(PIP) (Fig. 5b sets the DIP to 90 deg independently; on the
hand it is coupled, so we follow the coupling).

Volume: the point cloud is binned into cubic voxels of edge ``voxel`` and the occupied voxels
are counted.  With too few samples this under-estimates, with too coarse voxels it
over-estimates; ``workspace_volume`` therefore also reports the estimate on half the samples
so the convergence is visible.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hiro_kinematics.fk import finger_positions
from hiro_kinematics.hand_model import FingerModel, HandModel
from hiro_kinematics.opposition import Opposition

PAPER_ROLL_RANGE = (-math.pi / 2, math.pi / 2)
FLEX_RANGE = (0.0, math.pi / 2)


@dataclass(frozen=True)
class Workspace:
    """Sampled workspace: ``joints`` ``(N, 3)`` rad, ``points`` ``(N, 3)`` m (finger base frame
    or palm frame), volume estimates in m^3."""

    finger: str
    joints: np.ndarray
    points: np.ndarray
    voxel: float
    volume: float
    volume_half_samples: float
    frame: str


def sample_joints(
    n: int,
    rng: np.random.Generator,
    roll_range: tuple[float, float] = PAPER_ROLL_RANGE,
    flex_range: tuple[float, float] = FLEX_RANGE,
) -> np.ndarray:
    """``(n, 3)`` uniform samples of (mcp_roll, mcp_pitch, pip), radians."""
    if n < 1:
        raise ValueError(f"need at least one sample, got {n}")
    for name, (lo, hi) in (("roll", roll_range), ("flex", flex_range)):
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ValueError(f"{name} range must be finite with lower < upper, got {(lo, hi)}")
    lower = np.array([roll_range[0], flex_range[0], flex_range[0]])
    upper = np.array([roll_range[1], flex_range[1], flex_range[1]])
    return rng.uniform(lower, upper, size=(n, 3))


def voxel_volume(points: np.ndarray, voxel: float) -> float:
    """Occupied-voxel volume (m^3) of an ``(N, 3)`` point cloud with voxel edge ``voxel`` (m)."""
    if not voxel > 0.0:
        raise ValueError(f"voxel edge must be > 0 m, got {voxel}")
    cells = np.floor(points / voxel).astype(np.int64)
    return float(np.unique(cells, axis=0).shape[0]) * voxel**3


def compute_workspace(
    finger: FingerModel,
    n: int = 200_000,
    *,
    seed: int = 0,
    roll_range: tuple[float, float] = PAPER_ROLL_RANGE,
    flex_range: tuple[float, float] = FLEX_RANGE,
    voxel: float = 0.002,
    in_palm_frame: bool = False,
) -> Workspace:
    """Monte Carlo workspace of ``finger``'s tip (default: in its base frame, like Fig. 5b)."""
    rng = np.random.default_rng(seed)
    joints = sample_joints(n, rng, roll_range, flex_range)
    if finger.coupling is not None:
        from hiro_kinematics.coupling import check_pip_domain

        check_pip_domain(finger.coupling, joints[:, 2])
    points = finger_positions(finger, joints, mount=in_palm_frame)
    return Workspace(
        finger=finger.name,
        joints=joints,
        points=points,
        voxel=voxel,
        volume=voxel_volume(points, voxel),
        volume_half_samples=voxel_volume(points[: max(1, n // 2)], voxel),
        frame="hiro_palm" if in_palm_frame else f"{finger.name}_base",
    )


def plot_workspace(ws: Workspace, path: str | Path, *, max_points: int = 30_000) -> Path:
    """Write a Fig. 5(b)-like PNG: 3-D scatter of the tip cloud (mm) coloured by MCP pitch,
    plus its side (x-z) and top (x-y) projections.  Uses matplotlib's Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    pts = ws.points[:max_points] * 1e3
    colour = np.degrees(ws.joints[:max_points, 1])
    fig = plt.figure(figsize=(16, 5.5))
    ax3 = fig.add_subplot(1, 3, 1, projection="3d")
    sc = ax3.scatter(pts[:, 0], pts[:, 1], pts[:, 2], c=colour, s=0.5, cmap="viridis")
    ax3.set_xlabel("x (mm)")
    ax3.set_ylabel("y (mm)")
    ax3.set_zlabel("z (mm)")
    ax3.set_title(f"{ws.finger} fingertip workspace")
    for k, (i, j, name) in enumerate(((0, 2, "side (x-z)"), (0, 1, "top (x-y)"))):
        ax = fig.add_subplot(1, 3, k + 2)
        ax.scatter(pts[:, i], pts[:, j], c=colour, s=0.3, cmap="viridis")
        ax.set_xlabel("xyz"[i] + " (mm)")
        ax.set_ylabel("xyz"[j] + " (mm)")
        ax.set_aspect("equal")
        ax.set_title(name)
    fig.colorbar(sc, ax=fig.axes, label="MCP pitch (deg)", shrink=0.8, pad=0.02)
    fig.suptitle(
        f"{len(ws.points)} samples, frame {ws.frame}; volume ~ {ws.volume * 1e6:.1f} cm^3 "
        f"({ws.voxel * 1e3:g} mm voxels)"
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_opposition(
    hand: HandModel, results: Sequence[Opposition], path: str | Path, *, n: int = 15_000, seed: int = 0
) -> Path:
    """Write a PNG of the reachable pad clouds (:func:`hiro_kinematics.opposition.pads`) of
    the thumb and of each finger in ``results``, palm frame, in three projections, with each
    found thumb-pad contact marked: where the thumb's cloud meets a finger's, the thumb can
    oppose it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from hiro_kinematics.opposition import pads

    rng = np.random.default_rng(seed)
    clouds = {}
    for name in ("thumb", *(r.finger for r in results)):
        f = hand.finger(name)
        lo = [lim.lower for lim in f.actuated_limits]
        hi = [lim.upper for lim in f.actuated_limits]
        clouds[name] = pads(f, rng.uniform(lo, hi, size=(n, 3)))[0] * 1e3
    colours = {"thumb": "tab:red", "index": "tab:blue", "middle": "tab:green", "ring": "tab:purple"}
    half = np.asarray(hand.palm.size) * 1e3 / 2.0
    fig, axes = plt.subplots(1, 3, figsize=(17, 6))
    for ax, (i, j, title) in zip(axes, ((0, 1, "top (x-y)"), (0, 2, "side (x-z)"), (1, 2, "front (y-z)")), strict=True):
        ax.add_patch(plt.Rectangle((-half[i], -half[j]), 2 * half[i], 2 * half[j], color="0.8", label="palm"))
        for name, pts in clouds.items():
            ax.scatter(pts[:, i], pts[:, j], s=0.3, alpha=0.25, color=colours.get(name, "k"))
            ax.scatter([], [], s=20, color=colours.get(name, "k"), label=f"{name} pads")
        for r in results:
            ax.scatter(r.thumb_pad[i] * 1e3, r.thumb_pad[j] * 1e3, marker="x", s=80, color="k")
            ax.annotate(r.finger, (r.thumb_pad[i] * 1e3, r.thumb_pad[j] * 1e3), fontsize=8)
        ax.set_xlabel("xyz"[i] + " (mm)")
        ax.set_ylabel("xyz"[j] + " (mm)")
        ax.set_aspect("equal")
        ax.set_title(title)
    axes[0].legend(loc="lower left", fontsize=7, markerscale=1)
    summary = ", ".join(f"{r.finger} {r.distance * 1e3:.2f} mm / {r.pad_angle_deg:.0f} deg" for r in results)
    fig.suptitle(f"thumb pad vs finger pads (x: contact found; pad distance / normal angle): {summary}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
