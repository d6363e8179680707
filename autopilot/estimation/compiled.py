"""The estimator's compiled prediction: one numba call a sample on one preallocated buffer.

:meth:`KalmanEstimator.predict <autopilot.estimation.kalman.KalmanEstimator.predict>`'s
reference path (``compiled=False``) calls :func:`~autopilot.estimation.kernels.predict_kernel`
from Python between the schedule check, the thrust projection and the ground
clamp, passing seven arrays; at 16 states the calls and the argument unboxing
cost more than the arithmetic.  Here the state, the covariance, the scheduled
model and the constants live in one float buffer (:class:`PackedFilter`, whose
``x`` and ``P`` are views into it, so the class's live arrays stay what they
were), and :func:`predict_step` does the whole prediction in one call with the
same kernels and the same operations in the same order: the two paths give the
same bits (``tests/autopilot/test_estimation_compiled.py``).

An IMU reading (the group fused at 100 Hz) is likewise one call, :func:`imu_step`:
the measurement (:func:`~autopilot.estimation.kernels.imu_measurement`, the
clipped axis's widened variance) and :func:`~autopilot.estimation.kernels.group_update`
on the packed state; the bookkeeping around it (counters, gate resets) stays
the estimator's, shared with the reference path.  The ultrasonic, position and
barometer readings likewise (:class:`CompiledGroups`: :func:`ultrasonic_step`,
:func:`position_step`, :func:`barometer_step`), the reading's validation in
Python as the reference path does it.

The prediction only asks Python for what needs Python: a new schedule (the heading
moved by 0.5 deg, or the step changed: :class:`~autopilot.estimation.prediction.Prediction`
rotates the model, then :meth:`PackedFilter.load_model` copies it in) and a
wrench that is not finite (the reference path's check raises).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np

from autopilot.reference_switch import ReferenceSwitch

from .gating import ACCEPTED
from .ground import GROUND_HELD_BAND_M, GROUND_LIFT_M_S2, GROUND_SLIDE_STD_M_S, GROUND_STD_M, GROUND_TOLERANCE_M
from .kernels import csr_pattern, csr_size, group_update, imu_measurement, predict_csr, scratch_size, wrap_nb
from .model import YAW
from .prediction import RESCHEDULE_YAW_RAD
from sim.kernel_cache import njit

__all__ = ["NEED_SCHEDULE", "NOT_FINITE", "OK", "CompiledGroups", "PackedFilter", "PackedGroup", "PackedImu",
           "barometer_step", "builds_compiled", "imu_step", "position_step", "predict_step", "reference_estimators",
           "ultrasonic_step", "X_OFFSET"]

_jit = njit()

_SWITCH = ReferenceSwitch()  # what a part built now gets for compiled=True (see reference_estimators)


@contextmanager
def reference_estimators() -> Iterator[None]:
    """Estimators built inside the block run the reference path, as with ``compiled=False``.

    For comparing whole flights whose estimators are built by the flight's own
    code (``benchmarks/closed_loop.py``, the tests).
    """
    with _SWITCH.reference():
        yield


def builds_compiled() -> bool:
    """False inside :func:`reference_estimators`."""
    return _SWITCH.builds_compiled()


# status of predict_step
OK = 0
NEED_SCHEDULE = 1  # schedule the model (Python), load it, call again: nothing was changed
NOT_FINITE = 2  # the wrench is not finite: nothing was changed

# the configuration at the head of the buffer
(_SCHED_YAW, _SCHED_DT, _YAW_SCHED, _PROPAGATE, _PROJECT, _CLAMP, _GROUND_Z, _GROUND_TOL, _MASS, _G, _GROUND_VAR,
 _SLIDE_VAR, _RESCHED, _N, _ACCEL, MEASURED_THRUST, _DZ, _LIFT, GROUND_HELD, _HELD_BAND) = range(20)  # fmt: skip
_HOVER = 20  # the hover wrench (4)
_W_SCRATCH = 24  # the wrench the prediction is driven by (4): the applied one, its collective measured (accel_thrust)
_HEAD = 28
X_OFFSET = _HEAD  # where the state vector begins in the buffer (a compiled caller reads the estimate there)


def _offsets(n: int) -> tuple[int, int, int, int, int, int, int]:
    """Where x, P, Phi, Gamma, Q, the nonzero pattern of Phi (:func:`csr_pattern`) and the prediction's
    scratch (:func:`scratch_size`) begin in the buffer."""
    x = _HEAD
    p = x + n
    phi = p + n * n
    gamma = phi + n * n
    qd = gamma + 4 * n
    csr = qd + n * n
    return x, p, phi, gamma, qd, csr, csr + csr_size(n)


_offsets_nb = _jit(_offsets)


class PackedFilter:
    """The estimator's ``x``, ``P``, scheduled model and constants in one buffer (``buf``).

    ``x`` and ``P`` are views into the buffer; assigning to them copies in (so
    a gate reset or a test that sets ``P`` keeps the views live).  A copy or
    a pickle rebinds the views to its own buffer.
    """

    __slots__ = ("buf", "n", "_x", "_p", "_phi", "_gamma", "_qd", "_csr", "K")

    def __init__(self, n: int, hover_wrench, ground_z_m: float, mass_kg: float, gravity_m_s2: float, options,
                 dz_index: int = -1):  # fmt: skip
        self.buf = buf = np.zeros(_offsets(n)[-1] + scratch_size(n))
        self.n = n
        self._bind()
        self.K = np.zeros((n, 1))
        buf[_SCHED_YAW] = buf[_SCHED_DT] = np.nan
        buf[_YAW_SCHED] = float(options.yaw_scheduling)
        buf[_PROPAGATE] = float(options.covariance)
        buf[_PROJECT] = float(options.thrust_projection)
        buf[_CLAMP] = float(options.ground_clamp)
        buf[_GROUND_Z], buf[_GROUND_TOL] = ground_z_m, GROUND_TOLERANCE_M
        buf[_MASS], buf[_G] = mass_kg, gravity_m_s2
        buf[_GROUND_VAR], buf[_SLIDE_VAR] = GROUND_STD_M**2, GROUND_SLIDE_STD_M_S**2
        buf[_RESCHED] = RESCHEDULE_YAW_RAD
        buf[_N] = n
        buf[_ACCEL], buf[MEASURED_THRUST] = float(options.accel_thrust), np.nan
        buf[_DZ], buf[_LIFT] = dz_index, GROUND_LIFT_M_S2
        buf[GROUND_HELD], buf[_HELD_BAND] = 0.0, GROUND_HELD_BAND_M
        buf[_HOVER : _HOVER + 4] = hover_wrench

    def _bind(self) -> None:
        n, buf = self.n, self.buf
        ox, op, ophi, ogamma, oqd, ocsr, oscratch = _offsets(n)
        self._x = buf[ox:op]
        self._p = buf[op:ophi].reshape(n, n)
        self._phi = buf[ophi:ogamma].reshape(n, n)
        self._gamma = buf[ogamma:oqd].reshape(n, 4)
        self._qd = buf[oqd:ocsr].reshape(n, n)
        self._csr = buf[ocsr:oscratch]

    def __getstate__(self):
        return self.buf, self.n, self.K

    def __setstate__(self, state) -> None:
        self.buf, self.n, self.K = state
        self._bind()

    @property
    def x(self) -> np.ndarray:
        return self._x

    @x.setter
    def x(self, value) -> None:
        self._x[:] = value

    @property
    def P(self) -> np.ndarray:  # noqa: N802 (filterpy's name, as the reference state has it)
        return self._p

    @P.setter
    def P(self, value) -> None:  # noqa: N802
        self._p[:, :] = value

    def load_model(self, prediction) -> None:
        """Copy the scheduled ``Phi``, ``Gamma``, ``Q``, heading and step of ``prediction`` in."""
        self._phi[:, :] = prediction.phi
        csr_pattern(self._phi, self._csr)
        self._gamma[:, :] = prediction.gamma
        self._qd[:, :] = prediction.qd
        self.buf[_SCHED_YAW] = prediction.yaw
        self.buf[_SCHED_DT] = prediction.dt_s


@_jit
def _hold_on_ground(x, p, rested, x0, y0, cfg, lift):
    """:func:`~autopilot.estimation.ground.hold_on_ground`, the same assignments in the same order."""
    held = cfg[_ACCEL] != 0.0 and lift < cfg[_LIFT]
    x[2] = cfg[_GROUND_Z]
    if x[5] < 0.0 or held:
        x[5] = 0.0
    x[3] = 0.0
    x[4] = 0.0
    if rested:
        x[0] = x0
        x[1] = y0
    if cfg[_PROPAGATE] == 0.0:
        return held
    n = x.size
    for i in range(2, 5):
        var = cfg[_GROUND_VAR] if i == 2 else cfg[_SLIDE_VAR]
        for j in range(n):
            p[i, j] = 0.0
            p[j, i] = 0.0
        p[i, i] = var
    if held:
        for j in range(n):
            p[5, j] = 0.0
            p[j, 5] = 0.0
        p[5, 5] = cfg[_SLIDE_VAR]
        k = int(cfg[_DZ])
        if k >= 0:
            var = p[k, k]
            for j in range(n):
                p[k, j] = 0.0
                p[j, k] = 0.0
            p[k, k] = var
    if rested:
        for i in range(2):
            var = p[i, i]
            for j in range(n):
                p[i, j] = 0.0
                p[j, i] = 0.0
            p[i, i] = var
    return held


@_jit
def predict_step(buf, w, dt):
    """One prediction on the packed buffer (:class:`PackedFilter`): a status, OK when done.

    The reference path's order: the schedule check, the wrench's, the thrust
    projection's correction (on the prior attitude), :func:`predict_kernel` (on Phi's stored pattern),
    the correction, the ground clamp.
    """
    n = int(buf[_N])
    ox, op, ophi, ogamma, oqd, ocsr, oscratch = _offsets_nb(n)
    cfg = buf[:_HEAD]
    x = buf[ox:op]
    p = buf[op:ophi].reshape((n, n))
    yaw = x[YAW] if cfg[_YAW_SCHED] != 0.0 else 0.0
    if dt != cfg[_SCHED_DT] or not abs(wrap_nb(yaw - cfg[_SCHED_YAW])) < cfg[_RESCHED]:
        return NEED_SCHEDULE
    for j in range(4):
        if not np.isfinite(w[j]):
            return NOT_FINITE
    ws = cfg[_W_SCRATCH : _W_SCRATCH + 4]
    for j in range(4):
        ws[j] = w[j]
    if cfg[_ACCEL] != 0.0 and np.isfinite(cfg[MEASURED_THRUST]):
        ws[0] = cfg[MEASURED_THRUST]  # the collective the accelerometer felt (KalmanEstimator.predict's)
    w = ws
    project = cfg[_PROJECT] != 0.0
    c0 = c1 = c2 = 0.0
    if project:  # Prediction.thrust_projection_error, the same expressions
        phi_a, theta, psi = x[6], x[7], x[8]
        cphi, sphi = np.cos(phi_a), np.sin(phi_a)
        cth, sth = np.cos(theta), np.sin(theta)
        cpsi, spsi = np.cos(psi), np.sin(psi)
        a = w[0] / cfg[_MASS]
        g = cfg[_G]
        c0 = (cphi * sth * cpsi + sphi * spsi) * a - g * (theta * cpsi + phi_a * spsi)
        c1 = (cphi * sth * spsi - sphi * cpsi) * a - g * (theta * spsi - phi_a * cpsi)
        c2 = (cphi * cth * a - g) - (a - g)
    tol = cfg[_HELD_BAND] if cfg[GROUND_HELD] != 0.0 else cfg[_GROUND_TOL]
    rested = x[2] <= cfg[_GROUND_Z] + tol
    x0, y0 = x[0], x[1]
    lift = (w[0] - cfg[_HOVER]) / cfg[_MASS] + c2  # the predicted vertical acceleration: does the ground still hold it?
    if cfg[_DZ] >= 0.0:
        lift += x[int(cfg[_DZ])]
    phi = buf[ophi:ogamma].reshape((n, n))
    gamma = buf[ogamma:oqd].reshape((n, 4))
    qd = buf[oqd:ocsr].reshape((n, n))
    predict_csr(x, p, phi, buf[ocsr:oscratch], gamma, qd, w, cfg[_HOVER : _HOVER + 4], YAW, cfg[_PROPAGATE] != 0.0,
                buf[oscratch:])  # fmt: skip
    if project:
        h = 0.5 * dt * dt
        x[0] += h * c0
        x[1] += h * c1
        x[2] += h * c2
        x[3] += dt * c0
        x[4] += dt * c1
        x[5] += dt * c2
    cfg[GROUND_HELD] = 0.0
    if cfg[_CLAMP] != 0.0 and x[2] <= cfg[_GROUND_Z] + tol:
        if _hold_on_ground(x, p, rested, x0, y0, cfg, lift):
            cfg[GROUND_HELD] = 1.0
    return OK


# the IMU group's buffer: [gyro limit, its square, gyro_clip, gate threshold], then H (6 n), R (36), R widened (36),
# the innovation (6) and the gain (n 6)
_LIMIT, _LIMIT2, _CLIP, _GATE = range(4)
_IMU_HEAD = 4


class PackedImu:
    """The IMU group's ``H``, ``R``, innovation and gain and its constants in one buffer (``buf``, views on it).

    A copy or a pickle rebinds the views to its own buffer (:meth:`__setstate__`).
    """

    __slots__ = ("buf", "n", "h", "r", "r_wide", "nu", "k")

    def __init__(self, h: np.ndarray, r: np.ndarray, gyro_limit: float, gyro_clip: bool, gate_threshold: float):
        self.n = n = h.shape[1]
        self.buf = buf = np.zeros(_IMU_HEAD + 6 * n + 36 + 36 + 6 + 6 * n)
        self._bind()
        self.h[:, :] = h
        self.r[:, :] = r
        buf[_LIMIT], buf[_LIMIT2] = gyro_limit, gyro_limit**2
        buf[_CLIP], buf[_GATE] = float(gyro_clip), gate_threshold

    def _bind(self) -> None:
        n, buf, o = self.n, self.buf, _IMU_HEAD
        self.h = buf[o : o + 6 * n].reshape(6, n)
        self.r = buf[o + 6 * n : o + 6 * n + 36].reshape(6, 6)
        self.r_wide = buf[o + 6 * n + 36 : o + 6 * n + 72].reshape(6, 6)
        self.nu = buf[o + 6 * n + 72 : o + 6 * n + 78]
        self.k = buf[o + 6 * n + 78 :].reshape(n, 6)

    def __getstate__(self):
        return self.buf, self.n

    def __setstate__(self, state) -> None:
        self.buf, self.n = state
        self._bind()


@_jit
def imu_step(fbuf, gbuf, euler, gyro, fuse):
    """An IMU reading on the packed state: ``(code, nis)``.

    ``code`` is 1 when the reading is not finite (nothing changed), else
    :func:`imu_measurement`'s 0 or 2 (a gyro axis at its range), and the
    innovation, the NIS and, when ``fuse`` and it passes the gate, the update
    are :func:`group_update`'s (``R`` widened on the clipped axes when
    ``gyro_clip``, in the buffer's ``r_wide``).
    """
    n = int(fbuf[_N])
    ox, op, ophi, _, _, _, _ = _offsets_nb(n)
    x = fbuf[ox:op]
    p = fbuf[op:ophi].reshape((n, n))
    o = _IMU_HEAD
    h = gbuf[o : o + 6 * n].reshape((6, n))
    r = gbuf[o + 6 * n : o + 6 * n + 36].reshape((6, 6))
    nu = gbuf[o + 6 * n + 72 : o + 6 * n + 78]
    k = gbuf[o + 6 * n + 78 :].reshape((n, 6))
    limit = gbuf[_LIMIT]
    code, z = imu_measurement(euler, gyro, limit)
    if code == 1:
        return 1, np.nan
    if code == 2 and gbuf[_CLIP] != 0.0:
        wide = gbuf[o + 6 * n + 36 : o + 6 * n + 72].reshape((6, 6))
        for i in range(6):  # (element loops: numba compiles a shape-mismatch message for an array assignment)
            for j in range(6):
                wide[i, j] = r[i, j]
        for i in range(3):
            if abs(z[3 + i]) >= limit:
                wide[3 + i, 3 + i] = gbuf[_LIMIT2]
        r = wide
    # np.int64: a bare 2 would compile a second, Literal[int](2) specialisation of the kernels (seconds, cold)
    nis = group_update(z, x, p, h, r, np.int64(2), gbuf[_GATE], fuse, nu, k)
    return code, nis


# an m-row group's buffer (ultrasonic, position, barometer): [gate, sonar_tilt, offset, range variance], then
# H (m n), R (m m), R of this reading (m m), z (m), the innovation (m) and the gain (n m)
_G_GATE, _G_TILT, _G_OFFSET, _G_RANGE_VAR = range(4)
_GROUP_HEAD = 4


class PackedGroup:
    """An m-row group's ``H``, ``R``, measurement, innovation and gain and its constants in one buffer (``buf``).

    ``r_now`` is the covariance of the reading being fused (the ultrasonic's
    follows the attitude when ``sonar_tilt``); a copy or a pickle rebinds
    the views to its own buffer (:meth:`__setstate__`).
    """

    __slots__ = ("buf", "n", "m", "h", "r", "r_now", "z", "nu", "k")

    def __init__(self, h: np.ndarray, r: np.ndarray, gate_threshold: float, sonar_tilt: bool = False,
                 offset_m: float = 0.0, range_var_m2: float = 0.0):  # fmt: skip
        self.m, self.n = m, n = h.shape
        self.buf = buf = np.zeros(_GROUP_HEAD + m * n + 2 * m * m + 2 * m + n * m)
        self._bind()
        self.h[:, :] = h
        self.r[:, :] = r
        self.r_now[:, :] = r
        buf[_G_GATE], buf[_G_TILT], buf[_G_OFFSET], buf[_G_RANGE_VAR] = gate_threshold, float(sonar_tilt), offset_m, \
            range_var_m2  # fmt: skip

    def _bind(self) -> None:
        self.h, self.r, self.r_now, self.z, self.nu, self.k = _group_views(self.buf, self.n, self.m)

    def __getstate__(self):
        return self.buf, self.n, self.m

    def __setstate__(self, state) -> None:
        self.buf, self.n, self.m = state
        self._bind()


def _group_views(buf, n, m):
    """H, R, R of this reading, z, nu, K: views into an m-row group's buffer."""
    o = _GROUP_HEAD
    h = buf[o : o + m * n].reshape((m, n))
    o += m * n
    r = buf[o : o + m * m].reshape((m, m))
    o += m * m
    r_now = buf[o : o + m * m].reshape((m, m))
    o += m * m
    z = buf[o : o + m]
    nu = buf[o + m : o + 2 * m]
    k = buf[o + 2 * m :].reshape((n, m))
    return h, r, r_now, z, nu, k


_group_views_nb = _jit(_group_views)


@_jit
def _group_fuse(fbuf, gbuf, m, r_is_now, fuse):
    """group_update of the measurement in the group buffer's ``z`` on the packed state: the NIS.

    Callers pass ``np.int64``/``np.bool_`` constants (and so does this to :func:`group_update`): bare literals
    compile one specialisation per value, seconds each, cold.
    """
    n = int(fbuf[_N])
    ox, op, ophi, _, _, _, _ = _offsets_nb(n)
    x = fbuf[ox:op]
    p = fbuf[op:ophi].reshape((n, n))
    h, r, r_now, z, nu, k = _group_views_nb(gbuf, n, m)
    return group_update(z, x, p, h, r_now if r_is_now else r, np.int64(-1), gbuf[_G_GATE], fuse, nu, k)


@_jit
def ultrasonic_step(fbuf, gbuf, range_m, fuse):
    """A (valid, finite) ultrasonic range on the packed state: the NIS.

    The measurement is the reference path's
    (:meth:`~autopilot.estimation.measurements.SensorMeasurements.ultrasonic`):
    with ``sonar_tilt`` the CG's height from the range and the estimated
    attitude, its variance propagated from the range's and the attitude's
    (the same expressions as :func:`~autopilot.estimation.model.height_from_range`
    and :func:`~autopilot.estimation.model.height_variance`), else the range
    plus the sensor's offset with the group's ``R``.
    """
    n = int(fbuf[_N])
    h, r, r_now, z, nu, k = _group_views_nb(gbuf, n, np.int64(1))
    offset = gbuf[_G_OFFSET]
    if gbuf[_G_TILT] == 0.0:
        z[0] = range_m + offset
        return _group_fuse(fbuf, gbuf, np.int64(1), np.bool_(False), fuse)
    ox, op, _, _, _, _, _ = _offsets_nb(n)
    x = fbuf[ox:op]
    roll, pitch = x[6], x[7]
    z[0] = (range_m + offset) * math.cos(roll) * math.cos(pitch)
    cp, sp = math.cos(roll), math.sin(roll)
    ct, st = math.cos(pitch), math.sin(pitch)
    lever = range_m + offset
    p66 = fbuf[op + 6 * n + 6]
    p77 = fbuf[op + 7 * n + 7]
    r_now[0, 0] = (cp * ct) ** 2 * gbuf[_G_RANGE_VAR] + lever * lever * ((sp * ct) ** 2 * p66 + (cp * st) ** 2 * p77)
    return _group_fuse(fbuf, gbuf, np.int64(1), np.bool_(True), fuse)


@_jit
def position_step(fbuf, gbuf, position, velocity, fuse):
    """A position-sensor reading (two float (3,) arrays) on the packed state: ``(finite, nis)``; nothing is
    changed when it is not finite."""
    n = int(fbuf[_N])
    z = _group_views_nb(gbuf, n, np.int64(6))[3]
    for i in range(3):
        z[i] = position[i]
        z[3 + i] = velocity[i]
    for i in range(6):
        if not np.isfinite(z[i]):
            return False, np.nan
    return True, _group_fuse(fbuf, gbuf, np.int64(6), np.bool_(False), fuse)


@_jit
def barometer_step(fbuf, gbuf, altitude_m, fuse):
    """A (finite) barometric height on the packed state: the NIS."""
    n = int(fbuf[_N])
    _group_views_nb(gbuf, n, np.int64(1))[3][0] = altitude_m
    return _group_fuse(fbuf, gbuf, np.int64(1), np.bool_(False), fuse)


class CompiledGroups:
    """The ultrasonic, position and barometer readings as one compiled call each, on the estimator's packed state.

    :meth:`innovation` validates a reading as the reference path
    (:class:`~autopilot.estimation.measurements.SensorMeasurements`) does and
    hands it to the group's kernel, which forms the measurement and runs
    :func:`~autopilot.estimation.kernels.group_update` (the same operations as
    the reference path's, so the same bits).
    """

    def __init__(self, h: dict, r: dict, gate_threshold: dict, measurements, options) -> None:
        self.measurements = measurements
        self.groups = {g: PackedGroup(h[g], r[g], gate_threshold[g]) for g in ("position", "barometer")}
        self.groups["ultrasonic"] = PackedGroup(h["ultrasonic"], r["ultrasonic"], gate_threshold["ultrasonic"],
                                                options.sonar_tilt, measurements._offset_m,
                                                measurements._ultrasonic_var_m2)  # fmt: skip

    def innovation(self, group: str, reading, fbuf, fuse: bool):
        """``(R, nu, K, nis)`` of the fused (or tested) reading, the reason it is not a measurement, or None for a
        reading the reference path must validate (fields that are not plain floats or float (3,) arrays)."""
        meas = self.measurements
        g = self.groups[group]
        if group == "ultrasonic":
            rng = reading.range_m
            if rng is None:
                return reading.reason if reading.reason != ACCEPTED else "missing"
            if reading.reason != ACCEPTED:
                return reading.reason
            if not isinstance(rng, float):  # (a numpy float64 is one)
                return None
            if not math.isfinite(rng):
                return "non_finite"
            nis = ultrasonic_step(fbuf, g.buf, rng, fuse)
            return (g.r_now if meas.options.sonar_tilt else g.r), g.nu, g.k, nis
        if group == "position":
            if not meas.position_sensor:
                return "unused"
            pos, vel = reading.position_m, reading.velocity_m_s
            if pos is None or vel is None:
                return "missing"
            if not (type(pos) is np.ndarray and type(vel) is np.ndarray and pos.shape == (3,) and vel.shape == (3,)
                    and pos.dtype == np.float64 and vel.dtype == np.float64):  # fmt: skip
                return None
            finite, nis = position_step(fbuf, g.buf, pos, vel, fuse)
            if not finite:
                return "non_finite"
            return g.r, g.nu, g.k, nis
        if not meas.uses_barometer:
            return "unused"
        alt = reading.altitude_m
        if alt is None:
            return "missing"
        if not isinstance(alt, float):
            return None
        if not math.isfinite(alt):
            return "non_finite"
        return g.r, g.nu, g.k, barometer_step(fbuf, g.buf, alt, fuse)
