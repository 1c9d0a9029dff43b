"""Table 3 (single-finger repeatability with payload) by the paper's method, asserted against
its goal: every payload lifted 30 mm, std <= 0.14 mm and max <= 0.36 mm as the micrometer reads."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from hiro_sim.experiments import repeatability
from hiro_sim.experiments.rig import PALM_UP_QUAT, HandRig, rig_xml


def test_lift_angle_raises_the_fingertip_30_mm() -> None:
    angle = repeatability.lift_angle(0.030)
    assert np.degrees(angle) == pytest.approx(34.1, abs=0.05)  # 0.0535 m finger: asin(30/53.5)
    # the rig (palm up) really lifts the unloaded tip by 30 mm at that angle
    rig = HandRig(rig_xml(palm_quat=PALM_UP_QUAT))
    z0 = rig.tip("middle")[2]
    q = np.zeros(15)
    q[7] = angle
    rig.set_joints(q)
    assert rig.tip("middle")[2] - z0 == pytest.approx(0.030, abs=1e-4)


def test_micrometer_reads_to_its_graduation() -> None:
    assert repeatability.micrometer_mm(0.0301234) == pytest.approx(30.12)
    assert repeatability.micrometer_mm(0.0301251) == pytest.approx(30.13)


def test_table3_meets_the_goal_at_every_payload(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The CLI (the same ``run``) with 10 periods per payload after 2 warm-up periods."""
    argv = ["--out", str(tmp_path), "--cycles", "10", "--warmup", "2"]
    assert repeatability.main(argv) == 0
    for ext in ("csv", "md", "png"):
        assert (tmp_path / f"repeatability.{ext}").stat().st_size > 100
    assert (tmp_path / "repeatability.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with (tmp_path / "repeatability.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [r["payload_g"] for r in rows] == ["600", "900", "1200", "1500"]
    for r in rows:
        assert r["cycles"] == "10" and r["lifted"] == "True", r
        assert float(r["lift_reached_mm"]) == pytest.approx(30.0, abs=1.0), r
        assert float(r["std_dev_mm"]) <= repeatability.GOAL_STD_MM, r
        assert float(r["max_dev_mm"]) <= repeatability.GOAL_MAX_MM, r
    assert [r["paper_std_dev_mm"] for r in rows] == ["0.14", "0.08", "0.13", "0.11"]
    md = (tmp_path / "repeatability.md").read_text()
    assert "| 1500 | 10 | yes |" in md and "dial gauge" in md
    assert "[repeatability] 1500 g" in capsys.readouterr().out


def test_the_papers_gains_read_as_radians_do_not_lift_1500_g() -> None:
    """The reading the issue measured (paper_si: kp 0.5 duty/rad): 1500 g creeps up period by
    period as the slow integral winds (measured tops 0.2, 7.9, 15.4 mm), never the 30 mm; the
    default preset lifts it (the test above)."""
    r = repeatability.run(payloads=(1500,), cycles=3, warmup=0, pid_preset="paper_si")
    p = r.payloads[0]
    assert not p.lifted and p.mean_lift_mm < 15.0 and p.tops_mm.max() < 27.0, p.tops_mm
    assert p.std_mm > 10 * repeatability.GOAL_STD_MM and not r.meets_goal
    assert "| 1500 | 3 | no |" in r.markdown()


def test_repeatability_rejects_bad_arguments(tmp_path: Path) -> None:
    with pytest.raises(SystemExit):
        repeatability.main(["--out", str(tmp_path), "--cycles", "1"])
    with pytest.raises(ValueError, match="payload > 0"):
        repeatability.run_payload(0, 3)
