"""The grasp taxonomy in quick mode: it writes its CSV, Markdown and PNG, and gives the figures
measured on this model in quick mode (``<experiment> --out DIR --quick``), within the stated
margin (MARGIN: platform arithmetic and solver noise, not a change of the model).  Table 3, the
fingertip force and the 3 kg lift: ``test_exp_*.py``."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from hiro_sim.experiments import grasp_taxonomy

MARGIN = 0.10
"""Relative margin on a measured figure (a model change moves these by more)."""


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open() as f:
        return list(csv.DictReader(f))


def _outputs(out: Path, name: str) -> list[dict[str, str]]:
    for ext in ("csv", "md", "png"):
        assert (out / f"{name}.{ext}").stat().st_size > 100, f"{name}.{ext} missing or empty"
    assert (out / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "| " in (out / f"{name}.md").read_text()
    return _rows(out / f"{name}.csv")


@pytest.mark.parametrize(("name", "radius_mm"), [("tripod", 17.0), ("medium_wrap", 10.0), ("fixed_hook", 6.7)])
def test_grasp_object_placement_touches_the_fingers(name: str, radius_mm: float) -> None:
    g = {t.name: t for t in grasp_taxonomy.GRASP_TYPES}[name]
    placement = grasp_taxonomy.place_object(g)
    assert placement.feasible and placement.radius * 1e3 == pytest.approx(radius_mm, abs=0.1)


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
    # measured (quick): none of the three held; the tip pinch's object would be too small
    assert [r["result"] for r in attempts] == ["dropped", "dropped", "no object fits (radius 3.8 mm)"]
    assert [r["held"] for r in attempts] == ["False"] * 3 and total["held"] == "0/3"
    for r in attempts[:2]:  # dropped: it fell off the hand (metres, not a slip of millimetres)
        assert float(r["slip_mm"]) > 1000.0 and not math.isnan(float(r["slip_mm"]))


def test_grasp_taxonomy_rejects_unknown_types(tmp_path: Path) -> None:
    with pytest.raises(SystemExit):
        grasp_taxonomy.main(["--out", str(tmp_path), "--types", "telekinesis"])


@pytest.mark.slow
def test_grasp_taxonomy_all_28_quick(tmp_path: Path) -> None:
    assert grasp_taxonomy.main(["--out", str(tmp_path), "--quick"]) == 0
    rows = _outputs(tmp_path, "grasp_taxonomy")
    assert len(rows) == 29
    # measured (quick): 6 of 28 held (adducted_thumb, light_tool, index_finger_extension,
    # sphere_3_finger, fixed_hook, ventral; the full run drops sphere_3_finger); margin 1 type
    held = [r["grasp"] for r in rows[:-1] if r["held"] == "True"]
    assert abs(len(held) - 6) <= 1, held
    assert rows[-1]["held"] == f"{len(held)}/28"
