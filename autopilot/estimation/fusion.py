"""The Kalman estimator's update half: each reading gated, fused (or counted as refused) and its group's reset.

:class:`ReadingFusion` is the base of
:class:`~autopilot.estimation.kalman.KalmanEstimator`, which builds
everything it reads (the filter's state and packed buffers, the groups'
matrices, gates, resets and counters); the prediction and the estimate
stay there.  The time-varying filter fuses the readings one after the
other, the steady filter all on the same prediction.
"""

from __future__ import annotations

import math

import numpy as np

from .compiled import imu_step
from .gating import ACCEPTED, SATURATED
from .kernels import group_update, joseph_fixed_kernel, wrap_scalar
from .measurements import arrived
from .model import YAW

__all__ = ["ReadingFusion"]

_NONE3 = (None, None, None)
_F8 = np.dtype(np.float64)  # (the native float64 dtype is one object: `is` costs less than ==; any other
# dtype, equal or not, takes the reference path, which validates it)


def _float3(euler, gyro) -> bool:
    """Whether an IMU reading's attitude and rates are float (3,) arrays, as the compiled IMU step takes them."""
    return (type(euler) is np.ndarray and type(gyro) is np.ndarray and euler.shape == (3,) and gyro.shape == (3,)
            and euler.dtype is _F8 and gyro.dtype is _F8)  # fmt: skip


class ReadingFusion:
    """:meth:`update`: the readings of one sample into the filter (see the module)."""

    def _innovation(self, group: str, reading, x, p, fuse: bool):
        """Validate a reading: ``(nu, R)`` when it passes the gate, or the reason it is not fused.

        With ``fuse`` an accepted reading is also fused into ``x`` and ``p``
        (in place, the time-varying filter's update).

        ``"reset"``: the gate had rejected the group for ``gate_reset_s``, and
        the measured states were reset to this reading (:meth:`GateResets.reset`).
        """
        fast = None
        if self.compiled:  # one kernel call: measurement, innovation, gate statistic, update
            if group == "imu":
                fast = self._imu_compiled(reading, fuse)
            else:
                fast = self._groups.innovation(group, reading, self._kf.buf, fuse)
        if fast is not None:
            if isinstance(fast, str):
                return fast
            r, nu, k, nis = fast
        else:
            nu, k = self._nu[group], self._k[group]
            measured = self._measure[group](reading, x, p)
            if isinstance(measured, str):
                return measured
            z, r = measured
            nis = group_update(z, x, p, self._h[group], r, 2 if group == "imu" else -1, self._gate_threshold[group],
                               fuse, nu, k)  # fmt: skip
        return self._gated(group, r, nu, k, nis, fuse)

    def _gated(self, group: str, r, nu, k, nis: float, fuse: bool):
        """The gate's verdict on a tested reading (innovation ``nu``, gain ``k``, statistic ``nis``): ``(nu, R)``
        when it passed (and was fused, with ``fuse``), else ``"gate"`` or ``"reset"`` (see :meth:`_innovation`)."""
        self._nis[group] = nis
        self._nis_view = None
        if nis <= self._gate_threshold[group]:  # the kernel fused it on the same test
            self._resets.passed(group)
            if fuse:
                self._kf.K = k
            return nu, r
        nu_rate = self._resets.rejected(group, self._time_s, nu)
        if nu_rate is None:
            return "gate"
        x, p = self._resets.reset(group, self.x, self.covariance if self._propagate else None, nu, r, nu_rate)
        self._kf.x = x
        if p is not None:  # (a fixed covariance stays what it is)
            self._kf.P = p
        return "reset"

    def _imu_compiled(self, reading, fuse: bool):
        """:func:`~autopilot.estimation.compiled.imu_step` of an IMU reading: ``(R, nu, K, nis)`` or a reason, or
        None for a reading whose fields are not float (3,) arrays (the reference path validates those)."""
        euler, gyro = reading.euler_rad, reading.gyro_rad_s
        if euler is None or gyro is None:
            self._measurements.clipped = False
            return "missing"
        if not _float3(euler, gyro):
            return None
        code, nis = imu_step(self._kf.buf, self._imu.buf, euler, gyro, fuse)
        return self._imu_outcome(code, nis)

    def _imu_outcome(self, code: int, nis: float):
        """``(R, nu, K, nis)`` of :func:`~autopilot.estimation.compiled.imu_step`'s outcome (where the kernel wrote
        nu and K), or ``"non_finite"``."""
        self._measurements.clipped = code == 2
        if code == 1:
            return "non_finite"
        imu = self._imu
        return (imu.r_wide if code == 2 and self.options.gyro_clip else imu.r), imu.nu, imu.k, nis

    def imu_alone(self, readings):
        """``(IMU buffer, euler, gyro)`` when ``readings`` hold an IMU reading alone that a compiled caller may
        test and fuse itself (:func:`~autopilot.estimation.compiled.imu_step`, ``fuse`` true, on the packed
        buffer, then :meth:`imu_fused`); else None (:meth:`update` fuses them)."""
        if not self.compiled or self.kind != "time_varying":
            return None
        try:
            imu, others = readings.imu, (readings.ultrasonic, readings.position, readings.barometer)
        except AttributeError:
            return None
        if imu is None or others != _NONE3:
            return None
        euler, gyro = imu.euler_rad, imu.gyro_rad_s
        if not _float3(euler, gyro):
            return None
        if self._accel_thrust:  # measured after this sample's prediction, as update() does: see imu_fused
            f_z = float(imu.accel_m_s2[2])
            self._pending_thrust_n = self._mass_kg * f_z if math.isfinite(f_z) else None
        return self._imu.buf, euler, gyro

    def imu_fused(self, code: int, nis: float) -> None:
        """:meth:`update`'s bookkeeping of the readings :meth:`imu_alone` handed out, after the caller's
        ``imu_step`` returned ``(code, nis)``: the gate's verdict (a reset, if due), the counters."""
        self._estimate = None
        if self._accel_thrust and self._pending_thrust_n is not None:
            self.measure_thrust(self._pending_thrust_n)  # the reading's collective, for the next prediction
        fast = self._imu_outcome(code, nis)
        result = fast if isinstance(fast, str) else self._gated("imu", *fast, True)
        self._counter.count("imu", result if isinstance(result, str) else self._fused_as("imu"))

    def update(self, readings) -> None:
        """Fuse what arrived: a :class:`sim.sensors.SensorReadings` (None fields skipped), or None.

        The IMU is fused first, then the ultrasonic (its height uses the
        attitude estimate), then the position sensor, then the barometer.  The time-varying
        filter fuses them one after the other; the steady filter
        simultaneously (all innovations on the same prediction, which is
        what its gains are designed for).
        """
        present = arrived(readings)
        if not present:
            return
        if self._accel_thrust and present[0][0] == "imu":
            f_z = float(present[0][1].accel_m_s2[2])  # body z (FLU) specific force: +g at rest
            if math.isfinite(f_z):
                self.measure_thrust(self._mass_kg * f_z)
        self._estimate = None
        if self.kind == "time_varying":
            self._update_sequential(present)
        else:
            self._update_simultaneous(present)

    def _update_sequential(self, present) -> None:
        kf = self._kf
        for group, reading in present:  # (a gate reset replaces kf.x, kf.P)
            result = self._innovation(group, reading, kf.x, kf.P, True)
            self._counter.count(group, result if isinstance(result, str) else self._fused_as(group))

    def _update_simultaneous(self, present) -> None:
        pr = self._prediction
        dx = None
        for group, reading in present:  # (a gate reset of one group changes the state's x and P)
            result = self._innovation(group, reading, self._kf.x, self._kf.P, False)
            if isinstance(result, str):
                self._counter.count(group, result)
                continue
            nu, r = result
            self._counter.count(group, self._fused_as(group))
            step, kh_g, krk = pr.steady_terms(group, nu, r)
            if dx is None:
                dx, kh, noise = step, kh_g, krk
            else:
                dx, kh, noise = dx + step, kh + kh_g, noise + krk
        if dx is None:
            return
        x = self._kf.x
        x += dx
        x[YAW] = wrap_scalar(x[YAW])
        if self._propagate:  # Joseph form with the fixed gain: P = (I - K H) P (I - K H)^T + K R K^T
            joseph_fixed_kernel(self._kf.P, kh, noise)

    def _fused_as(self, group: str) -> str:
        """The counter a fused reading goes under: ``"saturated"`` for a clipped IMU reading, else ``"ok"``."""
        return SATURATED if group == "imu" and self._measurements.clipped else ACCEPTED

