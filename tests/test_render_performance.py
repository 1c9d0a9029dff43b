"""tools/render_performance.py: docs/performance.md from the reports bench/bench_report.py writes."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path
from types import ModuleType

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _load(name: str, path: Path) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look their module up while the class is built
    spec.loader.exec_module(module)
    return module


bench_report = _load("bench_report", ROOT / "bench" / "bench_report.py")
render_performance = _load("render_performance", ROOT / "tools" / "render_performance.py")


def _write_report(out: Path) -> Path:
    report = bench_report.BenchReport("bench_sim", "python bench/bench_sim.py --quick", quick=True)
    report.add(
        bench_report.Figure(
            "sim node DISARMED / bare loop at rest",
            0.8734,
            "ratio",
            ">= 0.80",
            True,
            "bare mj_step loop",
            21345.6,
            "node 18642 steps/s",
        )
    )
    report.add(
        bench_report.Figure("camera render | 160 x 320", 12.5, "ms", "<= 11", False, "MuJoCo default visuals", 48.25)
    )
    report.add(bench_report.Figure("real-time factor, camera off", 31.7, "x real time"))
    return report.write(out)


def test_renders_each_figure_with_its_goal_and_same_run_baseline(tmp_path: Path) -> None:
    path = _write_report(tmp_path / "bench")
    doc = json.loads(path.read_text())
    out = tmp_path / "performance.md"
    assert render_performance.main(["--bench-dir", str(tmp_path / "bench"), "--out", str(out)]) == 0
    text = out.read_text()
    assert text.startswith("# Performance\n")
    assert "## bench_sim" in text
    assert f"`python bench/bench_sim.py --quick` (quick): written {doc['written_at']} on " in text
    rows = [line for line in text.splitlines() if line.startswith("| ") and "---" not in line]
    assert rows[1:] == [
        "| sim node DISARMED / bare loop at rest | 0.873 | ratio | >= 0.80 | met | bare mj_step loop | 21346 "
        "| node 18642 steps/s |",
        "| camera render \\| 160 x 320 | 12.50 | ms | <= 11 | **not met** | MuJoCo default visuals | 48.25 |  |",
        "| real-time factor, camera off | 31.70 | x real time |  |  |  |  |  |",
    ]


def test_sections_in_file_order_and_bad_reports_are_named(tmp_path: Path) -> None:
    bench_dir = tmp_path / "bench"
    _write_report(bench_dir)
    kin = bench_report.BenchReport("bench_kinematics", "python bench/bench_kinematics.py")
    kin.add(bench_report.Figure("forward_kinematics service round trip p99", 1.2, "ms", "<= 2.5", True))
    kin.write(bench_dir)
    text = render_performance.render(bench_dir)
    assert text.index("## bench_kinematics") < text.index("## bench_sim")
    assert "`python bench/bench_kinematics.py`: written" in text

    (bench_dir / "broken.json").write_text('{"bench": "broken"')
    with pytest.raises(render_performance.ReportError, match="broken.json: not a readable JSON report"):
        render_performance.render(bench_dir)
    (bench_dir / "broken.json").write_text(json.dumps({"bench": "broken", "command": "x"}))
    with pytest.raises(render_performance.ReportError, match="broken.json: missing quick, written_at"):
        render_performance.render(bench_dir)
    out = tmp_path / "performance.md"
    assert render_performance.main(["--bench-dir", str(bench_dir), "--out", str(out)]) == 1
    assert not out.exists()  # nothing written from a bad report


def test_no_report_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(render_performance.ReportError, match="no benchmark report"):
        render_performance.render(tmp_path)
