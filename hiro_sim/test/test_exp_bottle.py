"""The three-finger 3 kg lift (paper Fig. 5b).  Goal: held >= 5 s.  NOT MET YET: with the
opposable thumb, the wearer's bottle grasp (its synergy and the bottle's placement were made for
the former thumb) tips the 90 mm bottle over while the fingers close, before the rail lifts
(measured, seed 0: held 0 s, the bottle rises at most 8.6 mm).  The test asserts that measured
value within a stated margin, so a change that makes it hold, or breaks it further, shows."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from hiro_sim.experiments import bottle_lift

MAX_LIFT_MM = 8.6
MAX_LIFT_MARGIN_MM = 3.0
"""The measured maximum rise and its margin (solver noise, not a change of the grasp)."""


def test_longest_hold_counts_the_longest_stretch_above_the_threshold() -> None:
    t = np.arange(0.0, 10.0, 0.5)
    z = np.where((t >= 2.0) & (t < 4.5), 0.03, 0.0) + np.where(t >= 6.0, 0.025, 0.0)
    assert bottle_lift.longest_hold(t, z) == pytest.approx(3.5)  # 6.0 .. 9.5
    assert bottle_lift.longest_hold(t, np.zeros_like(t)) == 0.0


def test_bottle_lift_measured_against_its_goal(tmp_path: Path) -> None:
    assert bottle_lift.main(["--out", str(tmp_path), "--seed", "0"]) == 0
    for ext in ("csv", "md", "png"):
        assert (tmp_path / f"bottle_lift.{ext}").stat().st_size > 50
    with (tmp_path / "bottle_lift.csv").open() as f:
        rows = list(csv.DictReader(f))
    held_s, max_lift = float(rows[0]["value"]), float(rows[1]["value"])
    assert held_s < bottle_lift.GOAL_HELD_S, "the 3 kg lift holds now: assert the goal instead"
    assert held_s == 0.0
    assert max_lift == pytest.approx(MAX_LIFT_MM, abs=MAX_LIFT_MARGIN_MM)
    assert "held" in (tmp_path / "bottle_lift.md").read_text()
    with pytest.raises(ValueError, match="squeeze_deg"):
        bottle_lift.run(squeeze_deg=-1.0)
