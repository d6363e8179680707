"""What every study is: trials planned from its parameters, a summary of their results, a report.

`quad-study` builds a study from its parameters, flies :meth:`Study.plan`
(stage by stage when the study has a ``next_stage``), then asks the study
for its summary, report sections and one-paragraph answer.
"""

from __future__ import annotations

import abc
from collections.abc import Iterator
from pathlib import Path

from autopilot.sitl.headless import FlightCase
from sim.params import Vehicle

from .trials import Trial, make_trial, vehicle_fingerprint


class Study(abc.ABC):
    """One of quad-study's studies.

    Parameters
    ----------
    params : dataclass
        The study's parameters, checked on construction (``RoaParams``, ...).
    vehicle : Vehicle

    Attributes
    ----------
    name : str
        The study's sub-command (``"roa"``, ``"toss"``, ...).
    record : str
        What each trial keeps of its flight (see `autopilot.study.trials.RECORDS`).
    trace_every_s : float
        Interval of the trace a ``"drift"`` record keeps, s.
    """

    name: str = ""
    record: str = "summary"
    trace_every_s: float = 0.0

    def __init__(self, params, vehicle: Vehicle):
        self.p = params
        self.vehicle = vehicle

    @abc.abstractmethod
    def cases(self) -> Iterator[tuple[dict, FlightCase]]:
        """Every flight of the study, in order: (its point in the study's grid, the flight)."""

    def plan(self) -> list[Trial]:
        """The trials, numbered in order; each id hashes its point, flight and the vehicle."""
        fp = vehicle_fingerprint(self.vehicle)
        return [make_trial(self.name, i, point, case, fp, record=self.record, trace_every_s=self.trace_every_s)
                for i, (point, case) in enumerate(self.cases())]  # fmt: skip

    @abc.abstractmethod
    def summarise(self, plan: list[Trial], results: dict) -> dict:
        """The study's figures from the trials' results (JSON-ready)."""

    @abc.abstractmethod
    def title(self) -> str:
        """The report's title."""

    @abc.abstractmethod
    def intro(self) -> str:
        """The report's first paragraph: what was flown."""

    @abc.abstractmethod
    def sections(self, plan: list[Trial], results: dict, summary: dict, out_dir: Path) -> list[str]:
        """The report's Markdown sections (writing its plots into ``out_dir``)."""

    @abc.abstractmethod
    def text(self, summary: dict) -> str:
        """The answer in a few lines, for the terminal."""

    @abc.abstractmethod
    def resolved_options(self) -> list[str]:
        """The study's options as they were resolved (defaults filled in), to reproduce the run."""
