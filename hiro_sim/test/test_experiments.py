"""The paper's measurements in quick mode: each writes its CSV, Markdown and PNG with
numbers in physically plausible ranges (nothing here knows the expected results)."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest
from hiro_sim.experiments import fingertip_force, grasp_taxonomy, repeatability
from hiro_sim.experiments.rig import PALM_UP_QUAT, HandRig, rig_xml


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open() as f:
        return list(csv.DictReader(f))


def _outputs(out: Path, name: str) -> list[dict[str, str]]:
    for ext in ("csv", "md", "png"):
        assert (out / f"{name}.{ext}").stat().st_size > 100, f"{name}.{ext} missing or empty"
    assert (out / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "| " in (out / f"{name}.md").read_text()
    return _rows(out / f"{name}.csv")


def test_lift_angle_raises_the_fingertip_30_mm() -> None:
    angle = repeatability.lift_angle(0.030)
    assert 0.2 < angle < 1.2  # 0.0535 m finger: asin(30/53.5) = 34 deg
    # the rig (palm up) really lifts the unloaded tip by 30 mm at that angle
    rig = HandRig(rig_xml(palm_quat=PALM_UP_QUAT))
    z0 = rig.tip("middle")[2]
    q = np.zeros(15)
    q[7] = angle
    rig.set_joints(q)
    assert rig.tip("middle")[2] - z0 == pytest.approx(0.030, abs=1e-4)


def test_repeatability_quick(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert repeatability.main(["--out", str(tmp_path), "--quick", "--payloads", "600", "1500"]) == 0
    rows = _outputs(tmp_path, "repeatability")
    assert [r["payload_g"] for r in rows] == ["600", "1500"]
    for r in rows:
        assert r["cycles"] == "3"
        std, mx = float(r["std_dev_mm"]), float(r["max_dev_mm"])
        assert 0.0 <= std <= mx < 40.0
        assert -2.0 < float(r["lift_reached_mm"]) < 40.0
        assert r["paper_std_dev_mm"] in ("0.14", "0.11")
    assert "[repeatability] 600 g" in capsys.readouterr().out


def test_repeatability_rejects_bad_arguments(tmp_path: Path) -> None:
    with pytest.raises(SystemExit):
        repeatability.main(["--out", str(tmp_path), "--cycles", "1"])


def test_fingertip_force_quick(tmp_path: Path) -> None:
    assert fingertip_force.main(["--out", str(tmp_path), "--quick"]) == 0
    rows = _outputs(tmp_path, "fingertip_force")
    force = float(rows[0]["value"])
    # 0.784 N*m over a ~35-54 mm lever: a few newtons to a few tens
    assert 1.0 < force < 60.0, rows[0]
    bottle = [r for r in rows if r["measurement"].startswith("3 kg bottle, thumb")]
    assert bottle and bottle[0]["value"] in ("True", "False")


@pytest.mark.parametrize("name", ["tripod", "medium_wrap", "fixed_hook"])
def test_grasp_object_placement_touches_the_fingers(name: str) -> None:
    g = {t.name: t for t in grasp_taxonomy.GRASP_TYPES}[name]
    placement = grasp_taxonomy.place_object(g)
    assert placement.feasible and 0.004 <= placement.radius < 0.06


def test_grasp_taxonomy_lists_28_distinct_types() -> None:
    types = grasp_taxonomy.GRASP_TYPES
    assert len(types) == 28 and len({t.name for t in types}) == 28
    assert [t.number for t in types] == list(range(1, 29))
    assert {t.category for t in types} == {"power", "intermediate", "precision"}
    lo, hi = np.radians(-20), np.radians(90)
    for t in types:
        q = t.closed()
        assert np.all(q >= lo - 1e-9) and np.all(q <= hi + 1e-9), t.name


def test_grasp_taxonomy_quick_subset(tmp_path: Path) -> None:
    names = ["tripod", "medium_wrap", "tip_pinch"]
    assert grasp_taxonomy.main(["--out", str(tmp_path), "--quick", "--types", *names]) == 0
    rows = _outputs(tmp_path, "grasp_taxonomy")
    attempts, total = rows[:-1], rows[-1]
    assert [r["grasp"] for r in attempts] == names
    held = sum(r["held"] == "True" for r in attempts)
    assert total["held"] == f"{held}/3"
    for r in attempts:
        if r["slip_mm"]:
            assert float(r["slip_mm"]) >= 0.0 and not math.isnan(float(r["slip_mm"]))


def test_grasp_taxonomy_rejects_unknown_types(tmp_path: Path) -> None:
    with pytest.raises(SystemExit):
        grasp_taxonomy.main(["--out", str(tmp_path), "--types", "telekinesis"])


@pytest.mark.slow
def test_grasp_taxonomy_all_28_quick(tmp_path: Path) -> None:
    assert grasp_taxonomy.main(["--out", str(tmp_path), "--quick"]) == 0
    rows = _outputs(tmp_path, "grasp_taxonomy")
    assert len(rows) == 29
    held = int(rows[-1]["held"].split("/")[0])
    assert 0 <= held <= 28
