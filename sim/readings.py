"""What the sensors report, as plain frozen data: the one contract between the world and the onboard software.

The simulated sensors (:mod:`sim.sensors`) produce these and the onboard
estimator and autopilot read them; the onboard code imports this module and
never the sensors, the plant or the world, so any source of readings (the
simulated world, another simulator, a recorded log, a rig) can feed it.
Frames are the paper's: K0 z-up, body FLU; SI units.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .frozen import positional_constructor

__all__ = ["NO_READINGS", "BarometerReading", "BatteryReading", "ImuReading", "PositionReading", "SensorReadings",
           "UltrasonicReading"]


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
class BarometerReading:
    """One barometric height, K0 z-up (offset and drift included: it is what the part reads)."""

    time_s: float
    altitude_m: float  # height above the ground plane from the static pressure, m


@dataclass(frozen=True, slots=True)
class SensorReadings:
    """What arrived during one plant step; a field is None when that sensor had no new sample."""

    imu: ImuReading | None
    ultrasonic: UltrasonicReading | None
    position: PositionReading | None
    barometer: BarometerReading | None = None


#: A period in which no sensor reported (immutable, so this one instance serves every quiet step)
NO_READINGS = SensorReadings(None, None, None, None)

# the sensors' per-sample constructors (all fields, in order: sim.frozen)
_make_imu_reading = positional_constructor(ImuReading)
_make_sensor_readings = positional_constructor(SensorReadings)


@dataclass(frozen=True, slots=True)
class BatteryReading:
    """The pack as a battery monitor (power module) reads it: terminal voltage and current drawn, not the charge."""

    voltage_v: float
    current_a: float
