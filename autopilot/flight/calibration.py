"""MAV_CMD_PREFLIGHT_CALIBRATION, answered as PX4 does: ACCEPTED, then the run reported by "[cal]" STATUSTEXTs.

PX4's commander acknowledges the command, runs the calibration and reports
it with the texts of its ``calibration_messages.h`` (``[cal] calibration
started: 2 gyro``, ``[cal] progress <N>``, ``[cal] calibration done: gyro``
or ``... failed: ...``), which QGroundControl and MAVSDK's calibration plugin
parse.  The gyroscope calibration is real: the IMU averages its gyro at rest
for `GYRO_CAL_S` and its attitude fusion takes that bias
(``sim.sensors.Imu.calibrate_gyro``, the power-up calibration again).  It is
refused while armed (TEMPORARILY_REJECTED, as PX4) and fails when the vehicle
turns meanwhile.  The accelerometer (six orientations by hand), magnetometer
(turning the vehicle through every axis), level-horizon, barometer and radio
calibrations need a vehicle handled by a person: UNSUPPORTED, at once.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from autopilot.mavlink.commands import Command, CommandResult
from autopilot.wire._dialect import mavlink

M = mavlink
GYRO_CAL_S = 2.0  # how long the gyro is averaged at rest
_MOTION_RAD_S = 0.2  # a gyro reading beyond this (after the bias) during the average: the vehicle moved
_PROGRESS_STEP = 10  # percent between progress texts (PX4: every 10 %)


class Calibrations:
    """The calibration the vehicle is running, if any.

    Parameters
    ----------
    start_gyro : callable
        ``start_gyro(duration_s)``: begin the IMU's at-rest gyro average.
    gyro_busy : callable
        ``gyro_busy() -> bool``: the average is still running.
    armed : callable
        ``armed() -> bool``.
    """

    def __init__(self, start_gyro: Callable[[float], None], gyro_busy: Callable[[], bool],
                 armed: Callable[[], bool]):  # fmt: skip
        self._start_gyro = start_gyro
        self._gyro_busy = gyro_busy
        self._armed = armed
        self._started_s: float | None = None
        self._reported = 0
        self._moved = False
        self._texts: list[tuple[int, str]] = []

    @property
    def running(self) -> bool:
        return self._started_s is not None

    def handle(self, cmd: Command, now_s: float) -> CommandResult:
        """The command handler: param1 = 1 gyro; every parameter 0 cancels; the rest UNSUPPORTED."""
        p = [0.0 if not math.isfinite(v) else v for v in cmd.params]
        if all(v == 0 for v in p):  # cancel: the IMU's average cannot be stopped; it just is not reported
            if self.running:
                self._started_s = None
                self._say(M.MAV_SEVERITY_INFO, "[cal] calibration cancelled")
            return CommandResult.accepted()
        if p[0] != 1 or any(p[1:6]):
            names = ("gyro", "magnetometer", "ground pressure", "radio", "accelerometer/level", "airspeed")
            wanted = [n for n, v in zip(names, p[:6], strict=True) if v][1 if p[0] == 1 else 0 :]
            return CommandResult.unsupported(f"{', '.join(wanted) or 'this'} calibration is not simulated "
                                             "(it needs the vehicle turned by hand)")  # fmt: skip
        if self._armed():
            return CommandResult.temporarily_rejected("Calibration denied: armed")
        if self.running:
            return CommandResult.temporarily_rejected("Calibration denied: another one is running")
        self._start_gyro(GYRO_CAL_S)
        self._started_s = now_s
        self._reported = 0
        self._moved = False
        self._say(M.MAV_SEVERITY_INFO, "[cal] calibration started: 2 gyro")
        return CommandResult.accepted()

    def note_gyro(self, gyro_rad_s) -> None:
        """A gyro reading during the run (motion fails the calibration)."""
        if self.running and gyro_rad_s is not None and float(np.max(np.abs(gyro_rad_s))) > _MOTION_RAD_S:
            self._moved = True

    def tick(self, now_s: float) -> list[tuple[int, str]]:
        """Progress, done or failed texts due now, as (MAV_SEVERITY, text)."""
        if self.running:
            if self._moved:
                self._started_s = None
                self._say(M.MAV_SEVERITY_CRITICAL, "[cal] calibration failed: motion, keep the vehicle still")
            elif not self._gyro_busy():
                self._started_s = None
                self._say(M.MAV_SEVERITY_INFO, "[cal] progress <100>")
                self._say(M.MAV_SEVERITY_INFO, "[cal] calibration done: gyro")
            else:
                pct = int(100 * (now_s - self._started_s) / GYRO_CAL_S) // _PROGRESS_STEP * _PROGRESS_STEP
                if _PROGRESS_STEP <= pct < 100 and pct > self._reported:
                    self._reported = pct
                    self._say(M.MAV_SEVERITY_INFO, f"[cal] progress <{pct}>")
        out, self._texts = self._texts, []
        return out

    def _say(self, severity: int, text: str) -> None:
        self._texts.append((severity, text))
