"""State estimators for the LQG loop (paper section 4.1, eq. 11-15).

:class:`KalmanEstimator` predicts with the linear hover model
(:mod:`autopilot.estimation.model`) driven by the applied wrench at the
control rate and fuses the sensors at their own rates:

* IMU (100 Hz): the built-in fusion's roll, pitch, yaw and the gyro rates;
* ultrasonic (20 Hz): the slant range, turned into the CG's height with the
  estimated attitude (:func:`~autopilot.estimation.model.height_from_range`);
* position sensor (when used): position and velocity;
* barometer (when used, time-varying filter only): the barometric height,
  whose offset is estimated as a state (:mod:`autopilot.estimation.model`).

Two filters share the model, the validation and the interface:

``kind="steady"``
    Fixed gains, one per measurement group, from ``control.dlqe``
    (:func:`~autopilot.estimation.model.steady_gains`): the paper's LQE.
    The estimator still propagates the covariance of the fixed-gain filter
    (``P- = Phi P Phi^T + Q``, Joseph update with the fixed gain), which is
    the true error covariance of that filter for the model: it gives the
    reported std and the gates' ``S``, and it shows the horizontal position
    growing without bound when nothing measures it.
``kind="time_varying"``
    The Kalman filter of :class:`filterpy.kalman.KalmanFilter`, predicted
    with the model and updated per group with that group's ``H`` and ``R``
    (``K = P H^T S^-1``, Joseph form), its equations compiled.

Cost: on 16 states a numpy call costs more than its arithmetic, and ``Phi``,
``H`` and ``K H`` are mostly zeros; predict, innovation, gate statistics and
update are therefore numba kernels that skip the zeros (about 1.5 us of
arithmetic for a prediction).  They give filterpy's and numpy's results to
rounding (``tests/autopilot/test_estimation_kernels.py``).

Neither pretends to know what it cannot: with only the IMU and the
ultrasonic, horizontal position and velocity are not observable (the paper's
conclusion: the drift "can not be measured with the noisy onboard inertial
sensors") and their std grows; with the position sensor it stays bounded.

A measurement is fused only when valid (:mod:`autopilot.estimation.gating`);
the rest are counted by group and reason.  Yaw innovations are wrapped to
(-pi, pi], and so is the yaw estimate.  When the chi-square gate has rejected
every reading of a group for ``gate_reset_s`` (`DEFAULT_GATE_RESET_S`), the
states that group reads are reset to its next reading (counted as
``"reset"``): a persistent jump (the ground rising under the ultrasonic, a
lost estimate) cannot lock the filter out for good.  The IMU gets 15 ms, the
others 0.5 s: the IMU is the attitude reference, and an unmodelled torque (a
toss, a failing motor) puts the model's attitude off within a sample or two;
blind for 0.5 s at 4 rad/s, the controller would see level flight through
115 degrees of roll.  Both kinds gate on their own
covariance; a fixed-gain filter applies its steady gains to whatever it
accepts, so a large accepted innovation gives the steady filter a larger
velocity kick than the time-varying one (the reset comes before the grown
covariance would let a 0.5 m jump through).

The ground holds the vehicle: a predicted height at or below the
landing-gear height is clamped to it with a 1 cm sigma, a descent to zero,
and the horizontal velocity to zero (a vehicle resting with its rotors
stopped would otherwise fall through the floor in the prediction, and its
height variance would grow without bound, the ultrasonic being below its
minimum range there; and the hover model, which reads a tilt as a horizontal
acceleration, would walk the position estimate metres away in half a
minute on the ground).

Each of these additions to the paper's LQE (and the model's ``dz``, gyro
bias, drag and heading scheduling) is a switch of
:class:`~autopilot.estimation.options.EstimatorOptions` (``options=``):
``PAPER`` turns them all off, leaving eq. 11-15's fixed gains on eq. 16's
model, every valid reading fused and ``P`` fixed at eq. 14's solution (then
the gate, a reset and the ground clamp, when switched on, leave ``P`` alone).

Timing: a reading is fused at the estimator's current time (the latest
prediction), whatever its ``time_s``; with predictions at 500 Hz this is at
most one control period late.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from types import MappingProxyType
from typing import Protocol, runtime_checkable

import numba
import numpy as np

from .gating import ACCEPTED, SATURATED, ChiSquareGate, EstimatorCounters, RejectionCounter
from .options import DEFAULT as DEFAULT_OPTIONS
from .options import EstimatorOptions
from .model import (
    GROUPS,
    YAW,
    EstimatorModel,
    EstimatorNoise,
    height_from_range,
    height_variance,
    steady_gains,
    wrap_angle,
)

__all__ = ["DEFAULT_GATE_RESET_S", "KINDS", "Estimator", "KalmanEstimator", "StateEstimate", "TruthEstimator"]

KINDS = ("steady", "time_varying")
_RESCHEDULE_YAW_RAD = math.radians(0.5)  # re-rotate the model when the heading moved this much
_GYRO_SATURATION = 0.999  # a gyro axis within this fraction of its range is saturated
#: How long the gate may reject every reading of a group before the states it measures are reset to it, s.
#: IMU: the third rejected reading in a row at 100 Hz (one- and two-reading glitches are still rejected).
DEFAULT_GATE_RESET_S = MappingProxyType({"imu": 0.015, "ultrasonic": 0.5, "position": 0.5, "barometer": 0.5})
_GROUND_TOLERANCE_M = 1e-3  # a height estimate this close to the landing-gear height rests on the ground
_GROUND_STD_M = 0.01  # sigma of the height while resting (gear and ground compliance)
_GROUND_SLIDE_STD_M_S = 0.01  # sigma of the horizontal velocity while resting (the legs do not slide)


def _frozen(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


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


def _check_wrench(wrench_applied) -> np.ndarray:
    w = np.asarray(wrench_applied, dtype=float)
    if w.shape != (4,):
        raise ValueError(f"wrench_applied: must have shape (4,) [U, tau_x, tau_y, tau_z], got {w.shape}")
    if not np.isfinite(w).all():
        raise ValueError(f"wrench_applied: must be finite, got {w}")
    return w


def _check_dt(dt_s) -> float:
    if not (isinstance(dt_s, (int, float, np.floating)) and math.isfinite(dt_s) and dt_s > 0):
        raise ValueError(f"dt_s: must be a finite number > 0, got {dt_s!r}")
    return float(dt_s)


_TWO_PI = 2.0 * math.pi
YAW_INDEX = YAW  # (a plain int the kernels can read)


def _two_vectors(a, b, what: str) -> np.ndarray:
    """``a`` and ``b`` (3 each) as one float (6,) measurement; the reading's fields named when they are not."""
    z = np.concatenate((a, b)).astype(float, copy=False)
    if z.shape != (6,):
        raise ValueError(f"readings.{what} must have 3 elements each, got {z.size} in all")
    return z


def _gate_reset_windows(gate_reset_s) -> dict[str, float | None]:
    """``gate_reset_s`` as a window (s, or None: never) per group; the argument checked by name."""

    def window(v, where: str):
        if v is None:
            return None
        if isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"gate_reset_s{where}: must be a finite number > 0 or None, got {v!r}")
        return float(v)

    if gate_reset_s is None or isinstance(gate_reset_s, (int, float)):
        w = window(gate_reset_s, "")
        return dict.fromkeys(GROUPS, w)
    if not isinstance(gate_reset_s, Mapping):
        raise ValueError(f"gate_reset_s: must be a number, a mapping by group or None, got {gate_reset_s!r}")
    unknown = set(gate_reset_s) - set(GROUPS)
    if unknown:
        raise ValueError(f"gate_reset_s: unknown group(s) {sorted(unknown)}, expected some of {GROUPS}")
    out = dict(DEFAULT_GATE_RESET_S)
    out.update({g: window(v, f"[{g!r}]") for g, v in gate_reset_s.items()})
    return out


def _options(options, kind, vertical_disturbance, gyro_bias, yaw_scheduling, nonlinear_prediction):
    """The estimator's :class:`EstimatorOptions`: ``options``, or the default with the old switches applied."""
    legacy = {"kind": kind, "vertical_disturbance": vertical_disturbance, "gyro_bias": gyro_bias,
              "yaw_scheduling": yaw_scheduling, "nonlinear_prediction": nonlinear_prediction}  # fmt: skip
    if options is not None:
        if not isinstance(options, EstimatorOptions):
            raise TypeError(f"options: must be an EstimatorOptions or None, got {type(options).__name__}")
        for name, value in legacy.items():
            if value is not None:
                raise ValueError(f"{name}: give it in options, not beside them")
        return options
    if kind is not None and kind not in KINDS:
        raise ValueError(f"kind: must be one of {KINDS}, got {kind!r}")
    changes = {"time_varying": (kind or "time_varying") == "time_varying", "dz": vertical_disturbance,
               "gyro_bias": gyro_bias, "yaw_scheduling": yaw_scheduling, "thrust_projection": nonlinear_prediction}
    changes = {k: bool(v) for k, v in changes.items() if v is not None}
    return replace(DEFAULT_OPTIONS, **changes)


def _steady_covariance(steady: dict, n: int) -> np.ndarray:
    """Eq. 14's fixed ``P`` (the designs' a-priori ``dlqe`` covariance), inf on the states no group observes.

    Each state takes its block from the fastest group that observes it (the
    slower designs, which lump the faster groups in, give the cross terms).
    """
    p = np.zeros((n, n))
    seen = np.zeros(n, dtype=bool)
    for sg in sorted(steady.values(), key=lambda g: g.period_s, reverse=True):
        p[np.ix_(sg.states, sg.states)] = sg.p_prior
        seen[sg.states] = True
    p[~seen, ~seen] = math.inf
    return p


def _rotated(p: np.ndarray, t: np.ndarray | None) -> np.ndarray:
    """``T P T^T`` of a covariance whose unobserved states have an infinite variance (and no correlations)."""
    if t is None:
        return p
    unseen = np.isinf(np.diag(p))
    finite = p.copy()
    finite[unseen, unseen] = 0.0
    out = t @ finite @ t.T
    out[unseen, unseen] = math.inf
    return out


def _wrap(angle_rad: float) -> float:
    """Scalar :func:`wrap_angle` (cheaper than the numpy one)."""
    return math.pi - (math.pi - float(angle_rad)) % _TWO_PI


# ------------------------------------------------------------ compiled kernels
# On 16 states a numpy call costs more than its arithmetic, and Phi, H and K H
# are mostly zeros: the filter's products are compiled loops that skip them.
_jit = numba.njit(cache=True, nogil=True)


@_jit
def _wrap_nb(angle_rad):
    """:func:`_wrap`, bit for bit (numba's float ``%`` is CPython's: ``fmod`` moved to the divisor's sign)."""
    return math.pi - (math.pi - angle_rad) % _TWO_PI


@_jit
def _rowsparse_matmul(a, b):
    """``a @ b`` (square, C-contiguous), skipping the zeros of ``a`` (contiguous rows of ``b``)."""
    n = b.shape[0]
    out = np.zeros((n, n))
    for i in range(n):
        for k in range(n):
            aik = a[i, k]
            if aik != 0.0:
                for j in range(n):
                    out[i, j] += aik * b[k, j]
    return out


@_jit
def _sandwich(a, p, q):
    """``a @ p @ a.T + q`` (square, C-contiguous), skipping the zeros of ``a``.

    ``W = a (a p)^T = (a p a^T)^T``, so the result is ``W^T + q``: both
    products run along contiguous rows.
    """
    m = _rowsparse_matmul(a, p)
    w = _rowsparse_matmul(a, np.ascontiguousarray(m.T))
    return w.T + q


@_jit
def _solve(s, b):
    """``s^-1 b`` for a small square ``s`` (Gaussian elimination, partial pivoting); ``ok`` False when singular."""
    m = s.shape[0]
    a = s.copy()
    x = b.copy()
    cols = x.shape[1]
    for c in range(m):
        piv = c
        big = abs(a[c, c])
        for r in range(c + 1, m):
            if abs(a[r, c]) > big:
                big = abs(a[r, c])
                piv = r
        if big == 0.0 or not math.isfinite(big):
            return False, x
        if piv != c:
            for j in range(m):
                a[c, j], a[piv, j] = a[piv, j], a[c, j]
            for j in range(cols):
                x[c, j], x[piv, j] = x[piv, j], x[c, j]
        d = a[c, c]
        for r in range(c + 1, m):
            f = a[r, c] / d
            if f != 0.0:
                for j in range(c, m):
                    a[r, j] -= f * a[c, j]
                for j in range(cols):
                    x[r, j] -= f * x[c, j]
    for c in range(m - 1, -1, -1):
        d = a[c, c]
        for j in range(cols):
            acc = x[c, j]
            for k in range(c + 1, m):
                acc -= a[c, k] * x[k, j]
            x[c, j] = acc / d
    return True, x


@_jit
def _predict_kernel(x, p, phi, gamma, qd, w, hover, yaw, propagate):
    """In place: ``x <- Phi x + Gamma (w - hover)`` (yaw wrapped), ``P <- Phi P Phi^T + Q`` when ``propagate``.

    False, and nothing changed, when ``w`` is not finite.
    """
    for j in range(4):
        if not math.isfinite(w[j]):
            return False
    n = x.size
    xo = np.empty(n)
    for i in range(n):
        acc = 0.0
        for k in range(n):
            a = phi[i, k]
            if a != 0.0:
                acc += a * x[k]
        xo[i] = acc
    for i in range(n):
        acc = 0.0
        for j in range(4):
            g = gamma[i, j]
            if g != 0.0:
                acc += g * (w[j] - hover[j])
        x[i] = xo[i] + acc
    x[yaw] = _wrap_nb(x[yaw])
    if propagate:
        p[:, :] = _sandwich(phi, p, qd)
    return True


@_jit
def _innovation_kernel(z, x, p, h, r, wrap_index):
    """Innovation ``nu = z - H x`` (``nu[wrap_index]`` wrapped when >= 0), ``P H^T``, ``S = H P H^T + R``
    and the NIS ``nu^T S^-1 nu`` (inf when ``S`` is singular or the NIS not finite, as :meth:`ChiSquareGate.nis`)."""
    m, n = h.shape
    nu = np.empty(m)
    for a in range(m):
        acc = 0.0
        for k in range(n):
            hk = h[a, k]
            if hk != 0.0:
                acc += hk * x[k]
        nu[a] = z[a] - acc
    if wrap_index >= 0:
        nu[wrap_index] = _wrap_nb(nu[wrap_index])
    pht = np.zeros((n, m))
    for a in range(m):
        for k in range(n):
            hk = h[a, k]
            if hk != 0.0:
                for i in range(n):
                    pht[i, a] += p[i, k] * hk
    s = np.zeros((m, m))
    for a in range(m):
        for k in range(n):
            hk = h[a, k]
            if hk != 0.0:
                for b in range(m):
                    s[a, b] += hk * pht[k, b]
    for a in range(m):
        for b in range(m):
            s[a, b] += r[a, b]
    ok, sol = _solve(s, nu.reshape(m, 1))
    nis = math.inf
    if ok:
        v = 0.0
        for a in range(m):
            v += nu[a] * sol[a, 0]
        if math.isfinite(v):
            nis = v
    return nu, pht, s, nis


@_jit
def _fuse_kernel(x, p, h, r, nu, pht, s, yaw):
    """Kalman update with ``K = P H^T S^-1``: ``x+ = x + K nu`` (yaw wrapped) and the Joseph form
    ``P+ = (I - K H) P (I - K H)^T + K R K^T`` (filterpy's ``KalmanFilter.update``).  ``ok`` False when ``S`` is singular.

    The Joseph form is evaluated as ``T = P - K (H P)``, ``P+ = T - (T H^T - K R) K^T``
    (the same products, grouped so that every loop runs along contiguous rows).
    """
    m, n = h.shape
    hp = np.ascontiguousarray(pht.T)  # H P (P symmetric)
    ok, kt = _solve(s, hp)  # K^T = S^-1 H P (S symmetric)
    if not ok:
        return False, x, p, np.ascontiguousarray(kt.T)
    k = np.ascontiguousarray(kt.T)
    xo = x.copy()
    for i in range(n):
        acc = 0.0
        for a in range(m):
            acc += k[i, a] * nu[a]
        xo[i] += acc
    xo[yaw] = _wrap_nb(xo[yaw])
    t = p.copy()
    for i in range(n):
        for a in range(m):
            kia = k[i, a]
            if kia != 0.0:
                for j in range(n):
                    t[i, j] -= kia * hp[a, j]
    v = np.zeros((n, m))  # T H^T - K R
    for a in range(m):
        for c in range(n):
            hc = h[a, c]
            if hc != 0.0:
                for i in range(n):
                    v[i, a] += t[i, c] * hc
    for i in range(n):
        for a in range(m):
            acc = 0.0
            for b in range(m):
                acc += k[i, b] * r[b, a]
            v[i, a] -= acc
    for i in range(n):
        for a in range(m):
            via = v[i, a]
            if via != 0.0:
                for j in range(n):
                    t[i, j] -= via * kt[a, j]
    return True, xo, t, k


@_jit
def _imu_measurement(euler, gyro, gyro_limit):
    """``z = [euler, gyro]`` and 0, or 1 (not finite), or 2 (a gyro axis at ``gyro_limit``)."""
    z = np.empty(6)
    for i in range(3):
        z[i] = euler[i]
        z[3 + i] = gyro[i]
    for i in range(6):
        if not math.isfinite(z[i]):
            return 1, z
    for i in range(3, 6):
        if abs(z[i]) >= gyro_limit:
            return 2, z
    return 0, z


@_jit
def _group_update(z, x, p, h, r, wrap_index, gate, fuse, nu, k):
    """One measurement group: innovation, gate statistic and (``fuse``) the Kalman update, in place.

    Writes ``nu = z - H x`` (``nu[wrap_index]`` wrapped when >= 0) into
    ``nu`` and returns the NIS ``nu^T S^-1 nu``, ``S = H P H^T + R`` (inf
    when ``S`` is singular or the NIS not finite, as :meth:`ChiSquareGate.nis`).
    When ``fuse`` and ``NIS <= gate``: ``x`` and ``P`` are updated
    (:func:`_fuse_kernel`) and the gain written into ``k`` (n, m).
    """
    nu_, pht, s, nis = _innovation_kernel(z, x, p, h, r, wrap_index)
    nu[:] = nu_
    if fuse and nis <= gate:
        ok, xo, po, ko = _fuse_kernel(x, p, h, r, nu_, pht, s, YAW_INDEX)
        if ok:
            x[:] = xo
            p[:, :] = po
            k[:, :] = ko
    return nis


@_jit
def _joseph_fixed_kernel(p, kh, noise):
    """In place: ``P <- (I - KH) P (I - KH)^T + noise`` for a fixed gain (``noise`` = the summed ``K R K^T``)."""
    n = p.shape[0]
    i_kh = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            i_kh[i, j] = (1.0 if i == j else 0.0) - kh[i, j]
    p[:, :] = _sandwich(i_kh, p, noise)


@_jit
def _estimate_kernel(x, p, dz, bias):
    """One buffer (32,): ``x[:12]``, its std, gyro bias and std (NaN without), ``dz`` and std (NaN without)."""
    out = np.empty(32)
    for i in range(12):
        out[i] = x[i]
        out[12 + i] = math.sqrt(max(p[i, i], 0.0))
    for i in range(3):
        if bias >= 0:
            out[24 + i] = x[bias + i]
            out[27 + i] = math.sqrt(max(p[bias + i, bias + i], 0.0))
        else:
            out[24 + i] = math.nan
            out[27 + i] = math.nan
    if dz >= 0:
        out[30] = x[dz]
        out[31] = math.sqrt(max(p[dz, dz], 0.0))
    else:
        out[30] = math.nan
        out[31] = math.nan
    return out


class _FilterState:
    """The time-varying filter's state: ``x``, ``P`` and the last update's gain ``K``."""

    __slots__ = ("x", "P", "K")

    def __init__(self, n: int):
        self.x = np.zeros(n)
        self.P = np.eye(n)
        self.K = np.zeros((n, 1))


class KalmanEstimator:
    """Kalman estimator of the 12-state (plus ``dz`` and gyro bias) at hover.

    Parameters
    ----------
    vehicle : sim.params.Vehicle
        The model's constants and the sensors' figures and rates.
    rate_hz : float
        Nominal prediction (control) rate; the discretisation for ``1/rate_hz``
        is precomputed, other steps are discretised on first use and cached.
    kind : {"steady", "time_varying"}, optional
        Fixed ``dlqe`` gains, or the time-varying Kalman filter (filterpy's equations).  Default
        ``time_varying``; with ``options``, leave it (and the other switches below) out.
    noise : EstimatorNoise, optional
        Default: :meth:`EstimatorNoise.from_vehicle`.
    position_sensor : bool, optional
        Fuse the position sensor.  Default: ``vehicle.sensors.position.enabled``.
    barometer : bool, optional
        Fuse the barometer (and estimate its offset).  Default:
        ``vehicle.sensors.barometer.enabled``.  Not with ``kind="steady"``.
    gate_probability : float
        Chi-square gate probability of a valid measurement (per group).
    gate_reset_s : float, mapping of str to float or None, or None
        When the gate has rejected every reading of a group for this long,
        s, the states the group measures are reset to the next reading
        (counted as ``"reset"``), so the estimate cannot lock itself out for
        good.  A number applies to every group; a mapping by group (``"imu"``,
        ``"ultrasonic"``, ``"position"``) to those it names, the rest keeping
        `DEFAULT_GATE_RESET_S`.  None: never (a persistent jump is then
        rejected until the covariance has grown enough, and fused with a
        large correction).
    initial_state : array_like (12,), optional
        Default: level, at rest on the ground (``z`` = landing-gear height).
    vertical_disturbance : bool, optional
        Estimate the vertical acceleration disturbance ``dz`` (default True).
    gyro_bias : bool, optional
        Estimate the gyro bias (default True).
    yaw_scheduling : bool, optional
        Rotate the horizontal rows of the model with the estimated heading
        (default True); False keeps the heading-0 model.
    nonlinear_prediction : bool, optional
        Predict position and velocity with the thrust projected by the
        estimated attitude (``R(eta) e3 U/m - g e3``) instead of the hover
        linearisation; the covariance still follows the linear model.  Off
        by default.
    options : EstimatorOptions, optional
        Every addition to the paper's LQE as a switch
        (:mod:`autopilot.estimation.options`); default: built from the
        arguments above, the others on (:data:`~autopilot.estimation.options.DEFAULT`).

    Attributes
    ----------
    kind : str
    model : EstimatorModel
        Matrices, noise and state layout (``model.layout``).
    rates_hz : dict
        The groups fused and their nominal rates (the steady gains' design rates).
    steady : dict of SteadyGain or None
        The steady gains (heading 0), for ``kind="steady"``.
    gate : ChiSquareGate
    """

    def __init__(
        self,
        vehicle,
        rate_hz: float = 500.0,
        kind: str | None = None,
        noise: EstimatorNoise | None = None,
        position_sensor: bool | None = None,
        gate_probability: float = 0.999,
        gate_reset_s: float | Mapping[str, float | None] | None = DEFAULT_GATE_RESET_S,
        initial_state=None,
        vertical_disturbance: bool | None = None,
        gyro_bias: bool | None = None,
        yaw_scheduling: bool | None = None,
        nonlinear_prediction: bool | None = None,
        barometer: bool | None = None,
        options: EstimatorOptions | None = None,
    ):
        options = _options(options, kind, vertical_disturbance, gyro_bias, yaw_scheduling, nonlinear_prediction)
        self.options = options
        kind = options.kind
        if not (isinstance(rate_hz, (int, float)) and math.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"rate_hz: must be a finite number > 0, got {rate_hz!r}")
        self.gate_reset_s = _gate_reset_windows(gate_reset_s if options.gate_reset else None)
        noise = EstimatorNoise.from_vehicle(vehicle) if noise is None else noise
        if not isinstance(noise, EstimatorNoise):
            raise TypeError(f"noise: must be an EstimatorNoise or None, got {type(noise).__name__}")
        self.kind = kind
        self.name = f"kalman_{kind}"
        self.barometer = bool(vehicle.sensors.barometer.enabled if barometer is None else barometer)
        if self.barometer and kind == "steady":
            raise ValueError("barometer: the steady (fixed-gain) filter cannot fuse it; use kind='time_varying'")
        self.model = model = EstimatorModel(vehicle, noise, options.dz, options.gyro_bias, self.barometer,
                                            drag=options.drag)  # fmt: skip
        self.layout = model.layout
        self.position_sensor = bool(vehicle.sensors.position.enabled if position_sensor is None else position_sensor)
        self.gate = ChiSquareGate(gate_probability, max_dim=6)
        self.yaw_scheduling = options.yaw_scheduling
        self.nonlinear_prediction = options.thrust_projection
        self._mass_kg = vehicle.airframe.mass_kg
        self._gravity_m_s2 = vehicle.environment.gravity_m_s2
        s = vehicle.sensors
        self.rates_hz = {"imu": s.imu.rate_hz, "ultrasonic": s.ultrasonic.rate_hz}
        if self.position_sensor:
            self.rates_hz["position"] = s.position.rate_hz
        if self.barometer:
            self.rates_hz["barometer"] = s.barometer.rate_hz
        self._h = {g: model.h(g) for g in GROUPS}
        self._ht = {g: np.ascontiguousarray(h.T) for g, h in self._h.items()}
        self._r = {g: model.r(g) for g in GROUPS}
        self._ultrasonic_var_m2 = noise.ultrasonic_m**2
        self._offset_m = model.offset_below_cg_m
        self._gyro_limit = _GYRO_SATURATION * model.gyro_range_rad_s
        self._ground_z_m = vehicle.airframe.landing_gear_height_m
        self._nominal_dt = 1.0 / rate_hz
        self._disc = {}
        self._discretization(self._nominal_dt)
        self.steady = steady_gains(model, self.rates_hz) if kind == "steady" else None
        self._counter = RejectionCounter(GROUPS)
        self._reset_states = {g: model.reset_states(g) for g in GROUPS}
        self._tv = kind == "time_varying"
        self._nu = {g: np.empty(h.shape[0]) for g, h in self._h.items()}  # innovation and gain buffers
        self._k = {g: np.zeros((self.layout.n, h.shape[0])) for g, h in self._h.items()}
        # the gate's NIS threshold per group (inf: no gate, every valid reading is fused)
        self._gate_threshold = {g: self.gate.threshold(h.shape[0]) if options.gate else math.inf
                                for g, h in self._h.items()}  # fmt: skip
        self._propagate = options.covariance
        self._ground_clamp = options.ground_clamp
        self._fixed_p = None if options.covariance else _steady_covariance(self.steady, self.layout.n)
        self._bias_index = -1 if self.layout.gyro_bias_slice is None else self.layout.gyro_bias_slice.start
        self._dz_index = -1 if self.layout.dz is None else self.layout.dz
        if kind == "time_varying":
            self._kf = _FilterState(self.layout.n)
        self.reset(initial_state)

    # ------------------------------------------------------------ state
    def reset(self, initial_state=None) -> None:
        """Start again from ``initial_state`` (12,) with the initial covariance; counters cleared."""
        self._clipped = False  # the IMU reading being fused has a gyro axis at its range
        x = np.zeros(self.layout.n)
        if initial_state is None:
            x[2] = self._ground_z_m
        else:
            x0 = np.asarray(initial_state, dtype=float)
            if x0.shape not in ((12,), (self.layout.n,)):
                raise ValueError(f"initial_state: must have shape (12,) or ({self.layout.n},), got {x0.shape}")
            if not np.all(np.isfinite(x0)):
                raise ValueError("initial_state: must be finite")
            x[: x0.size] = x0
        x[YAW] = float(wrap_angle(x[YAW]))
        p = np.diag(self.model.initial_std() ** 2) if self._fixed_p is None else self._fixed_p.copy()
        if self.kind == "time_varying":
            self._kf.x = x
            self._kf.P = p
        else:
            self._x, self._p = x, p
        self._time_s = 0.0
        self._counter.reset()
        self._nis = {g: math.nan for g in GROUPS}
        self._nis_view = None
        self._gate_since = {g: None for g in GROUPS}
        self._gate_first_nu = {g: None for g in GROUPS}  # the innovation of a rejected run's first reading
        self._sched_yaw = math.nan
        self._sched_dt = math.nan
        self._schedule(self._nominal_dt)  # the steady gains are needed before the first prediction
        self._estimate = None

    @property
    def x(self) -> np.ndarray:
        """The full state vector (n,): the live array, updated in place by predict and update (copy it to keep it)."""
        return self._kf.x if self.kind == "time_varying" else self._x

    @property
    def covariance(self) -> np.ndarray:
        """The full covariance (n, n): the live array, updated in place by predict and update (copy it to keep it)."""
        return self._kf.P if self.kind == "time_varying" else self._p

    # ------------------------------------------------------------ model
    def _discretization(self, dt_s: float):
        d = self._disc.get(dt_s)
        if d is None:
            if len(self._disc) > 64:  # a free-running caller with jittery dt: keep the cache small
                self._disc = {self._nominal_dt: self._disc[self._nominal_dt]}
            d = self._disc[dt_s] = self.model.discretize(dt_s)
        return d

    def _schedule(self, dt_s: float) -> None:
        """Rotate the model (and the steady gains) to the estimated heading when it moved."""
        yaw = float(self.x[YAW]) if self.yaw_scheduling else 0.0
        if dt_s == self._sched_dt and abs(_wrap(yaw - self._sched_yaw)) < _RESCHEDULE_YAW_RAD:
            return
        phi, gamma, qd = self._discretization(dt_s)
        if yaw == 0.0:
            self._phi, self._gamma, self._qd = phi, gamma, qd
            t = None
        else:
            t = self.model.heading_rotation(yaw)
            self._phi, self._gamma, self._qd = t @ phi @ t.T, t @ gamma, t @ qd @ t.T
        if self._fixed_p is not None:
            self._p[:, :] = _rotated(self._fixed_p, t)
        if self.steady is not None:
            # per group: K, K H and K R K^T (R at level flight; the ultrasonic's is rescaled per reading)
            self._gain, self._kh, self._krk = {}, {}, {}
            for g, sg in self.steady.items():
                k = sg.gain
                if t is not None:
                    k = t @ k
                    if g == "position":
                        k = k @ self.model.measurement_rotation(g, yaw).T
                self._gain[g] = k
                self._kh[g] = k @ self._h[g]
                self._krk[g] = k @ self._r[g] @ k.T
        self._sched_yaw, self._sched_dt = yaw, dt_s

    # ------------------------------------------------------------ predict
    def predict(self, wrench_applied: np.ndarray, dt_s: float) -> None:
        """Advance by ``dt_s`` driven by the applied wrench.

        Parameters
        ----------
        wrench_applied : array_like (4,)
            ``[U (N), tau_x, tau_y, tau_z (N m)]`` the commanded rotor speeds
            produce (``ControlOutput.wrench_applied``), absolute: the hover
            wrench ``[m g, 0, 0, 0]`` is subtracted here.
        dt_s : float
            Time step, s.
        """
        w = wrench_applied
        if type(w) is not np.ndarray or w.dtype != np.float64 or w.shape != (4,):
            w = _check_wrench(w)
        if dt_s != self._sched_dt:  # (the scheduled step was checked when it was scheduled)
            dt_s = _check_dt(dt_s)
        self._schedule(dt_s)
        correction = self._thrust_projection_error(w[0]) if self.nonlinear_prediction else None
        tv = self._tv
        x, p = (self._kf.x, self._kf.P) if tv else (self._x, self._p)
        resting = x[2] <= self._ground_z_m + _GROUND_TOLERANCE_M
        xy = (float(x[0]), float(x[1])) if resting else None
        if not _predict_kernel(x, p, self._phi, self._gamma, self._qd, w, self.model.hover_wrench, YAW,
                               self._propagate):  # fmt: skip
            _check_wrench(w)  # raises: not finite (nothing was changed)
        if correction is not None:
            x[0:3] += 0.5 * dt_s * dt_s * correction
            x[3:6] += dt_s * correction
        if self._ground_clamp and x[2] <= self._ground_z_m + _GROUND_TOLERANCE_M:
            self._on_ground(x, p, xy)
        self._time_s += dt_s
        self._estimate = None

    def _thrust_projection_error(self, thrust_n: float) -> np.ndarray:
        """Nonlinear minus linearised acceleration of the thrust at the estimated attitude, m/s^2 (K0).

        The hover model has ``v' = g (theta cos psi + phi sin psi, ...)`` and
        ``vz' = (U - m g) / m``; the rigid body has ``v' = R(eta) e3 U / m - g e3``.
        At 60 deg of roll the two differ by half the weight: the linear
        prediction then believes the vehicle holds altitude while it falls.
        """
        x = self.x
        phi, theta, psi = float(x[6]), float(x[7]), float(x[8])
        cphi, sphi = math.cos(phi), math.sin(phi)
        cth, sth = math.cos(theta), math.sin(theta)
        cpsi, spsi = math.cos(psi), math.sin(psi)
        a = thrust_n / self._mass_kg
        g = self._gravity_m_s2
        nonlinear = np.array([
            (cphi * sth * cpsi + sphi * spsi) * a,
            (cphi * sth * spsi - sphi * cpsi) * a,
            cphi * cth * a - g,
        ])  # fmt: skip
        linear = np.array([g * (theta * cpsi + phi * spsi), g * (theta * spsi - phi * cpsi), a - g])
        return nonlinear - linear

    def _on_ground(self, x, p, xy: tuple[float, float] | None) -> None:
        """The ground holds the vehicle up (``x`` and ``p`` in place).

        At or below the landing-gear height the estimate rests on the
        ground: ``z`` is the landing-gear height (sigma
        :data:`_GROUND_STD_M`, uncorrelated), it does not descend, and it
        does not slide (horizontal velocity zero, sigma
        :data:`_GROUND_SLIDE_STD_M_S`; the horizontal position ``xy`` it
        had before this prediction, if it rested then too, its variance
        kept and its correlations cut).  Without this, the prediction of a
        vehicle resting with its rotors stopped falls through the floor,
        nothing bounds the height's variance (the ultrasonic is below its
        minimum range there), so the estimate never looks settled before
        take-off; and the hover model turns the IMU's tilt error into a
        horizontal acceleration (thrust equal to the weight, which the
        ground carries now), walking the position estimate away.
        """
        x[2] = self._ground_z_m
        if x[5] < 0.0:
            x[5] = 0.0
        x[3] = x[4] = 0.0
        if xy is not None:
            x[0], x[1] = xy
        if not self._propagate:
            return
        for i, std in ((2, _GROUND_STD_M), (3, _GROUND_SLIDE_STD_M_S), (4, _GROUND_SLIDE_STD_M_S)):
            p[i, :] = 0.0
            p[:, i] = 0.0
            p[i, i] = std**2
        if xy is not None:
            for i in (0, 1):
                var = p[i, i]
                p[i, :] = 0.0
                p[:, i] = 0.0
                p[i, i] = var

    # ------------------------------------------------------------ update
    def _measure_imu(self, reading, x, p):
        """(z, R) of an IMU reading, or a rejection reason.

        A gyro axis at its range (clipped: the rate is at least that) is
        still a measurement, far nearer the truth than a model that did not
        see the torque coming: as PX4 does with clipped IMU data, it is
        fused, with that axis's rate variance widened to the range squared
        (the steady filter's fixed gains take it as they are), and counted
        as ``"saturated"``.
        """
        self._clipped = False
        euler, gyro = reading.euler_rad, reading.gyro_rad_s
        if euler is None or gyro is None:
            return "missing"
        if (type(euler) is np.ndarray and type(gyro) is np.ndarray and euler.shape == (3,) and gyro.shape == (3,)
                and euler.dtype == np.float64 and gyro.dtype == np.float64):  # fmt: skip
            code, z = _imu_measurement(euler, gyro, self._gyro_limit)
            if code == 1:
                return "non_finite"
        else:
            z = _two_vectors(euler, gyro, "imu: euler_rad and gyro_rad_s")
            if not np.isfinite(z).all():
                return "non_finite"
            code = 2 if np.abs(z[3:]).max() >= self._gyro_limit else 0
        if code == 0 or not self.options.gyro_clip:
            self._clipped = code != 0
            return z, self._r["imu"]
        self._clipped = True
        r = self._r["imu"].copy()
        for i in range(3):
            if abs(z[3 + i]) >= self._gyro_limit:
                r[3 + i, 3 + i] = self._gyro_limit**2
        return z, r

    def _measure_ultrasonic(self, reading, x, p):
        rng = reading.range_m
        if rng is None:
            return reading.reason if reading.reason != ACCEPTED else "missing"
        if reading.reason != ACCEPTED:
            return reading.reason
        if not math.isfinite(rng):
            return "non_finite"
        if not self.options.sonar_tilt:  # the range (plus the sensor's offset) taken as the height
            return np.array([rng + self._offset_m]), self._r["ultrasonic"]
        roll, pitch = float(x[6]), float(x[7])
        z = height_from_range(rng, roll, pitch, self._offset_m)
        var = height_variance(rng, roll, pitch, self._offset_m, self._ultrasonic_var_m2, p[6, 6], p[7, 7])
        return np.array([z]), np.array([[var]])

    def _measure_position(self, reading, x, p):
        if not self.position_sensor:
            return "unused"
        pos, vel = reading.position_m, reading.velocity_m_s
        if pos is None or vel is None:
            return "missing"
        z = _two_vectors(pos, vel, "position: position_m and velocity_m_s")
        if not np.isfinite(z).all():
            return "non_finite"
        return z, self._r["position"]

    def _measure_barometer(self, reading, x, p):
        if not self.barometer:
            return "unused"
        alt = reading.altitude_m
        if alt is None:
            return "missing"
        if not math.isfinite(alt):
            return "non_finite"
        return np.array([float(alt)]), self._r["barometer"]

    def _innovation(self, group: str, reading, x, p, fuse: bool):
        """Validate a reading: ``(nu, R)`` when it passes the gate, or the reason it is not fused.

        With ``fuse`` an accepted reading is also fused into ``x`` and ``p``
        (in place, the time-varying filter's update).

        ``"reset"``: the gate had rejected the group for ``gate_reset_s``, and
        the measured states were reset to this reading (:meth:`_reset_to`).
        """
        measured = getattr(self, f"_measure_{group}")(reading, x, p)
        if isinstance(measured, str):
            return measured
        z, r = measured
        nu, k = self._nu[group], self._k[group]
        nis = _group_update(z, x, p, self._h[group], r, 2 if group == "imu" else -1, self._gate_threshold[group],
                            fuse, nu, k)  # fmt: skip
        self._nis[group] = nis
        self._nis_view = None
        if nis <= self._gate_threshold[group]:  # the kernel fused it on the same test
            self._gate_since[group] = None
            if fuse:
                self._kf.K = k
            return nu, r
        since = self._gate_since[group]
        if since is None:
            self._gate_since[group] = self._time_s
            self._gate_first_nu[group] = nu.copy()
            return "gate"
        window = self.gate_reset_s[group]
        if window is None or self._time_s - since < window:
            return "gate"
        self._gate_since[group] = None
        self._reset_to(group, nu, r, (nu - self._gate_first_nu[group]) / (self._time_s - since))
        return "reset"

    def _reset_to(self, group: str, nu: np.ndarray, r: np.ndarray, nu_rate: np.ndarray | None = None) -> None:
        """Take the states ``group`` measures from the measurement itself; re-open the vertical states behind them.

        After a run of gate rejections as long as ``gate_reset_s`` the
        estimate has most likely lost the measurement (an unmodelled push,
        the ground changing height), not the other way round.  Fusing it
        then would be worse than rejecting it: the covariance has grown
        meanwhile, its correlations would turn the jump into a large
        velocity (and ``dz``) correction, and the gate would lock out again.
        So the measured states are set to the measurement (``x += nu`` on
        them: exact, as every row of ``H`` reads one state, plus the gyro
        bias for the rates), their variance to the measurement's and their
        correlations to zero.

        The run also shows that the states driving a measured height were
        wrong: a height measured without its velocity re-opens the vertical
        velocity's variance to at least the square of the innovation's
        growth over the run (``nu_rate``, per s) and its initial variance; a
        measured height or vertical velocity re-opens ``dz``'s to at least
        its initial variance (correlations cut, estimates kept).  Without
        that, a ``dz`` learnt in a steep tilt (the hover model's thrust
        error) and a vertical velocity, both wrong and both confident, made
        the next reading fail the gate again: a height reset every 0.55 s
        and a climb to 5 m after a 50 deg roll
        (``test_a_gate_reset_reopens_the_vertical_channel``).  The other
        states keep their estimate and covariance.
        """
        idx = self._reset_states[group]
        x = self.x.copy()
        x[idx] += nu
        x[YAW] = _wrap(x[YAW])
        if not self._propagate:  # a fixed covariance stays what it is
            self._x = x
            return
        p = self.covariance.copy()
        p[idx, :] = 0.0
        p[:, idx] = 0.0
        p[idx, idx] = np.diag(r)
        measured = idx.tolist()
        initial = self.model.initial_std() ** 2
        reopen = {}  # state index -> variance floor
        if not self.options.reset_reopen:
            pass
        elif 2 in measured and 5 not in measured:
            rate = 0.0 if nu_rate is None else float(nu_rate[measured.index(2)])
            reopen[5] = max(initial[5], rate * rate)
        if self._dz_index >= 0 and (2 in measured or 5 in measured):
            reopen[self._dz_index] = initial[self._dz_index]
        for i, floor in reopen.items():
            var = max(p[i, i], floor)
            p[i, :] = 0.0
            p[:, i] = 0.0
            p[i, i] = var
        if self.kind == "time_varying":
            self._kf.x, self._kf.P = x, p
        else:
            self._x, self._p = x, p

    def update(self, readings) -> None:
        """Fuse what arrived: a :class:`sim.sensors.SensorReadings` (None fields skipped), or None.

        The IMU is fused first, then the ultrasonic (its height uses the
        attitude estimate), then the position sensor, then the barometer.  The time-varying
        filter fuses them one after the other; the steady filter
        simultaneously (all innovations on the same prediction, which is
        what its gains are designed for).
        """
        if readings is None:
            return
        try:
            imu, ultrasonic, position = readings.imu, readings.ultrasonic, readings.position
        except AttributeError:
            raise TypeError(
                f"readings: must be a SensorReadings (fields imu, ultrasonic, position), got {type(readings).__name__}"
            ) from None
        barometer = getattr(readings, "barometer", None)
        if imu is None and ultrasonic is None and position is None and barometer is None:
            return
        present = [(g, r) for g, r in zip(GROUPS, (imu, ultrasonic, position, barometer), strict=True)
                   if r is not None]  # fmt: skip
        self._estimate = None
        if self.kind == "time_varying":
            self._update_sequential(present)
        else:
            self._update_simultaneous(present)

    def _update_sequential(self, present) -> None:
        kf = self._kf
        for group, reading in present:  # (a gate reset replaces kf.x, kf.P)
            result = self._innovation(group, reading, kf.x, kf.P, True)
            self._counter.count(group, result if isinstance(result, str) else self._fused_as(group))

    def _update_simultaneous(self, present) -> None:
        dx = None
        for group, reading in present:  # (a gate reset of one group changes self._x, self._p)
            result = self._innovation(group, reading, self._x, self._p, False)
            if isinstance(result, str):
                self._counter.count(group, result)
                continue
            nu, r = result
            self._counter.count(group, self._fused_as(group))
            krk = self._krk[group]
            if group == "ultrasonic":  # R follows the attitude: rescale K R K^T
                krk = krk * (r[0, 0] / self._r[group][0, 0])
            step = self._gain[group].dot(nu)
            if dx is None:
                dx, kh, noise = step, self._kh[group], krk
            else:
                dx, kh, noise = dx + step, kh + self._kh[group], noise + krk
        if dx is None:
            return
        x = self._x
        x += dx
        x[YAW] = _wrap(x[YAW])
        if self._propagate:  # Joseph form with the fixed gain: P = (I - K H) P (I - K H)^T + K R K^T
            _joseph_fixed_kernel(self._p, kh, noise)

    def _fused_as(self, group: str) -> str:
        """The counter a fused reading goes under: ``"saturated"`` for a clipped IMU reading, else ``"ok"``."""
        return SATURATED if group == "imu" and self._clipped else ACCEPTED

    # ------------------------------------------------------------ output
    def current_x(self) -> np.ndarray:
        """``estimate.x`` (a new read-only (12,) array) without building the whole :attr:`estimate`.

        What a control sample needs; the std, counters and NIS are left for
        whoever asks for :attr:`estimate`.
        """
        x = self.x[:12].copy()
        x.flags.writeable = False
        return x

    @property
    def counters(self) -> EstimatorCounters:
        """Accepted / rejected measurements per group and reason."""
        return self._counter.snapshot()

    @property
    def estimate(self) -> StateEstimate:
        """The current estimate (built once per change)."""
        if self._estimate is None:
            buf = _estimate_kernel(self.x, self.covariance, self._dz_index, self._bias_index)
            buf.setflags(write=False)  # the views below are read-only too
            if self._nis_view is None:
                self._nis_view = MappingProxyType(dict(self._nis))
            self._estimate = StateEstimate(
                self._time_s,
                buf[0:12],  # x
                buf[12:24],  # std
                float(buf[30]),  # vertical disturbance
                float(buf[31]),
                buf[24:27],  # gyro bias
                buf[27:30],
                self._counter.snapshot(),
                self._nis_view,
            )
        return self._estimate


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
        _check_wrench(wrench_applied)
        _check_dt(dt_s)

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
