"""Render ``docs/performance.md`` from the benchmarks' JSON reports (pure stdlib).

    python tools/render_performance.py [--bench-dir output/bench] [--out docs/performance.md]

Each ``bench/bench_*.py`` writes ``output/bench/<bench>.json`` through ``bench/bench_report.py``;
this renders one section per report, in the name order of the files: the command that
produced it, when it was written and on what machine, and a table of its figures (value, goal,
met or not, and the baseline measured in the same run).  A report that is not valid JSON or
lacks a field is a clear error naming the file; nothing is written then.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
BENCH_DIR = ROOT / "output" / "bench"
OUT = ROOT / "docs" / "performance.md"

HEADER = """# Performance

Figures measured by the benchmarks under `bench/`, each against a baseline measured in the same
run on the same machine.  Rendered by `python tools/render_performance.py` from the JSON reports
the benchmarks write to `output/bench/`; re-measure a section with its command (after `source
env.sh`), then render again.  A run with `--quick` is marked: shorter windows, noisier figures.
"""

REQUIRED = ("bench", "command", "quick", "written_at", "machine", "figures")
FIGURE_FIELDS = ("name", "value", "unit")


class ReportError(ValueError):
    """A benchmark report that cannot be rendered (not JSON, or a field missing)."""


def load_report(path: Path) -> dict[str, Any]:
    """One ``<bench>.json`` report, checked for the fields the renderer needs."""
    try:
        doc = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as err:
        raise ReportError(f"{path}: not a readable JSON report ({err})") from err
    if not isinstance(doc, dict):
        raise ReportError(f"{path}: a report is a JSON object, got {type(doc).__name__}")
    missing = [k for k in REQUIRED if k not in doc]
    if missing:
        raise ReportError(f"{path}: missing {', '.join(missing)}")
    if not doc["figures"]:
        raise ReportError(f"{path}: holds no figure")
    for k, fig in enumerate(doc["figures"]):
        lacking = [f for f in FIGURE_FIELDS if f not in fig]
        if lacking:
            raise ReportError(f"{path}: figure {k} lacks {', '.join(lacking)}")
    return doc


def _number(value: float | None) -> str:
    if value is None:
        return ""
    magnitude = abs(value)
    if magnitude >= 100:
        return f"{value:.0f}"
    if magnitude >= 1:
        return f"{value:.2f}"
    return f"{value:.3g}"


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _met(fig: dict[str, Any]) -> str:
    met = fig.get("met")
    if not fig.get("goal") or met is None:
        return ""
    return "met" if met else "**not met**"


def render_report(doc: dict[str, Any]) -> str:
    """The Markdown section of one report."""
    machine = doc["machine"]
    lines = [
        f"## {doc['bench']}",
        "",
        f"`{doc['command']}`{' (quick)' if doc['quick'] else ''}: written {doc['written_at']} on "
        f"{machine.get('cpu_count', '?')} cores, load average {machine.get('load_1min', '?')} (1 min).",
        "",
        "| figure | value | unit | goal | | baseline (same run) | baseline value | note |",
        "| --- | ---: | --- | --- | --- | --- | ---: | --- |",
    ]
    for fig in doc["figures"]:
        lines.append(
            "| "
            + " | ".join(
                [
                    _cell(fig["name"]),
                    _number(fig["value"]),
                    _cell(fig["unit"]),
                    _cell(fig.get("goal", "")),
                    _met(fig),
                    _cell(fig.get("baseline", "")),
                    _number(fig.get("baseline_value")),
                    _cell(fig.get("note", "")),
                ]
            )
            + " |"
        )
    return "\n".join(lines) + "\n"


def render(bench_dir: Path) -> str:
    """``docs/performance.md`` from every ``*.json`` report in ``bench_dir``."""
    paths = sorted(bench_dir.glob("*.json"))
    if not paths:
        raise ReportError(f"no benchmark report in {bench_dir} (run a bench/bench_*.py first)")
    sections = [render_report(load_report(p)) for p in paths]
    return HEADER + "\n" + "\n".join(sections)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bench-dir", type=Path, default=BENCH_DIR, help="where the JSON reports are")
    parser.add_argument("--out", type=Path, default=OUT, help="the Markdown file written")
    args = parser.parse_args(argv)
    try:
        text = render(args.bench_dir)
    except ReportError as err:
        print(f"render_performance: {err}", file=sys.stderr)
        return 1
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
