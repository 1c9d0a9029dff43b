"""Writing an experiment's results: CSV, a Markdown table and a PNG plot (matplotlib Agg)."""

from __future__ import annotations

import argparse
import csv
from collections.abc import Sequence
from pathlib import Path
from typing import Any, ClassVar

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


def titled_markdown(title: str, header: Sequence[str], rows: Sequence[Sequence[Any]], notes: str = "") -> str:
    """``### title``, the table and the notes: an experiment's Markdown section."""
    md = f"### {title}\n\n{markdown_table(header, rows)}"
    return md + (f"\n{notes.strip()}\n" if notes else "")


class TableResult:
    """An experiment's result that is a table beside the paper's: subclasses set ``TITLE`` and
    ``HEADER`` and give ``rows()`` and ``notes()`` (how it was measured)."""

    TITLE: ClassVar[str] = ""
    HEADER: ClassVar[tuple[str, ...]] = ()

    def rows(self) -> list[list[object]]:
        raise NotImplementedError

    def notes(self) -> str:
        raise NotImplementedError

    def markdown(self) -> str:
        """The table beside the paper's, with how it was measured."""
        return titled_markdown(self.TITLE, self.HEADER, self.rows(), self.notes())

    def write(self, out_dir: Path, name: str, command: str) -> tuple[Path, Path]:
        """``<name>.csv`` and ``<name>.md`` (the notes followed by ``command``)."""
        return write_table(
            out_dir, name, self.HEADER, self.rows(), self.TITLE, f"{self.notes()}  Command: `{command}`."
        )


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
    md_path.write_text(titled_markdown(title, header, rows, notes))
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


def seeds_option(parser: argparse.ArgumentParser, text: str) -> list[int]:
    """The ``--seeds`` option's seeds (``"1-10"``, ``"1,4,7"``), or the parser's usage error."""
    from hiro_sim.experiments.wearer_success import parse_seeds

    try:
        return parse_seeds(text)
    except ValueError as err:
        parser.error(str(err))
