"""State estimation for the LQG loop (paper section 4.1, eq. 11-15).

:class:`KalmanEstimator` (steady-state ``dlqe`` gains or a time-varying
Kalman filter, filterpy's equations compiled) and :class:`TruthEstimator`, behind the
:class:`Estimator` protocol; see :mod:`autopilot.estimation.kalman`.
"""

from .gating import ChiSquareGate, EstimatorCounters
from .kalman import DEFAULT_GATE_RESET_S, KINDS, Estimator, KalmanEstimator, StateEstimate, TruthEstimator
from .model import GROUPS, EstimatorModel, EstimatorNoise, SteadyGain, height_from_range, steady_gains, wrap_angle

__all__ = [
    "DEFAULT_GATE_RESET_S",
    "KINDS",
    "ChiSquareGate",
    "Estimator",
    "EstimatorCounters",
    "EstimatorModel",
    "EstimatorNoise",
    "GROUPS",
    "KalmanEstimator",
    "StateEstimate",
    "SteadyGain",
    "TruthEstimator",
    "height_from_range",
    "steady_gains",
    "wrap_angle",
]
