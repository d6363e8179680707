"""What the studies' flights share: one copy of the fields every study composes.

:class:`TrialSettings` is how many trials fly and how (seeds, length, start
altitude; ``cost``, which sweeps the rates itself, uses it alone);
:class:`FlightSettings` adds the rates (``roa``, ``ablate``, ``toss``,
``drift``); :class:`RecoverySettings` how a recovery is judged and
where the estimators start (``roa`` and ``ablate``).  The studies check
them in their own ``__post_init__``, naming the command-line option.
"""

from __future__ import annotations

from dataclasses import dataclass

from autopilot.sitl.headless import criterion

__all__ = ["FlightSettings", "RecoverySettings", "TrialSettings"]


@dataclass(frozen=True)
class TrialSettings:
    """How many trials fly and how long (``--trials-per-point``, ``--seed``, ``--duration``, ``--alt0``)."""

    trials_per_point: int = 3
    seed: int = 0
    duration_s: float = 5.0
    alt0_m: float = 2.0


@dataclass(frozen=True)
class FlightSettings(TrialSettings):
    """:class:`TrialSettings` and the rates (``--rate``, ``--plant-rate``)."""

    control_rate_hz: float = 500.0
    plant_rate_hz: float = 1000.0


@dataclass(frozen=True)
class RecoverySettings:
    """Where the estimators start and what counts as recovered (``--estimator-start``, ``--*tolerance*``)."""

    estimator_starts: tuple[str, ...] = ("truth",)
    attitude_tolerance_deg: float = 2.0
    yaw_tolerance_deg: float = 5.0
    altitude_tolerance_m: float = 0.1

    @property
    def criterion(self) -> str:
        return criterion(self.attitude_tolerance_deg, self.yaw_tolerance_deg, self.altitude_tolerance_m)
