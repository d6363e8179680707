"""Measurement validation: chi-square innovation gate and rejection counters.

A measurement is fused only when it is valid: present, finite, inside the
sensor's range, and with a normalised innovation squared

``NIS = nu^T S^-1 nu``,  ``S = H P- H^T + R``

below the chi-square quantile of the gate probability for the measurement's
dimension (``scipy.stats.chi2.ppf``, computed once).  For a consistent filter
the NIS of a valid measurement is chi-square distributed, so a gate of
probability 0.999 rejects one valid measurement in a thousand.  A rejected
measurement is counted under its reason and not fused.  While a group is
rejected the covariance of what it measures grows, and ``S`` with it; a
persistent change (the ground rising under the vehicle) would eventually pass
the gate, but the grown correlations would then turn it into a large velocity
correction.  The estimator therefore resets the measured states to the
measurement once the gate has rejected a group for a while
(``KalmanEstimator(gate_reset_s=...)``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np
import scipy.special

__all__ = ["ACCEPTED", "FUSED", "SATURATED", "ChiSquareGate", "EstimatorCounters", "RejectionCounter"]

ACCEPTED = "ok"
#: An IMU reading with a gyro axis at its range, fused with that axis widened (see ``KalmanEstimator``).
SATURATED = "saturated"
#: The outcomes in which the reading was fused.
FUSED = frozenset({ACCEPTED, SATURATED})


class ChiSquareGate:
    """Chi-square gate on the normalised innovation squared.

    Parameters
    ----------
    probability : float
        Probability, in (0, 1), that a valid measurement passes.
    max_dim : int
        Largest measurement dimension to precompute a threshold for.
    """

    def __init__(self, probability: float = 0.999, max_dim: int = 6):
        if not (isinstance(probability, (int, float)) and 0.0 < probability < 1.0):
            raise ValueError(f"probability: must lie in (0, 1), got {probability!r}")
        if not (isinstance(max_dim, int) and max_dim >= 1):
            raise ValueError(f"max_dim: must be an integer >= 1, got {max_dim!r}")
        self.probability = float(probability)
        # scipy.stats.chi2.ppf's own formula (the same to the bit): scipy.stats costs a process ~0.7 s to import
        self._threshold = tuple(float(2.0 * scipy.special.gammaincinv(d / 2, probability)) for d in range(1, max_dim + 1))

    def threshold(self, dim: int) -> float:
        """Gate threshold on the NIS of a ``dim``-dimensional measurement."""
        return self._threshold[dim - 1]

    @staticmethod
    def nis(innovation: np.ndarray, s: np.ndarray) -> float:
        """``nu^T S^-1 nu``; infinite when ``S`` is singular or the result is not finite."""
        try:
            value = float(innovation @ np.linalg.solve(s, innovation))
        except np.linalg.LinAlgError:
            return math.inf
        return value if math.isfinite(value) else math.inf

    def accepts(self, nis: float, dim: int) -> bool:
        """True when ``nis`` passes the gate for a ``dim``-dimensional measurement."""
        return nis <= self._threshold[dim - 1]


@dataclass(frozen=True)
class EstimatorCounters:
    """Accepted and rejected measurements per group and reason (a snapshot).

    ``counts["ultrasonic"]`` is e.g. ``{"ok": 812, "dropout": 17, "gate": 1}``;
    ``"ok"`` counts the fused ones, and ``"saturated"`` the IMU readings fused
    with a gyro axis at its range (widened).  Reasons for not fusing are
    ``"gate"`` (innovation failed the chi-square gate), ``"non_finite"`` (NaN
    or inf in the reading), ``"unused"`` (position
    readings while the estimator does not use the position sensor),
    ``"reset"`` (not fused: the gate had rejected the group for
    ``gate_reset_s`` and the states it reads were reset to this reading), and
    the ultrasonic's own reasons for a missing echo (``"out_of_range"``,
    ``"beyond_cone"``, ``"dropout"``, ...).
    """

    counts: Mapping[str, Mapping[str, int]]

    def __getitem__(self, group: str) -> Mapping[str, int]:
        return self.counts.get(group, MappingProxyType({}))

    def accepted(self, group: str) -> int:
        """Measurements of ``group`` fused (``"ok"`` and ``"saturated"``)."""
        c = self[group]
        return sum(c.get(k, 0) for k in FUSED)

    def rejected(self, group: str, reason: str | None = None) -> int:
        """Measurements of ``group`` not fused (for ``reason``, or for any)."""
        c = self[group]
        if reason is not None:
            return c.get(reason, 0)
        return sum(n for r, n in c.items() if r not in FUSED)


class RejectionCounter:
    """The mutable counts behind :class:`EstimatorCounters`."""

    def __init__(self, groups):
        self._counts = {g: {} for g in groups}
        self._snapshot: EstimatorCounters | None = None

    def count(self, group: str, reason: str) -> None:
        c = self._counts.setdefault(group, {})
        c[reason] = c.get(reason, 0) + 1
        self._snapshot = None

    def snapshot(self) -> EstimatorCounters:
        """The counts now (immutable; the same object until the next :meth:`count` or :meth:`reset`)."""
        if self._snapshot is None:
            self._snapshot = EstimatorCounters(
                MappingProxyType({g: MappingProxyType(dict(c)) for g, c in self._counts.items()})
            )
        return self._snapshot

    def reset(self) -> None:
        for c in self._counts.values():
            c.clear()
        self._snapshot = None
