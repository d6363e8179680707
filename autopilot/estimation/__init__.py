"""State estimation for the LQG loop (paper section 4.1, eq. 11-15).

:class:`KalmanEstimator` (steady-state ``dlqe`` gains or a time-varying
Kalman filter, filterpy's equations compiled) and :class:`TruthEstimator`, behind the
:class:`Estimator` protocol; see :mod:`autopilot.estimation.kalman`.  Which additions to the paper's
filter are on: :class:`EstimatorOptions` (:mod:`autopilot.estimation.options`).
"""

from .gating import ChiSquareGate, EstimatorCounters
from .kalman import DEFAULT_GATE_RESET_S, KINDS, Estimator, KalmanEstimator, StateEstimate, TruthEstimator
from .options import DEFAULT, PAPER, PRESETS, SWITCHES, EstimatorOptions, parse_estimator
from .model import GROUPS, EstimatorModel, EstimatorNoise, SteadyGain, height_from_range, steady_gains, wrap_angle

__all__ = [
    "DEFAULT",
    "DEFAULT_GATE_RESET_S",
    "KINDS",
    "ChiSquareGate",
    "Estimator",
    "EstimatorCounters",
    "EstimatorModel",
    "EstimatorNoise",
    "EstimatorOptions",
    "GROUPS",
    "KalmanEstimator",
    "PAPER",
    "PRESETS",
    "SWITCHES",
    "StateEstimate",
    "SteadyGain",
    "TruthEstimator",
    "height_from_range",
    "parse_estimator",
    "steady_gains",
    "wrap_angle",
]
