"""Each sensor group's reading as the filter's measurement ``(z, R)``, or the reason it is not one.

The IMU gives roll, pitch, yaw and the gyro rates; the ultrasonic the CG's
height from its slant range and the estimated attitude
(:func:`~autopilot.estimation.model.height_from_range`); the position sensor
position and velocity; the barometer its height.  Validation only: the gate
and the update are the estimator's (:mod:`autopilot.estimation.kalman`).
"""

from __future__ import annotations

import math

import numpy as np

from sim.readings import NO_READINGS

from .gating import ACCEPTED
from .kernels import imu_measurement
from .model import GROUPS, height_from_range, height_variance

__all__ = ["GYRO_SATURATION", "SensorMeasurements", "arrived"]

GYRO_SATURATION = 0.999  # a gyro axis within this fraction of its range is saturated


def _two_vectors(a, b, what: str) -> np.ndarray:
    """``a`` and ``b`` (3 each) as one float (6,) measurement; the reading's fields named when they are not."""
    z = np.concatenate((a, b)).astype(float, copy=False)
    if z.shape != (6,):
        raise ValueError(f"readings.{what} must have 3 elements each, got {z.size} in all")
    return z


def arrived(readings) -> list:
    """``(group, reading)`` of each group a :class:`sim.sensors.SensorReadings` (or None) holds, in fusion order."""
    if readings is None or readings is NO_READINGS:  # (the world's quiet period: most samples)
        return []
    try:
        imu, ultrasonic, position = readings.imu, readings.ultrasonic, readings.position
    except AttributeError:
        raise TypeError(
            f"readings: must be a SensorReadings (fields imu, ultrasonic, position), got {type(readings).__name__}"
        ) from None
    barometer = getattr(readings, "barometer", None)
    if ultrasonic is None and position is None and barometer is None:  # (the IMU alone, or nothing: most readings)
        return [] if imu is None else [(GROUPS[0], imu)]
    return [(g, r) for g, r in zip(GROUPS, (imu, ultrasonic, position, barometer), strict=True) if r is not None]


class SensorMeasurements:
    """``(z, R)`` of a reading per group (:meth:`imu`, :meth:`ultrasonic`, :meth:`position`, :meth:`barometer`).

    Parameters
    ----------
    model : EstimatorModel
        The sensors' offsets and ranges.
    noise : EstimatorNoise
        The ultrasonic's sigma (its height variance follows the attitude).
    r : dict of str to ndarray
        Each group's measurement covariance at level flight.
    options : EstimatorOptions
        ``gyro_clip`` and ``sonar_tilt``.
    position_sensor, barometer : bool
        Whether those groups are fused (otherwise their readings are ``"unused"``).

    Attributes
    ----------
    clipped : bool
        The last IMU reading had a gyro axis at its range.
    gyro_limit : float
        The rate at which a gyro axis counts as clipped, rad/s.
    """

    def __init__(self, model, noise, r, options, position_sensor: bool, barometer: bool):
        self.options = options
        self.position_sensor = position_sensor
        self.uses_barometer = barometer
        self._r = r
        self._ultrasonic_var_m2 = noise.ultrasonic_m**2
        self._offset_m = model.offset_below_cg_m
        self.gyro_limit = GYRO_SATURATION * model.gyro_range_rad_s
        self.clipped = False

    def imu(self, reading, x, p):
        """(z, R) of an IMU reading, or a rejection reason.

        A gyro axis at its range (clipped: the rate is at least that) is
        still a measurement, far nearer the truth than a model that did not
        see the torque coming: as PX4 does with clipped IMU data, it is
        fused, with that axis's rate variance widened to the range squared
        (the steady filter's fixed gains take it as they are), and counted
        as ``"saturated"``.
        """
        self.clipped = False
        euler, gyro = reading.euler_rad, reading.gyro_rad_s
        if euler is None or gyro is None:
            return "missing"
        if (type(euler) is np.ndarray and type(gyro) is np.ndarray and euler.shape == (3,) and gyro.shape == (3,)
                and euler.dtype == np.float64 and gyro.dtype == np.float64):  # fmt: skip
            code, z = imu_measurement(euler, gyro, self.gyro_limit)
            if code == 1:
                return "non_finite"
        else:
            z = _two_vectors(euler, gyro, "imu: euler_rad and gyro_rad_s")
            if not np.isfinite(z).all():
                return "non_finite"
            code = 2 if np.abs(z[3:]).max() >= self.gyro_limit else 0
        if code == 0 or not self.options.gyro_clip:
            self.clipped = code != 0
            return z, self._r["imu"]
        self.clipped = True
        r = self._r["imu"].copy()
        for i in range(3):
            if abs(z[3 + i]) >= self.gyro_limit:
                r[3 + i, 3 + i] = self.gyro_limit**2
        return z, r

    def ultrasonic(self, reading, x, p):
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

    def position(self, reading, x, p):
        if not self.position_sensor:
            return "unused"
        pos, vel = reading.position_m, reading.velocity_m_s
        if pos is None or vel is None:
            return "missing"
        z = _two_vectors(pos, vel, "position: position_m and velocity_m_s")
        if not np.isfinite(z).all():
            return "non_finite"
        return z, self._r["position"]

    def barometer(self, reading, x, p):
        if not self.uses_barometer:
            return "unused"
        alt = reading.altitude_m
        if alt is None:
            return "missing"
        if not math.isfinite(alt):
            return "non_finite"
        return np.array([float(alt)]), self._r["barometer"]
