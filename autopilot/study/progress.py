"""The progress bar of a study (stderr): trials done of the total, trials per second, time elapsed and left."""

from __future__ import annotations

import sys


class TrialProgress:
    """A rich progress bar, or nothing when ``enabled`` is false.

    Parameters
    ----------
    total : int
        Trials in the plan.
    completed : int
        Already done (read back from the store): shown as done, not counted in the rate.
    description : str
    enabled : bool
    """

    def __init__(self, total: int, completed: int, description: str, enabled: bool = True):
        self.total = total
        self.completed = completed
        self.description = description
        self.enabled = enabled
        self._progress = None
        self._task = None

    def __enter__(self) -> TrialProgress:
        if self.enabled:
            from rich.console import Console
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                ProgressColumn,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )
            from rich.text import Text

            class RateColumn(ProgressColumn):
                def render(self, task):
                    speed = task.finished_speed or task.speed
                    return Text(f"{speed:.1f} trials/s" if speed else "- trials/s")

            self._progress = Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                                      RateColumn(), TimeElapsedColumn(), TextColumn("left"), TimeRemainingColumn(),
                                      console=Console(file=sys.stderr), transient=False)  # fmt: skip
            self._progress.start()
            self._task = self._progress.add_task(self.description, total=self.total, completed=self.completed)
        return self

    def advance(self, n: int) -> None:
        self.completed += n
        if self._progress is not None:
            self._progress.advance(self._task, n)

    def __exit__(self, *exc) -> None:
        if self._progress is not None:
            self._progress.stop()
