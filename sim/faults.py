"""The ``SIM_*`` parameters applied to a :class:`~sim.world.World`: wind and tosses, sensor noise, faults.

The parameters arrive where PX4 SITL's do, in the autopilot's parameter set
(over MAVLink PARAM_SET, from a parameter file, from ``--fault``); the
harness that joins the autopilot to the world hands their values here, and
only the world changes: the onboard software is not told.  The radio
blackout (``SIM_LINK_BLK``) acts on the link, not on the world: the harness
keeps it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

from . import frames
from .world import World

#: Parameters whose change is a fault injection (announced as such by the harness).
FAULT_PREFIXES = ("SIM_GYR", "SIM_ACC", "SIM_SONAR", "SIM_GPS", "SIM_ENGINE", "SIM_LINK")


def is_fault(name: str) -> bool:
    """``name`` injects a fault (a failing sensor, motor or link), rather than weather or noise."""
    return name.startswith(FAULT_PREFIXES)


class WorldFaults:
    """The ``SIM_*`` settings of one world, applied on every change.

    Parameters
    ----------
    world : World
    """

    def __init__(self, world: World) -> None:
        if not isinstance(world, World):
            raise TypeError(f"world: must be a sim.world.World, got {type(world).__name__}")
        self.world = world
        self._gyro_bias_injected = np.zeros(3)  # FLU, rad/s: what SIM_GYR_BIAS_* added so far

    def apply(self, value: Callable[[str], float]) -> None:
        """Set the world to the parameters ``value(name)`` gives (every ``SIM_*`` but ``SIM_LINK_BLK``).

        A gyro bias is a step from the bias injected so far (the sensor's own
        bias and its random walk are kept); the wind blows *from*
        ``SIM_WIND_DIR`` (degrees clockwise from north).
        """
        g = value
        world = self.world
        sensors = world.sensors
        sensors.set_noise_scale(float(g("SIM_NOISE_SCALE")))
        bias_flu = frames.frd_to_flu(np.array([g("SIM_GYR_BIAS_X"), g("SIM_GYR_BIAS_Y"), g("SIM_GYR_BIAS_Z")]))
        if np.any(bias_flu != self._gyro_bias_injected):
            sensors.imu.inject_gyro_bias_step(bias_flu - self._gyro_bias_injected)
            self._gyro_bias_injected = bias_flu
        sensors.imu.stick_accelerometer(bool(g("SIM_ACC_STUCK")))
        sensors.imu.set_output_errors([g(f"SIM_ACC_SCL_{a}") for a in "XYZ"],  # a scale is the same in FLU and FRD
                                      frames.frd_to_flu(np.array([g(f"SIM_MAG_OFF_{a}") for a in "XYZ"]) * 1e-4))
        sensors.ultrasonic.force_dropout(bool(g("SIM_SONAR_FAIL")))
        sensors.position.force_failure(bool(g("SIM_GPS_FAIL")))
        failed, mul = int(g("SIM_ENGINE_FAIL")), float(g("SIM_ENGINE_MUL"))
        world.set_motor_thrust_fraction([mul if failed >> i & 1 else 1.0 for i in range(4)])
        speed, direction = g("SIM_WIND_SPD"), math.radians(g("SIM_WIND_DIR"))
        # wind blowing *from* direction (clockwise from north): velocity points the other way; K0 y is west
        wind = (-speed * math.cos(direction), speed * math.sin(direction), 0.0)
        env = dataclasses.replace(world.environment.params, wind_mean_m_s=wind,
                                  turbulence_sigma_m_s=g("SIM_WIND_TURB"), toss_rate_per_s=g("SIM_TOSS_RATE"),
                                  toss_torque_n_m=g("SIM_TOSS_TORQ"))  # fmt: skip
        world.environment.reconfigure(env)


__all__ = ["FAULT_PREFIXES", "WorldFaults", "is_fault"]
