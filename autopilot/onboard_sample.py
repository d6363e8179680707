"""The usual LQG sample in one compiled call: Kalman prediction, LQR law, mixer and integrator.

:meth:`Onboard.step <autopilot.onboard.Onboard.step>` on the compiled Kalman
filter (:mod:`autopilot.estimation.compiled`) and the compiled LQR sample
(:mod:`autopilot.control.sample`) calls, per sample, the prediction's kernel,
the controller's and the Python around each (argument checks, the setpoint
cache, the state copy, the output built): at these sizes the Python and the
dispatch of kernels with many array arguments cost more than the arithmetic.
:class:`FusedSample` does the same work as :func:`onboard_sample_kernel`,
one call on two buffers (the filter's packed buffer and one holding the
controller's constants, setpoint, gain, mixer table and the applied wrench)
and the sample's output array: the same kernels in the same order, so the
same bits as the two calls (``tests/autopilot/test_onboard_sample.py``).
A sample with an IMU reading alone (most readings) predicts, tests and
fuses it and controls in one call too (:func:`onboard_imu_sample_kernel`;
the gate's bookkeeping after it, :meth:`ReadingFusion.imu_fused
<autopilot.estimation.fusion.ReadingFusion.imu_fused>`, and a refused
reading's, maybe a reset, before the control); with other readings it
predicts in the kernel, fuses them in Python as before
(:meth:`KalmanEstimator.update`), then controls in the same kernel.
The estimator's and the controller's shares of the time are read inside the
kernel (:mod:`autopilot.compiled_clock`).

A new setpoint is noted by the controller as its :meth:`compute` notes it
(:meth:`~autopilot.control.lqr.LqrController.note_setpoint`) and copied in.
Anything else runs the reference path of :meth:`Onboard.step`: another
controller or estimator, a replaced mixer, a non-finite wrench or estimate,
the idle case.
"""

from __future__ import annotations

from time import perf_counter

from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np

from autopilot.compiled_clock import AVAILABLE as CLOCK_AVAILABLE
from autopilot.compiled_clock import monotonic_ns
from autopilot.control.sample import lqr_fusable, lqr_sample_constants, lqr_sample_done, lqr_sample_kernel
from autopilot.estimation.compiled import _GATE as _IMU_GATE
from autopilot.estimation.compiled import NEED_SCHEDULE, X_OFFSET, imu_step, predict_step
from autopilot.estimation.kalman import KalmanEstimator
from autopilot.reference_switch import ReferenceSwitch
from sim.readings import NO_READINGS, ImuReading, SensorReadings
from sim.kernel_cache import njit

__all__ = ["FusedSample", "builds_fused", "fusable", "onboard_imu_sample_kernel", "onboard_sample_kernel",
           "unfused_samples"]

_jit = njit()

_SWITCH = ReferenceSwitch()  # whether an Onboard built now fuses its samples (see unfused_samples)


@contextmanager
def unfused_samples() -> Iterator[None]:
    """Onboards built inside the block call the estimator and the controller one by one (the path
    :class:`FusedSample` is tested against); their parts stay compiled."""
    with _SWITCH.reference():
        yield


def builds_fused() -> bool:
    """False inside :func:`unfused_samples`, and where compiled code cannot read a clock (Windows)."""
    return CLOCK_AVAILABLE and _SWITCH.builds_compiled()

# what the kernel does (its ``what`` argument)
PREDICT_AND_CONTROL, PREDICT, CONTROL = 0, 1, 2
# its status
DONE = 0  # what was asked is done
CONTROL_BY_REFERENCE = 1  # predicted (if asked); the estimate is not finite: the reference controller must run
SCHEDULE = 2  # nothing done: the filter's model must be scheduled (Python), then call again
WRENCH_NOT_FINITE = 3  # nothing done: the applied wrench is not finite (the reference path raises)
IMU_TESTED = 4  # predicted, the IMU reading tested and not fused: its bookkeeping, then a CONTROL call

# the controller buffer: [applied wrench (4), table columns, cfg (16), setpoint (14), gain (4 x 13), e (13), table]
_W, _NCOL, _CFG = 0, 4, 5
_SP = _CFG + 16
_K = _SP + 14
_E = _K + 52
_TABLE = _E + 13
_BLOCK = 64  # samples' output rows allocated at once (FusedSample)
_Z3 = np.zeros(3)
_WARM_UP_IMU = SensorReadings(ImuReading(0.0, _Z3, _Z3, _Z3, np.array([1.0, 0.0, 0.0, 0.0]), _Z3), None, None)


@_jit
def onboard_sample_kernel(kbuf, cbuf, outs, row, integral, dt, what):
    """One onboard sample on the packed buffers (module docstring).

    ``outs[row]`` (24,): the wrench demand, the rotor speeds, the applied
    wrench (4 each) and the estimate controlled on (12).  Returns (status,
    saturated, collective shift, yaw scale, roll/pitch scale, integral,
    estimator ns, controller ns).
    """
    t0 = monotonic_ns()
    if what != CONTROL:
        status = predict_step(kbuf, cbuf[_W : _W + 4], dt)
        if status != 0:
            return (SCHEDULE if status == NEED_SCHEDULE else WRENCH_NOT_FINITE), False, 0.0, 1.0, 1.0, integral, 0, 0
    t1 = monotonic_ns()
    if what == PREDICT:
        return DONE, False, 0.0, 1.0, 1.0, integral, t1 - t0, 0
    return _control(kbuf, cbuf, outs[row], integral, dt, t1 - t0, t1)


@_jit
def onboard_imu_sample_kernel(kbuf, cbuf, outs, row, integral, dt, gbuf, euler, gyro):
    """:func:`onboard_sample_kernel` of a sample with an IMU reading alone: predict, test and fuse the reading
    (:func:`~autopilot.estimation.compiled.imu_step` on the IMU's buffer ``gbuf``), control.

    Returns (the 8 of :func:`onboard_sample_kernel`, imu_step's code, its NIS); status IMU_TESTED when the
    reading was not fused (not finite, or refused by the gate: its bookkeeping, maybe a reset, comes before
    the control), SCHEDULE or WRENCH_NOT_FINITE with nothing done.
    """
    t0 = monotonic_ns()
    status = predict_step(kbuf, cbuf[_W : _W + 4], dt)
    if status != 0:
        return ((SCHEDULE if status == NEED_SCHEDULE else WRENCH_NOT_FINITE), False, 0.0, 1.0, 1.0, integral, 0,
                0), 0, 0.0  # fmt: skip
    # np.bool_: a bare True would compile a second, Literal[bool] specialisation of imu_step (seconds, cold)
    code, nis = imu_step(kbuf, gbuf, euler, gyro, np.bool_(True))
    t1 = monotonic_ns()
    if code == 1 or not nis <= gbuf[_IMU_GATE]:
        return (IMU_TESTED, False, 0.0, 1.0, 1.0, integral, t1 - t0, 0), code, nis
    return _control(kbuf, cbuf, outs[row], integral, dt, t1 - t0, t1), code, nis


@_jit
def _control(kbuf, cbuf, out, integral, dt, estimator_ns, t1):
    """The control half of a sample into ``out`` (24,), the estimator's part done in ``estimator_ns``."""
    x = out[12:24]
    for i in range(12):
        x[i] = kbuf[X_OFFSET + i]
    ncol = int(cbuf[_NCOL])
    status, saturated, shift, alpha, beta, integral = lqr_sample_kernel(
        x, cbuf[_SP : _SP + 14], cbuf[_K : _K + 52].reshape((4, 13)), cbuf[_CFG : _CFG + 16],
        cbuf[_TABLE : _TABLE + 4 * ncol].reshape((4, ncol)), cbuf[_E : _E + 13], out[0:12].reshape((3, 4)),
        integral, dt)  # fmt: skip
    if status != 0:
        return CONTROL_BY_REFERENCE, False, 0.0, 1.0, 1.0, integral, estimator_ns, 0
    for i in range(4):
        cbuf[_W + i] = out[8 + i]
    return DONE, saturated, shift, alpha, beta, integral, estimator_ns, monotonic_ns() - t1


def fusable(estimator, controller) -> bool:
    """Whether :class:`FusedSample` can run the samples of ``estimator`` and ``controller``."""
    return type(estimator) is KalmanEstimator and estimator.compiled and lqr_fusable(controller)


class FusedSample:
    """The compiled LQG sample of one estimator and one controller (:func:`fusable` ones).

    :meth:`step` runs a sample or returns None, having changed nothing, for
    the reference path to run it.  The controller's constants, setpoint and
    gain are copied into :attr:`cbuf` when the setpoint, the gains (new
    weights) or the mixer change.  Each sample's output is a fresh row of a
    block of :data:`_BLOCK` rows (a row is never written again: what a sample
    left, e.g. its estimate, stays as it was); the estimate is handed out as a
    view of the block's read-only alias, so it is read-only without a flag set
    a sample.
    """

    def __init__(self, estimator: KalmanEstimator, controller: LqrController):
        self.estimator = estimator
        self.controller = controller
        self.kbuf = estimator.packed_buffer
        ncol = controller.mixer.table.shape[1]
        self.cbuf = np.zeros(_TABLE + 4 * ncol)
        self.cbuf[_NCOL] = ncol
        self._key = None  # (setpoint, gains, mixer) the buffer holds
        self._copied = (None, None)  # the gain and the mixer table the buffer holds
        self._outs = None  # the block of sample outputs
        self._speeds = self._x_hats = None  # its rows' rotor speeds, and estimates (read-only), as views
        self._row = _BLOCK  # the next row of the block to use (_BLOCK: a new block is due)

    def load_wrench(self, wrench_applied: np.ndarray) -> None:
        """The applied wrench the next prediction is driven by (after a sample on the reference path)."""
        self.cbuf[_W : _W + 4] = wrench_applied

    def wrench(self) -> np.ndarray:
        """A copy of the applied wrench the next prediction is driven by."""
        return self.cbuf[_W : _W + 4].copy()

    def warm_up(self, dt_s: float) -> None:
        """Compile (or load) the kernel, on copies of the buffers: nothing of the estimator's or controller's changes."""
        onboard_sample_kernel(self.kbuf.copy(), self.cbuf.copy(), np.zeros((1, 24)), 0, 0.0, dt_s,
                              PREDICT_AND_CONTROL)  # fmt: skip
        alone = self.estimator.imu_alone(_WARM_UP_IMU)
        if alone is not None:
            gbuf, euler, gyro = alone
            onboard_imu_sample_kernel(self.kbuf.copy(), self.cbuf.copy(), np.zeros((1, 24)), 0, 0.0, dt_s,
                                      gbuf.copy(), euler, gyro)  # fmt: skip

    def _sync(self, setpoint) -> bool:
        """Copy the controller's constants in for ``setpoint``; False when its mixer was replaced."""
        ctrl = self.controller
        constants = lqr_sample_constants(ctrl, setpoint)
        if constants is None:
            return False
        cfg, sp, gain, table = constants
        c = self.cbuf
        if table.shape[1] != c[_NCOL]:
            return False
        c[_CFG : _CFG + 16] = cfg
        c[_SP : _SP + 14] = sp
        if gain is not self._copied[0]:  # (a new setpoint of the same mode: the same gain, not copied again)
            c[_K : _K + 52] = gain.ravel()
        if table is not self._copied[1]:
            c[_TABLE:] = table.ravel()
        self._copied = (gain, table)  # (gains and mixers are replaced, never written: same object, same numbers)
        self._key = (setpoint, ctrl.lqr_gains, ctrl.mixer)
        return True

    def __getstate__(self) -> dict:
        """A copy or a pickle starts a new block of output rows (copied views would not be views of the copy's
        block; what the samples before left stays as it is)."""
        state = self.__dict__.copy()
        state.update(_outs=None, _speeds=None, _x_hats=None, _row=_BLOCK)
        return state

    def _new_block(self) -> None:
        """A new block of output rows (the old one lives on in what its samples left), and its rows' views
        (made by iterating over the block: a view costs less than by indexing it a sample)."""
        self._outs = outs = np.empty((_BLOCK, 24))
        ro = outs.view()
        ro.setflags(write=False)
        self._speeds, self._x_hats = list(outs[:, 4:8]), list(ro[:, 12:24])
        self._row = 0

    def step(self, onboard, time_s: float, readings, setpoint):
        """One sample of ``onboard`` (its rotor commands), or None, nothing changed, for the reference path."""
        ctrl = self.controller
        key = self._key
        if key is None or setpoint is not key[0] or ctrl.lqr_gains is not key[1] or ctrl.mixer is not key[2]:
            if not self._sync(setpoint):
                return None
        if self._row == _BLOCK:
            self._new_block()
        i = self._row
        self._row = i + 1
        est, dt, outs = self.estimator, onboard.dt_s, self._outs
        if readings is None or readings is NO_READINGS:  # the usual sample: one call
            res = onboard_sample_kernel(self.kbuf, self.cbuf, outs, i, ctrl.altitude_integral_m_s, dt,
                                        PREDICT_AND_CONTROL)  # fmt: skip
            if res[0] != DONE:
                return self._unusual(onboard, time_s, None, setpoint, i, res)
            est.predicted(dt)
            estimator_s = res[6] * 1e-9
        else:
            alone = est.imu_alone(readings)
            if alone is not None:  # the IMU alone (most readings): one call unless the gate refused it
                res, code, nis = onboard_imu_sample_kernel(self.kbuf, self.cbuf, outs, i, ctrl.altitude_integral_m_s,
                                                           dt, *alone)  # fmt: skip
                status = res[0]
                if status == DONE or status == CONTROL_BY_REFERENCE or status == IMU_TESTED:
                    est.predicted(dt)
                    estimator_s = res[6] * 1e-9
                    est.imu_fused(code, nis)
                    if status == IMU_TESTED:
                        res = onboard_sample_kernel(self.kbuf, self.cbuf, outs, i, ctrl.altitude_integral_m_s, dt,
                                                    CONTROL)  # fmt: skip
                    if res[0] != DONE:
                        return self._unusual(onboard, time_s, readings, setpoint, i, res, estimator_s)
                    return self._done(onboard, ctrl, i, res, estimator_s)
                # nothing done (a model to schedule, a non-finite wrench): as below
            res = onboard_sample_kernel(self.kbuf, self.cbuf, outs, i, ctrl.altitude_integral_m_s, dt, PREDICT)
            if res[0] != DONE:
                return self._unusual(onboard, time_s, readings, setpoint, i, res)
            est.predicted(dt)
            estimator_s = res[6] * 1e-9 + self._fuse(readings)
            res = onboard_sample_kernel(self.kbuf, self.cbuf, outs, i, ctrl.altitude_integral_m_s, dt, CONTROL)
            if res[0] != DONE:
                return self._unusual(onboard, time_s, readings, setpoint, i, res, estimator_s)
        return self._done(onboard, ctrl, i, res, estimator_s)

    def _fuse(self, readings) -> float:
        """Fuse ``readings`` (the reference update): its wall time, s."""
        t0 = perf_counter()
        self.estimator.update(readings)
        return perf_counter() - t0

    def _done(self, onboard, ctrl, i, res, estimator_s: float):
        """Leave a finished sample (row ``i``) in the controller and ``onboard``: the rotor commands."""
        _, saturated, shift, alpha, beta, integral, _, controller_ns = res
        outs, speeds = self._outs, self._speeds[i]
        mode = lqr_sample_done(ctrl, outs, i, speeds, saturated, shift, alpha, beta, integral)
        onboard.fused_sample_done(outs, i, self._x_hats[i], speeds, saturated, estimator_s, controller_ns * 1e-9,
                                  mode, integral)  # fmt: skip
        return speeds

    def _unusual(self, onboard, time_s, readings, setpoint, i, res, estimator_s=None):
        """A sample (output row ``i``) whose kernel call did not finish: the model to schedule, a non-finite
        wrench (None: the reference path runs the sample) or a non-finite estimate (the reference controller's
        safe output)."""
        est, ctrl, dt, outs = self.estimator, self.controller, onboard.dt_s, self._outs
        status = res[0]
        if estimator_s is None:  # the prediction's call
            what = PREDICT_AND_CONTROL if readings is None else PREDICT
            if status == SCHEDULE:
                est.schedule_for(dt)
                res = onboard_sample_kernel(self.kbuf, self.cbuf, outs, i, ctrl.altitude_integral_m_s, dt, what)
                status = res[0]
                if status == SCHEDULE:  # (cannot happen: the schedule just made fits)
                    return None
            if status == WRENCH_NOT_FINITE:
                return None
            est.predicted(dt)
            estimator_s = res[6] * 1e-9
            if what == PREDICT:
                estimator_s += self._fuse(readings)
                res = onboard_sample_kernel(self.kbuf, self.cbuf, outs, i, ctrl.altitude_integral_m_s, dt, CONTROL)
                status = res[0]
        if status == CONTROL_BY_REFERENCE:  # the estimate is not finite: the reference controller's safe output
            return onboard.control_reference(time_s, est.current_x(), setpoint, estimator_s)
        return self._done(onboard, ctrl, i, res, estimator_s)
