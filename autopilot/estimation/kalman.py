"""State estimators for the LQG loop (paper section 4.1, eq. 11-15).

:class:`KalmanEstimator` predicts with the linear hover model
(:mod:`autopilot.estimation.model`) driven by the applied wrench at the
control rate and fuses the sensors at their own rates:

* IMU (100 Hz): the built-in fusion's roll, pitch, yaw and the gyro rates;
* ultrasonic (20 Hz): the slant range, turned into the CG's height with the
  estimated attitude (:func:`~autopilot.estimation.model.height_from_range`);
* position sensor (when used): position and velocity.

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
    A :class:`filterpy.kalman.KalmanFilter`, predicted with the model and
    updated per group with that group's ``H`` and ``R``.

Neither pretends to know what it cannot: with only the IMU and the
ultrasonic, horizontal position and velocity are not observable (the paper's
conclusion: the drift "can not be measured with the noisy onboard inertial
sensors") and their std grows; with the position sensor it stays bounded.

A measurement is fused only when valid (:mod:`autopilot.estimation.gating`);
the rest are counted by group and reason.  Yaw innovations are wrapped to
(-pi, pi], and so is the yaw estimate.  When the chi-square gate has rejected
every reading of a group for ``gate_reset_s`` (default 0.5 s), the states
that group reads are reset to its next reading (counted as ``"reset"``): a
persistent jump (the ground rising under the ultrasonic, a lost estimate)
cannot lock the filter out for good.  Both kinds gate on their own
covariance; a fixed-gain filter applies its steady gains to whatever it
accepts, so a large accepted innovation gives the steady filter a larger
velocity kick than the time-varying one (the reset comes before the grown
covariance would let a 0.5 m jump through).

The ground holds the vehicle: a predicted height at or below the
landing-gear height is clamped to it with a 1 cm sigma, and a descent to
zero (a vehicle resting with its rotors stopped would otherwise fall through
the floor in the prediction, and its height variance would grow without
bound, the ultrasonic being below its minimum range there).

Timing: a reading is fused at the estimator's current time (the latest
prediction), whatever its ``time_s``; with predictions at 500 Hz this is at
most one control period late.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Protocol, runtime_checkable

import numpy as np

from .gating import ACCEPTED, ChiSquareGate, EstimatorCounters, RejectionCounter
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

__all__ = ["KINDS", "Estimator", "KalmanEstimator", "StateEstimate", "TruthEstimator"]

KINDS = ("steady", "time_varying")
_RESCHEDULE_YAW_RAD = math.radians(0.5)  # re-rotate the model when the heading moved this much
_GYRO_SATURATION = 0.999  # a gyro axis within this fraction of its range is saturated
_GROUND_TOLERANCE_M = 1e-3  # a height estimate this close to the landing-gear height rests on the ground
_GROUND_STD_M = 0.01  # sigma of the height while resting (gear and ground compliance)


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


def _wrap(angle_rad: float) -> float:
    """Scalar :func:`wrap_angle` (cheaper than the numpy one)."""
    return math.pi - (math.pi - float(angle_rad)) % _TWO_PI


class KalmanEstimator:
    """Kalman estimator of the 12-state (plus ``dz`` and gyro bias) at hover.

    Parameters
    ----------
    vehicle : sim.params.Vehicle
        The model's constants and the sensors' figures and rates.
    rate_hz : float
        Nominal prediction (control) rate; the discretisation for ``1/rate_hz``
        is precomputed, other steps are discretised on first use and cached.
    kind : {"steady", "time_varying"}
        Fixed ``dlqe`` gains, or a time-varying filterpy Kalman filter.
    noise : EstimatorNoise, optional
        Default: :meth:`EstimatorNoise.from_vehicle`.
    position_sensor : bool, optional
        Fuse the position sensor.  Default: ``vehicle.sensors.position.enabled``.
    gate_probability : float
        Chi-square gate probability of a valid measurement (per group).
    gate_reset_s : float or None
        When the gate has rejected every reading of a group for this long,
        the states the group measures are reset to the next reading (counted
        as ``"reset"``), so the estimate cannot lock itself out for good.
        None: never (a persistent jump is then rejected until the covariance
        has grown enough, and fused with a large correction).
    initial_state : array_like (12,), optional
        Default: level, at rest on the ground (``z`` = landing-gear height).
    vertical_disturbance : bool
        Estimate the vertical acceleration disturbance ``dz`` (default True).
    gyro_bias : bool
        Estimate the gyro bias (default True).
    yaw_scheduling : bool
        Rotate the horizontal rows of the model with the estimated heading
        (default True); False keeps the heading-0 model.
    nonlinear_prediction : bool
        Predict position and velocity with the thrust projected by the
        estimated attitude (``R(eta) e3 U/m - g e3``) instead of the hover
        linearisation; the covariance still follows the linear model.  Off
        by default: the paper's LQG estimator is the linear one.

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
        kind: str = "time_varying",
        noise: EstimatorNoise | None = None,
        position_sensor: bool | None = None,
        gate_probability: float = 0.999,
        gate_reset_s: float | None = 0.5,
        initial_state=None,
        vertical_disturbance: bool = True,
        gyro_bias: bool = True,
        yaw_scheduling: bool = True,
        nonlinear_prediction: bool = False,
    ):
        if kind not in KINDS:
            raise ValueError(f"kind: must be one of {KINDS}, got {kind!r}")
        if not (isinstance(rate_hz, (int, float)) and math.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"rate_hz: must be a finite number > 0, got {rate_hz!r}")
        if gate_reset_s is not None and not (
            isinstance(gate_reset_s, (int, float)) and math.isfinite(gate_reset_s) and gate_reset_s > 0
        ):
            raise ValueError(f"gate_reset_s: must be a finite number > 0 or None, got {gate_reset_s!r}")
        self.gate_reset_s = None if gate_reset_s is None else float(gate_reset_s)
        noise = EstimatorNoise.from_vehicle(vehicle) if noise is None else noise
        if not isinstance(noise, EstimatorNoise):
            raise TypeError(f"noise: must be an EstimatorNoise or None, got {type(noise).__name__}")
        self.kind = kind
        self.name = f"kalman_{kind}"
        self.model = model = EstimatorModel(vehicle, noise, vertical_disturbance, gyro_bias)
        self.layout = model.layout
        self.position_sensor = bool(vehicle.sensors.position.enabled if position_sensor is None else position_sensor)
        self.gate = ChiSquareGate(gate_probability, max_dim=6)
        self.yaw_scheduling = bool(yaw_scheduling)
        self.nonlinear_prediction = bool(nonlinear_prediction)
        self._mass_kg = vehicle.airframe.mass_kg
        self._gravity_m_s2 = vehicle.environment.gravity_m_s2
        s = vehicle.sensors
        self.rates_hz = {"imu": s.imu.rate_hz, "ultrasonic": s.ultrasonic.rate_hz}
        if self.position_sensor:
            self.rates_hz["position"] = s.position.rate_hz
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
        self._eye = np.eye(self.layout.n)
        self._reset_states = {g: model.reset_states(g) for g in GROUPS}
        if kind == "time_varying":
            from filterpy.kalman import KalmanFilter

            self._kf = KalmanFilter(dim_x=self.layout.n, dim_z=6)
        self.reset(initial_state)

    # ------------------------------------------------------------ state
    def reset(self, initial_state=None) -> None:
        """Start again from ``initial_state`` (12,) with the initial covariance; counters cleared."""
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
        p = np.diag(self.model.initial_std() ** 2)
        if self.kind == "time_varying":
            self._kf.x = x
            self._kf.P = p
        else:
            self._x, self._p = x, p
        self._time_s = 0.0
        self._counter.reset()
        self._nis = {g: math.nan for g in GROUPS}
        self._gate_since = {g: None for g in GROUPS}
        self._sched_yaw = math.nan
        self._sched_dt = math.nan
        self._schedule(self._nominal_dt)  # the steady gains are needed before the first prediction
        self._estimate = None

    @property
    def x(self) -> np.ndarray:
        """The full state vector (n,) (a view: do not modify)."""
        return self._kf.x if self.kind == "time_varying" else self._x

    @property
    def covariance(self) -> np.ndarray:
        """The full covariance (n, n) (a view: do not modify)."""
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
        self._phi_t = np.ascontiguousarray(self._phi.T)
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
        w = _check_wrench(wrench_applied)
        u = w - self.model.hover_wrench
        dt_s = _check_dt(dt_s)
        self._schedule(dt_s)
        correction = self._thrust_projection_error(w[0]) if self.nonlinear_prediction else None
        if self.kind == "time_varying":
            kf = self._kf
            kf.predict(u=u, B=self._gamma, F=self._phi, Q=self._qd)
            if correction is not None:
                kf.x[0:3] += 0.5 * dt_s * dt_s * correction
                kf.x[3:6] += dt_s * correction
            kf.x[YAW] = _wrap(kf.x[YAW])
            if kf.x[2] <= self._ground_z_m + _GROUND_TOLERANCE_M:
                kf.P = self._on_ground(kf.x, kf.P)
        else:
            phi = self._phi
            x = phi.dot(self._x)
            x += self._gamma.dot(u)
            if correction is not None:
                x[0:3] += 0.5 * dt_s * dt_s * correction
                x[3:6] += dt_s * correction
            x[YAW] = _wrap(x[YAW])
            p = phi.dot(self._p).dot(self._phi_t)
            p += self._qd
            if x[2] <= self._ground_z_m + _GROUND_TOLERANCE_M:
                p = self._on_ground(x, p)
            self._x, self._p = x, p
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

    def _on_ground(self, x, p) -> np.ndarray:
        """The ground holds the vehicle up (``x`` in place; returns the new covariance).

        At or below the landing-gear height the estimate rests on the
        ground: ``z`` is the landing-gear height (sigma
        :data:`_GROUND_STD_M`, uncorrelated) and it does not descend.
        Without this, the prediction of a vehicle resting with its rotors
        stopped falls through the floor, and nothing bounds the height's
        variance (the ultrasonic is below its minimum range there), so the
        estimate never looks settled before take-off.
        """
        x[2] = self._ground_z_m
        if x[5] < 0.0:
            x[5] = 0.0
        p = p.copy()
        p[2, :] = 0.0
        p[:, 2] = 0.0
        p[2, 2] = _GROUND_STD_M**2
        return p

    # ------------------------------------------------------------ update
    def _measure_imu(self, reading, x, p):
        """(z, R) of an IMU reading, or a rejection reason."""
        euler, gyro = reading.euler_rad, reading.gyro_rad_s
        if euler is None or gyro is None:
            return "missing"
        z = np.concatenate((euler, gyro)).astype(float, copy=False)
        if z.shape != (6,):
            raise ValueError(f"readings.imu: euler_rad and gyro_rad_s must have 3 elements each, got {z.size} in all")
        if not np.isfinite(z).all():
            return "non_finite"
        if np.abs(z[3:]).max() >= self._gyro_limit:
            return "saturated"
        return z, self._r["imu"]

    def _measure_ultrasonic(self, reading, x, p):
        rng = reading.range_m
        if rng is None:
            return reading.reason if reading.reason != ACCEPTED else "missing"
        if reading.reason != ACCEPTED:
            return reading.reason
        if not math.isfinite(rng):
            return "non_finite"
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
        z = np.concatenate((pos, vel)).astype(float, copy=False)
        if z.shape != (6,):
            raise ValueError(
                f"readings.position: position_m and velocity_m_s must have 3 elements each, got {z.size} in all"
            )
        if not np.isfinite(z).all():
            return "non_finite"
        return z, self._r["position"]

    def _innovation(self, group: str, reading, x, p):
        """Validate a reading: ``(nu, R)`` to fuse, or the reason it is not fused.

        ``"reset"``: the gate had rejected the group for ``gate_reset_s``, and
        the measured states were reset to this reading (:meth:`_reset_to`).
        """
        measured = getattr(self, f"_measure_{group}")(reading, x, p)
        if isinstance(measured, str):
            return measured
        z, r = measured
        h, ht = self._h[group], self._ht[group]
        nu = z - h.dot(x)
        if group == "imu":
            nu[2] = _wrap(nu[2])
        s = h.dot(p).dot(ht)
        s += r
        nis = self.gate.nis(nu, s)
        self._nis[group] = nis
        if self.gate.accepts(nis, nu.size):
            self._gate_since[group] = None
            return nu, r
        since = self._gate_since[group]
        if since is None:
            self._gate_since[group] = self._time_s
            return "gate"
        if self.gate_reset_s is None or self._time_s - since < self.gate_reset_s:
            return "gate"
        self._gate_since[group] = None
        self._reset_to(group, nu, r)
        return "reset"

    def _reset_to(self, group: str, nu: np.ndarray, r: np.ndarray) -> None:
        """Take the states ``group`` measures from the measurement itself.

        After a run of gate rejections as long as ``gate_reset_s`` the
        estimate has most likely lost the measurement (an unmodelled push,
        the ground changing height), not the other way round.  Fusing it
        then would be worse than rejecting it: the covariance has grown
        meanwhile, its correlations would turn the jump into a large
        velocity (and ``dz``) correction, and the gate would lock out again.
        So the measured states are set to the measurement (``x += nu`` on
        them: exact, as every row of ``H`` reads one state, plus the gyro
        bias for the rates), their variance to the measurement's and their
        correlations to zero; the other states keep their estimate.
        """
        idx = self._reset_states[group]
        x = self.x.copy()
        x[idx] += nu
        x[YAW] = _wrap(x[YAW])
        p = self.covariance.copy()
        p[idx, :] = 0.0
        p[:, idx] = 0.0
        p[idx, idx] = np.diag(r)
        if self.kind == "time_varying":
            self._kf.x, self._kf.P = x, p
        else:
            self._x, self._p = x, p

    def update(self, readings) -> None:
        """Fuse what arrived: a :class:`sim.sensors.SensorReadings` (None fields skipped), or None.

        The IMU is fused first, then the ultrasonic (its height uses the
        attitude estimate), then the position sensor.  The time-varying
        filter fuses them one after the other; the steady filter
        simultaneously (all innovations on the same prediction, which is
        what its gains are designed for).
        """
        if readings is None:
            return
        present = []
        for group in GROUPS:
            try:
                reading = getattr(readings, group)
            except AttributeError:
                raise TypeError(
                    f"readings: must be a SensorReadings (fields imu, ultrasonic, position), got {type(readings).__name__}"
                ) from None
            if reading is not None:
                present.append((group, reading))
        if not present:
            return
        self._estimate = None
        if self.kind == "time_varying":
            self._update_sequential(present)
        else:
            self._update_simultaneous(present)

    def _update_sequential(self, present) -> None:
        kf = self._kf
        for group, reading in present:
            result = self._innovation(group, reading, kf.x, kf.P)
            if isinstance(result, str):
                self._counter.count(group, result)
                continue
            nu, r = result
            h = self._h[group]
            # filterpy forms nu = z - H x itself: hand it H x + nu, so the yaw innovation stays wrapped
            kf.update(h.dot(kf.x) + nu, R=r, H=h)
            kf.x[YAW] = _wrap(kf.x[YAW])
            self._counter.count(group, ACCEPTED)

    def _update_simultaneous(self, present) -> None:
        dx = None
        for group, reading in present:  # (a gate reset of one group changes self._x, self._p)
            result = self._innovation(group, reading, self._x, self._p)
            if isinstance(result, str):
                self._counter.count(group, result)
                continue
            nu, r = result
            self._counter.count(group, ACCEPTED)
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
        x = self._x + dx
        x[YAW] = _wrap(x[YAW])
        # Joseph form with the fixed gain: P = (I - K H) P (I - K H)^T + K R K^T
        i_kh = self._eye - kh
        p = i_kh.dot(self._p).dot(i_kh.T)
        p += noise
        self._x, self._p = x, p

    # ------------------------------------------------------------ output
    @property
    def counters(self) -> EstimatorCounters:
        """Accepted / rejected measurements per group and reason."""
        return self._counter.snapshot()

    @property
    def estimate(self) -> StateEstimate:
        """The current estimate (built once per change)."""
        if self._estimate is None:
            x, p = self.x, self.covariance
            std = np.sqrt(np.maximum(np.diag(p), 0.0))
            lay = self.layout
            if lay.dz is not None:
                dz, dz_std = float(x[lay.dz]), float(std[lay.dz])
            else:
                dz, dz_std = math.nan, math.nan
            if lay.gyro_bias_slice is not None:
                b, b_std = x[lay.gyro_bias_slice], std[lay.gyro_bias_slice]
            else:
                b = b_std = np.full(3, math.nan)
            self._estimate = StateEstimate(
                time_s=self._time_s,
                x=_frozen(x[:12]),
                std=_frozen(std[:12]),
                vertical_disturbance_m_s2=dz,
                vertical_disturbance_std_m_s2=dz_std,
                gyro_bias_rad_s=_frozen(b),
                gyro_bias_std_rad_s=_frozen(b_std),
                counters=self._counter.snapshot(),
                nis=MappingProxyType(dict(self._nis)),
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
