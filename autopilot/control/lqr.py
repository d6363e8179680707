"""LQR about hover (paper section 4.1, eq. 8-10), with altitude integral action.

Model
-----
The design model is the hover linearisation of the Euler model
(:func:`autopilot.control.linearize.hover_linearization`, wrench inputs
``u = [U - m g, tau_x, tau_y, tau_z]``) augmented with the altitude integral
``x_13 = int (z - z_ref) dt``, so that a constant thrust error (a vehicle
heavier than its model, a sagging battery) is integrated out::

    augmented state e (13) = [r - r_ref (3), v - v_ref (3), phi, theta,
                              wrap(psi - psi_ref), omega (3), int(z - z_ref)]

Continuous or discrete design
-----------------------------
The gains come from the continuous algebraic Riccati equation,
``control.lqr(A, B, Q, R)`` (computed as it does, by scipy), not from ``control.dlqr`` on the zero-order-hold
discretisation at the control rate: at the control rates used the two differ
by far less than the model error (the rotors' lag is not in the model at
all), the difference shrinks linearly with the sampling interval
(:func:`compare_continuous_discrete` measures it; the README lists the
figures), and the SDRE must solve a *continuous* CARE every sample (eq. 19),
so designing both continuously makes the comparison between them fair: at
x = 0 the SDRE gain is exactly this LQR gain.

Weights
-------
Bryson's rule: ``Q_ii = 1 / x_i,max^2`` and ``R_jj = 1 / u_j,max^2`` with the
largest acceptable deviation of each state group and input
(:class:`LqrWeights`).  The defaults were chosen on the full nonlinear plant
(true state, rotor limits, motor lag): a torque budget of 0.3 N m (about a
third of what the rotors can give at hover) and soft horizontal weights
(2 m, 2 m/s, 0.5 rad) keep the saturated attitude loop from winding into a
growing roll oscillation after a large upset, where stiffer weights (0.5 m,
1 m/s, 0.25 rad, 0.8 N m) recovered from far smaller upsets (README).
Horizontal weights are the same for x and y (and for
v_x, v_y), roll and pitch share theirs: with isotropic horizontal weights the
LQR problem at heading psi is the psi = 0 problem in the heading frame, which
is what makes the heading rotation below exact.

Setpoint modes
--------------
``"position"``
    Full state feedback on ``e``.  The horizontal errors (position and
    velocity) are rotated into the heading frame (``R_z(psi)^T``) before the
    psi = 0 gain is applied: the hover linearisation's horizontal rows depend
    on the heading (``v_x = g (theta cos psi + phi sin psi)`` ...), and in the
    heading frame they do not.
``"altitude"``
    The paper's setting: no position sensor, so neither horizontal position
    nor horizontal velocity is fed back.  Roll and pitch are held at
    ``Setpoint.roll_rad`` / ``pitch_rad`` (level by default; ALTCTL's
    sticks).  The gain is designed on the reduced model (z, v_z, attitude, rates, altitude integral: 9 states), not by
    zeroing columns of the position gain, whose attitude columns are tuned to
    move the vehicle.  Horizontal velocity is *not* fed back either: with an
    IMU and an ultrasonic range finder it is unobservable (the estimate is a
    drifting integral of accelerometer bias), and feeding it back would tilt
    the vehicle to cancel a velocity that is not there -- the "slow horizontal
    drift" of the paper becomes a fast one.  As PX4's ALTCTL does, the
    vehicle holds attitude level and drifts; a velocity-damping mode belongs
    with a velocity sensor.
``"attitude"``
    Track roll, pitch and yaw (or, when ``Setpoint.yaw_rate_rad_s`` is set,
    the yaw rate, with the heading not fed back) with a gain designed on the
    attitude subsystem; the collective thrust is ``Setpoint.thrust_n`` (or
    ``m g``) passed straight through, without tilt compensation.  The
    altitude integrator is frozen.

Yaw (and roll) errors are wrapped into (-pi, pi].  The altitude integrator
is clamped so that its share of the collective stays within
``integral_limit_fraction * m g`` and is not advanced while the mixer has
cut the collective in the direction the integration would push
(conditional integration).
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, fields

import numpy as np

from sim.euler_model import EulerModelParams
from sim.params import Vehicle

from .collective import DEFAULT_TILT_COS_MIN, tilt_compensated_collective_n
from .interface import ControlOutput, Setpoint
from .linearize import hover_linearization
from .mixer import Mixer, MixerResult
from .riccati import solve_care_scipy
from sim.kernel_cache import njit

__all__ = [
    "LqrController",
    "LqrWeights",
    "MODE_INPUTS",
    "MODE_STATES",
    "N_AUG",
    "augmented_hover_model",
    "compare_continuous_discrete",
    "design_gains",
    "lqr_gain",
    "wrap_angle",
]

N_AUG = 13  # 12 Euler-model states + altitude integral
I_INT = 12

# which states / inputs each mode's gain is designed on
MODE_STATES = {
    "position": tuple(range(13)),
    "altitude": (2, 5, 6, 7, 8, 9, 10, 11, 12),
    "attitude": (6, 7, 8, 9, 10, 11),
    "attitude_yaw_rate": (6, 7, 9, 10, 11),
}
MODE_INPUTS = {
    "position": (0, 1, 2, 3),
    "altitude": (0, 1, 2, 3),
    "attitude": (1, 2, 3),
    "attitude_yaw_rate": (1, 2, 3),
}
GAIN_MODES = tuple(MODE_STATES)


def wrap_angle(angle_rad: float) -> float:
    """``angle_rad`` wrapped into (-pi, pi]."""
    return -((-angle_rad + math.pi) % (2.0 * math.pi) - math.pi)


def _positive_finite(name: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: must be a number, got {value!r}") from None
    if not (math.isfinite(v) and v > 0.0):
        raise ValueError(f"{name}: must be a finite number > 0, got {value!r}")
    return v


@dataclass(frozen=True)
class LqrWeights:
    """Bryson's-rule weights: the largest acceptable deviation of each group.

    ``Q = diag(1 / x_max^2)``, ``R = diag(1 / u_max^2)``.  All fields are
    finite and > 0.

    Attributes
    ----------
    horizontal_position_m : float
        x and y position error, m.
    altitude_m : float
        z error, m.
    horizontal_velocity_m_s, vertical_velocity_m_s : float
        Velocity errors, m/s.
    roll_pitch_rad, yaw_rad : float
        Attitude errors, rad.
    roll_pitch_rate_rad_s, yaw_rate_rad_s : float
        Body-rate deviations, rad/s.
    altitude_integral_m_s : float
        Altitude-error integral, m s.
    collective_n : float
        Collective-thrust deviation from ``m g``, N.
    roll_pitch_torque_n_m, yaw_torque_n_m : float
        Body torques, N m.
    integral_limit_fraction : float
        Anti-windup: the integrator's share of the collective is clamped to
        this fraction of ``m g`` (not a weight, but a tuning of the same loop).
    """

    horizontal_position_m: float = 2.0
    altitude_m: float = 0.2
    horizontal_velocity_m_s: float = 2.0
    vertical_velocity_m_s: float = 0.5
    roll_pitch_rad: float = 0.5
    yaw_rad: float = 0.5
    roll_pitch_rate_rad_s: float = 2.0
    yaw_rate_rad_s: float = 2.0
    altitude_integral_m_s: float = 0.2
    collective_n: float = 2.0
    roll_pitch_torque_n_m: float = 0.3
    yaw_torque_n_m: float = 0.05
    integral_limit_fraction: float = 0.5

    def __post_init__(self):
        for f in fields(self):
            object.__setattr__(self, f.name, _positive_finite(f.name, getattr(self, f.name)))

    @property
    def state_max(self) -> np.ndarray:
        """(13,) the largest acceptable deviation of each augmented state."""
        h, z = self.horizontal_position_m, self.altitude_m
        vh, vz = self.horizontal_velocity_m_s, self.vertical_velocity_m_s
        a, ay = self.roll_pitch_rad, self.yaw_rad
        w, wy = self.roll_pitch_rate_rad_s, self.yaw_rate_rad_s
        return np.array([h, h, z, vh, vh, vz, a, a, ay, w, w, wy, self.altitude_integral_m_s])

    @property
    def input_max(self) -> np.ndarray:
        """(4,) the largest acceptable input deviation [U - m g, tau_x, tau_y, tau_z]."""
        t = self.roll_pitch_torque_n_m
        return np.array([self.collective_n, t, t, self.yaw_torque_n_m])

    @property
    def q_diagonal(self) -> np.ndarray:
        """(13,) diagonal of Q, ``1 / state_max^2``."""
        return 1.0 / self.state_max**2

    @property
    def r_diagonal(self) -> np.ndarray:
        """(4,) diagonal of R, ``1 / input_max^2``."""
        return 1.0 / self.input_max**2

    @property
    def Q(self) -> np.ndarray:  # noqa: N802 - the textbook name
        """(13, 13) state weight."""
        return np.diag(self.q_diagonal)

    @property
    def R(self) -> np.ndarray:  # noqa: N802
        """(4, 4) input weight."""
        return np.diag(self.r_diagonal)


def augmented_hover_model(params: EulerModelParams, yaw_rad: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Hover (A, B) with wrench inputs, augmented with the altitude integral.

    Parameters
    ----------
    params : EulerModelParams
    yaw_rad : float
        Heading of the hover point.

    Returns
    -------
    A : (13, 13) ndarray
    B : (13, 4) ndarray
    """
    a12, b12 = hover_linearization(params, "wrench", yaw_rad)
    a = np.zeros((N_AUG, N_AUG))
    a[:12, :12] = a12
    a[I_INT, 2] = 1.0  # d/dt int(z - z_ref) = z - z_ref
    b = np.zeros((N_AUG, 4))
    b[:12] = b12
    return a, b


def lqr_gain(a, b, q, r) -> np.ndarray:
    """Continuous LQR gain ``K = R^-1 B^T P``: ``control.lqr``'s own computation without slycot (scipy's CARE).

    Not through python-control itself: importing it (it imports matplotlib's pyplot) costs every
    process about three CPU-seconds, and the result is the same to the bit.
    """
    return np.asarray(solve_care_scipy(a, b, q, r).K, dtype=float)


# index grids of each mode's reduced model (np.ix_ costs ~10 us a call: build them once)
_IX = {
    mode: (
        np.ix_(MODE_STATES[mode], MODE_STATES[mode]),
        np.ix_(MODE_STATES[mode], MODE_INPUTS[mode]),
        np.ix_(MODE_INPUTS[mode], MODE_INPUTS[mode]),
        np.ix_(MODE_INPUTS[mode], MODE_STATES[mode]),
    )
    for mode in GAIN_MODES
}


def _embed(k_red: np.ndarray, mode: str) -> np.ndarray:
    k = np.zeros((4, N_AUG))
    k[_IX[mode][3]] = k_red
    return k


def reduce(mode: str, a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray):
    """The (A, B, Q, R) of ``mode``'s reduced model, sliced from the 13-state ones."""
    ss, si, ii, _ = _IX[mode]
    return a[ss], b[si], q[ss], r[ii]


def design_gains(params: EulerModelParams, weights: LqrWeights) -> dict[str, np.ndarray]:
    """LQR gains of every mode, each embedded in a (4, 13) matrix.

    ``u = -K e`` with ``e`` the augmented deviation (module docstring);
    columns of states a mode does not feed back, and rows of inputs it does
    not set, are zero.
    """
    return {mode: k.copy() for mode, k in _design_gains_cached(params, weights)}


@functools.lru_cache(maxsize=32)
def _design_gains_cached(params: EulerModelParams, weights: LqrWeights) -> tuple[tuple[str, np.ndarray], ...]:
    # a pure function of two frozen dataclasses: a study building thousands of controllers for one vehicle
    # solves the four CAREs once (about 4 ms of each 5 s flight otherwise)
    a, b = augmented_hover_model(params)
    out = []
    for mode in GAIN_MODES:
        ar, br, qr, rr = reduce(mode, a, b, weights.Q, weights.R)
        k = _embed(lqr_gain(ar, br, qr, rr), mode)
        k.setflags(write=False)
        out.append((mode, k))
    return tuple(out)


def compare_continuous_discrete(vehicle: Vehicle, weights: LqrWeights | None = None, rate_hz: float = 500.0) -> dict:
    """Continuous ``lqr`` against ``dlqr`` on the ZOH model, full 13-state design.

    Returns
    -------
    dict
        ``gain_rel_diff_fro``: ||K_d - K_c||_F / ||K_c||_F;
        ``gain_rel_diff_max``: largest |K_d - K_c| over the largest |K_c|;
        ``rho_continuous_gain``, ``rho_discrete_gain``: spectral radius of the
        sampled closed loop ``A_d - B_d K`` with each gain;
        ``pole_shift_max``: largest distance between the two closed loops'
        poles (z-plane, closest pairs); ``pole_shift_rel_max``: the same relative to
        the pole, mapped to the s-plane (``log(z) / T``);
        ``continuous_poles``: eigenvalues of ``A - B K_c``.
    """
    weights = LqrWeights() if weights is None else weights
    rate_hz = _positive_finite("rate_hz", rate_hz)
    p = EulerModelParams.from_vehicle(vehicle)
    a, b = augmented_hover_model(p)
    q, r = weights.Q, weights.R
    kc = lqr_gain(a, b, q, r)
    import control  # python-control and scipy.optimize are slow to import: only for this comparison
    import scipy.optimize

    sysd = control.c2d(control.ss(a, b, np.eye(N_AUG), np.zeros((N_AUG, 4))), 1.0 / rate_hz, "zoh")
    ad, bd = np.asarray(sysd.A), np.asarray(sysd.B)
    kd, _, _ = control.dlqr(ad, bd, q / rate_hz, r / rate_hz)
    kd = np.asarray(kd)
    zc = np.linalg.eigvals(ad - bd @ kc)
    zd = np.linalg.eigvals(ad - bd @ kd)
    # pair the poles of the two loops (closest match), then compare
    rows, cols = scipy.optimize.linear_sum_assignment(np.abs(zc[:, None] - zd[None, :]))
    zc_sorted, zd_sorted = zc[rows], zd[cols]
    sc = np.log(zc_sorted.astype(complex)) * rate_hz
    sd = np.log(zd_sorted.astype(complex)) * rate_hz
    return {
        "rate_hz": rate_hz,
        "gain_rel_diff_fro": float(np.linalg.norm(kd - kc) / np.linalg.norm(kc)),
        "gain_rel_diff_max": float(np.abs(kd - kc).max() / np.abs(kc).max()),
        "rho_continuous_gain": float(np.abs(zc).max()),
        "rho_discrete_gain": float(np.abs(zd).max()),
        "pole_shift_max": float(np.abs(zc_sorted - zd_sorted).max()),
        "pole_shift_rel_max": float((np.abs(sc - sd) / np.abs(sd)).max()),
        "continuous_poles": np.linalg.eigvals(a - b @ kc),
        "k_continuous": kc,
        "k_discrete": kd,
    }


def _mode_key(setpoint: Setpoint) -> str:
    if setpoint.mode == "attitude" and setpoint.yaw_rate_rad_s is not None:
        return "attitude_yaw_rate"
    return setpoint.mode


# ---------------------------------------------------------------------------
# Compiled per-sample kernels.  On arrays of 4 to 13 elements numpy spends
# its time in per-call overhead (about 1 us per ufunc or reduction); one
# numba call (~0.3 us) does the whole error or feedback law.
# ---------------------------------------------------------------------------

_jit = njit()

# setpoint codes of the kernels, and the layout of the setpoint vector
_MODE_CODES = {"position": 0, "altitude": 1, "attitude": 2, "attitude_yaw_rate": 3}


def _setpoint_vector(setpoint: Setpoint) -> np.ndarray:
    """[position (3), velocity (3), yaw, roll, pitch, yaw rate (0 if None)] of ``setpoint``."""
    rate = setpoint.yaw_rate_rad_s
    return np.array([*setpoint.position_m, *setpoint.velocity_m_s, setpoint.yaw_rad, setpoint.roll_rad,
                     setpoint.pitch_rad, 0.0 if rate is None else rate], dtype=float)  # fmt: skip


@_jit
def _wrap(a):
    # the same expression as wrap_angle (numba's float % follows Python's)
    return -((-a + math.pi) % (2.0 * math.pi) - math.pi)


@_jit
def _error_kernel(x, sp, code, integral, e):
    """Write the augmented deviation into ``e`` (13,); False if ``x`` is not finite."""
    finite = True
    for i in range(12):
        if not math.isfinite(x[i]):
            finite = False
    for i in range(6):
        e[i] = x[i] - sp[i]
    if code >= 2:  # attitude: roll and pitch relative to their setpoints
        e[6] = _wrap(x[6] - sp[7])
        e[7] = _wrap(x[7] - sp[8])
    elif code == 1:  # altitude: relative to the (stick) tilt setpoint, level unless given (ALTCTL)
        e[6] = _wrap(x[6] - sp[7])
        e[7] = x[7] - sp[8]
    else:
        e[6] = _wrap(x[6])
        e[7] = x[7]
    e[8] = _wrap(x[8] - sp[6])
    for i in range(9, 12):
        e[i] = x[i]
    if code == 3:  # yaw rate instead of heading
        e[8] = 0.0
        e[11] = x[11] - sp[9]
    e[12] = integral
    return finite


@_jit
def _feedback_kernel(k, e, psi, rotate, u):
    """``u = -K e`` (4,), with the horizontal errors first rotated into the heading frame if ``rotate``."""
    n = e.shape[0]
    er = e.copy()
    if rotate:
        c, s = math.cos(psi), math.sin(psi)
        for i in (0, 3):  # R_z(psi)^T
            ex, ey = e[i], e[i + 1]
            er[i] = c * ex + s * ey
            er[i + 1] = -s * ex + c * ey
    for r in range(4):
        acc = 0.0
        for j in range(n):
            acc += k[r, j] * er[j]
        u[r] = -acc


class _StateFeedbackController:
    """What LQR and SDRE share: errors, integrator, mixer, output, handover.

    Subclasses implement ``_control(mode, e, x_hat) -> (u_dev (4,), fallback, info)``
    with ``e`` the augmented deviation (13,) in K0; ``u_dev`` must be a new
    array (it becomes the sample's ``wrench_demand``).
    """

    name = "state-feedback"

    def __init__(self, vehicle: Vehicle, weights: LqrWeights | None, rate_hz: float, mixer: Mixer | None,
                 compiled: bool = True):  # fmt: skip
        if not isinstance(vehicle, Vehicle):
            raise TypeError(f"vehicle: must be a sim.params.Vehicle, got {type(vehicle).__name__}")
        if weights is None:
            weights = LqrWeights()
        if not isinstance(weights, LqrWeights):
            raise TypeError(f"weights: must be an LqrWeights, got {type(weights).__name__}")
        if mixer is None:
            mixer = Mixer(vehicle)
        if not isinstance(mixer, Mixer):
            raise TypeError(f"mixer: must be a Mixer, got {type(mixer).__name__}")
        self.vehicle = vehicle
        self.params = EulerModelParams.from_vehicle(vehicle)
        self.rate_hz = _positive_finite("rate_hz", rate_hz)
        self.mixer = mixer
        self.hover_thrust_n = self.params.mass_kg * self.params.gravity_m_s2
        self.weights = weights
        self._q, self._r = weights.Q, weights.R
        self.lqr_gains = design_gains(self.params, weights)
        self._k_int, self._int_lim = self._integrator_constants()
        self.altitude_integral_m_s = 0.0
        self.last_rotor_speed_rad_s = np.full(4, self.params.hover_rotor_speed_rad_s)
        self._last_mix = None  # the last sample's MixerResult (see last_mix)
        self._last_mix_fields = None  # or what it is made of, when a compiled sample left it unbuilt
        # the last setpoint seen by compute() and what was derived from it
        # (Setpoint is frozen: the same object always means the same values)
        self._sp = None
        self._sp_mode = "altitude"
        self._sp_code = 1
        self._sp_vec = np.zeros(10)
        if not isinstance(compiled, bool):
            raise TypeError(f"compiled: must be a bool, got {compiled!r}")
        self.compiled = compiled
        self._sample = None  # the compiled sample (autopilot.control.sample), set by the subclass
        self._buffers = None

    @property
    def last_mix(self):
        """The last sample's :class:`~autopilot.control.mixer.MixerResult` (None before the first, after reset).

        A compiled sample leaves its fields here and the result is built when asked for: few
        callers ever ask, and building it costs as much as the rest of an LQR sample's Python.
        """
        if self._last_mix_fields is not None:  # (the sample's output, flat or row `row` of it: speeds at 4-7,
            out, row, saturated, shift, alpha, beta = self._last_mix_fields  # applied wrench at 8-11)
            flat = out.reshape(-1) if row is None else out[row]
            self._last_mix = MixerResult(flat[4:8], flat[8:12], saturated, shift, alpha, beta)
            self._last_mix_fields = None
        return self._last_mix

    @last_mix.setter
    def last_mix(self, mix) -> None:
        self._last_mix = mix
        self._last_mix_fields = None

    def _use_compiled_sample(self, sample_fn, base: type, hooks: tuple[str, ...]) -> None:
        """With ``compiled``, run the samples ``sample_fn`` handles as one kernel call (:mod:`.sample`).

        The kernel does what ``base``'s ``hooks`` do; a subclass that overrides
        one of them gets the reference path (``compiled`` False), which calls it.
        """
        from .sample import SampleBuffers, builds_compiled  # here: sample imports this module

        overridden = any(getattr(type(self), h) is not getattr(base, h) for h in hooks)
        self.compiled = self.compiled and builds_compiled() and not overridden
        if self.compiled:
            self._buffers = SampleBuffers.for_controller(self)
            self._sample = sample_fn

    # ------------------------------------------------------------ weights
    def set_weights(self, weights: LqrWeights) -> None:
        """Replace the weights and recompute every gain."""
        if not isinstance(weights, LqrWeights):
            raise TypeError(f"weights: must be an LqrWeights, got {type(weights).__name__}")
        self.weights = weights
        self._q, self._r = weights.Q, weights.R
        self.lqr_gains = design_gains(self.params, weights)
        self._k_int, self._int_lim = self._integrator_constants()
        if self._buffers is not None:
            self._buffers.configure(self)

    def gain(self, mode: str) -> np.ndarray:
        """The (4, 13) hover LQR gain of ``mode`` (a key of ``MODE_STATES``)."""
        if mode not in self.lqr_gains:
            raise ValueError(f"mode: must be one of {GAIN_MODES}, got {mode!r}")
        return self.lqr_gains[mode].copy()

    # ------------------------------------------------------------ integrator limit
    def _integral_limit(self) -> float:
        k = abs(self.lqr_gains["altitude"][0, I_INT])
        if k == 0.0:
            return 0.0
        return self.weights.integral_limit_fraction * self.hover_thrust_n / k

    def _integrator_constants(self) -> tuple[float, float]:
        """The altitude gain's integral entry and the integrator limit (per design)."""
        return float(self.lqr_gains["altitude"][0, I_INT]), float(self._integral_limit())

    # ------------------------------------------------------------ errors
    def error(self, x_hat: np.ndarray, setpoint: Setpoint) -> np.ndarray:
        """The augmented deviation ``e`` (13,) in K0 for ``setpoint``.

        ``[r - r_ref, v - v_ref, wrap(phi - phi_ref), theta - theta_ref,
        wrap(psi - psi_ref), omega, int(z - z_ref)]``: outside attitude mode
        the roll and pitch references are level in position mode, the
        setpoint's in altitude mode (and pitch is not wrapped);
        with ``Setpoint.yaw_rate_rad_s`` set (attitude mode) the heading
        error is 0 and the yaw-rate error replaces ``omega_z``.
        """
        x = np.ascontiguousarray(x_hat, dtype=float)
        if x.shape != (12,):
            raise ValueError(f"x_hat: must have shape (12,), got {x.shape}")
        e = np.empty(N_AUG)
        code = _MODE_CODES[_mode_key(setpoint)]
        _error_kernel(x, _setpoint_vector(setpoint), code, float(self.altitude_integral_m_s), e)
        return e

    # ------------------------------------------------------------ protocol
    def compute(self, time_s: float, x_hat, setpoint: Setpoint, dt_s: float) -> ControlOutput:
        """One control sample (the :class:`~autopilot.control.interface.Controller` protocol).

        Parameters
        ----------
        time_s : float
            Time of the sample (informational).
        x_hat : (12,) array_like
            State estimate r, v, (phi, theta, psi), omega; K0 z-up, FLU rates.
            A non-finite estimate gives the mixer's safe output (hover thrust,
            no torque) and ``info["bad_estimate"] = True``.
        setpoint : Setpoint
        dt_s : float
            Time since the previous sample, s (advances the integrator).
        """
        t0 = time.perf_counter()
        x_hat = np.asarray(x_hat, dtype=float)
        if x_hat.shape != (12,):
            raise ValueError(f"x_hat: must have shape (12,), got {x_hat.shape}")
        if setpoint is not self._sp:
            self.note_setpoint(setpoint)
        if not (math.isfinite(dt_s) and dt_s >= 0.0):
            raise ValueError(f"dt_s: must be a finite number >= 0, got {dt_s!r}")
        if not x_hat.flags.c_contiguous:
            x_hat = np.ascontiguousarray(x_hat)
        if self._sample is not None:
            out = self._sample(self, x_hat, dt_s, t0)
            if out is not None:
                return out
        mode = self._sp_mode
        fallback = None
        info: dict = {"mode": mode}
        e = np.empty(N_AUG)
        if not _error_kernel(x_hat, self._sp_vec, self._sp_code, float(self.altitude_integral_m_s), e):
            info["bad_estimate"] = True
            demand = np.full(4, np.nan)
            e = None
        else:
            demand, fallback, extra = self._control(mode, e, x_hat)
            if extra:
                info.update(extra)
            if self._sp_code >= 2:  # attitude
                demand[0] = self.hover_thrust_n if setpoint.thrust_n is None else setpoint.thrust_n
            else:
                demand[0] = self._collective_n(demand[0], x_hat)
                if self._sp_code == 1 and (setpoint.roll_rad or setpoint.pitch_rad):
                    demand[0] += self._tilt_feedforward_n(setpoint)
        mix = self.mixer.mix(demand)
        if e is not None and self._sp_code < 2:
            self._integrate(e[2], dt_s, mix, demand)
        self.last_rotor_speed_rad_s = mix.rotor_speed_rad_s
        self.last_mix = mix
        info["altitude_integral_m_s"] = self.altitude_integral_m_s
        return ControlOutput(
            rotor_speed_cmd_rad_s=mix.rotor_speed_rad_s,
            wrench_demand=demand,
            wrench_applied=mix.wrench_applied,
            saturated=mix.saturated,
            compute_time_s=time.perf_counter() - t0,
            fallback=fallback,
            info=info,
        )

    def note_setpoint(self, setpoint: Setpoint) -> None:
        """What :meth:`compute` derives from a new ``setpoint`` (its mode, vector, the compiled sample's copy)."""
        if not isinstance(setpoint, Setpoint):
            raise TypeError(f"setpoint: must be a Setpoint, got {type(setpoint).__name__}")
        self._sp_mode = _mode_key(setpoint)
        self._sp_code = _MODE_CODES[self._sp_mode]
        self._sp_vec = _setpoint_vector(setpoint)
        if self._buffers is not None:
            self._buffers.set_setpoint(self, setpoint, self._sp_vec, self._sp_code)
        self._sp = setpoint

    def _integrate(self, z_err: float, dt_s: float, mix, demand) -> None:
        z_err = float(z_err)
        push = -self._k_int * z_err  # sign of the change integration makes to U
        cut = float(mix.wrench_applied[0] - demand[0])  # < 0: collective was cut down
        if (cut < -1e-9 and push > 0) or (cut > 1e-9 and push < 0):
            return
        lim = self._int_lim
        self.altitude_integral_m_s = min(max(self.altitude_integral_m_s + z_err * dt_s, -lim), lim)

    def reset(self) -> None:
        """Forget the integrator and the last sample (on arming)."""
        self.altitude_integral_m_s = 0.0
        self.last_rotor_speed_rad_s = np.full(4, self.params.hover_rotor_speed_rad_s)
        self.last_mix = None

    def export_handover_state(self) -> dict:
        """What another controller needs to take over without a jump."""
        return {
            "altitude_integral_m_s": self.altitude_integral_m_s,
            "last_rotor_speed_rad_s": self.last_rotor_speed_rad_s.copy(),
        }

    def handover(self, other) -> None:
        """Take over ``other``'s integrator and last rotor speeds.

        ``other`` must offer ``export_handover_state()`` (every controller of
        this module does); anything else raises ``TypeError``.  With the same
        weights, LQR and SDRE have the same gain at hover, so at hover the
        switch is exact; away from it the jump is ``(K_new(x) - K_old(x)) e``
        plus, for the SDRE's vertical-thrust input, the tilt compensation of
        the collective (the README gives the rotor-speed jumps measured).
        """
        export = getattr(other, "export_handover_state", None)
        if export is None:
            raise TypeError(f"other: {type(other).__name__} has no export_handover_state()")
        state = export()
        integral = float(state.get("altitude_integral_m_s", 0.0))
        lim = self._integral_limit()
        self.altitude_integral_m_s = min(max(integral, -lim), lim) if math.isfinite(integral) else 0.0
        speeds = np.asarray(state.get("last_rotor_speed_rad_s", self.last_rotor_speed_rad_s), dtype=float)
        if speeds.shape == (4,) and np.all(np.isfinite(speeds)):
            self.last_rotor_speed_rad_s = speeds.copy()

    def _collective_n(self, u0: float, x_hat: np.ndarray) -> float:
        """The collective thrust U (N) for the control law's first input ``u0``."""
        return self.hover_thrust_n + u0

    def _tilt_feedforward_n(self, setpoint: Setpoint) -> float:
        """Altitude mode with a tilt setpoint (ALTCTL's sticks): the extra collective that keeps ``m g`` vertical."""
        c = max(math.cos(setpoint.roll_rad) * math.cos(setpoint.pitch_rad), 0.5)
        return self.hover_thrust_n * (1.0 / c - 1.0)

    def _control(self, mode, e, x_hat):  # pragma: no cover - abstract
        raise NotImplementedError


# what the compiled sample does in their place (a subclass overriding one gets the reference path)
_SAMPLE_HOOKS = ("compute", "_integrate", "_collective_n", "_tilt_feedforward_n", "_control", "error")
_LQR_HOOKS = _SAMPLE_HOOKS


class LqrController(_StateFeedbackController):
    """Hover LQR with altitude integral action (module docstring).

    Parameters
    ----------
    vehicle : sim.params.Vehicle
        The *model* the gains are designed on (nominal parameters).
    weights : LqrWeights, optional
        Bryson's-rule weights; the defaults when omitted.
    rate_hz : float
        Control rate, Hz (500 by default).  The design is continuous (see the
        module docstring); the rate is kept for reporting and comparisons.
    mixer : Mixer, optional
        Built from ``vehicle`` when omitted.
    tilt_compensation : bool
        Divide the collective by ``max(cos phi cos theta, tilt_cos_min)``
        (:mod:`.collective`), as the SDRE's vertical-thrust input does; off
        by default (the paper's LQR).  Attitude mode passes its thrust
        through either way.
    tilt_cos_min : float
        The cap of that division, in (0, 1].
    compiled : bool
        Run each sample as one compiled kernel (:mod:`.sample`, the default);
        False runs the reference path, kernel by kernel from Python (the
        oracle the compiled samples are tested and benchmarked against).
    """

    name = "lqr"

    def __init__(self, vehicle: Vehicle, weights: LqrWeights | None = None, rate_hz: float = 500.0,
                 mixer: Mixer | None = None, tilt_compensation: bool = False,
                 tilt_cos_min: float = DEFAULT_TILT_COS_MIN, *, compiled: bool = True):  # fmt: skip
        super().__init__(vehicle, weights, rate_hz, mixer, compiled)
        if not isinstance(tilt_compensation, bool):
            raise TypeError(f"tilt_compensation: must be a bool, got {tilt_compensation!r}")
        if not (isinstance(tilt_cos_min, (int, float)) and 0.0 < tilt_cos_min <= 1.0):
            raise ValueError(f"tilt_cos_min: must be within (0, 1], got {tilt_cos_min!r}")
        self.tilt_compensation = tilt_compensation
        self.tilt_cos_min = float(tilt_cos_min)
        from .sample import lqr_sample  # here: sample imports this module

        self._use_compiled_sample(lqr_sample, LqrController, _LQR_HOOKS)

    def _collective_n(self, u0: float, x_hat: np.ndarray) -> float:
        """``m g + u0``, divided by ``max(cos phi cos theta, tilt_cos_min)`` with ``tilt_compensation``."""
        if not self.tilt_compensation:
            return self.hover_thrust_n + u0
        return tilt_compensated_collective_n(self.hover_thrust_n + u0, x_hat[6], x_hat[7], self.tilt_cos_min)

    def _control(self, mode, e, x_hat):
        # position mode: the horizontal errors into the heading frame, R_z(psi)^T
        u = np.empty(4)
        _feedback_kernel(self.lqr_gains[mode], e, float(x_hat[8]), mode == "position", u)
        return u, None, None
