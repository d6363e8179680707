"""Onboard sensors: IMU (with built-in fusion), ultrasonic height, position.

TO BE IMPLEMENTED (see the reading types below: they are the interface).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class ImuReading:
    """One IMU sample. Body axes FLU (the paper's), SI units."""

    time_s: float
    accel_m_s2: np.ndarray  # (3,) specific force, reads +g on body z at rest, level
    gyro_rad_s: np.ndarray  # (3,) body rates
    mag_t: np.ndarray  # (3,) magnetic field, tesla
    quaternion: np.ndarray  # (4,) w,x,y,z, the built-in fusion's attitude estimate, body to K0
    euler_rad: np.ndarray  # (3,) roll, pitch, yaw of that estimate, ZYX, paper convention


@dataclass(frozen=True, slots=True)
class UltrasonicReading:
    """One ultrasonic ranging. ``range_m`` is None when no echo came back."""

    time_s: float
    range_m: float | None  # slant range along the sensor axis, quantised, m
    reason: str  # "ok", "out_of_range", "beyond_cone", "dropout"


@dataclass(frozen=True, slots=True)
class PositionReading:
    """One position-sensor fix, K0 z-up."""

    time_s: float
    position_m: np.ndarray  # (3,)
    velocity_m_s: np.ndarray  # (3,)


@dataclass(frozen=True, slots=True)
class SensorReadings:
    """What arrived during one plant step; a field is None when that sensor had no new sample."""

    imu: ImuReading | None
    ultrasonic: UltrasonicReading | None
    position: PositionReading | None
