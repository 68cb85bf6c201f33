"""The progress display of ``run`` and ``sweep`` on a terminal (rich): per line its count, rate, elapsed time and
time left.

A display starts at its first update, not before: a command refused for its arguments prints nothing but its
error line. A run with phases has a line per phase, with the phase's own count against its budget (the periods
its stop rule allows: a phase that converges or arrives early ends before it); without phases, one line.
"""

from __future__ import annotations

import math

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    ProgressColumn,
    Task,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.text import Text

__all__ = ["RateColumn", "LazyProgress", "RunProgress", "progress_columns"]


class RateColumn(ProgressColumn):
    """``12.3 it/s``: the task's rate over rich's recent window (a finished task's over its whole time, when the
    window saw too few updates), in the unit of its ``unit`` field."""

    def render(self, task: Task) -> Text:
        unit = task.fields.get("unit", "it")
        speed = task.finished_speed or task.speed
        if speed is None and task.finished and task.elapsed:
            speed = task.completed / task.elapsed
        return Text("-- " + f"{unit}/s" if speed is None else f"{speed:,.1f} {unit}/s", style="progress.data.speed")


def progress_columns(extra: str = "") -> list[ProgressColumn]:
    """The columns of every display: description, bar, done/total, rate, elapsed, ETA, then ``extra`` (a
    :class:`rich.progress.TextColumn` format over the task's fields)."""
    cols: list[ProgressColumn] = [
        TextColumn("[bold]{task.description}"), BarColumn(bar_width=24), MofNCompleteColumn(), RateColumn(),
        TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(),
    ]  # fmt: skip
    if extra:
        cols.append(TextColumn(extra))
    return cols


class LazyProgress:
    """A :class:`rich.progress.Progress` started at its first :meth:`add`, stopped by :meth:`close`."""

    def __init__(self, extra: str = "", *, transient: bool = False, console: Console | None = None) -> None:
        self.progress = Progress(*progress_columns(extra), transient=transient, console=console)
        self.started = False

    def add(self, description: str, total: int | None, completed: int = 0, **fields) -> int:
        """A new line (the display starts with the first), ``completed`` of ``total`` done already."""
        if not self.started:
            self.progress.start()
            self.started = True
        return self.progress.add_task(description, total=total, completed=completed, **fields)

    def update(self, task: int, **kwargs) -> None:
        self.progress.update(task, **kwargs)

    def close(self) -> None:
        if self.started:
            self.progress.stop()

    def __enter__(self) -> LazyProgress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class RunProgress(LazyProgress):
    """``run``'s display: ``phase(...)`` at each phase's start (a new line), ``tick(...)`` as the loop goes
    (:func:`vservo_sim.loop.runner.run`'s ``on_phase`` and ``progress``)."""

    def __init__(self, name: str, phases: int | None, total: int | None, *, console: Console | None = None):
        super().__init__("{task.fields[err]}", transient=True, console=console)
        self.name, self.phases, self.total = name, phases, total
        self.task: int | None = None
        self.start_row = 0

    def phase(self, index: int, name: str, start_row: int, budget: int) -> None:
        """A phase starts at trace row ``start_row`` with at most ``budget`` periods (its own count)."""
        if self.phases is None:  # a run without phases: one line, the run's own budget
            return
        if self.task is not None:  # the previous phase ended here: its line shows the periods it ran, as done
            done = start_row - self.start_row
            self.update(self.task, total=done, completed=done)
        self.start_row = start_row
        self.task = self.add(f"{self.name} {name} ({index + 1}/{self.phases})", budget, err="", unit="it")

    def tick(self, row: int, error_norm: float) -> None:
        """The loop is at trace row ``row`` with ``||s - s_d|| = error_norm`` (NaN: a joint move)."""
        if self.task is None:
            self.task = self.add(self.name, self.total, err="", unit="it")
        err = "joint move" if math.isnan(error_norm) else f"||s - s_d|| = {error_norm:.2e}"
        self.update(self.task, completed=row - self.start_row, err=err)
