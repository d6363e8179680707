"""The stored sensor calibration, applied to every IMU reading before the onboard software uses it.

PX4 corrects each sensor sample with its calibration parameters before the
estimator sees it; so does :class:`ImuCorrections`, from the parameter
store (kept current by subscribing to it):

* accelerometer: ``a = scale * (raw - offset)`` per FRD axis
  (``CAL_ACC0_[XYZ]OFF``, m/s^2, and ``CAL_ACC0_[XYZ]SCALE``);
* magnetometer: ``m = raw - offset`` (``CAL_MAG0_[XYZ]OFF``, gauss);
* board level (``SENS_BOARD_X_OFF`` roll, ``SENS_BOARD_Y_OFF`` pitch, deg):
  the board is mounted that much rotated from the body, so the attitude the
  IMU's fusion reports is turned back by it (``q_body = q_sensor q_off^-1``
  in NED/FRD) and its vectors are turned into body axes (``v = R_off v``).

With every parameter at its default (0 offsets, unit scales) a reading is
passed through untouched, so nothing changes for a vehicle never calibrated.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from sim import frames
from sim.rotations import euler_to_quat, quat_multiply, quat_to_euler, quat_to_rotmat

#: Every parameter this module reads, with its default.
PARAMS = {f"CAL_ACC0_{a}OFF": 0.0 for a in "XYZ"} | {f"CAL_ACC0_{a}SCALE": 1.0 for a in "XYZ"} | {
    f"CAL_MAG0_{a}OFF": 0.0 for a in "XYZ"} | {"SENS_BOARD_X_OFF": 0.0, "SENS_BOARD_Y_OFF": 0.0}  # fmt: skip
_T_PER_GAUSS = 1e-4


class ImuCorrections:
    """Applies the calibration parameters of ``store`` (a ``ParamStore``) to IMU readings."""

    def __init__(self, store):
        self._store = store
        self._load()
        store.subscribe(self._changed)

    def _changed(self, name: str, value) -> None:
        if name in PARAMS:
            self._load()

    def _load(self) -> None:
        g = self._store.get
        self.accel_offset = np.array([float(g(f"CAL_ACC0_{a}OFF")) for a in "XYZ"])
        self.accel_scale = np.array([float(g(f"CAL_ACC0_{a}SCALE")) for a in "XYZ"])
        self.mag_offset_t = np.array([float(g(f"CAL_MAG0_{a}OFF")) for a in "XYZ"]) * _T_PER_GAUSS
        roll, pitch = math.radians(float(g("SENS_BOARD_X_OFF"))), math.radians(float(g("SENS_BOARD_Y_OFF")))
        self._q_off_inv = euler_to_quat(roll, pitch, 0.0) * np.array([1.0, -1.0, -1.0, -1.0])
        self._r_off = quat_to_rotmat(euler_to_quat(roll, pitch, 0.0))
        self._identity = (not self.accel_offset.any() and np.all(self.accel_scale == 1.0)
                          and not self.mag_offset_t.any() and roll == 0.0 and pitch == 0.0)  # fmt: skip

    def imu(self, reading):
        """``reading`` (``sim.sensors.ImuReading``, body FLU) corrected; itself when nothing is calibrated."""
        if reading is None or self._identity:
            return reading
        accel = (frames.flu_to_frd(reading.accel_m_s2) - self.accel_offset) * self.accel_scale
        mag = frames.flu_to_frd(reading.mag_t) - self.mag_offset_t
        gyro = frames.flu_to_frd(reading.gyro_rad_s)
        r = self._r_off
        q_ned = quat_multiply(frames.quaternion_zup_to_ned(reading.quaternion), self._q_off_inv)
        q = frames.quaternion_ned_to_zup(q_ned)
        return dataclasses.replace(reading, accel_m_s2=frames.frd_to_flu(r @ accel),
                                   gyro_rad_s=frames.frd_to_flu(r @ gyro), mag_t=frames.frd_to_flu(r @ mag),
                                   quaternion=q, euler_rad=quat_to_euler(q))  # fmt: skip

    def readings(self, readings):
        """A ``SensorReadings`` with its IMU reading corrected."""
        if readings is None or readings.imu is None or self._identity:
            return readings
        return dataclasses.replace(readings, imu=self.imu(readings.imu))
