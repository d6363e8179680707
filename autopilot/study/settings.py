"""What the studies' flights share: one copy of the fields ``roa``, ``ablate``, ``toss`` and ``drift`` compose.

:class:`FlightSettings` is how each trial flies (seeds, length, start
altitude, rates); :class:`RecoverySettings` how a recovery is judged and
where the estimators start (``roa`` and ``ablate``).  The studies check
them in their own ``__post_init__``, naming the command-line option.
"""

from __future__ import annotations

from dataclasses import dataclass

from autopilot.sitl.headless import criterion

__all__ = ["FlightSettings", "RecoverySettings"]


@dataclass(frozen=True)
class FlightSettings:
    """How each trial flies (``--trials-per-point``, ``--seed``, ``--duration``, ``--alt0``, ``--rate``, ``--plant-rate``)."""

    trials_per_point: int = 3
    seed: int = 0
    duration_s: float = 5.0
    alt0_m: float = 2.0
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
