"""Writing an experiment's results: CSV, a Markdown table and a PNG plot (matplotlib Agg)."""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def _cell(value: Any) -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.3g}" if abs(value) < 1000 else f"{value:.0f}"
    return str(value)


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A GitHub-flavoured Markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(_cell(v) for v in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def write_table(
    out_dir: Path, name: str, header: Sequence[str], rows: Sequence[Sequence[Any]], title: str, notes: str = ""
) -> tuple[Path, Path]:
    """Write ``<name>.csv`` and ``<name>.md`` (title, table, notes); returns both paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    csv_path, md_path = out_dir / f"{name}.csv", out_dir / f"{name}.md"
    with csv_path.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        writer.writerows(rows)
    md = f"### {title}\n\n{markdown_table(header, rows)}"
    if notes:
        md += f"\n{notes.strip()}\n"
    md_path.write_text(md)
    return csv_path, md_path


def new_figure(n_axes: int = 1, width: float = 7.0, height: float = 4.0) -> tuple[Any, Any]:
    fig, axes = plt.subplots(1, n_axes, figsize=(width * n_axes if n_axes > 1 else width, height))
    return fig, axes


def save_figure(fig: Any, out_dir: Path, name: str) -> Path:
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{name}.png"
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
