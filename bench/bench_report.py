"""The figures a benchmark measured, written as JSON under ``output/bench/`` (pure stdlib).

Every ``bench/bench_*.py`` (and ``bench/soak.py``) collects its figures with ``BenchReport`` and
calls ``write`` once at the end; ``tools/render_performance.py`` turns the JSON files into
``docs/performance.md``.  One file per benchmark, ``output/bench/<bench>.json``::

    {"bench": "bench_sim", "command": "python bench/bench_sim.py", "quick": false,
     "written_at": "2026-12-20T12:00:00Z", "machine": {"cpu_count": 2, "load_1min": 1.2},
     "figures": [{"name": "...", "value": 0.87, "unit": "ratio", "goal": ">= 0.8", "met": true,
                  "baseline": "what the value is compared with", "baseline_value": 21000.0,
                  "note": "how it was measured"}]}

A benchmark that measured nothing (received no message, timed nothing) must not write a
report: it calls ``fail`` instead, which says so on stderr and exits non-zero.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
import math
import os
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import NoReturn

OUTPUT_DIR = Path(__file__).resolve().parents[1] / "output" / "bench"
"""Where the reports go (``output/`` is ignored by git)."""


@dataclass(frozen=True)
class Figure:
    """One measured figure: its value, unit, goal (text such as ``">= 0.8"``, or empty when the
    figure has none), whether the goal was met (None without a goal), and its baseline."""

    name: str
    value: float
    unit: str
    goal: str = ""
    met: bool | None = None
    baseline: str = ""
    baseline_value: float | None = None
    note: str = ""


@dataclass
class BenchReport:
    """Figures of one benchmark run, written to ``output/bench/<bench>.json`` by ``write``."""

    bench: str
    command: str
    quick: bool = False
    figures: list[Figure] = field(default_factory=list)

    def add(self, figure: Figure) -> Figure:
        """Record ``figure`` (its value must be finite; numpy scalars become Python numbers, so
        the report stays plain JSON) and return it."""
        figure = dataclasses.replace(
            figure,
            value=float(figure.value),
            met=None if figure.met is None else bool(figure.met),
            baseline_value=None if figure.baseline_value is None else float(figure.baseline_value),
        )
        if not math.isfinite(figure.value):
            raise ValueError(f"{self.bench}: figure {figure.name!r} is not finite ({figure.value})")
        self.figures.append(figure)
        return figure

    def write(self, out_dir: Path = OUTPUT_DIR) -> Path:
        """Write the report; refuses (exits non-zero through ``fail``) when it holds no figure."""
        if not self.figures:
            fail(f"{self.bench}: no figure was measured")
        out_dir.mkdir(parents=True, exist_ok=True)
        path = out_dir / f"{self.bench}.json"
        doc = {
            "bench": self.bench,
            "command": self.command,
            "quick": self.quick,
            "written_at": _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
            "machine": {"cpu_count": os.cpu_count(), "load_1min": round(os.getloadavg()[0], 2)},
            "figures": [asdict(f) for f in self.figures],
        }
        tmp = path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(doc, indent=2) + "\n")
        tmp.replace(path)
        print(f"figures written to {path}")
        return path


def fail(message: str) -> NoReturn:
    """A figure could not be measured (nothing received, nothing timed): say so and exit 1."""
    print(f"BENCH FAILED: {message}", file=sys.stderr, flush=True)
    raise SystemExit(1)
