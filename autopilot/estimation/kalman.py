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

This module holds the filter's steps and state; each concern beside it has
its module: the compiled products (:mod:`~autopilot.estimation.kernels`), the
compiled prediction and IMU update on a packed buffer (:mod:`~autopilot.estimation.compiled`,
``compiled=False`` the reference path),
the heading-scheduled model (:mod:`~autopilot.estimation.prediction`), each
sensor's measurement (:mod:`~autopilot.estimation.measurements`), the gate
resets (:mod:`~autopilot.estimation.gate_reset`), the ground-rest clamp
(:mod:`~autopilot.estimation.ground`); the estimate and the protocol are in
:mod:`~autopilot.estimation.estimate`, the truth pass-through in
:mod:`~autopilot.estimation.truth`.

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
minute on the ground).  On the measured thrust (``accel_thrust``) the ground
also holds the vertical velocity at zero and ``dz`` still while the
prediction does not lift the vehicle (:func:`~autopilot.estimation.ground.hold_on_ground`).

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
from dataclasses import replace
from types import MappingProxyType

import numpy as np

from .compiled import (GROUND_HELD, MEASURED_THRUST, NEED_SCHEDULE, OK, CompiledGroups, PackedFilter, PackedImu,
                       builds_compiled, predict_step)
from .estimate import Estimator, StateEstimate, check_dt, check_wrench
from .fusion import ReadingFusion
from .gate_reset import DEFAULT_GATE_RESET_S, GateResets, gate_reset_windows
from .gating import ChiSquareGate, EstimatorCounters, RejectionCounter
from .ground import hold_on_ground, resting
from .kernels import predict_kernel
from .measurements import SensorMeasurements
from .model import GROUPS, YAW, EstimatorModel, EstimatorNoise, steady_gains, wrap_angle
from .options import DEFAULT as DEFAULT_OPTIONS
from .options import EstimatorOptions
from .prediction import Prediction, steady_covariance
from .truth import TruthEstimator

__all__ = ["DEFAULT_GATE_RESET_S", "KINDS", "Estimator", "KalmanEstimator", "StateEstimate", "TruthEstimator"]

KINDS = ("steady", "time_varying")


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


class _FilterState:
    """The filter's state: ``x``, ``P`` and (time-varying) the last update's gain ``K``; the reference path's."""

    __slots__ = ("x", "P", "K")

    def __init__(self, n: int):
        self.x = np.zeros(n)
        self.P = np.eye(n)
        self.K = np.zeros((n, 1))


class KalmanEstimator(ReadingFusion):
    """Kalman estimator of the 12-state (plus ``dz`` and gyro bias) at hover.

    Prediction, scheduling and the estimate here; the readings' gate, update and counting in
    :class:`~autopilot.estimation.fusion.ReadingFusion`.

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
    vertical_disturbance, gyro_bias, yaw_scheduling, nonlinear_prediction : bool, optional
        The older names of the ``dz``, ``gyro_bias``, ``yaw_scheduling`` and
        ``thrust_projection`` switches of ``options`` (default: those of
        :data:`~autopilot.estimation.options.DEFAULT`).
    options : EstimatorOptions, optional
        Every addition to the paper's LQE as a switch
        (:mod:`autopilot.estimation.options`); default: built from the
        arguments above, the others on (:data:`~autopilot.estimation.options.DEFAULT`).
    compiled : bool
        Predict in one compiled call on a preallocated buffer (:mod:`~autopilot.estimation.compiled`,
        the default); False: the reference path, the oracle it is tested and benchmarked against
        (also inside :func:`~autopilot.estimation.compiled.reference_estimators`).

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
        *,
        compiled: bool = True,
    ):
        options = _options(options, kind, vertical_disturbance, gyro_bias, yaw_scheduling, nonlinear_prediction)
        self.options = options
        kind = options.kind
        if not (isinstance(rate_hz, (int, float)) and math.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"rate_hz: must be a finite number > 0, got {rate_hz!r}")
        self.gate_reset_s = gate_reset_windows(gate_reset_s if options.gate_reset else None)
        noise = EstimatorNoise.from_vehicle(vehicle) if noise is None else noise
        if not isinstance(noise, EstimatorNoise):
            raise TypeError(f"noise: must be an EstimatorNoise or None, got {type(noise).__name__}")
        self.kind = kind
        self.name = f"kalman_{kind}"
        self.barometer = bool(vehicle.sensors.barometer.enabled if barometer is None else barometer)
        if self.barometer and kind == "steady":
            raise ValueError("barometer: the steady (fixed-gain) filter cannot fuse it; use kind='time_varying'")
        self.model = model = EstimatorModel(vehicle, noise, options.dz, options.gyro_bias, self.barometer,
                                            drag=options.drag, vertical_drag=not options.accel_thrust)  # fmt: skip
        self.layout = model.layout
        self.position_sensor = bool(vehicle.sensors.position.enabled if position_sensor is None else position_sensor)
        self.gate = ChiSquareGate(gate_probability, max_dim=6)
        self.yaw_scheduling = options.yaw_scheduling
        self.nonlinear_prediction = options.thrust_projection
        s = vehicle.sensors
        self.rates_hz = {"imu": s.imu.rate_hz, "ultrasonic": s.ultrasonic.rate_hz}
        if self.position_sensor:
            self.rates_hz["position"] = s.position.rate_hz
        if self.barometer:
            self.rates_hz["barometer"] = s.barometer.rate_hz
        self._h = {g: model.h(g) for g in GROUPS}
        self._r = {g: model.r(g) for g in GROUPS}
        self._measurements = SensorMeasurements(model, noise, self._r, options, self.position_sensor, self.barometer)
        self._measure = {g: getattr(self._measurements, g) for g in GROUPS}
        self._ground_z_m = vehicle.airframe.landing_gear_height_m
        self._mass_kg = vehicle.airframe.mass_kg
        self.steady = steady_gains(model, self.rates_hz) if kind == "steady" else None
        self._counter = RejectionCounter(GROUPS)
        self._nu = {g: np.empty(h.shape[0]) for g, h in self._h.items()}  # innovation and gain buffers
        self._k = {g: np.zeros((self.layout.n, h.shape[0])) for g, h in self._h.items()}
        # the gate's NIS threshold per group (inf: no gate, every valid reading is fused)
        self._gate_threshold = {g: self.gate.threshold(h.shape[0]) if options.gate else math.inf
                                for g, h in self._h.items()}  # fmt: skip
        self._propagate = options.covariance
        self._ground_clamp = options.ground_clamp
        self._fixed_p = None if options.covariance else steady_covariance(self.steady, self.layout.n)
        self._prediction = Prediction(model, rate_hz, self.steady, self._h, self._r, self._fixed_p,
                                      vehicle.airframe.mass_kg, vehicle.environment.gravity_m_s2)  # fmt: skip
        self._bias_index = -1 if self.layout.gyro_bias_slice is None else self.layout.gyro_bias_slice.start
        self._dz_index = -1 if self.layout.dz is None else self.layout.dz
        self._resets = GateResets(self.gate_reset_s, model, self._dz_index, options.reset_reopen)
        if not isinstance(compiled, bool):
            raise TypeError(f"compiled: must be a bool, got {compiled!r}")
        self.compiled = compiled and builds_compiled()
        self._accel_thrust = options.accel_thrust
        self._measured_thrust_n: float | None = None  # mass x the last IMU reading's body-z specific force
        self._pending_thrust_n: float | None = None  # imu_alone's reading's, measured by imu_fused
        self._held = False  # the ground held the estimate at the last prediction (ground.hold_on_ground)
        if self.compiled:
            self._kf = PackedFilter(self.layout.n, model.hover_wrench, self._ground_z_m, vehicle.airframe.mass_kg,
                                    vehicle.environment.gravity_m_s2, options, self._dz_index)  # fmt: skip
            self._imu = PackedImu(self._h["imu"], self._r["imu"], self._measurements.gyro_limit, options.gyro_clip,
                                  self._gate_threshold["imu"])  # fmt: skip
            self._groups = CompiledGroups(self._h, self._r, self._gate_threshold, self._measurements, options)
        else:
            self._kf = _FilterState(self.layout.n)
        self.reset(initial_state)

    # ------------------------------------------------------------ state
    def reset(self, initial_state=None) -> None:
        """Start again from ``initial_state`` (12,) with the initial covariance; counters cleared."""
        self._measurements.clipped = False  # the IMU reading being fused has a gyro axis at its range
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
        self._kf.x = x  # (the packed state copies into its buffer)
        self._kf.P = p
        self._time_s = 0.0
        self.measure_thrust(None)
        self._held = False
        if self.compiled:
            self._kf.buf[GROUND_HELD] = 0.0
        self._counter.reset()
        self._nis = {g: math.nan for g in GROUPS}
        self._nis_view = None
        self._resets.clear()
        self._prediction.forget()
        self._schedule(self._prediction.nominal_dt)  # the steady gains are needed before the first prediction
        self._estimate = None

    def measure_thrust(self, thrust_n: float | None) -> None:
        """The collective the accelerometer measured (N; None: none yet): what ``accel_thrust`` predicts with."""
        self._measured_thrust_n = thrust_n
        if self.compiled:
            self._kf.buf[MEASURED_THRUST] = math.nan if thrust_n is None else thrust_n

    @property
    def x(self) -> np.ndarray:
        """The full state vector (n,): the live array, updated in place by predict and update (copy it to keep it)."""
        return self._kf.x

    @property
    def packed_buffer(self) -> np.ndarray:
        """The compiled filter's buffer (:class:`~autopilot.estimation.compiled.PackedFilter`), for a compiled caller
        of :func:`~autopilot.estimation.compiled.predict_step`; AttributeError on the reference path."""
        return self._kf.buf

    @property
    def covariance(self) -> np.ndarray:
        """The full covariance (n, n): the live array, updated in place by predict and update (copy it to keep it)."""
        return self._kf.P

    # ------------------------------------------------------------ predict
    def _schedule(self, dt_s: float) -> None:
        """Rotate the model (and the steady gains) to the estimated heading when it moved."""
        self._prediction.schedule(float(self.x[YAW]) if self.yaw_scheduling else 0.0, dt_s, self.covariance)
        if self.compiled:
            self._kf.load_model(self._prediction)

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
            w = check_wrench(w)
        pr = self._prediction
        if dt_s != pr.dt_s:  # (the scheduled step was checked when it was scheduled)
            dt_s = check_dt(dt_s)
        if self.compiled:  # one kernel call (autopilot.estimation.compiled), Python only for a new schedule
            status = predict_step(self._kf.buf, w, dt_s)
            if status == NEED_SCHEDULE:
                self._schedule(dt_s)
                status = predict_step(self._kf.buf, w, dt_s)
            if status != OK:
                check_wrench(w)  # raises: not finite (nothing was changed)
            self._time_s += dt_s
            self._estimate = None
            return
        if self._accel_thrust and self._measured_thrust_n is not None:
            w = w.copy()
            w[0] = self._measured_thrust_n  # the collective the accelerometer felt, not the commanded one
        self._schedule(dt_s)
        x, p = self._kf.x, self._kf.P
        correction = pr.thrust_projection_error(x, w[0]) if self.nonlinear_prediction else None
        xy = (float(x[0]), float(x[1])) if resting(x[2], self._ground_z_m, self._held) else None
        lift = None
        if self._accel_thrust:  # the predicted vertical acceleration: does the ground still hold it?
            lift = (w[0] - self.model.hover_wrench[0]) / self._mass_kg + (0.0 if correction is None else correction[2])
            if self._dz_index >= 0:
                lift += x[self._dz_index]
        if not predict_kernel(x, p, pr.phi, pr.gamma, pr.qd, w, self.model.hover_wrench, YAW, self._propagate):
            check_wrench(w)  # raises: not finite (nothing was changed)
        if correction is not None:
            x[0:3] += 0.5 * dt_s * dt_s * correction
            x[3:6] += dt_s * correction
        held, self._held = self._held, False
        if self._ground_clamp and resting(x[2], self._ground_z_m, held):
            self._held = hold_on_ground(x, p, xy, self._ground_z_m, self._propagate, lift, self._dz_index)
        self._time_s += dt_s
        self._estimate = None

    def schedule_for(self, dt_s: float) -> None:
        """Schedule the model for a prediction of ``dt_s`` that a compiled caller runs on the packed buffer
        (:func:`~autopilot.estimation.compiled.predict_step` said ``NEED_SCHEDULE``)."""
        self._schedule(check_dt(dt_s))

    def predicted(self, dt_s: float) -> None:
        """The bookkeeping of a prediction of ``dt_s`` a compiled caller ran on the packed buffer (as :meth:`predict`)."""
        self._time_s += dt_s
        self._estimate = None

    # ------------------------------------------------------------ output
    def current_x(self) -> np.ndarray:
        """``estimate.x`` (a new read-only (12,) array) without building the whole :attr:`estimate`.

        What a control sample needs; the std, counters and NIS are left for
        whoever asks for :attr:`estimate`.
        """
        x = self._kf.x[:12].copy()
        x.setflags(write=False)  # (cheaper than x.flags.writeable = False: no flags object)
        return x

    @property
    def counters(self) -> EstimatorCounters:
        """Accepted / rejected measurements per group and reason."""
        return self._counter.snapshot()

    @property
    def estimate(self) -> StateEstimate:
        """The current estimate (built once per change)."""
        if self._estimate is None:
            if self._nis_view is None:
                self._nis_view = MappingProxyType(dict(self._nis))
            self._estimate = StateEstimate.of_filter(self._time_s, self.x, self.covariance, self._dz_index,
                                                     self._bias_index, self._counter.snapshot(), self._nis_view)  # fmt: skip
        return self._estimate
