"""Progress display of the pipeline stages (rich on stderr; silent when disabled)."""

from __future__ import annotations

import time
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from typing import TypeVar

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

T = TypeVar("T")


class StageProgress:
    """Prints one line per stage with its duration and shows bars for long loops."""

    def __init__(self, enabled: bool = True):
        self.enabled = enabled
        self.console = Console(stderr=True, highlight=False)
        self.timings: dict[str, float] = {}

    @contextmanager
    def stage(self, name: str, what: str = "") -> Iterator[None]:
        """Time the stage ``name`` into :attr:`timings` and report it."""
        if self.enabled:
            self.console.print(f"[bold cyan]{name:>9}[/] {what}")
        t0 = time.perf_counter()
        try:
            yield
        finally:
            dt = time.perf_counter() - t0
            self.timings[name] = self.timings.get(name, 0.0) + dt
        if self.enabled:
            self.console.print(f"[green]{'done':>9}[/] {name} in {dt:.2f} s")

    def track(self, items: Iterable[T], description: str, total: int | None = None) -> Iterator[T]:
        """Iterate over ``items`` with a progress bar."""
        if not self.enabled:
            yield from items
            return
        columns = (TextColumn(f"{'':>9} {description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
        with Progress(*columns, console=self.console, transient=False) as bar:
            task = bar.add_task(description, total=total if total is not None else _len(items))
            for item in items:
                yield item
                bar.advance(task)

    def note(self, text: str) -> None:
        if self.enabled:
            self.console.print(f"{'':>9} {text}")


def _len(items: Iterable[object]) -> int | None:
    try:
        return len(items)  # type: ignore[arg-type]
    except TypeError:
        return None
