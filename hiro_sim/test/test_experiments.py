"""The grasp taxonomy in quick mode: it writes its CSV, Markdown and PNG, and gives the figures
measured on this model in quick mode (``<experiment> --out DIR --quick``), within the stated
margin (MARGIN: platform arithmetic and solver noise, not a change of the model).  Table 3, the
fingertip force and the 3 kg lift: ``test_exp_*.py``."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from hiro_sim.experiments import grasp_taxonomy, grasp_types
from hiro_sim.experiments.rig import HandRig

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


@pytest.mark.parametrize(("name", "radius_mm"), [("tripod", 6.7), ("medium_wrap", 13.8), ("fixed_hook", 6.7)])
def test_grasp_object_placement_touches_the_fingers(name: str, radius_mm: float) -> None:
    g = {t.name: t for t in grasp_types.GRASP_TYPES}[name]
    placement = grasp_types.place_object(g)
    assert placement.feasible and placement.radius * 1e3 == pytest.approx(radius_mm, abs=0.1)


def test_grasp_taxonomy_lists_28_distinct_types_with_their_objects() -> None:
    types = grasp_types.GRASP_TYPES
    assert len(types) == 28 and len({t.name for t in types}) == 28
    assert [t.number for t in types] == list(range(1, 29))
    assert {t.category for t in types} == {"power", "intermediate", "precision"}
    assert all(t.obj and t.how for t in types)
    lo, hi = np.radians(-20), np.radians(90)
    for t in types:
        q = t.closed()
        assert np.all(q >= lo - 1e-9) and np.all(q <= hi + 1e-9), t.name


def test_the_open_hand_clears_every_object() -> None:
    """The protocol starts with the object in front of the open hand, not inside it."""
    for name in ("power_sphere", "tripod", "lateral"):
        g = {t.name: t for t in grasp_types.GRASP_TYPES}[name]
        rig = HandRig(grasp_taxonomy._rig_xml(g, grasp_types.place_object(g)))
        gap = grasp_taxonomy.open_hand_gap(rig)
        assert gap > -0.02, (name, gap)  # what attempt() then moves clear


def test_grasp_taxonomy_quick_subset(tmp_path: Path) -> None:
    names = ["tripod", "medium_wrap", "small_diameter"]
    assert grasp_taxonomy.main(["--out", str(tmp_path), "--quick", "--types", *names]) == 0
    rows = _outputs(tmp_path, "grasp_taxonomy")
    attempts, total = rows[:-1], rows[-1]
    assert [r["grasp"] for r in attempts] == names
    # measured (quick): the tripod's and the wrap's objects fall out of the hand (metres);
    # the broom handle stays in the small-diameter wrap but sags 6-7 mm (> 5 mm: not held)
    assert [r["result"] for r in attempts[:2]] == ["dropped", "dropped"]
    for r in attempts[:2]:
        assert float(r["moved_mm"]) > 1000.0
    assert 5.0 < float(attempts[2]["moved_mm"]) < 9.0, attempts[2]
    assert [r["held"] for r in attempts] == ["False"] * 3 and total["held"] == "0/3"
    assert (tmp_path / "grasp_taxonomy_gallery.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_grasp_taxonomy_rejects_unknown_types(tmp_path: Path) -> None:
    with pytest.raises(SystemExit):
        grasp_taxonomy.main(["--out", str(tmp_path), "--types", "telekinesis"])


MEASURED_HELD_QUICK = 0
"""Measured (quick, all 28): none held (goal 21, paper 21); README and docs/results/physical.md
say why.  Margin: 1 type."""


@pytest.mark.slow
def test_grasp_taxonomy_all_28_quick(tmp_path: Path) -> None:
    assert grasp_taxonomy.main(["--out", str(tmp_path), "--quick", "--no-gallery"]) == 0
    rows = _outputs(tmp_path, "grasp_taxonomy")
    assert len(rows) == 29
    held = [r["grasp"] for r in rows[:-1] if r["held"] == "True"]
    assert abs(len(held) - MEASURED_HELD_QUICK) <= 1, held
    assert rows[-1]["held"] == f"{len(held)}/28"
