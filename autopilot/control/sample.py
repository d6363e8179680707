"""Compiled control samples: one numba call does an LQR or SDRE sample from the estimate to the rotor speeds.

The controllers' reference path (:meth:`~autopilot.control.lqr._StateFeedbackController.compute`
with ``compiled=False``) already runs its arithmetic in small kernels (error,
feedback, SDC matrices, staircase, Newton-Kleinman, mixer), but calls them one
by one from Python, and at these sizes (4 to 13 elements) the calls, the
argument checks and the temporaries cost more than the flops.  Here the same
kernels are called from one kernel per sample, on arrays the controller keeps
(:class:`SampleBuffers`), so a sample is one dispatch: error, gain (the hover
LQR's or, for the SDRE, ``A(x), B(x)``, the stabilisability staircase and the
warm-started CARE step on the solver's own history), feedback, collective,
mix and integrator.

The compiled sample handles the usual case only and says so by its status;
for anything else (a non-finite estimate, theta near +-90 deg, an
uncontrollable mode whose eigenvalues must be checked, a Newton step that
fails and needs the Schur or scipy fallback, a first solve with no history,
``q_of_x``/``r_of_x``/``care_solver`` hooks, a mixer other than :class:`Mixer`)
it changes no state and the controller runs the reference path for that
sample; a subclass that overrides one of the steps the kernel does in its
place gets the reference path throughout.  Being made of the same kernels, the two paths give the same numbers
(the tests check it sample by sample; ``benchmarks/control_samples.py``
compares whole flights).
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from autopilot.reference_switch import ReferenceSwitch

from . import riccati
from .interface import ControlOutput, control_output
from .lqr import GAIN_MODES, MODE_INPUTS, MODE_STATES, N_AUG, _error_kernel, _feedback_kernel
from .mixer import Mixer, _mix
from .sdre import _sdc_reduced_kernel
from sim.kernel_cache import njit

__all__ = ["SampleBuffers", "lqr_fusable", "lqr_sample", "lqr_sample_constants", "lqr_sample_done", "reference_samples",
           "sdre_sample"]

_jit = njit()

_SWITCH = ReferenceSwitch()  # what a part built now gets for compiled=True (see reference_samples)


@contextmanager
def reference_samples() -> Iterator[None]:
    """Controllers built inside the block run the reference path, as with ``compiled=False``.

    For comparing whole flights (``benchmarks/control_samples.py``, the tests)
    where the controllers are built by the flight's own code
    (``autopilot.sitl.headless.fly``), not by the caller.
    """
    with _SWITCH.reference():
        yield


def builds_compiled() -> bool:
    """False inside :func:`reference_samples`."""
    return _SWITCH.builds_compiled()


# status of a compiled sample
OK = 0
REFERENCE = 1  # not handled here: run the reference path (no state was changed)

# layout of the configuration vector (cfg) built by SampleBuffers
_HOVER, _TILT, _TILT_COS_MIN, _K_INT, _INT_LIM, _S_MIN, _S_MAX, _MIX_HOVER, _VERTICAL, _STAB_TOL = range(10)
_CONSTS = 10  # the SDC constants [g, m, J_xx, J_yy, J_zz, J_r] follow
# layout of the setpoint vector: lqr._setpoint_vector's 10 entries, then these
_SP_CODE, _SP_THRUST, _SP_FF_ON, _SP_FF = range(10, 14)


@dataclass
class SampleBuffers:
    """What a controller's compiled samples keep between calls: constants and scratch.

    ``cfg`` is rebuilt by :meth:`configure` whenever the gains (weights) or the
    mixer change; ``setpoint`` by :meth:`set_setpoint` when the setpoint does.
    """

    cfg: np.ndarray
    setpoint: np.ndarray
    work: np.ndarray  # the augmented deviation e (13)
    gains: dict  # SDRE: per mode, the (4, 13) buffer the embedded gain is written to
    index: dict  # SDRE: per mode, (states, inputs) as int64 arrays
    mixer: Mixer | None = None  # the mixer cfg was built from

    @classmethod
    def for_controller(cls, ctrl) -> SampleBuffers:
        index = {m: (np.array(MODE_STATES[m], dtype=np.int64), np.array(MODE_INPUTS[m], dtype=np.int64))
                 for m in GAIN_MODES}  # fmt: skip
        buf = cls(np.zeros(_CONSTS + 6), np.zeros(14), np.zeros(N_AUG),
                  {m: np.zeros((4, N_AUG)) for m in GAIN_MODES}, index)  # fmt: skip
        buf.configure(ctrl)
        return buf

    def configure(self, ctrl) -> None:
        """Copy the controller's and its mixer's constants into ``cfg``."""
        mixer = ctrl.mixer
        c = self.cfg
        c[_HOVER] = ctrl.hover_thrust_n
        vertical = getattr(ctrl, "factorization", None) == "vertical_thrust"
        c[_TILT] = 1.0 if (vertical or getattr(ctrl, "tilt_compensation", False)) else 0.0
        c[_TILT_COS_MIN] = ctrl.tilt_cos_min
        c[_K_INT], c[_INT_LIM] = ctrl._k_int, ctrl._int_lim
        c[_S_MIN], c[_S_MAX], c[_MIX_HOVER] = mixer._s_min, mixer._s_max, mixer.hover_thrust_n
        c[_VERTICAL] = 1.0 if vertical else 0.0
        c[_STAB_TOL] = 1e-8  # riccati.is_stabilizable's default, as the reference path calls it
        p = ctrl.params
        c[_CONSTS:] = (p.gravity_m_s2, p.mass_kg, p.jxx_kg_m2, p.jyy_kg_m2, p.jzz_kg_m2, p.rotor_inertia_kg_m2)
        self.mixer = mixer

    def set_setpoint(self, ctrl, setpoint, sp_vec: np.ndarray, code: int) -> None:
        """The setpoint vector of the kernels: ``sp_vec``, the mode code, the attitude thrust, the feed-forward."""
        s = self.setpoint
        s[:10] = sp_vec
        s[_SP_CODE] = code
        s[_SP_THRUST] = ctrl.hover_thrust_n if setpoint.thrust_n is None else setpoint.thrust_n
        ff_on = code == 1 and bool(setpoint.roll_rad or setpoint.pitch_rad)
        s[_SP_FF_ON] = 1.0 if ff_on else 0.0
        s[_SP_FF] = ctrl._tilt_feedforward_n(setpoint) if ff_on else 0.0


# ---------------------------------------------------------------------------
# kernels
# ---------------------------------------------------------------------------


@_jit
def _finish(x, e, sp, cfg, table, integral, dt, out):
    """Collective, mix and integrator after the law has written ``u`` into ``out[0]``.

    ``out`` (3, 4): the wrench demand, the rotor speeds, the applied wrench.
    Returns (saturated, collective shift, yaw scale, roll/pitch scale, new integral).
    """
    u, speeds, applied = out[0], out[1], out[2]
    code = int(sp[_SP_CODE])
    if code >= 2:  # attitude: the setpoint's thrust (or m g), no tilt compensation
        u[0] = sp[_SP_THRUST]
    else:
        if cfg[_TILT] != 0.0:  # collective.tilt_compensated_collective_n
            u[0] = (cfg[_HOVER] + u[0]) / max(math.cos(x[6]) * math.cos(x[7]), cfg[_TILT_COS_MIN])
        else:
            u[0] = cfg[_HOVER] + u[0]
        if code == 1 and sp[_SP_FF_ON] != 0.0:
            u[0] += sp[_SP_FF]
    saturated, shift, alpha, beta = _mix(u, table, cfg[_S_MIN], cfg[_S_MAX], cfg[_MIX_HOVER], speeds, applied)
    if code < 2:  # conditional integration (lqr._StateFeedbackController._integrate)
        z_err = e[2]
        push = -cfg[_K_INT] * z_err
        cut = applied[0] - u[0]
        if not ((cut < -1e-9 and push > 0) or (cut > 1e-9 and push < 0)):
            lim = cfg[_INT_LIM]
            integral = min(max(integral + z_err * dt, -lim), lim)
    return saturated, shift, alpha, beta, integral


@_jit
def lqr_sample_kernel(x, sp, k, cfg, table, e, out, integral, dt):
    """One LQR sample (status, saturated, shift, yaw scale, roll/pitch scale, integral); ``k`` the mode's gain."""
    code = int(sp[_SP_CODE])
    if not _error_kernel(x, sp, code, integral, e):
        return REFERENCE, False, 0.0, 1.0, 1.0, integral
    _feedback_kernel(k, e, x[8], code == 0, out[0])
    saturated, shift, alpha, beta, integral = _finish(x, e, sp, cfg, table, integral, dt, out)
    return OK, saturated, shift, alpha, beta, integral


@_jit
def sdre_sample_kernel(x, sp, cfg, table, e, out, integral, dt, rotor_speeds, states, inputs, q, r, history,
                       n_hist, tol, max_iter, k_full):  # fmt: skip
    """One SDRE sample (sdre.SdreController._gain_reduced's default path, then the feedback and :func:`_finish`).

    Returns (status, saturated, shift, yaw scale, roll/pitch scale, integral,
    Newton steps, CARE residual); with status REFERENCE nothing (the solver's
    history included) has been changed.  On OK ``k_full`` holds the embedded gain.
    """
    code = int(sp[_SP_CODE])
    if not _error_kernel(x, sp, code, integral, e):
        return REFERENCE, False, 0.0, 1.0, 1.0, integral, 0, 0.0
    if abs(math.cos(x[7])) < 1e-6:
        return REFERENCE, False, 0.0, 1.0, 1.0, integral, 0, 0.0
    ar, br, finite = _sdc_reduced_kernel(x, cfg[_CONSTS:], rotor_speeds, cfg[_VERTICAL] != 0.0, cfg[_TILT_COS_MIN],
                                         states, inputs)  # fmt: skip
    if not finite:
        return REFERENCE, False, 0.0, 1.0, 1.0, integral, 0, 0.0
    bad, dim, _ = riccati._stabilizable_kernel(ar, br, cfg[_STAB_TOL])
    if bad != 0 or dim != ar.shape[0]:  # not finite, or uncontrollable modes to check by their eigenvalues
        return REFERENCE, False, 0.0, 1.0, 1.0, integral, 0, 0.0
    # np.bool_: bare True would compile a second, Literal[bool] specialisation of the kernel (seconds, cold)
    status, _, k_red, iters, rel = riccati._newton_kernel(ar, br, q, r, history, n_hist, tol, max_iter,
                                                          np.bool_(True), np.bool_(True))  # fmt: skip
    if status != riccati._OK:  # the history is updated only on success
        return REFERENCE, False, 0.0, 1.0, 1.0, integral, 0, 0.0
    # sdre._embed_feedback_kernel, into the controller's buffer
    u = out[0]
    k_full[:, :] = 0.0
    for i in range(inputs.shape[0]):
        for j in range(states.shape[0]):
            k_full[inputs[i], states[j]] = k_red[i, j]
    for row in range(4):
        acc = 0.0
        for j in range(13):
            acc += k_full[row, j] * e[j]
        u[row] = -acc
    saturated, shift, alpha, beta, integral = _finish(x, e, sp, cfg, table, integral, dt, out)
    return OK, saturated, shift, alpha, beta, integral, iters, rel


# ---------------------------------------------------------------------------
# the controllers' side
# ---------------------------------------------------------------------------


def _buffers(ctrl) -> SampleBuffers | None:
    """The controller's buffers, reconfigured if its mixer was replaced; None for a mixer the kernels do not know."""
    buf = ctrl._buffers
    mixer = ctrl.mixer
    if buf.mixer is not mixer:
        if type(mixer) is not Mixer:
            return None
        buf.configure(ctrl)
    return buf


def _output(ctrl, out, status, saturated, shift, alpha, beta, integral, info, t0) -> ControlOutput:
    ctrl.altitude_integral_m_s = integral
    demand, speeds, applied = out[0], out[1], out[2]  # (the rows as views, each made once)
    ctrl.last_rotor_speed_rad_s = speeds
    ctrl._last_mix_fields = (out, None, saturated, shift, alpha, beta)  # last_mix builds it when asked
    info["altitude_integral_m_s"] = integral
    return control_output(speeds, demand, applied, saturated, time.perf_counter() - t0, None, info)


def lqr_sample(ctrl, x_hat: np.ndarray, dt_s: float, t0: float) -> ControlOutput | None:
    """An :class:`~autopilot.control.lqr.LqrController` sample, or None when the reference path must run it."""
    buf = ctrl._buffers
    if buf.mixer is not ctrl.mixer:  # (the usual case checked inline: this runs every sample)
        buf = _buffers(ctrl)
        if buf is None:
            return None
    mode = ctrl._sp_mode
    out = np.empty((3, 4))
    status, saturated, shift, alpha, beta, integral = lqr_sample_kernel(
        x_hat, buf.setpoint, ctrl.lqr_gains[mode], buf.cfg, buf.mixer._table, buf.work, out,
        ctrl.altitude_integral_m_s, dt_s)  # fmt: skip
    if status != OK:
        return None
    return _output(ctrl, out, status, saturated, shift, alpha, beta, integral, {"mode": mode}, t0)


def sdre_sample(ctrl, x_hat: np.ndarray, dt_s: float, t0: float) -> ControlOutput | None:
    """A :class:`~autopilot.control.sdre.SdreController` sample, or None when the reference path must run it."""
    if ctrl.q_of_x is not None or ctrl.r_of_x is not None or ctrl.care_solver is not None:
        return None
    buf = _buffers(ctrl)
    if buf is None:
        return None
    mode = ctrl._sp_mode
    solver = ctrl._solvers[mode]
    history = solver._hist
    states, inputs = buf.index[mode]
    if solver._n_hist == 0 or history.shape[1] != states.shape[0]:
        return None  # a cold start: the Schur method
    q, r = ctrl._reduced_qr[mode]
    k_full = buf.gains[mode]
    out = np.empty((3, 4))
    status, saturated, shift, alpha, beta, integral, iters, rel = sdre_sample_kernel(
        x_hat, buf.setpoint, buf.cfg, buf.mixer._table, buf.work, out, ctrl.altitude_integral_m_s, dt_s,
        ctrl.last_rotor_speed_rad_s, states, inputs, q, r, history, solver._n_hist, solver.tol, solver.max_iter,
        k_full)  # fmt: skip
    if status != OK:
        return None
    solver.count_compiled_newton()
    ctrl._last_good[mode] = k_full
    info = {"mode": mode, "care_method": "newton", "care_iterations": iters, "care_residual": float(rel)}
    return _output(ctrl, out, status, saturated, shift, alpha, beta, integral, info, t0)


# ---------------------------------------------------------------------------
# what a caller that runs lqr_sample_kernel inside its own kernel needs (autopilot.onboard_sample)
# ---------------------------------------------------------------------------


def lqr_fusable(ctrl) -> bool:
    """Whether ``ctrl`` runs :func:`lqr_sample` (an :class:`LqrController` on the compiled path, its own mixer kind)."""
    from .lqr import LqrController

    return type(ctrl) is LqrController and ctrl._sample is lqr_sample and type(ctrl.mixer) is Mixer


def lqr_sample_constants(ctrl, setpoint):
    """``(cfg, setpoint vector, gain, mixer table)`` of :func:`lqr_sample_kernel` for ``setpoint`` (noted by the
    controller as :meth:`compute` notes it), or None when the controller's mixer was replaced (a sample of
    :meth:`compute` must come first)."""
    buf = ctrl._buffers
    if buf.mixer is not ctrl.mixer:
        return None
    if setpoint is not ctrl._sp:
        ctrl.note_setpoint(setpoint)
    return buf.cfg, buf.setpoint, ctrl.lqr_gains[ctrl._sp_mode], ctrl.mixer._table


def lqr_sample_done(ctrl, outs, row, speeds, saturated, shift, alpha, beta, integral) -> str:
    """Leave a sample :func:`lqr_sample_kernel` ran elsewhere in ``ctrl`` as :func:`lqr_sample` does; its mode.

    ``outs[row]``: an array whose elements 4-7 are the rotor speeds (``speeds``, a view) and 8-11 the applied
    wrench (the row is taken when :attr:`~autopilot.control.lqr.LqrController.last_mix` is asked for).
    """
    ctrl.altitude_integral_m_s = integral
    ctrl.last_rotor_speed_rad_s = speeds
    ctrl._last_mix_fields = (outs, row, saturated, shift, alpha, beta)  # last_mix builds it when asked
    return ctrl._sp_mode
