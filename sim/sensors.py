"""Onboard sensors: IMU (with built-in fusion), ultrasonic height, position, barometer.

Each sensor turns the simulator's :class:`sim.plant.Truth` into what the real
part would report, at its own rate:

* :class:`Imu` -- accelerometer, gyroscope and magnetometer (white noise,
  turn-on bias plus bias random walk, saturation, quantisation) and the
  IMU's built-in attitude fusion, a Mahony explicit complementary filter
  (Mahony, Hamel, Pflimlin, IEEE TAC 53(5), 2008) running on the simulated
  *raw* readings, so its errors are the physical ones: a tilt error under
  sustained acceleration and, without the magnetometer, a yaw drift of the
  gyro's bias.
* :class:`Ultrasonic` -- a range finder looking along body -z at the ground
  plane z = 0: slant range, beam cone, range limits, dropouts, 1 cm steps.
* :class:`PositionSensor` -- an optional GPS/motion-capture-like fix of
  position and velocity (K0), off unless enabled.
* :class:`Barometer` -- an optional barometric altimeter: the height above
  the ground with a turn-on offset that drifts (random walk) and white noise.
* :class:`SensorSuite` -- all of them, called once per plant step.

Conventions
-----------
Frames are the paper's: K0 is z-up (x north, y west, z up), the body frame is
FLU; quaternions are (w, x, y, z), body to K0.  SI units throughout.

Noise figures follow the Kalibr (continuous-time) convention: a white-noise
density ``sigma_c`` (unit/sqrt(Hz)) becomes a discrete standard deviation
``sigma_c * sqrt(rate_hz)`` per sample, whose one-sided power spectral density
is ``2 sigma_c**2``; a bias random-walk density ``sigma_b`` (unit/s/sqrt(Hz))
becomes a per-sample step of ``sigma_b * sqrt(dt)``.

Timing
------
A sensor samples on its own grid ``k / rate_hz`` (computed from the integer
``k``, never accumulated, so it cannot drift).  ``sample(truth)`` returns a
reading at the first call whose ``truth.time_s`` reaches the next grid point
(within a tolerance of 1 microsecond, so the plant's accumulated float time is
not one step late), stamped with the grid time; otherwise it returns None.
The first grid point is the first one at or after the first call's time.
When the plant steps are longer than a sensor's period, the sensor reports
once per step (the latest grid point) and its bias random walk and fusion
advance by the elapsed grid intervals.  Use one sensor object per run: time
must not go backwards.

Randomness
----------
Every draw comes from the ``numpy.random.Generator`` handed in; noise is drawn
in blocks (deterministic), so the same seed gives bit-identical readings.
Draws do not depend on the sensor's outputs or on faults, so a fault or a
dropout never shifts the noise sequence.

Faults (for failsafe tests; ``SIM_*`` parameters of the autopilot drive them)
-------------------------------------------------------------------------------
:meth:`Imu.inject_gyro_bias_step` (a gyro bias step), :meth:`Imu.stick_accelerometer`
(the accelerometer repeats its last reading), :meth:`Ultrasonic.force_dropout`
(every ranging lost), :meth:`PositionSensor.force_failure` (no fix) and
:meth:`SensorSuite.set_noise_scale` (every white-noise figure times a factor;
the same draws, scaled, so the sequence is unchanged).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from . import params as _params
from .readings import (NO_READINGS, BarometerReading, ImuReading, PositionReading, SensorReadings,
                       UltrasonicReading, _make_imu_reading, _make_sensor_readings)
from .plant import A_FSP, N_STATE, QUAT, RATE
from .rotations import euler_to_quat, quat_multiply, quat_to_euler, quat_to_rotmat
from sim.kernel_cache import njit

__all__ = [
    "ACCEL_GATE_FRACTION",
    "Barometer",
    "BarometerReading",
    "Imu",
    "ImuReading",
    "PositionReading",
    "PositionSensor",
    "SensorReadings",
    "SensorSuite",
    "Ultrasonic",
    "UltrasonicReading",
    "mahony_initial_quaternion",
    "mahony_update",
    "mag_field_k0_t",
]



#: The fusion uses the accelerometer only when its norm lies within this
#: fraction of g (0.2: between 0.8 g and 1.2 g).
ACCEL_GATE_FRACTION = 0.2

_TIME_TOL_S = 1e-6  # a grid point counts as reached this close before it
_BLOCK = 256  # samples of noise drawn from the Generator at once
_OUT_BLOCK = 64  # IMU readings' output rows allocated at once

_jit = njit()


# ---------------------------------------------------------------- checks
def _check_rng(rng) -> None:
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng: must be a numpy.random.Generator, got {type(rng).__name__}")


def _check_params(params, cls, name: str = "params") -> None:
    if not isinstance(params, cls):
        raise TypeError(f"{name}: must be a sim.params.{cls.__name__}, got {type(params).__name__}")


def _check_vector(value, name: str, size: int = 3) -> np.ndarray:
    v = np.asarray(value, dtype=float)
    if v.shape != (size,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name}: must be {size} finite numbers, got {value!r}")
    return v


def mag_field_k0_t(mag_field_ned_t) -> np.ndarray:
    """The Earth field (N, E, D), tesla, expressed in K0 (x north, y west, z up): (N, -E, -D)."""
    n, e, d = _check_vector(mag_field_ned_t, "mag_field_ned_t")
    return np.array([n, -e, -d])


# ---------------------------------------------------------------- timing
class _Clock:
    """A sample grid ``k / rate_hz``; ``due_s`` is the earliest time that reaches the next point."""

    __slots__ = ("rate_hz", "tol_s", "next_index", "due_s", "last_index")

    def __init__(self, rate_hz: float):
        self.rate_hz = float(rate_hz)
        self.tol_s = min(_TIME_TOL_S, 0.25 / self.rate_hz)
        self.next_index = -1  # unknown until the first call
        self.due_s = -math.inf
        self.last_index = -1  # grid index of the last sample, -1 before the first

    def tick(self, time_s: float) -> int:
        """Grid index of the sample taken at ``time_s``, or -1 when none is due."""
        if time_s < self.due_s:
            return -1
        if self.next_index < 0:  # first call: the first grid point at or after it
            self.next_index = max(0, math.ceil((time_s - self.tol_s) * self.rate_hz))
            self.due_s = self.next_index / self.rate_hz - self.tol_s
            if time_s < self.due_s:
                return -1
        index = max(self.next_index, math.floor((time_s + self.tol_s) * self.rate_hz))
        self.last_index = index
        self.next_index = index + 1
        self.due_s = self.next_index / self.rate_hz - self.tol_s
        return index


# ---------------------------------------------------------------- compiled kernels
@_jit
def _quantise(x, resolution, limit):
    """Saturate ``x`` at +-``limit`` and round it to a multiple of ``resolution`` (0: none).

    ``limit`` is already a multiple of ``resolution`` (the ADC's full-scale code).
    """
    if x > limit:
        x = limit
    elif x < -limit:
        x = -limit
    if resolution > 0.0:
        x = math.floor(x / resolution + 0.5) * resolution
        if x > limit:
            x = limit
        elif x < -limit:
            x = -limit
    return x


@_jit
def mahony_initial_quaternion(accel, mag, mag_ref, use_mag):
    """Attitude from one reading: level from the accelerometer, yaw from the magnetometer.

    Parameters
    ----------
    accel : (3,) ndarray
        Specific force, body FLU, m/s^2 (any scale: only its direction counts).
    mag : (3,) ndarray
        Magnetic field, body FLU, tesla.
    mag_ref : (3,) ndarray
        The Earth field in K0, tesla.
    use_mag : bool
        When False (or the field has no usable horizontal part) yaw is 0.

    Returns
    -------
    (4,) ndarray
        Unit quaternion (w, x, y, z), body to K0, ZYX Euler (roll, pitch, yaw).
    """
    ax, ay, az = accel[0], accel[1], accel[2]
    roll = 0.0
    pitch = 0.0
    if ax * ax + ay * ay + az * az > 0.0:
        roll = math.atan2(ay, az)
        pitch = math.atan2(-ax, math.sqrt(ay * ay + az * az))
    yaw = 0.0
    if use_mag:
        cr, sr = math.cos(roll), math.sin(roll)
        cp, sp = math.cos(pitch), math.sin(pitch)
        mx, my, mz = mag[0], mag[1], mag[2]
        # the field de-rotated by roll and pitch: h = Ry(pitch) Rx(roll) m; K0 field = Rz(yaw) h
        hx = cp * mx + sp * (sr * my + cr * mz)
        hy = cr * my - sr * mz
        if hx * hx + hy * hy > 0.0 and mag_ref[0] * mag_ref[0] + mag_ref[1] * mag_ref[1] > 0.0:
            yaw = math.atan2(mag_ref[1], mag_ref[0]) - math.atan2(hy, hx)
            yaw = math.atan2(math.sin(yaw), math.cos(yaw))
    return euler_to_quat(roll, pitch, yaw)


@_jit
def mahony_update(q, integral, gyro, accel, mag, mag_ref, dt, kp, ki, gravity, gate, use_mag):
    """One step of the Mahony explicit complementary filter (pure: returns new arrays).

    The correction is ``e = a x v_hat`` (measured against predicted "up" in
    body axes, ``v_hat = R(q)^T e_z``) when ``|a|`` lies within ``gate * g`` of
    ``g``, plus, with the magnetometer, the heading error about K0's vertical
    (the horizontal part of ``R(q) m`` against that of the reference field,
    mapped back to body axes) so the magnetometer never tilts the estimate.
    Then ``integral += ki e dt`` and the attitude turns by
    ``gyro + kp e + integral`` over ``dt`` (exact exponential map).

    Parameters
    ----------
    q : (4,) ndarray
        Current estimate (w, x, y, z), body to K0.
    integral : (3,) ndarray
        Integral term, rad/s (it converges to minus the gyro bias).
    gyro, accel, mag : (3,) ndarray
        Raw readings, body FLU: rad/s, m/s^2, tesla.
    mag_ref : (3,) ndarray
        Earth field in K0, tesla.
    dt : float
        Time since the previous update, s.
    kp, ki : float
        Proportional (1/s) and integral (1/s^2) gains.
    gravity : float
        g, m/s^2, for the accelerometer gate.
    gate : float
        Accept the accelerometer when ``| |a| - g | < gate * g``.
    use_mag : bool
        Use the magnetometer for heading.

    Returns
    -------
    q_new : (4,) ndarray
        Updated unit quaternion.
    integral_new : (3,) ndarray
        Updated integral term, rad/s.
    """
    w, x, y, z = q[0], q[1], q[2], q[3]
    # predicted direction of "up" (the specific force at rest) in body axes: third row of R(q)
    vx = 2.0 * (x * z - w * y)
    vy = 2.0 * (y * z + w * x)
    vz = 1.0 - 2.0 * (x * x + y * y)
    ex = 0.0
    ey = 0.0
    ez = 0.0
    an = math.sqrt(accel[0] * accel[0] + accel[1] * accel[1] + accel[2] * accel[2])
    if abs(an - gravity) < gate * gravity:
        ax, ay, az = accel[0] / an, accel[1] / an, accel[2] / an
        ex += ay * vz - az * vy
        ey += az * vx - ax * vz
        ez += ax * vy - ay * vx
    if use_mag:
        r = quat_to_rotmat(q)
        hx = r[0, 0] * mag[0] + r[0, 1] * mag[1] + r[0, 2] * mag[2]
        hy = r[1, 0] * mag[0] + r[1, 1] * mag[1] + r[1, 2] * mag[2]
        h_norm = math.sqrt(hx * hx + hy * hy)
        ref_norm = math.sqrt(mag_ref[0] * mag_ref[0] + mag_ref[1] * mag_ref[1])
        if h_norm > 0.0 and ref_norm > 0.0:
            # sine of the heading error about K0 z (from measured to reference), then to body axes
            s = (hx * mag_ref[1] - hy * mag_ref[0]) / (h_norm * ref_norm)
            ex += s * vx
            ey += s * vy
            ez += s * vz
    integral_new = np.empty(3)
    integral_new[0] = integral[0] + ki * ex * dt
    integral_new[1] = integral[1] + ki * ey * dt
    integral_new[2] = integral[2] + ki * ez * dt
    wx = gyro[0] + kp * ex + integral_new[0]
    wy = gyro[1] + kp * ey + integral_new[1]
    wz = gyro[2] + kp * ez + integral_new[2]
    rate = math.sqrt(wx * wx + wy * wy + wz * wz)
    dq = np.empty(4)
    half = 0.5 * rate * dt
    dq[0] = math.cos(half)
    if rate > 0.0:
        s = math.sin(half) / rate
    else:
        s = 0.5 * dt
    dq[1] = s * wx
    dq[2] = s * wy
    dq[3] = s * wz
    q_new = quat_multiply(q, dq)
    n = math.sqrt(q_new[0] ** 2 + q_new[1] ** 2 + q_new[2] ** 2 + q_new[3] ** 2)
    for i in range(4):
        q_new[i] /= n
    if q_new[0] < 0.0:  # keep the scalar part non-negative (same rotation)
        for i in range(4):
            q_new[i] = -q_new[i]
    return q_new, integral_new


# layout of the IMU's parameter vector
(
    _P_GYRO_SIGMA, _P_GYRO_RW, _P_GYRO_LIM, _P_GYRO_RES,
    _P_ACC_SIGMA, _P_ACC_RW, _P_ACC_LIM, _P_ACC_RES,
    _P_MAG_SIGMA, _P_MAG_LIM, _P_MAG_RES,
    _P_KP, _P_KI, _P_G, _P_GATE, _P_USE_MAG, _P_DT,
    _P_MREF,
) = range(18)  # fmt: skip
_N_P = 20  # the reference field takes 3
# layout of the IMU's state vector
_S_GYRO_BIAS, _S_ACC_BIAS, _S_Q, _S_INT, _S_INIT, _S_STUCK, _S_LAST_ACC = 0, 3, 6, 10, 13, 14, 15
_N_S = 18
# layout of one row of noise: white gyro, white accel, white mag, gyro walk, accel walk
_N_NOISE = 15
_PLANT_FSP = N_STATE + A_FSP.start  # the specific force in the plant's state buffer
_PLANT_RATE, _PLANT_QUAT = RATE.start, QUAT.start


@_jit
def _imu_kernel(state, p, specific_force, omega, q_true, noise, row, n_steps, outs, out_row):
    """Raw readings and fused attitude for one IMU sample into ``outs[out_row]``; advances ``state`` in place.

    ``outs[out_row]`` (16,): accel (3), gyro (3), mag (3), quaternion (4), euler (3).  The caller allocates
    it (an array made here and returned would cost its boxing and a Python call numba makes to box it).
    """
    out = outs[out_row]
    nz = noise[row]
    first = state[_S_INIT] < 0.5
    if not first:  # the bias random walk over the grid intervals since the last sample
        scale = math.sqrt(n_steps)
        for i in range(3):
            state[_S_GYRO_BIAS + i] += p[_P_GYRO_RW] * scale * nz[9 + i]
            state[_S_ACC_BIAS + i] += p[_P_ACC_RW] * scale * nz[12 + i]
    # accelerometer (repeats its last output while stuck)
    if state[_S_STUCK] > 0.5 and not first:
        for i in range(3):
            out[i] = state[_S_LAST_ACC + i]
    else:
        for i in range(3):
            a = specific_force[i] + state[_S_ACC_BIAS + i] + p[_P_ACC_SIGMA] * nz[3 + i]
            out[i] = _quantise(a, p[_P_ACC_RES], p[_P_ACC_LIM])
    for i in range(3):
        state[_S_LAST_ACC + i] = out[i]
    # gyroscope
    for i in range(3):
        g = omega[i] + state[_S_GYRO_BIAS + i] + p[_P_GYRO_SIGMA] * nz[i]
        out[3 + i] = _quantise(g, p[_P_GYRO_RES], p[_P_GYRO_LIM])
    # magnetometer: the K0 field in body axes, R(q)^T m
    r = quat_to_rotmat(q_true)
    mref = p[_P_MREF : _P_MREF + 3]
    for i in range(3):
        m = r[0, i] * mref[0] + r[1, i] * mref[1] + r[2, i] * mref[2] + p[_P_MAG_SIGMA] * nz[6 + i]
        out[6 + i] = _quantise(m, p[_P_MAG_RES], p[_P_MAG_LIM])
    # fusion on the raw readings
    use_mag = p[_P_USE_MAG] > 0.5
    if first:
        q = mahony_initial_quaternion(out[0:3], out[6:9], mref, use_mag)
        state[_S_INIT] = 1.0
    else:
        q, integral = mahony_update(
            state[_S_Q : _S_Q + 4], state[_S_INT : _S_INT + 3], out[3:6], out[0:3], out[6:9], mref,
            p[_P_DT] * n_steps, p[_P_KP], p[_P_KI], p[_P_G], p[_P_GATE], use_mag,
        )  # fmt: skip
        for i in range(3):  # (element loops: numba compiles a shape-mismatch message for an array assignment)
            state[_S_INT + i] = integral[i]
    euler = quat_to_euler(q)
    for i in range(4):
        state[_S_Q + i] = q[i]
        out[9 + i] = q[i]
    for i in range(3):
        out[13 + i] = euler[i]


@_jit
def _imu_kernel_state(state, p, plant_state, noise, row, n_steps, outs, out_row):
    """:func:`_imu_kernel` on the plant's state buffer (state vector, then auxiliary outputs): one call, no copies."""
    sf = plant_state[_PLANT_FSP : _PLANT_FSP + 3]
    omega = plant_state[_PLANT_RATE : _PLANT_RATE + 3]
    q = plant_state[_PLANT_QUAT : _PLANT_QUAT + 4]
    _imu_kernel(state, p, sf, omega, q, noise, row, n_steps, outs, out_row)


def _full_scale(range_value: float, resolution: float) -> float:
    """The largest reading an ADC of this range and step can give."""
    if resolution <= 0:
        return float(range_value)
    steps = math.floor(range_value / resolution + 1e-9)
    return min(steps * resolution, float(range_value))  # never beyond the range by rounding


# ---------------------------------------------------------------- sensors
class Imu:
    """Accelerometer, gyroscope and magnetometer with built-in Mahony fusion.

    Parameters
    ----------
    params : sim.params.Imu
        Rates, noise, bias, range, resolution, field and fusion gains.
    gravity_m_s2 : float
        g, m/s^2; the fusion trusts the accelerometer only near it.
    rng : numpy.random.Generator
        The only source of randomness: the turn-on biases are drawn at
        construction, the rest in blocks as samples are taken.
    accel_gate_fraction : float, optional
        The fusion uses the accelerometer when ``| |a| - g | < fraction * g``
        (default :data:`ACCEL_GATE_FRACTION`).

    Notes
    -----
    Per sample, with ``dt = 1 / rate_hz``::

        accel = specific_force + b_a + sigma_a sqrt(rate) n      b_a += rw_a sqrt(dt) n
        gyro  = omega          + b_g + sigma_g sqrt(rate) n      b_g += rw_g sqrt(dt) n
        mag   = R(q)^T m_K0 + mag_noise n,   m_K0 = (N, -E, -D)

    each then saturated at +-range (the largest multiple of the resolution
    within it) and rounded to the nearest multiple of the resolution.  The
    turn-on biases are drawn once, 1-sigma ``*_initial_bias_*`` per axis.
    The fusion starts from the first sample (level from the accelerometer,
    yaw from the magnetometer or 0) and then runs :func:`mahony_update`.

    The fused estimate carries the physical errors of the raw readings: an
    accelerometer bias ``b_a`` tilts it by about ``b_a / g``; a gyro bias
    ``b`` tilts it by about ``b / kp`` until the integral term has learnt
    ``b`` (time constant about ``kp / ki``); a sustained horizontal
    acceleration pulls it towards the apparent vertical (time constant
    ``1 / kp``); with the magnetometer, a tilt error ``e`` becomes a heading
    error of about ``e tan(dip)`` (the field's vertical part leaks into the
    horizontal); without it, yaw integrates the vertical gyro bias.
    """

    def __init__(self, params, gravity_m_s2: float, rng, *, accel_gate_fraction: float = ACCEL_GATE_FRACTION):
        _check_params(params, _params.Imu)
        if not (isinstance(gravity_m_s2, (int, float)) and math.isfinite(gravity_m_s2) and gravity_m_s2 > 0):
            raise ValueError(f"gravity_m_s2: must be a finite number > 0, got {gravity_m_s2!r}")
        _check_rng(rng)
        if not (math.isfinite(accel_gate_fraction) and 0 <= accel_gate_fraction < 1):
            raise ValueError(f"accel_gate_fraction: must lie in [0, 1), got {accel_gate_fraction!r}")
        self.params = params
        self.gravity_m_s2 = float(gravity_m_s2)
        self._rng = rng
        self._clock = _Clock(params.rate_hz)
        dt = 1.0 / params.rate_hz
        sqrt_rate = math.sqrt(params.rate_hz)
        p = np.zeros(_N_P)
        p[_P_GYRO_SIGMA] = params.gyro_noise_density_rad_s_sqrt_hz * sqrt_rate
        p[_P_GYRO_RW] = params.gyro_bias_random_walk_rad_s2_sqrt_hz * math.sqrt(dt)
        p[_P_GYRO_LIM] = _full_scale(params.gyro_range_rad_s, params.gyro_resolution_rad_s)
        p[_P_GYRO_RES] = params.gyro_resolution_rad_s
        p[_P_ACC_SIGMA] = params.accel_noise_density_m_s2_sqrt_hz * sqrt_rate
        p[_P_ACC_RW] = params.accel_bias_random_walk_m_s3_sqrt_hz * math.sqrt(dt)
        p[_P_ACC_LIM] = _full_scale(params.accel_range_m_s2, params.accel_resolution_m_s2)
        p[_P_ACC_RES] = params.accel_resolution_m_s2
        p[_P_MAG_SIGMA] = params.mag_noise_t
        p[_P_MAG_LIM] = _full_scale(params.mag_range_t, params.mag_resolution_t)
        p[_P_MAG_RES] = params.mag_resolution_t
        p[_P_KP] = params.fusion_kp
        p[_P_KI] = params.fusion_ki
        p[_P_G] = self.gravity_m_s2
        p[_P_GATE] = accel_gate_fraction
        p[_P_USE_MAG] = 1.0 if params.use_magnetometer else 0.0
        p[_P_DT] = dt
        p[_P_MREF : _P_MREF + 3] = mag_field_k0_t(params.mag_field_ned_t)
        self._p = p
        self._nominal_sigma = (p[_P_GYRO_SIGMA], p[_P_ACC_SIGMA], p[_P_MAG_SIGMA])
        self.noise_scale = 1.0
        s = np.zeros(_N_S)
        s[_S_GYRO_BIAS : _S_GYRO_BIAS + 3] = params.gyro_initial_bias_rad_s * rng.standard_normal(3)
        s[_S_ACC_BIAS : _S_ACC_BIAS + 3] = params.accel_initial_bias_m_s2 * rng.standard_normal(3)
        s[_S_Q] = 1.0
        self._s = s
        self._noise = rng.standard_normal((_BLOCK, _N_NOISE))
        self._row = 0
        self._cal_left = 0  # samples of a gyro calibration still to average
        self._cal_sum = np.zeros(3)
        self._cal_n = 0
        self._accel_scale = np.ones(3)  # output errors (set_output_errors); none by default
        self._mag_offset_t = np.zeros(3)
        self._output_errors = False
        self._outs = self._out_views = None  # the readings' block of output rows, and its fields' views
        self._out_next = _OUT_BLOCK  # the next row to use (_OUT_BLOCK: a new block is due)

    # -- what the tests and the fault injector look at
    @property
    def rate_hz(self) -> float:
        """Sample rate, Hz."""
        return self.params.rate_hz

    @property
    def next_due_s(self) -> float:
        """Earliest ``truth.time_s`` at which :meth:`sample` returns a reading."""
        return self._clock.due_s

    @property
    def gyro_bias_rad_s(self) -> np.ndarray:
        """The gyroscope's true current bias (3,), rad/s (a copy)."""
        return self._s[_S_GYRO_BIAS : _S_GYRO_BIAS + 3].copy()

    @property
    def accel_bias_m_s2(self) -> np.ndarray:
        """The accelerometer's true current bias (3,), m/s^2 (a copy)."""
        return self._s[_S_ACC_BIAS : _S_ACC_BIAS + 3].copy()

    @property
    def fusion_gyro_bias_estimate_rad_s(self) -> np.ndarray:
        """The fusion's estimate of the gyro bias (minus its integral term), rad/s."""
        return -self._s[_S_INT : _S_INT + 3]

    # -- faults
    def inject_gyro_bias_step(self, step_rad_s) -> None:
        """Add ``step_rad_s`` (3 numbers, rad/s, body FLU) to the gyroscope's bias, from now on."""
        self._s[_S_GYRO_BIAS : _S_GYRO_BIAS + 3] += _check_vector(step_rad_s, "step_rad_s")

    def set_noise_scale(self, scale: float) -> None:
        """Multiply the white noise of gyro, accelerometer and magnetometer by ``scale`` (>= 0; 1 = as specified)."""
        if not (isinstance(scale, (int, float)) and math.isfinite(scale) and scale >= 0):
            raise ValueError(f"scale: must be a finite number >= 0, got {scale!r}")
        self.noise_scale = float(scale)
        gyro, accel, mag = self._nominal_sigma
        self._p[_P_GYRO_SIGMA], self._p[_P_ACC_SIGMA], self._p[_P_MAG_SIGMA] = gyro * scale, accel * scale, mag * scale

    @property
    def accelerometer_stuck(self) -> bool:
        """Whether the accelerometer is stuck (:meth:`stick_accelerometer`)."""
        return bool(self._s[_S_STUCK] > 0.5)

    def stick_accelerometer(self, stuck: bool = True) -> None:
        """While ``stuck``, the accelerometer repeats its last reading (the fusion sees it too)."""
        if not isinstance(stuck, (bool, np.bool_)):
            raise TypeError(f"stuck: must be a bool, got {type(stuck).__name__}")
        self._s[_S_STUCK] = 1.0 if stuck else 0.0

    @property
    def output_errors(self) -> tuple[np.ndarray, np.ndarray]:
        """The accelerometer's scale errors and the magnetometer's offset, tesla (FLU; copies)."""
        return self._accel_scale.copy(), self._mag_offset_t.copy()

    def set_output_errors(self, accel_scale=(1.0, 1.0, 1.0), mag_offset_t=(0.0, 0.0, 0.0)) -> None:
        """Scale errors of the accelerometer's output and a hard-iron offset of the magnetometer's (body FLU).

        What an autopilot's accelerometer and magnetometer calibrations are
        for: the readings become ``accel_scale * a`` and ``m + mag_offset_t``.
        The module's built-in fusion works on its own factory-calibrated data
        and is not affected.  Default: none (the readings as before).
        """
        scale, off = _check_vector(accel_scale, "accel_scale"), _check_vector(mag_offset_t, "mag_offset_t")
        if np.any(scale <= 0):
            raise ValueError(f"accel_scale: must be > 0, got {accel_scale!r}")
        self._accel_scale, self._mag_offset_t = scale, off
        self._output_errors = bool(np.any(scale != 1.0) or np.any(off != 0.0))

    def calibrate_gyro(self, duration_s: float) -> None:
        """Average the gyroscope over the next ``duration_s`` and give the fusion that bias.

        The at-rest gyro calibration autopilots run at power-up (the
        vehicle must not rotate meanwhile): the fusion then starts with its
        integral term at the measured bias instead of learning it over
        ``kp/ki`` seconds.  :attr:`calibrating` is True until it is done.
        """
        if not (math.isfinite(duration_s) and duration_s > 0):
            raise ValueError(f"duration_s: must be a finite number > 0, got {duration_s!r}")
        self._cal_left = max(1, round(duration_s * self.params.rate_hz))
        self._cal_sum[:] = 0.0
        self._cal_n = 0

    @property
    def calibrating(self) -> bool:
        """A gyro calibration is in progress."""
        return self._cal_left > 0

    def reset_fusion(self, quaternion, gyro_bias_estimate_rad_s=None) -> None:
        """Set the fusion's attitude (and its learnt gyro bias) as if it had tracked the vehicle there.

        Parameters
        ----------
        quaternion : (4,) w, x, y, z, body to K0; normalised here.
        gyro_bias_estimate_rad_s : (3,) or None
            The bias the integral term has learnt (e.g. :attr:`gyro_bias_rad_s`
            for a fusion that has run for minutes); None keeps the current one.
        """
        q = np.asarray(quaternion, dtype=float)
        norm = float(np.linalg.norm(q)) if q.shape == (4,) else 0.0
        if not (math.isfinite(norm) and norm > 0.5):
            raise ValueError(f"quaternion: must be 4 finite numbers of about unit norm, got {quaternion!r}")
        self._s[_S_Q : _S_Q + 4] = q / norm
        self._s[_S_INIT] = 1.0
        if gyro_bias_estimate_rad_s is not None:
            self._s[_S_INT : _S_INT + 3] = -_check_vector(gyro_bias_estimate_rad_s, "gyro_bias_estimate_rad_s")

    # -- sampling
    def sample(self, truth) -> ImuReading | None:
        """The reading taken at this plant step, or None when none is due.

        Parameters
        ----------
        truth : sim.plant.Truth
            The true state after the plant step (its ``time_s``,
            ``specific_force_m_s2``, ``omega_rad_s`` and ``quaternion`` are read).
        """
        n_steps = self._tick(truth.time_s)
        if n_steps < 0.0:
            return None
        i = self._out_row()
        _imu_kernel(
            self._s, self._p,
            np.asarray(truth.specific_force_m_s2, dtype=np.float64),
            np.asarray(truth.omega_rad_s, dtype=np.float64),
            np.asarray(truth.quaternion, dtype=np.float64),
            self._noise, self._row, n_steps, self._outs, i,
        )  # fmt: skip
        return self._finish(i)

    def sample_state(self, time_s: float, state: np.ndarray) -> ImuReading | None:
        """:meth:`sample` read from the plant's state buffer (:attr:`sim.plant.Plant.state_buffer`), no Truth built.

        The same reading, bit for bit, as ``sample(plant.truth())``: one
        compiled call takes the specific force, rates and attitude from the
        buffer.
        """
        n_steps = self._tick(time_s)
        if n_steps < 0.0:
            return None
        i = self._out_row()
        _imu_kernel_state(self._s, self._p, state, self._noise, self._row, n_steps, self._outs, i)
        return self._finish(i)

    def _tick(self, time_s: float) -> float:
        """Grid intervals since the last sample (1 for the first), -1 when none is due; new noise if needed."""
        clock = self._clock
        last = clock.last_index
        index = clock.tick(time_s)
        if index < 0:
            return -1.0
        if self._row == _BLOCK:
            self._noise = self._rng.standard_normal((_BLOCK, _N_NOISE))
            self._row = 0
        return float(index - last if last >= 0 else 1)

    def __getstate__(self) -> dict:
        """A copy or a pickle starts a new block of reading rows (copied views would not be views of the copy's
        block; the readings handed out before stay as they are)."""
        state = self.__dict__.copy()
        state.update(_outs=None, _out_views=None, _out_next=_OUT_BLOCK)
        return state

    def _out_row(self) -> int:
        """The row of :attr:`_outs` the next reading is written to: a fresh one (a row is never written again,
        so a reading handed out stays as it was), in a new block of rows when one is used up."""
        i = self._out_next
        if i == _OUT_BLOCK:
            self._outs = outs = np.empty((_OUT_BLOCK, 16))
            # the fields' views of every row, made by iterating over the block (less than indexing it a reading)
            self._out_views = (list(outs[:, 0:3]), list(outs[:, 3:6]), list(outs[:, 6:9]), list(outs[:, 9:13]),
                               list(outs[:, 13:16]))  # fmt: skip
            i = 0
        self._out_next = i + 1
        return i

    def _finish(self, i: int) -> ImuReading:
        """The reading of the kernel's output row ``i`` (the clock has ticked): calibration and output errors."""
        accel, gyro, mag, quaternion, euler = self._out_views
        accel, gyro, mag = accel[i], gyro[i], mag[i]
        self._row += 1
        if self._cal_left > 0:
            self._cal_sum += gyro
            self._cal_n += 1
            self._cal_left -= 1
            if self._cal_left == 0:
                self._s[_S_INT : _S_INT + 3] = -self._cal_sum / self._cal_n
        if self._output_errors:
            accel *= self._accel_scale
            mag += self._mag_offset_t
        clock = self._clock
        return _make_imu_reading(clock.last_index / clock.rate_hz, accel, gyro, mag, quaternion[i], euler[i])


class Ultrasonic:
    """Downward-looking ultrasonic range finder over the ground plane z = 0.

    Parameters
    ----------
    params : sim.params.Ultrasonic
        Rate, noise, resolution, range limits, beam cone, dropout probability
        and mounting offset.
    rng : numpy.random.Generator
        The only source of randomness.

    Notes
    -----
    The sensor sits ``offset_below_cg_m`` below the CG along body -z and looks
    along body -z.  With ``tilt`` the angle between body -z and K0 down and
    ``h`` the sensor's height, in this order:

    * ``tilt > beam_half_angle_rad`` (upside down included): no echo, "beyond_cone";
    * slant range ``h / cos(tilt)`` outside ``[range_min_m, range_max_m]``
      (or the sensor at or below the ground): "out_of_range";
    * with ``dropout_probability`` (or while :meth:`force_dropout`): "dropout";
    * otherwise the slant range plus gaussian noise, rounded to ``resolution_m``: "ok".
    """

    def __init__(self, params, rng):
        _check_params(params, _params.Ultrasonic)
        _check_rng(rng)
        self.params = params
        self._rng = rng
        self._clock = _Clock(params.rate_hz)
        self._cos_cone = math.cos(params.beam_half_angle_rad)
        self._forced_dropout = False
        self.noise_scale = 1.0
        self._draw()

    def _draw(self) -> None:
        self._normal = self._rng.standard_normal(_BLOCK).tolist()
        self._uniform = self._rng.random(_BLOCK).tolist()
        self._row = 0

    @property
    def rate_hz(self) -> float:
        """Sample rate, Hz."""
        return self.params.rate_hz

    @property
    def next_due_s(self) -> float:
        """Earliest ``truth.time_s`` at which :meth:`sample` returns a reading."""
        return self._clock.due_s

    def set_noise_scale(self, scale: float) -> None:
        """Multiply the ranging noise by ``scale`` (>= 0; 1 = as specified)."""
        if not (isinstance(scale, (int, float)) and math.isfinite(scale) and scale >= 0):
            raise ValueError(f"scale: must be a finite number >= 0, got {scale!r}")
        self.noise_scale = float(scale)

    @property
    def dropout_forced(self) -> bool:
        """Whether every ranging is being lost (:meth:`force_dropout`)."""
        return self._forced_dropout

    def force_dropout(self, on: bool = True) -> None:
        """While ``on``, every ranging is lost (reason "dropout")."""
        if not isinstance(on, (bool, np.bool_)):
            raise TypeError(f"on: must be a bool, got {type(on).__name__}")
        self._forced_dropout = bool(on)

    def slant_range_m(self, position_m, quaternion) -> tuple[float | None, str]:
        """The noiseless geometry: (slant range, "ok") or (None, reason).

        Parameters
        ----------
        position_m : (3,) CG position, K0, m.
        quaternion : (4,) attitude (w, x, y, z), body to K0.
        """
        w, x, y, z = map(float, quaternion)
        n2 = w * w + x * x + y * y + z * z
        cos_tilt = 1.0 - 2.0 * (x * x + y * y) / n2  # R[2, 2]: body z against K0 z
        if cos_tilt < self._cos_cone:
            return None, "beyond_cone"
        height_m = float(position_m[2]) - self.params.offset_below_cg_m * cos_tilt
        if height_m <= 0.0:
            return None, "out_of_range"
        slant_m = height_m / cos_tilt
        if not (self.params.range_min_m <= slant_m <= self.params.range_max_m):
            return None, "out_of_range"
        return slant_m, "ok"

    def sample(self, truth) -> UltrasonicReading | None:
        """The ranging finished at this plant step, or None when none is due.

        Parameters
        ----------
        truth : sim.plant.Truth
            The true state (``time_s``, ``position_m`` and ``quaternion`` are read).
        """
        index = self._clock.tick(truth.time_s)
        if index < 0:
            return None
        if self._row == _BLOCK:
            self._draw()
        noise = self._normal[self._row]
        lost = self._uniform[self._row] < self.params.dropout_probability
        self._row += 1
        time_s = index / self._clock.rate_hz
        slant_m, reason = self.slant_range_m(truth.position_m, truth.quaternion)
        if slant_m is None:
            return UltrasonicReading(time_s, None, reason)
        if lost or self._forced_dropout:
            return UltrasonicReading(time_s, None, "dropout")
        res = self.params.resolution_m
        value = round((slant_m + self.params.noise_m * self.noise_scale * noise) / res) * res
        return UltrasonicReading(time_s, max(value, 0.0), "ok")


class PositionSensor:
    """Optional position and velocity fix (GPS/motion-capture-like), K0 z-up.

    Parameters
    ----------
    params : sim.params.PositionSensor
        ``enabled``, rate and 1-sigma white noise per axis.
    rng : numpy.random.Generator
        The only source of randomness.

    Notes
    -----
    When ``params.enabled`` is False, :meth:`sample` always returns None
    (and draws nothing).  While :meth:`force_failure` holds, no fix comes
    (the receiver lost its fix or its link); the noise is still drawn, so
    the sequence after the fault is the one without it.
    """

    def __init__(self, params, rng):
        _check_params(params, _params.PositionSensor)
        _check_rng(rng)
        self.params = params
        self.enabled = bool(params.enabled)
        self._rng = rng
        self._clock = _Clock(params.rate_hz)
        if not self.enabled:
            self._clock.due_s = math.inf
        self._noise = None
        self._row = _BLOCK
        self._sigma = np.array([params.noise_m, params.noise_m, params.vertical_noise_m]
                               + [params.velocity_noise_m_s] * 3)  # fmt: skip
        self.noise_scale = 1.0
        self._failed = False

    @property
    def failed(self) -> bool:
        """Whether the sensor gives no fix (:meth:`force_failure`)."""
        return self._failed

    def force_failure(self, on: bool = True) -> None:
        """While ``on``, no fix is reported (the autopilot's ``SIM_GPS_FAIL``)."""
        if not isinstance(on, (bool, np.bool_)):
            raise TypeError(f"on: must be a bool, got {type(on).__name__}")
        self._failed = bool(on)

    @property
    def rate_hz(self) -> float:
        """Sample rate, Hz."""
        return self.params.rate_hz

    @property
    def next_due_s(self) -> float:
        """Earliest ``truth.time_s`` at which :meth:`sample` returns a reading (inf when disabled)."""
        return self._clock.due_s

    def sample(self, truth) -> PositionReading | None:
        """The fix taken at this plant step, or None (always None when disabled).

        Parameters
        ----------
        truth : sim.plant.Truth
            The true state (``time_s``, ``position_m``, ``velocity_m_s`` are read).
        """
        if not self.enabled:
            return None
        index = self._clock.tick(truth.time_s)
        if index < 0:
            return None
        if self._row == _BLOCK:
            self._noise = self._rng.standard_normal((_BLOCK, 6)) * self._sigma
            self._row = 0
        nz = self._noise[self._row]
        if self.noise_scale != 1.0:
            nz = nz * self.noise_scale
        self._row += 1
        if self._failed:
            return None
        return PositionReading(
            index / self._clock.rate_hz,
            np.asarray(truth.position_m, dtype=float) + nz[0:3],
            np.asarray(truth.velocity_m_s, dtype=float) + nz[3:6],
        )


class Barometer:
    """Optional barometric altimeter, K0 z-up.

    Parameters
    ----------
    params : sim.params.Barometer
        ``enabled``, rate, white noise, turn-on offset and its random walk.
    rng : numpy.random.Generator
        The only source of randomness.

    Notes
    -----
    A reading is ``z + offset + noise``: the offset is drawn once (sigma
    ``initial_bias_m``) and walks by ``bias_random_walk * sqrt(dt)`` per
    sample.  Disabled, :meth:`sample` always returns None and draws nothing.
    """

    def __init__(self, params, rng):
        _check_params(params, _params.Barometer)
        _check_rng(rng)
        self.params = params
        self.enabled = bool(params.enabled)
        self._rng = rng
        self._clock = _Clock(params.rate_hz)
        if not self.enabled:
            self._clock.due_s = math.inf
        self.noise_scale = 1.0
        self._bias_m = float(params.initial_bias_m * rng.standard_normal()) if self.enabled else 0.0
        self._step_m = params.bias_random_walk_m_s_sqrt_hz * math.sqrt(1.0 / params.rate_hz)
        self._row = _BLOCK
        self._noise: list = []

    @property
    def rate_hz(self) -> float:
        """Sample rate, Hz."""
        return self.params.rate_hz

    @property
    def bias_m(self) -> float:
        """The offset the readings carry now, m (truth, for tests)."""
        return self._bias_m

    @property
    def next_due_s(self) -> float:
        """Earliest ``truth.time_s`` at which :meth:`sample` returns a reading (inf when disabled)."""
        return self._clock.due_s

    def sample(self, truth) -> BarometerReading | None:
        """The reading taken at this plant step, or None (always None when disabled).

        Parameters
        ----------
        truth : sim.plant.Truth
            The true state (``time_s`` and ``position_m`` are read).
        """
        if not self.enabled:
            return None
        last = self._clock.last_index
        index = self._clock.tick(truth.time_s)
        if index < 0:
            return None
        if self._row == _BLOCK:
            self._noise = self._rng.standard_normal((_BLOCK, 2)).tolist()
            self._row = 0
        white, walk = self._noise[self._row]
        self._row += 1
        if last >= 0:
            self._bias_m += self._step_m * math.sqrt(index - last) * walk
        value = float(truth.position_m[2]) + self._bias_m + self.params.noise_m * self.noise_scale * white
        return BarometerReading(index / self._clock.rate_hz, value)


def _children(rng: np.random.Generator, n: int) -> list[np.random.Generator]:
    """``n`` independent Generators derived from ``rng``."""
    try:
        return rng.spawn(n)
    except (TypeError, AttributeError):  # a bit generator without a spawnable SeedSequence
        seeds = rng.integers(0, 2**63, size=n)
        return [np.random.default_rng(int(s)) for s in seeds]


class SensorSuite:
    """The vehicle's IMU, ultrasonic range finder and (optional) position sensor and barometer.

    Parameters
    ----------
    sensors : sim.params.Sensors
        The ``[sensors.*]`` sections of the vehicle.
    gravity_m_s2 : float
        g, m/s^2 (for the IMU's fusion).
    rng : numpy.random.Generator
        Each sensor gets its own child Generator, spawned from it in a fixed
        order (IMU, ultrasonic, position, barometer), so fitting the position
        sensor or the barometer does not change the other sensors' noise.
    position_enabled, barometer_enabled : bool or None
        Override ``sensors.position.enabled`` / ``sensors.barometer.enabled``; None keeps it.

    Attributes
    ----------
    imu : Imu
    ultrasonic : Ultrasonic
    position : PositionSensor
    barometer : Barometer
    """

    def __init__(self, sensors, gravity_m_s2: float, rng, position_enabled: bool | None = None,
                 barometer_enabled: bool | None = None):  # fmt: skip
        _check_params(sensors, _params.Sensors, "sensors")
        _check_rng(rng)

        def fitted(params, enabled, name):
            if enabled is None:
                return params
            if not isinstance(enabled, (bool, np.bool_)):
                raise TypeError(f"{name}: must be a bool or None, got {type(enabled).__name__}")
            return dataclasses.replace(params, enabled=bool(enabled))

        position_params = fitted(sensors.position, position_enabled, "position_enabled")
        baro_params = fitted(sensors.barometer, barometer_enabled, "barometer_enabled")
        # (spawn(4)'s first three children are spawn(3)'s: the barometer changes no other sensor's noise)
        rng_imu, rng_us, rng_pos, rng_baro = _children(rng, 4)
        self.imu = Imu(sensors.imu, gravity_m_s2, rng_imu)
        self.ultrasonic = Ultrasonic(sensors.ultrasonic, rng_us)
        self.position = PositionSensor(position_params, rng_pos)
        self.barometer = Barometer(baro_params, rng_baro)
        self._due_s = self._earliest_due_s()
        self._others_due_s = self._due_s  # the earliest of the sensors other than the IMU (a lower bound)

    def set_noise_scale(self, scale: float) -> None:
        """Every sensor's white noise times ``scale`` (>= 0; 1 = as the vehicle file says)."""
        if not (isinstance(scale, (int, float)) and math.isfinite(scale) and scale >= 0):
            raise ValueError(f"scale: must be a finite number >= 0, got {scale!r}")
        self.imu.set_noise_scale(scale)
        self.ultrasonic.set_noise_scale(scale)
        self.position.noise_scale = float(scale)
        self.barometer.noise_scale = float(scale)

    @property
    def next_due_s(self) -> float:
        """Earliest ``truth.time_s`` at which some sensor of the suite reports (kept by :meth:`sample`, the only
        thing that moves the sensors' clocks: a sensor sampled on its own can only make it early, which
        costs a :meth:`sample` that returns nothing)."""
        return self._due_s

    def _earliest_due_s(self) -> float:
        self._others_due_s = others = min(self.ultrasonic._clock.due_s, self.position._clock.due_s,
                                          self.barometer._clock.due_s)  # fmt: skip
        return min(self.imu._clock.due_s, others)

    def sample(self, truth) -> SensorReadings:
        """What each sensor reports at this plant step (None for the quiet ones).

        Parameters
        ----------
        truth : sim.plant.Truth
            The true state after the plant step.
        """
        if truth.time_s < self._due_s:
            return NO_READINGS
        imu = self.imu.sample(truth)
        ultrasonic = self.ultrasonic.sample(truth)
        position = self.position.sample(truth)
        barometer = self.barometer.sample(truth)
        self._due_s = self._earliest_due_s()
        if imu is None and ultrasonic is None and position is None and barometer is None:
            return NO_READINGS
        return _make_sensor_readings(imu, ultrasonic, position, barometer)

    def sample_state(self, time_s: float, state: np.ndarray, truth) -> SensorReadings:
        """:meth:`sample` at ``time_s`` from the plant's state buffer, bit for bit the same readings.

        When only the IMU is due it reads ``state`` (:attr:`sim.plant.Plant.state_buffer`) in one
        compiled call and no Truth is built; otherwise ``truth()`` (e.g. :meth:`sim.plant.Plant.truth`)
        gives the state the other sensors read.
        """
        if time_s < self._due_s:
            return NO_READINGS
        if time_s >= self._others_due_s:
            return self.sample(truth())
        imu = self.imu
        reading = imu.sample_state(time_s, state)
        due = imu._clock.due_s
        self._due_s = due if due < self._others_due_s else self._others_due_s
        return NO_READINGS if reading is None else _make_sensor_readings(reading, None, None, None)
