"""The fingertip force by the stated method (rated torque on MCP pitch, plate under the
fingertip), asserted against the paper's 15 N +- 20 %."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from hiro_kinematics.actuator_params import load_actuator_params
from hiro_sim.experiments import fingertip_force


def test_rated_duty_gives_the_rated_torque_past_the_deadband() -> None:
    m = load_actuator_params().motor
    effective = (fingertip_force.rated_duty() - m.deadband) / (1.0 - m.deadband)
    assert effective * m.stall_torque == pytest.approx(m.rated_torque)


def test_fingertip_force_meets_the_goal_and_stall_exceeds_it() -> None:
    r = fingertip_force.run()
    assert r.meets_goal, r.markdown()
    assert r.rated.force_n == pytest.approx(fingertip_force.PAPER_FORCE_N, rel=fingertip_force.GOAL_TOLERANCE)
    stall = {s.driven: s.force_n for s in r.stall}
    # full duty on MCP pitch alone: the stall torque over the same lever, 3 x rated (+-10 %)
    ratio = load_actuator_params().motor.stall_torque / load_actuator_params().motor.rated_torque
    assert stall["mcp_pitch"] == pytest.approx(ratio * r.rated.force_n, rel=0.10)
    assert stall["pip"] > stall["mcp_pitch"]  # the shorter lever
    assert "| rated force, middle, mcp_pitch at duty 0.353 |" in r.markdown()


def test_fingertip_force_cli_writes_its_table_and_plot(tmp_path: Path) -> None:
    assert fingertip_force.main(["--out", str(tmp_path), "--quick", "--no-bottle"]) == 0
    for ext in ("csv", "md", "png"):
        assert (tmp_path / f"fingertip_force.{ext}").stat().st_size > 50
    with (tmp_path / "fingertip_force.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 1 and rows[0]["paper"] == "15.0"
    assert abs(float(rows[0]["value"]) - 15.0) <= 3.0
    with pytest.raises(ValueError, match="finger must be"):
        fingertip_force.run(finger="thumb")
