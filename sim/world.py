"""The simulated world as the onboard computer meets it: plant, environment, sensors.

:class:`World` advances the plant a whole control period at once with the
rotor commands held (zero-order hold, as a real ESC holds its last command)
and gathers the sensor readings that arrived meanwhile.  Randomness: one
``np.random.Generator`` handed in, split into independent streams for the
environment and the sensors so that switching one on or off does not change
the other's noise.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .bench import CalibrationBench
from .carry import Carry
from .environment import Toss, WindAndTosses
from .params import Vehicle
from .plant import Plant, Truth, initial_state
from .readings import NO_READINGS, BatteryReading, SensorReadings, _make_sensor_readings
from .sensors import SensorSuite


def _merge(a: SensorReadings | None, b: SensorReadings) -> SensorReadings:
    """Readings of one period: the latest of each sensor."""
    if a is None:
        return b
    return _make_sensor_readings(
        b.imu if b.imu is not None else a.imu,
        b.ultrasonic if b.ultrasonic is not None else a.ultrasonic,
        b.position if b.position is not None else a.position,
        b.barometer if b.barometer is not None else a.barometer,
    )


class World:
    """Plant + wind and tosses + sensors, stepped per control period.

    Parameters
    ----------
    vehicle : Vehicle
    rng : np.random.Generator
    plant_rate_hz : float
    state : initial plant state vector (see :func:`sim.plant.initial_state`); resting if None.
    position_sensor, barometer : bool or None
        Override of the vehicle's ``sensors.position.enabled`` / ``sensors.barometer.enabled``.
    tosses : sequence of Toss
        Scheduled tosses (random ones follow ``environment.toss_rate_per_s``).
    """

    def __init__(self, vehicle: Vehicle, rng: np.random.Generator, plant_rate_hz: float = 1000.0, state=None,
                 position_sensor: bool | None = None, tosses: tuple[Toss, ...] = (),
                 barometer: bool | None = None):  # fmt: skip
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng: must be a numpy.random.Generator, got {type(rng).__name__}")
        env_rng, sensor_rng = rng.spawn(2)
        self.vehicle = vehicle
        self.environment = WindAndTosses(vehicle.environment, env_rng, schedule=tosses)
        self.plant = Plant(vehicle, rate_hz=plant_rate_hz, environment=self.environment, state=state)
        self.sensors = SensorSuite(vehicle.sensors, vehicle.environment.gravity_m_s2, sensor_rng,
                                   position_enabled=position_sensor, barometer_enabled=barometer)  # fmt: skip
        self._truth: Truth | None = self.plant.truth()
        self._speed_factor = np.ones(4)  # per rotor: sqrt of the thrust fraction a failing motor still gives
        self._motor_fault = False
        #: The hands that hold the vehicle: turn it for a calibration (:class:`sim.bench.CalibrationBench`) or
        #: carry it up to a toss (:class:`sim.carry.Carry`); None: no one.  Anything with ``held(truth)``.
        #: While they hold the vehicle, the sensors see the state they hold, not the plant's.
        self.bench: CalibrationBench | Carry | None = None
        self._period_s, self._period_steps = math.nan, 0  # the last advance's duration and its plant steps

    @property
    def motor_thrust_fraction(self) -> np.ndarray:
        """Per rotor, the fraction of the commanded thrust it gives (1 = healthy; a copy)."""
        return self._speed_factor**2

    def set_motor_thrust_fraction(self, fraction) -> None:
        """A motor losing thrust: rotor ``i`` gives only ``fraction[i]`` (0...1) of the thrust commanded.

        The fault sits between the onboard computer and the rotor: the ESC
        spins the rotor at ``sqrt(fraction)`` times the commanded speed (thrust
        is quadratic in speed), as a motor that cannot deliver its torque
        would; the controller is not told.
        """
        f = np.asarray(fraction, dtype=float)
        if f.shape != (4,) or not np.all(np.isfinite(f)) or np.any(f < 0) or np.any(f > 1):
            raise ValueError(f"fraction: must be 4 numbers in [0, 1], got {fraction!r}")
        self._speed_factor = np.sqrt(f)
        self._motor_fault = bool(np.any(f < 1.0))

    @property
    def time_s(self) -> float:
        return self.plant.time_s

    @property
    def battery_soc(self) -> float:
        """The battery's state of charge, 0..1, now (cheaper than ``truth.battery_soc``)."""
        return self.plant.battery_soc

    def battery_reading(self) -> BatteryReading:
        """The pack as a battery monitor reads it after the last :meth:`advance`: voltage and current, not the charge."""
        voltage_v, current_a = self.plant.battery_terminal()
        return BatteryReading(voltage_v, current_a)

    @property
    def truth(self) -> Truth:
        """The true state at the end of the last :meth:`advance` (built on first use)."""
        if self._truth is None:
            self._truth = self.plant.truth()
        return self._truth

    def place(self, state) -> None:
        """The vehicle is in ``state`` now (:meth:`sim.plant.Plant.place`: the hands let go); the clock runs on."""
        self.plant.place(state)
        self._truth = None

    def advance(self, rotor_speed_cmd_rad_s, duration_s: float) -> SensorReadings:
        """Run the plant for ``duration_s`` (a whole number of plant steps) on held commands.

        The sensors see the true state after every step at which one of them
        is due (:attr:`sim.sensors.SensorSuite.next_due_s`); the steps in
        between run as one compiled loop (:meth:`sim.plant.Plant.advance`),
        and no :class:`~sim.plant.Truth` is built for them, nor when only the
        IMU is due (:meth:`sim.sensors.SensorSuite.sample_state` reads the
        plant's state buffer) and no hands hold the vehicle.  The result is
        the same, bit for bit, as sampling the sensors after every step.

        Returns
        -------
        SensorReadings
            The latest reading of each sensor that reported meanwhile.
        """
        plant, sensors = self.plant, self.sensors
        if self._motor_fault:
            rotor_speed_cmd_rad_s = np.asarray(rotor_speed_cmd_rad_s, dtype=float) * self._speed_factor
        if duration_s != self._period_s:  # (the steps of a period: computed once per period length)
            self._period_s, self._period_steps = duration_s, max(1, round(duration_s / plant.dt_s))
        n = self._period_steps
        self._truth = None  # built when asked for
        due = sensors.next_due_s
        n -= plant.advance(rotor_speed_cmd_rad_s, n, due)
        if n == 0 and plant.time_s < due:  # the usual period: no sensor due in it
            return NO_READINGS
        readings = None
        while True:
            if plant.time_s >= due:
                readings = _merge(readings, self._sample_sensors())
            if n <= 0:
                return NO_READINGS if readings is None else readings
            due = sensors.next_due_s
            self._truth = None  # (a Truth built for the sensors is the state before these steps)
            n -= plant.advance(rotor_speed_cmd_rad_s, n, due)

    def _sample_sensors(self) -> SensorReadings:
        """The sensors at the plant's present step: from its state buffer unless hands hold the vehicle.

        A :class:`~sim.plant.Truth` they need is the one :attr:`truth` keeps (built once per step).
        """
        if self.bench is None:
            return self.sensors.sample_state(self.plant.time_s, self.plant.state_buffer, self._current_truth)
        return self.sensors.sample(self.bench.held(self.truth))

    def _current_truth(self) -> Truth:
        return self.truth


def with_overrides(vehicle: Vehicle, *, wind_m_s: float | None = None, toss_rate_per_s: float | None = None,
                   position_sensor: bool | None = None, barometer: bool | None = None) -> Vehicle:  # fmt: skip
    """The vehicle with the command-line overrides of wind, tosses, the position sensor and the barometer."""
    env = vehicle.environment
    if wind_m_s is not None:
        if not math.isfinite(wind_m_s):
            raise ValueError(f"wind_m_s: must be finite, got {wind_m_s!r}")
        env = dataclasses.replace(env, wind_mean_m_s=(wind_m_s, 0.0, 0.0), turbulence_sigma_m_s=0.2 * abs(wind_m_s))
    if toss_rate_per_s is not None:
        if not (math.isfinite(toss_rate_per_s) and toss_rate_per_s >= 0):
            raise ValueError(f"toss_rate_per_s: must be a finite number >= 0, got {toss_rate_per_s!r}")
        env = dataclasses.replace(env, toss_rate_per_s=toss_rate_per_s)
    sensors = vehicle.sensors
    if position_sensor is not None:
        sensors = dataclasses.replace(sensors, position=dataclasses.replace(sensors.position, enabled=position_sensor))
    if barometer is not None:
        sensors = dataclasses.replace(sensors, barometer=dataclasses.replace(sensors.barometer, enabled=barometer))
    return vehicle.replace(environment=env, sensors=sensors)


__all__ = ["World", "with_overrides", "initial_state"]
