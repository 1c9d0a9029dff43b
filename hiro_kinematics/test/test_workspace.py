"""Monte Carlo workspace: cloud, volume, and the installed ``workspace`` CLI writing a PNG."""

from __future__ import annotations

import math
import subprocess

import numpy as np
import pytest

from hiro_kinematics.workspace import compute_workspace, voxel_volume
from hiro_kinematics.workspace_cli import main as workspace_main


def test_cloud_stays_within_the_finger_reach_and_in_the_flexion_half_space(hand) -> None:
    middle = hand.finger("middle")
    ws = compute_workspace(middle, 20_000, seed=1)
    assert ws.points.shape == (20_000, 3)
    dist = np.linalg.norm(ws.points, axis=1)
    assert dist.max() <= middle.length + 1e-12
    assert dist.max() > middle.length - 0.002  # the open finger is sampled near its full reach
    assert ws.points[:, 2].min() >= -1e-12  # flexion 0..90 deg bends toward +z0 only
    assert ws.points[:, 1].min() < -0.06 and ws.points[:, 1].max() > 0.06  # roll +-90 deg


def test_volume_estimate_converges_and_is_bounded(hand) -> None:
    middle = hand.finger("middle")
    ws = compute_workspace(middle, 100_000, seed=2)
    half_sphere = 2.0 / 3.0 * math.pi * middle.length**3
    assert 0.2 * half_sphere < ws.volume < half_sphere
    assert ws.volume_half_samples <= ws.volume
    assert ws.volume_half_samples > 0.85 * ws.volume  # sampling is dense enough for 2 mm voxels
    narrow = compute_workspace(middle, 100_000, seed=2, roll_range=(-0.35, 0.35))
    assert narrow.volume < 0.5 * ws.volume


def test_voxel_volume_of_a_known_cube() -> None:
    grid = np.stack(np.meshgrid(*[np.arange(0.0005, 0.01, 0.001)] * 3), axis=-1).reshape(-1, 3)
    assert voxel_volume(grid, 0.001) == pytest.approx(1e-6)
    with pytest.raises(ValueError, match="-1"):
        voxel_volume(grid, -1)


def test_cli_writes_a_png_and_the_points(tmp_path, capsys) -> None:
    png, pts = tmp_path / "ws.png", tmp_path / "pts.npy"
    assert workspace_main(["--samples", "5000", "--output", str(png), "--points", str(pts)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert np.load(pts).shape == (5000, 3)
    assert "volume:" in capsys.readouterr().out
    assert workspace_main(["--samples", "0", "--output", str(png)]) == 2
    assert "at least one sample" in capsys.readouterr().err


def test_cli_opposition_plots_the_pad_clouds_meeting(tmp_path, capsys) -> None:
    png = tmp_path / "opposition.png"
    assert workspace_main(["--opposition", "--samples", "3000", "--output", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    out = capsys.readouterr().out
    for finger in ("index", "middle", "ring"):
        line = next(x for x in out.splitlines() if x.startswith(f"thumb-{finger}: pad distance "))
        assert float(line.split("pad distance ")[1].split(" mm")[0]) <= 1.0


@pytest.mark.e2e
def test_installed_workspace_executable(tmp_path) -> None:
    from tests.harness import executable_path

    png = tmp_path / "fig5b.png"
    done = subprocess.run(
        [
            str(executable_path("hiro_kinematics", "workspace")),
            "--samples",
            "4000",
            "--roll-limits",
            "--finger",
            "index",
            "--output",
            str(png),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert "roll: [-20.0, 20.0] deg" in done.stdout
    assert png.stat().st_size > 10_000
