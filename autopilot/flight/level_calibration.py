"""PX4's level-horizon calibration: the board's roll and pitch at rest become SENS_BOARD_X_OFF / Y_OFF.

As PX4's ``level_calibration.cpp``: the attitude is averaged over
`LEVEL_AVERAGE_S` (progress every 20 %); a spread of more than 0.5 deg in
roll or pitch meanwhile is motion and the average starts again (at most
`_RETRIES` times); a mean beyond 0.8 rad fails ("excess roll angle").  The
attitude averaged is the sensor's own (before the board offsets), in
MAVLink's NED/FRD Euler angles, and the means are stored in degrees; the
onboard attitude then has the offsets taken out
(:class:`autopilot.flight.sensor_corrections.ImuCorrections`), so a vehicle
standing level reads level.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from autopilot.wire._dialect import mavlink
from sim import frames
from sim.rotations import quat_to_euler

M = mavlink
LEVEL_AVERAGE_S = 0.5  # PX4: calibration_duration
_MOTION_RAD = math.radians(0.5)
_EXCESS_RAD = 0.8
_RETRIES = 50


class LevelCalibration:
    """One level-horizon run.

    Parameters
    ----------
    say : callable
        ``say(severity, text)``.
    store : callable
        ``store(values)``: set these parameters; returns an error text or None.
    now_s : float
    """

    def __init__(self, say: Callable[[int, str], None], store: Callable[[dict[str, float]], str | None],
                 now_s: float):  # fmt: skip
        self._say, self._store = say, store
        self.finished = self.succeeded = False
        self._retries = 0
        say(M.MAV_SEVERITY_INFO, "[cal] calibration started: 2 level")
        self._restart(now_s)

    def _restart(self, now_s: float) -> None:
        self._from = now_s
        self._angles: list[tuple[float, float]] = []
        self._reported = -100

    def feed(self, reading, now_s: float) -> None:
        """One IMU reading (its built-in fusion's attitude, uncorrected)."""
        if self.finished or reading is None:
            return
        roll, pitch, _ = quat_to_euler(frames.quaternion_zup_to_ned(reading.quaternion))
        self._angles.append((roll, pitch))
        progress = int(100 * (now_s - self._from) / LEVEL_AVERAGE_S)
        if progress < 100:
            if progress >= self._reported + 20:
                self._reported = progress
                self._say(M.MAV_SEVERITY_INFO, f"[cal] progress <{progress}>")
            return
        a = np.array(self._angles)
        if np.any(a.max(axis=0) - a.min(axis=0) >= _MOTION_RAD) and self._retries < _RETRIES:
            self._retries += 1
            self._restart(now_s)
            return
        self.finished = True
        self._say(M.MAV_SEVERITY_INFO, "[cal] progress <100>")
        roll_mean, pitch_mean = a.mean(axis=0)
        why = None
        if np.any(a.max(axis=0) - a.min(axis=0) >= _MOTION_RAD):
            why = "motion during calibration"
        elif abs(roll_mean) > _EXCESS_RAD:
            why = "excess roll angle"
        elif abs(pitch_mean) > _EXCESS_RAD:
            why = "excess pitch angle"
        else:
            self.result = {"SENS_BOARD_X_OFF": math.degrees(roll_mean), "SENS_BOARD_Y_OFF": math.degrees(pitch_mean)}
            why = self._store(self.result)
        if why is None:
            self.succeeded = True
            self._say(M.MAV_SEVERITY_INFO, "[cal] calibration done: level")
        else:
            self._say(M.MAV_SEVERITY_CRITICAL, why)
            self._say(M.MAV_SEVERITY_CRITICAL, "[cal] calibration failed: level")
