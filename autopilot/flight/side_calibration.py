"""PX4's six-side calibrations (accelerometer, magnetometer), fed one IMU reading at a time.

PX4's commander (``calibration_routines.cpp``, ``calibrate_from_orientation``)
announces the sides still to do (``[cal] pending: back front ...``), waits
until the accelerometer has been still for a while (an exponential moving
average and a max-hold dispersion, `_STILL_M_S2`), names the side the
gravity vector says the vehicle rests on (``[cal] back orientation
detected``; the sides of `sim.bench.SIDES`), runs the sensor's worker on it
and says ``[cal] back side done, rotate to a different side``.  The workers:

* accelerometer (``accelerometer_calibration.cpp``): the mean specific force
  over `ACCEL_AVERAGE_S` on each side; from the six means, per axis, the
  offset is the mean of the +g and -g sides and the scale the diagonal of
  ``g A^-1`` (``calculate_calibration_values``).  Stored as PX4's
  ``CAL_ACC0_[XYZ]OFF`` (m/s^2) and ``CAL_ACC0_[XYZ]SCALE``, sensor FRD;
* magnetometer (``mag_calibration.cpp``): the field while the vehicle turns
  a full turn about the vertical on each side (the gyro measures the turn);
  a least-squares sphere through all the samples gives the hard-iron offset,
  stored as ``CAL_MAG0_[XYZ]OFF`` (gauss, FRD).

Sans IO and in simulated time: :meth:`SideCalibration.feed` takes each IMU
reading (body FLU, as the sensor gives it, before any correction).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from autopilot.wire._dialect import mavlink
from sim import frames

M = mavlink
SIDE_ORDER = ("back", "front", "left", "right", "up", "down")  # PX4's detect_orientation_return order
#: FRD unit vector the specific force points along on each side (PX4's detect_orientation)
_SIDE_AXIS = {"back": (1, 0, 0), "front": (-1, 0, 0), "left": (0, 1, 0), "right": (0, -1, 0),
              "up": (0, 0, 1), "down": (0, 0, -1)}  # fmt: skip
_EMA_S = 0.5  # PX4: EMA time constant
_STILL_M_S2 = 0.25  # PX4: normal still threshold (x3 when lenient, as for the magnetometer)
_SIDE_ERR_M_S2 = 5.0  # PX4: accel error threshold when naming the side
STILL_S = {"accel": 1.3, "mag": 0.5}  # PX4: still time required (lenient for the magnetometer)
DETECT_TIMEOUT_S = 90.0  # PX4: no rest position this long: failed
ACCEL_AVERAGE_S = 1.0  # the accelerometer's mean on each side
MAG_TURN_RAD = 2 * math.pi  # a full turn about the vertical on each side
MAG_SIDE_TIMEOUT_S = 30.0
_MAX_FAILURES = 4  # PX4: orientation failures before "timeout: no motion"
_T_PER_GAUSS = 1e-4
ACCEL_OFFSET_MAX_M_S2 = 2.0  # beyond these the sensor is broken, not miscalibrated
ACCEL_SCALE_RANGE = (0.8, 1.2)
MAG_OFFSET_MAX_GAUSS = 2.0


def sphere_fit(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares sphere through ``points`` (N, 3): centre and radius (solves ``|p|^2 = 2 p.c + k``)."""
    a = np.column_stack((2.0 * points, np.ones(len(points))))
    sol, *_ = np.linalg.lstsq(a, np.sum(points**2, axis=1), rcond=None)
    c = sol[:3]
    return c, math.sqrt(max(float(sol[3] + c @ c), 0.0))


def accel_offsets_scales(means: dict[str, np.ndarray], g: float) -> tuple[np.ndarray, np.ndarray]:
    """PX4's ``calculate_calibration_values``: per-axis offset and scale (FRD) from the six sides' means."""
    plus, minus = ("back", "left", "up"), ("front", "right", "down")  # +g and -g on x, y, z
    offs = np.array([(means[plus[i]][i] + means[minus[i]][i]) / 2 for i in range(3)])
    a = np.array([means[plus[i]] - offs for i in range(3)])
    t = np.linalg.inv(a) * g
    return offs, np.diag(t).copy()


class SideCalibration:
    """One accelerometer or magnetometer calibration run (see the module docstring).

    Parameters
    ----------
    sensor : str
        ``"accel"`` or ``"mag"``.
    gravity_m_s2 : float
    say : callable
        ``say(severity, text)``: a STATUSTEXT.
    store : callable
        ``store(values)``: set these parameters (name to value); returns an error text or None.
    now_s : float
        When the run starts.
    """

    def __init__(self, sensor: str, gravity_m_s2: float, say: Callable[[int, str], None],
                 store: Callable[[dict[str, float]], str | None], now_s: float):  # fmt: skip
        if sensor not in STILL_S:
            raise ValueError(f"sensor: must be accel or mag, got {sensor!r}")
        self.sensor = sensor
        self._g = gravity_m_s2
        self._say = say
        self._store = store
        self.done: set[str] = set()
        self.finished = False
        self.succeeded = False
        self._failures = 0
        self._means: dict[str, np.ndarray] = {}
        self._mag: list[np.ndarray] = []
        self._last_t: float | None = None
        say(M.MAV_SEVERITY_INFO, f"[cal] calibration started: 2 {sensor}")
        self._announce(now_s)

    # ------------------------------------------------------------ the orientation loop
    def _announce(self, now_s: float) -> None:
        pending = " ".join(s for s in SIDE_ORDER if s not in self.done)
        self._say(M.MAV_SEVERITY_INFO, f"[cal] pending: {pending}")
        self._say(M.MAV_SEVERITY_INFO, "[cal] hold vehicle still on a pending side")
        self._phase = "detect"
        self._detect_from = now_s
        self._ema: np.ndarray | None = None
        self._disp = np.zeros(3)
        self._still_since: float | None = None

    def feed(self, reading, now_s: float) -> None:
        """One IMU reading (``sim.sensors.ImuReading``, body FLU, uncorrected)."""
        if self.finished or reading is None:
            return
        dt = 0.0 if self._last_t is None else max(now_s - self._last_t, 0.0)
        self._last_t = now_s
        accel = frames.flu_to_frd(reading.accel_m_s2)
        if self._phase == "detect":
            self._detect(accel, dt, now_s)
        elif self._phase == "accel":
            self._sum += accel
            self._n += 1
            if now_s - self._side_from >= ACCEL_AVERAGE_S:
                self._means[self._side] = self._sum / self._n
                self._side_done(now_s)
        elif self._phase == "mag":
            self._mag_sample(reading, dt, now_s)

    def _detect(self, accel: np.ndarray, dt: float, now_s: float) -> None:
        thr2 = (_STILL_M_S2 * (3.0 if self.sensor == "mag" else 1.0)) ** 2
        if self._ema is None:
            self._ema = accel.copy()
        w = min(dt / _EMA_S, 1.0)
        d = accel - self._ema
        self._ema += d * w
        self._disp = np.maximum(self._disp * (1.0 - w), np.minimum(d * d, 8.0 * thr2))
        if np.all(self._disp < thr2):
            if self._still_since is None:
                self._say(M.MAV_SEVERITY_INFO, "[cal] detected rest position, hold still...")
                self._still_since = now_s
            elif now_s - self._still_since > STILL_S[self.sensor]:
                self._on_rest(now_s)
                return
        elif np.any(self._disp > 4.0 * thr2) and self._still_since is not None:
            self._say(M.MAV_SEVERITY_INFO, "[cal] detected motion, hold still...")
            self._still_since = None
        if self._still_since is None and now_s - self._detect_from > DETECT_TIMEOUT_S:
            self._fail("timeout: no rest position", now_s)

    def _on_rest(self, now_s: float) -> None:
        side = next((s for s, axis in _SIDE_AXIS.items()
                     if np.all(np.abs(self._ema - self._g * np.array(axis)) < _SIDE_ERR_M_S2)), None)  # fmt: skip
        if side is None or side in self.done:
            self._failures += 1
            if side is None:
                self._say(M.MAV_SEVERITY_CRITICAL, "ERROR: invalid orientation")
            else:
                self._say(M.MAV_SEVERITY_INFO, f"[cal] {side} side already completed")
            if self._failures > _MAX_FAILURES:
                self._fail("timeout: no motion", now_s)
            else:
                self._announce(now_s)
            return
        self._failures = 0
        self._side, self._side_from = side, now_s
        self._say(M.MAV_SEVERITY_INFO, f"[cal] {side} orientation detected")
        if self.sensor == "accel":
            self._phase, self._sum, self._n = "accel", np.zeros(3), 0
        else:
            self._phase, self._turned_rad, self._reported = "mag", 0.0, -1
            self._say(M.MAV_SEVERITY_INFO, "[cal] Rotate vehicle around the detected orientation")

    def _mag_sample(self, reading, dt: float, now_s: float) -> None:
        axis = np.array(_SIDE_AXIS[self._side], dtype=float)  # the FRD axis that points along gravity's push
        self._turned_rad += abs(float(frames.flu_to_frd(reading.gyro_rad_s) @ axis)) * dt
        self._mag.append(frames.flu_to_frd(reading.mag_t) / _T_PER_GAUSS)
        part = min(self._turned_rad / MAG_TURN_RAD, 1.0)
        pct = int(100 * (len(self.done) + part) / len(SIDE_ORDER))
        if pct // 5 > self._reported:
            self._reported = pct // 5
            self._say(M.MAV_SEVERITY_INFO, f"[cal] {self._side} side calibration: progress <{pct}>")
        if self._turned_rad >= MAG_TURN_RAD:
            self._side_done(now_s)
        elif now_s - self._side_from > MAG_SIDE_TIMEOUT_S:
            self._fail("timeout: no rotation", now_s)

    def _side_done(self, now_s: float) -> None:
        self._say(M.MAV_SEVERITY_INFO, f"[cal] {self._side} side done, rotate to a different side")
        self.done.add(self._side)
        self._say(M.MAV_SEVERITY_INFO, f"[cal] progress <{100 * len(self.done) // len(SIDE_ORDER)}>")
        if len(self.done) == len(SIDE_ORDER):
            self._finish(now_s)
        else:
            self._announce(now_s)

    # ------------------------------------------------------------ results
    def _finish(self, now_s: float) -> None:
        if self.sensor == "accel":
            offs, scale = accel_offsets_scales(self._means, self._g)
            if np.any(np.abs(offs) > ACCEL_OFFSET_MAX_M_S2) or np.any(scale < ACCEL_SCALE_RANGE[0]) or np.any(
                    scale > ACCEL_SCALE_RANGE[1]):  # fmt: skip
                return self._fail("accel offset or scale out of range", now_s)
            values = {f"CAL_ACC0_{a}OFF": float(v) for a, v in zip("XYZ", offs, strict=True)}
            values |= {f"CAL_ACC0_{a}SCALE": float(v) for a, v in zip("XYZ", scale, strict=True)}
        else:
            centre, radius = sphere_fit(np.array(self._mag))
            if np.any(np.abs(centre) > MAG_OFFSET_MAX_GAUSS) or not radius > 0:
                return self._fail("mag offset out of range", now_s)
            values = {f"CAL_MAG0_{a}OFF": float(v) for a, v in zip("XYZ", centre, strict=True)}
        error = self._store(values)
        if error is not None:
            return self._fail(f"to set parameters ({error})", now_s)
        self.finished = self.succeeded = True
        self.result = values
        self._say(M.MAV_SEVERITY_INFO, f"[cal] calibration done: {self.sensor}")

    def _fail(self, why: str, now_s: float) -> None:
        self.finished = True
        self._say(M.MAV_SEVERITY_CRITICAL, f"[cal] calibration failed: {why}")
