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
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hiro_kinematics.fk import finger_positions
from hiro_kinematics.hand_model import FingerModel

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
