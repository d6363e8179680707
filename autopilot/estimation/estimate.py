"""What an estimator gives and takes: :class:`StateEstimate`, the :class:`Estimator` protocol, their argument checks."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from .gating import EstimatorCounters
from .kernels import estimate_kernel

__all__ = ["Estimator", "StateEstimate", "check_dt", "check_wrench"]


@dataclass(frozen=True, slots=True)
class StateEstimate:
    """One estimate, as the controllers and telemetry see it.

    Attributes
    ----------
    time_s : float
        Time of the estimate (sum of the prediction steps since the start).
    x : ndarray (12,)
        ``[r (m), v (m/s), roll, pitch, yaw (rad), omega (rad/s)]``, K0 z-up, body FLU.
    std : ndarray (12,)
        1-sigma of each, from the filter's covariance.
    vertical_disturbance_m_s2, vertical_disturbance_std_m_s2 : float
        Estimated unmodelled vertical acceleration and its sigma (NaN when not estimated).
    gyro_bias_rad_s, gyro_bias_std_rad_s : ndarray (3,)
        Estimated gyro bias and its sigma (NaN when not estimated).
    counters : EstimatorCounters
        Accepted and rejected measurements per group and reason.
    nis : Mapping[str, float]
        Last normalised innovation squared of each group (NaN before the first).
    """

    time_s: float
    x: np.ndarray
    std: np.ndarray
    vertical_disturbance_m_s2: float
    vertical_disturbance_std_m_s2: float
    gyro_bias_rad_s: np.ndarray
    gyro_bias_std_rad_s: np.ndarray
    counters: EstimatorCounters
    nis: Mapping[str, float]

    @classmethod
    def of_filter(cls, time_s: float, x, p, dz_index: int, bias_index: int, counters, nis) -> StateEstimate:
        """The estimate of a filter's state ``x`` and covariance ``p`` (read-only views of one new buffer)."""
        buf = estimate_kernel(x, p, dz_index, bias_index)
        buf.setflags(write=False)  # the views below are read-only too
        return cls(time_s, buf[0:12], buf[12:24], float(buf[30]), float(buf[31]), buf[24:27], buf[27:30], counters, nis)


@runtime_checkable
class Estimator(Protocol):
    """What the autopilot loop needs from a state estimator."""

    def predict(self, wrench_applied: np.ndarray, dt_s: float) -> None:
        """Advance ``dt_s`` driven by the applied wrench ``[U (N), tau (N m)]`` (absolute)."""
        ...

    def update(self, readings) -> None:
        """Fuse the sensor readings (:class:`sim.sensors.SensorReadings`) that arrived."""
        ...

    @property
    def estimate(self) -> StateEstimate:
        """The current estimate."""
        ...

    def reset(self, initial_state=None) -> None:
        """Start again from ``initial_state`` (12,) with the initial covariance."""
        ...


def check_wrench(wrench_applied) -> np.ndarray:
    w = np.asarray(wrench_applied, dtype=float)
    if w.shape != (4,):
        raise ValueError(f"wrench_applied: must have shape (4,) [U, tau_x, tau_y, tau_z], got {w.shape}")
    if not np.isfinite(w).all():
        raise ValueError(f"wrench_applied: must be finite, got {w}")
    return w


def check_dt(dt_s) -> float:
    if not (isinstance(dt_s, (int, float, np.floating)) and math.isfinite(dt_s) and dt_s > 0):
        raise ValueError(f"dt_s: must be a finite number > 0, got {dt_s!r}")
    return float(dt_s)
