"""A short summary of a finished run on the terminal."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from rich.console import Console
from rich.table import Table


def print_summary(report: dict[str, Any], out: Path) -> None:
    """Print the scalar metrics and where the outputs are."""
    console = Console(highlight=False)
    table = Table(title=f"{report['task']}: metrics", show_header=True)
    table.add_column("metric")
    table.add_column("value", justify="right")
    for name, value in report["metrics"].items():
        if isinstance(value, (int, float)):
            table.add_row(name, f"{value:.4g}")
    console.print(table)
    console.print(f"report: {out / 'report.json'}")
