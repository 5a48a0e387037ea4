"""A short summary of a finished run on the terminal."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from rich.console import Console
from rich.table import Table
from rich.text import Text


def fit_warning_lines(report: dict[str, Any]) -> list[str]:
    """The warnings of the learnt policy's fit (``details.fit.warnings`` of ``report.json``: every
    hyperparameter that ended at a bound, :func:`lfdkit.policies.gp.fit_warnings`)."""
    fit = (report.get("details") or {}).get("fit") or {}
    return [str(w) for w in fit.get("warnings") or []]


def print_summary(report: dict[str, Any], out: Path) -> None:
    """Print the scalar metrics, the fit's warnings and where the outputs are."""
    console = Console(highlight=False)
    table = Table(title=f"{report['task']}: metrics", show_header=True)
    table.add_column("metric")
    table.add_column("value", justify="right")
    units = (report.get("details") or {}).get("metric_units") or {}
    if units:
        table.add_column("unit")
    for name, value in report["metrics"].items():
        if isinstance(value, (int, float)):
            # Text: names such as rmse[x] are not rich markup; the unit of a prefixed name
            # (variant.split.rmse[x]) is that of its last part
            base = name.rsplit(".", 1)[-1] if name not in units else name
            unit = units.get(name, units.get(base))
            if unit and len(unit) > 24:
                unit = "mixed units" if unit.startswith("mixed") else "see report.json"
            row = [Text(name), f"{value:.4g}"] + ([Text(unit or "")] if units else [])
            table.add_row(*row)
    console.print(table)
    for line in fit_warning_lines(report):
        console.print(Text.assemble(("warning:", "yellow"), f" fit: {line}"), soft_wrap=True)
    console.print(f"report: {out / 'report.json'}" + (f" (open {out / 'report.html'} in a browser)"
                                                      if "report.html" in report.get("artifacts", []) else ""))
