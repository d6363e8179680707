"""MAV_CMD_PREFLIGHT_CALIBRATION, answered as PX4 does: ACCEPTED, then the run reported by "[cal]" STATUSTEXTs.

PX4's commander acknowledges the command, runs the calibration and reports
it with the texts of its ``calibration_messages.h`` (``[cal] calibration
started: 2 gyro``, ``[cal] progress <N>``, ``[cal] calibration done: gyro``
or ``... failed: ...``), which QGroundControl and MAVSDK's calibration plugin
parse.  Each is real:

* gyroscope (param1 = 1): the IMU averages its gyro at rest for `GYRO_CAL_S`
  and its attitude fusion takes that bias (``sim.sensors.Imu.calibrate_gyro``,
  the power-up calibration again); it fails when the vehicle turns meanwhile;
* accelerometer (param5 = 1) and magnetometer (param2 = 1): PX4's six-side
  runs (:mod:`autopilot.flight.side_calibration`); in the simulation the
  calibration bench (:mod:`sim.bench`) turns the vehicle to the sides asked;
* level horizon (param5 = 2): :mod:`autopilot.flight.level_calibration`.

The results are stored as PX4's parameters and applied to every IMU reading
(:mod:`autopilot.flight.sensor_corrections`).  A calibration is refused
while armed or while another runs (TEMPORARILY_REJECTED, as PX4); the
barometer, radio, airspeed and other calibrations are UNSUPPORTED, at once.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from autopilot.flight.level_calibration import LevelCalibration
from autopilot.flight.side_calibration import SideCalibration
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
    params : ParamStore or None
        Where the accelerometer, magnetometer and level results are stored
        (without it those calibrations are UNSUPPORTED).
    gravity_m_s2 : float
    """

    def __init__(self, start_gyro: Callable[[float], None], gyro_busy: Callable[[], bool],
                 armed: Callable[[], bool], params=None, gravity_m_s2: float = 9.81):  # fmt: skip
        self._start_gyro = start_gyro
        self._gyro_busy = gyro_busy
        self._armed = armed
        self._params = params
        self._g = gravity_m_s2
        self._routine: SideCalibration | LevelCalibration | None = None  # the non-gyro run in progress
        self._started_s: float | None = None
        self._reported = 0
        self._moved = False
        self._texts: list[tuple[int, str]] = []

    @property
    def running(self) -> bool:
        return self._started_s is not None or self._routine is not None

    @property
    def ticking(self) -> bool:
        """A gyro calibration runs or texts wait: `tick` has something to do (else it returns nothing)."""
        return self._started_s is not None or bool(self._texts)

    def handle(self, cmd: Command, now_s: float) -> CommandResult:
        """The command handler: param1 = 1 gyro, param2 = 1 mag, param5 = 1 accel, 2 level; all 0 cancels."""
        p = [0.0 if not math.isfinite(v) else v for v in cmd.params]
        if all(v == 0 for v in p[:6]):  # cancel: the IMU's average cannot be stopped; it just is not reported
            if self.running:
                self._started_s = self._routine = None
                self._say(M.MAV_SEVERITY_CRITICAL, "[cal] calibration cancelled")
            return CommandResult.accepted()
        which = {(1, 0, 0, 0, 0, 0): "gyro", (0, 1, 0, 0, 0, 0): "mag", (0, 0, 0, 0, 1, 0): "accel",
                 (0, 0, 0, 0, 2, 0): "level"}.get(tuple(int(v) if v == int(v) else -1 for v in p[:6]))  # fmt: skip
        if which is None or (which != "gyro" and self._params is None):
            names = ("gyro", "magnetometer", "ground pressure", "radio", "accelerometer/level", "airspeed")
            wanted = [n for n, v in zip(names, p[:6], strict=True) if v]
            return CommandResult.unsupported(f"{' and '.join(wanted) or 'this'} calibration is not simulated")
        if self._armed():
            return CommandResult.temporarily_rejected("Calibration denied: armed")
        if self.running:
            return CommandResult.temporarily_rejected("Calibration denied: another one is running")
        if which == "level":
            self._routine = LevelCalibration(self._say, self._store, now_s)
            return CommandResult.accepted()
        if which in ("accel", "mag"):
            self._routine = SideCalibration(which, self._g, self._say, self._store, now_s)
            return CommandResult.accepted()
        self._start_gyro(GYRO_CAL_S)
        self._started_s = now_s
        self._reported = 0
        self._moved = False
        self._say(M.MAV_SEVERITY_INFO, "[cal] calibration started: 2 gyro")
        return CommandResult.accepted()

    def note_imu(self, reading, now_s: float) -> None:
        """An IMU reading (``sim.sensors.ImuReading``, uncorrected) during a run."""
        if reading is None:
            return
        if self._routine is not None:
            self._routine.feed(reading, now_s)
            if self._routine.finished:
                self._routine = None
        g = reading.gyro_rad_s
        if self._started_s is not None and g is not None and float(np.max(np.abs(g))) > _MOTION_RAD_S:
            self._moved = True

    def _store(self, values: dict[str, float]) -> str | None:
        """Set the calibration parameters; the first refusal's reason, or None."""
        for name, value in values.items():
            result = self._params.set(name, value)
            if not result.accepted:
                return f"{name}: {result.reason}"
        return None

    def tick(self, now_s: float) -> list[tuple[int, str]]:
        """Progress, done or failed texts due now, as (MAV_SEVERITY, text)."""
        if self._started_s is not None:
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
