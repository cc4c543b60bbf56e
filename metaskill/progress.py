"""A live progress line on stderr for long commands: shown on a terminal, never with --json.

Off a terminal (a pipe, a file, CI) or with `--json` nothing is drawn, so stdout stays the
command's result alone and stderr stays empty but for errors and logs.
"""

from __future__ import annotations

import sys
import time
from types import TracebackType
from typing import Any


def wanted(as_json: bool) -> bool:
    """True if a progress line should be drawn: not asked for JSON, and stderr is a terminal."""
    return not as_json and sys.stderr.isatty()


class ProgressLine:
    """One line: a description, a bar over `total` (when known), `completed/total unit`, extra
    fields as `key value`, and the elapsed time.

    With `auto_refresh` a rich thread redraws it a few times a second (the elapsed time ticks);
    without, it is redrawn by `update` at most every `min_interval_s`, in the caller's thread,
    so that a benchmark's own timings are not disturbed by a drawing thread. Disabled, every
    method does nothing."""

    def __init__(
        self,
        enabled: bool,
        description: str,
        total: float | None = None,
        unit: str = "",
        auto_refresh: bool = True,
        min_interval_s: float = 0.25,
        **fields: object,
    ) -> None:
        self.enabled = enabled
        self.unit = unit
        self.auto_refresh = auto_refresh
        self.min_interval_s = min_interval_s
        self._last_draw = 0.0
        self._bar: Any = None
        self._task: Any = None
        self._fields = {k: str(v) for k, v in fields.items()}
        if not enabled:
            return
        from rich.console import Console
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

        columns: list[Any] = [TextColumn("[bold]{task.description}")]
        if total is not None:
            columns += [
                BarColumn(bar_width=24),
                TextColumn("{task.completed:.0f}/{task.total:.0f}" + (f" {unit}" if unit else "")),
            ]
        columns += [TextColumn("{task.fields[extra]}"), TimeElapsedColumn()]
        self._bar = Progress(
            *columns,
            console=Console(stderr=True),
            transient=True,
            auto_refresh=auto_refresh,
            refresh_per_second=4,
        )
        self._task = self._bar.add_task(description, total=total, extra=self._extra())

    def _extra(self) -> str:
        return "  ".join(f"{k} {v}" for k, v in self._fields.items() if v)

    def __enter__(self) -> ProgressLine:
        if self._bar is not None:
            self._bar.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if self._bar is not None:
            self._bar.stop()

    def update(
        self,
        description: str | None = None,
        completed: float | None = None,
        advance: float | None = None,
        total: float | None = None,
        **fields: object,
    ) -> None:
        """Change what the line says; None leaves a part as it is."""
        if self._bar is None:
            return
        self._fields.update({k: str(v) for k, v in fields.items()})
        self._bar.update(
            self._task,
            description=description,
            completed=completed,
            advance=advance,
            total=total,
            extra=self._extra(),
        )
        now = time.monotonic()
        if not self.auto_refresh and now - self._last_draw >= self.min_interval_s:
            self._last_draw = now
            self._bar.refresh()
