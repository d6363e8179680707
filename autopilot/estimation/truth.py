"""The simulator's true state as the estimate (``--estimator truth``)."""

from __future__ import annotations

import math
from types import MappingProxyType

import numpy as np

from .estimate import StateEstimate, check_dt, check_wrench
from .gating import ACCEPTED, RejectionCounter
from .model import GROUPS

__all__ = ["TruthEstimator"]


def _frozen(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


class TruthEstimator:
    """Passes the simulator's true state through (``--estimator truth``).

    Call :meth:`observe_truth` with each :class:`sim.plant.Truth`; ``predict``
    only advances the clock, ``update`` counts what arrived (as ``"ok"``) and
    fuses nothing.  ``std`` is zero.
    """

    name = "truth"

    def __init__(self, initial_state=None):
        self.reset(initial_state)

    def reset(self, initial_state=None) -> None:
        """Start again from ``initial_state`` (12,), zeros if None."""
        x = np.zeros(12) if initial_state is None else np.asarray(initial_state, dtype=float)
        if x.shape != (12,) or not np.all(np.isfinite(x)):
            raise ValueError(f"initial_state: must be 12 finite numbers, got shape {x.shape}")
        self._x = x.copy()
        self._time_s = 0.0
        self._counter = RejectionCounter(GROUPS)
        self._estimate = None

    def observe_truth(self, truth) -> None:
        """Take the true state of a :class:`sim.plant.Truth`."""
        x = truth.euler_state()
        if x.shape != (12,) or not np.all(np.isfinite(x)):
            raise ValueError("truth: its euler_state() must be 12 finite numbers")
        self._x = x
        self._time_s = float(truth.time_s)
        self._estimate = None

    def predict(self, wrench_applied: np.ndarray, dt_s: float) -> None:
        """Check the arguments; the truth needs no prediction."""
        check_wrench(wrench_applied)
        check_dt(dt_s)

    def update(self, readings) -> None:
        """Count the readings that arrived; nothing is fused."""
        if readings is None:
            return
        for group in GROUPS:
            if getattr(readings, group, None) is not None:
                self._counter.count(group, ACCEPTED)
        self._estimate = None

    def current_x(self) -> np.ndarray:
        """``estimate.x`` (a new read-only (12,) array) without building the whole :attr:`estimate`."""
        x = self._x.copy()
        x.flags.writeable = False
        return x

    @property
    def estimate(self) -> StateEstimate:
        """The true state, zero std."""
        if self._estimate is None:
            nan3 = _frozen(np.full(3, math.nan))
            self._estimate = StateEstimate(
                time_s=self._time_s,
                x=_frozen(self._x),
                std=_frozen(np.zeros(12)),
                vertical_disturbance_m_s2=math.nan,
                vertical_disturbance_std_m_s2=math.nan,
                gyro_bias_rad_s=nan3,
                gyro_bias_std_rad_s=nan3,
                counters=self._counter.snapshot(),
                nis=MappingProxyType({g: math.nan for g in GROUPS}),
            )
        return self._estimate
