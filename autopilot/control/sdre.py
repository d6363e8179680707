"""SDRE control (paper section 4.2, eq. 17-20, with the notes of ERRATA.md).

Deviation coordinates
---------------------
The SDC form ``e_dot = A(x) e + B(x) u`` needs ``f(0) = 0``; gravity and the
hover thrust break it in absolute coordinates.  The state and input are
therefore deviations from the hover equilibrium at the setpoint: the
augmented deviation ``e`` (13) of :mod:`autopilot.control.lqr` (position,
velocity, attitude and rate errors plus the altitude integral) and an input
deviation ``u = [u_1, tau_x, tau_y, tau_z]`` whose thrust component ``u_1``
depends on the factorisation (below).  Hover at any position and heading is
an equilibrium, so ``f(x_ref, 0) = 0`` and the deviation dynamics are
``e_dot = f(x_ref + e, u) - f(x_ref, 0)``.  The coefficients depend on the
*actual* state x (angles, rates) and on the rotor speeds of the last sample
(the gyroscopic term).  Horizontal errors stay in K0: the coefficients carry
the actual heading, and with the isotropic horizontal weights of
:class:`~autopilot.control.lqr.LqrWeights` the gain at hover equals the
LQR's heading-rotated gain.

Common rows (both factorisations, exact)
----------------------------------------
* ``r_dot = v``: ``A_rv = I``.
* ``eta_dot = W(eta) omega``: ``A_eta_omega = W(eta)``, singular at
  theta = +-90 deg (the controller falls back there).
* ``omega_dot = -J^-1 (omega x J omega) - J_r J^-1 [omega_y, -omega_x, 0] Omega_r
  + J^-1 tau``: ``A_omega_omega = -J^-1 S(omega) J + J_r Omega_r J^-1 E`` with
  ``S`` the skew matrix and ``E = [[0, -1, 0], [1, 0, 0], [0, 0, 0]]``;
  ``Omega_r = O2 + O4 - O1 - O3`` of the last commanded rotor speeds.
  ``B_omega = J^-1``: the rates are fully actuated, so the rate block can
  never cost stabilisability.
* ``d/dt int(z - z_ref) = e_z``.

Translational rows: two factorisations
--------------------------------------
``factorization="wrench"`` -- the input is the wrench deviation
``u_1 = U - m g``, and
``v_dot = g (R e3 - e3) + R e3 u_1 / m``: ``B_v(x) = R(eta) e3 / m`` and, with
``sin a = a sinc a`` and ``1 - cos a = a h(a)``, ``h(a) = sin(a/2) sinc(a/2)``::

    (R e3)_x      = theta (c_phi sinc_theta c_psi) + phi (sinc_phi s_psi)
    (R e3)_y      = theta (c_phi sinc_theta s_psi) - phi (sinc_phi c_psi)
    (R e3)_z - 1  = -phi (c_theta h(phi)) - theta h(theta)

Exact everywhere off theta = +-90 deg.  But the lift lost to tilt, an *even*
function of the angles, can only be written on the tilt columns, and the
frozen model then reads "rolling further (even through level) gives lift":
the SDRE uses roll as an altitude actuator (and, above the setpoint, as an
altitude *brake*, a negative roll stiffness).  Under the rotors' torque
limit this drives large roll rates and overshoots, and it recovers from far
smaller upsets than the default (README).

``factorization="vertical_thrust"`` (default) -- the thrust input is the
*vertical* thrust deviation ``u_1 = U c - m g`` with
``c = max(cos phi cos theta, c_min)``, i.e. the collective is
``U = (m g + u_1) / c`` (tilt compensation).  Where ``cos phi cos theta >=
c_min`` (tilt below ``acos(c_min)``, 78 deg for the default 0.2):

* ``v_z_dot = u_1 / m`` exactly: no tilt terms in the vertical row;
* ``v_h_dot = (R e3)_h (m g + u_1) / (m c)``: the horizontal rows of the
  wrench factorisation divided by ``c``.

Beyond it (near 90 deg and inverted) ``v_z_dot = rho (m g + u_1)/m - g``,
``rho = cos phi cos theta / c_min``: ``B_vz = rho / m`` is kept (the SDRE
knows the collective pushes down when inverted) but the lift deficit
``(rho - 1) g`` is left out of A -- its only exact SDC form is again the tilt
columns, with the pathology above -- so there the model is knowingly
inexact (an unmodelled, bounded disturbance).  At x = 0 both factorisations
equal the hover linearisation.

In position mode the remaining coupling is physical: tilted, the collective
pushes sideways (``B_v_h``, magnified by ``1 / c``), so with constant weights
the CARE answers a horizontal error with collective and attitude at once,
and the saturated attitude loop overshoots.  :func:`tilt_scheduled_q`
(translational weights faded out beyond 20 deg of tilt) puts attitude first
and beats the LQR there in position mode; it is a hook, not the default.
Pitch upsets beyond 90 deg go through the Euler angles' gimbal lock (the
state jumps to roll 180 deg, pitch < 90 deg, yaw 180 deg) and W(eta) blows
up near it, so there the SDRE recovers from smaller pitch upsets than the
LQR (which, ignoring W, happens to rotate the short way).  The README lists
the recovery limits measured for each variant.

Stabilisability: the blocks other than the rates form a chain with no
self-dynamics, so the pair is stabilisable unless ``[A(x), B(x)]`` loses rank
at lambda = 0, which happens only on thin sets: theta = +-90 deg (W
singular); in position mode, where the thrust direction and the two tilt
columns become dependent (phi = +-90 deg with theta = 0); with
``"vertical_thrust"`` also where ``cos phi cos theta = 0`` in altitude mode.
:func:`autopilot.control.riccati.is_stabilizable` decides each sample.

Each sample
-----------
1. build ``A(x), B(x)`` (13 x 13, 13 x 4) and slice the mode's reduced model
   (the same reductions as the LQR: altitude mode drops x, y, v_x, v_y;
   attitude mode keeps attitude and rates), compiled (numba) in one call;
2. stabilisability check (controllability staircase, then PBH on the
   uncontrollable modes);
3. solve the CARE (eq. 19) with ``Q(x)``, ``R(x)`` -- constant by default,
   hooks ``q_of_x(x, e) -> (13, 13)``, ``r_of_x(x, e) -> (4, 4)`` (see
   :func:`tilt_scheduled_q` for one that helps recovery) -- with a
   warm-started :class:`autopilot.control.riccati.CareSolver`, one per mode;
4. accept the gain if it is finite and ``A - B K`` is Hurwitz.  With the
   default solver and constant ``Q`` both hold by construction (the
   solver's convergence certifies the closed loop, see
   ``SdreController._gain_reduced``), so the eigenvalues, which cost more
   than the rest of the check, are computed only for a ``care_solver`` or
   ``q_of_x`` hook;
5. otherwise use the last accepted gain of this mode (``fallback =
   "last_good"``), and without one the hover LQR gain (``"lqr"``); every
   fallback is counted in :attr:`SdreController.fallback_counts` and its
   reason in :attr:`SdreController.failure_counts`.  With the vertical-thrust
   factorisation a fallback gain's thrust output is read as ``u_1`` too (the
   same at hover).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from autopilot.sitl.interrupts import raise_if_interrupt
from sim.euler_model import EulerModelParams
from sim.params import Vehicle

from . import riccati
from .collective import tilt_compensated_collective_n
from .lqr import (
    _IX,
    GAIN_MODES,
    I_INT,
    MODE_INPUTS,
    MODE_STATES,
    N_AUG,
    LqrWeights,
    _embed,
    _SAMPLE_HOOKS,
    _feedback_kernel,
    _StateFeedbackController,
)
from .mixer import Mixer
from sim.kernel_cache import njit

__all__ = [
    "FACTORIZATIONS",
    "SdreController",
    "sdc_matrices",
    "sdc_matrices_vertical_thrust",
    "tilt_scheduled_q",
    "vertical_thrust_collective_n",
]

FACTORIZATIONS = ("vertical_thrust", "wrench")
#: What a CARE solve raises when it fails numerically: the SDRE then falls back (``care_failed``).
SOLVER_FAILURES = (riccati.RiccatiError, np.linalg.LinAlgError, ValueError, ArithmeticError)
TRANSLATIONAL_STATES = (0, 1, 2, 3, 4, 5, I_INT)


def _check_x(x) -> np.ndarray:
    x = np.ascontiguousarray(x, dtype=float)
    if x.shape != (12,):
        raise ValueError(f"x: must have shape (12,), got {x.shape}")
    return x


_jit = njit()


@_jit
def _sinc_k(a):
    if abs(a) < 1e-4:
        return 1.0 - a * a / 6.0
    return math.sin(a) / a


@_jit
def _h_k(a):
    return math.sin(0.5 * a) * _sinc_k(0.5 * a)


@_jit
def _sdc_kernel(x, consts, rotor_imbalance, vertical, tilt_cos_min):
    """A (13, 13), B (13, 4) of :func:`sdc_matrices` or, with ``vertical``,
    :func:`sdc_matrices_vertical_thrust`; ``consts`` = [g, m, J_xx, J_yy,
    J_zz, J_r]."""
    g, m = consts[0], consts[1]
    jxx, jyy, jzz, jr = consts[2], consts[3], consts[4], consts[5]
    phi, theta, psi = x[6], x[7], x[8]
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cpsi, spsi = math.cos(psi), math.sin(psi)
    sinc_phi, sinc_th = _sinc_k(phi), _sinc_k(theta)
    a = np.zeros((13, 13))
    b = np.zeros((13, 4))
    a[0, 3] = 1.0
    a[1, 4] = 1.0
    a[2, 5] = 1.0
    # v rows: g (R e3 - e3) = A_v_eta eta
    a[3, 6] = g * sinc_phi * spsi
    a[3, 7] = g * cphi * sinc_th * cpsi
    a[4, 6] = -g * sinc_phi * cpsi
    a[4, 7] = g * cphi * sinc_th * spsi
    a[5, 6] = -g * cth * _h_k(phi)
    a[5, 7] = -g * _h_k(theta)
    # B_v = R e3 / m
    b[3, 0] = (cphi * sth * cpsi + sphi * spsi) / m
    b[4, 0] = (cphi * sth * spsi - sphi * cpsi) / m
    b[5, 0] = cphi * cth / m
    # eta rows: W(eta)
    tth = sth / cth
    a[6, 9] = 1.0
    a[6, 10] = sphi * tth
    a[6, 11] = cphi * tth
    a[7, 10] = cphi
    a[7, 11] = -sphi
    a[8, 10] = sphi / cth
    a[8, 11] = cphi / cth
    # omega rows
    wx, wy, wz = x[9], x[10], x[11]
    a[9, 10] = wz * jyy / jxx
    a[9, 11] = -wy * jzz / jxx
    a[10, 9] = -wz * jxx / jyy
    a[10, 11] = wx * jzz / jyy
    a[11, 9] = wy * jxx / jzz
    a[11, 10] = -wx * jyy / jzz
    jr_or = jr * rotor_imbalance
    a[9, 10] -= jr_or / jxx
    a[10, 9] += jr_or / jyy
    b[9, 1] = 1.0 / jxx
    b[10, 2] = 1.0 / jyy
    b[11, 3] = 1.0 / jzz
    a[12, 2] = 1.0
    if vertical:
        cc = math.cos(x[6]) * math.cos(x[7])
        c = max(cc, tilt_cos_min)
        for i in range(3, 5):
            for j in range(6, 8):
                a[i, j] /= c
            b[i, 0] /= c
        a[5, 6] = 0.0
        a[5, 7] = 0.0
        b[5, 0] = (cc / c) / m
    return a, b


@_jit
def _sdc_reduced_kernel(x, consts, rotor_speeds, vertical, tilt_cos_min, states, inputs):
    """The mode's reduced (A, B) at ``x`` and whether the full A(x), B(x) are finite.

    ``rotor_speeds`` are the last commanded ones (the gyroscopic term's
    ``Omega_r = O2 + O4 - O1 - O3``); ``states``, ``inputs`` the mode's indices.
    """
    o = rotor_speeds
    a, b = _sdc_kernel(x, consts, o[1] + o[3] - o[0] - o[2], vertical, tilt_cos_min)
    finite = True
    for i in range(13):
        for j in range(13):
            if not math.isfinite(a[i, j]):
                finite = False
        for j in range(4):
            if not math.isfinite(b[i, j]):
                finite = False
    n, p = states.shape[0], inputs.shape[0]
    ar = np.empty((n, n))
    br = np.empty((n, p))
    for i in range(n):
        for j in range(n):
            ar[i, j] = a[states[i], states[j]]
        for j in range(p):
            br[i, j] = b[states[i], inputs[j]]
    return ar, br, finite


@_jit
def _embed_feedback_kernel(k_red, states, inputs, e, u):
    """The (4, 13) embedding of the reduced gain, and ``u = -K e`` written into ``u``."""
    k = np.zeros((4, 13))
    for i in range(inputs.shape[0]):
        for j in range(states.shape[0]):
            k[inputs[i], states[j]] = k_red[i, j]
    for r in range(4):
        acc = 0.0
        for j in range(13):
            acc += k[r, j] * e[j]
        u[r] = -acc
    return k


def _sdc_consts(params: EulerModelParams) -> np.ndarray:
    return np.array([params.gravity_m_s2, params.mass_kg, params.jxx_kg_m2, params.jyy_kg_m2, params.jzz_kg_m2,
                     params.rotor_inertia_kg_m2])  # fmt: skip


def sdc_matrices(params: EulerModelParams, x, rotor_imbalance_rad_s: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """SDC coefficients of the deviation dynamics, wrench input ``u_1 = U - m g``.

    Parameters
    ----------
    params : sim.euler_model.EulerModelParams
    x : (12,) array_like
        The actual state (angles and rates are used; position and velocity
        do not enter the coefficients).
    rotor_imbalance_rad_s : float
        ``Omega_r = O2 + O4 - O1 - O3`` for the gyroscopic term, rad/s.

    Returns
    -------
    A : (13, 13) ndarray
    B : (13, 4) ndarray
        With ``e`` the augmented deviation and ``u = [U - m g, tau]``,
        ``A @ e + B @ u`` equals the Euler model's deviation dynamics (and the
        altitude-integral row) exactly; at x = 0 they are the hover model.
    """
    x = _check_x(x)
    return _sdc_kernel(x, _sdc_consts(params), float(rotor_imbalance_rad_s), False, 1.0)


def sdc_matrices_vertical_thrust(
    params: EulerModelParams, x, rotor_imbalance_rad_s: float = 0.0, tilt_cos_min: float = 0.2
) -> tuple[np.ndarray, np.ndarray]:
    """SDC coefficients with the vertical-thrust input ``u_1 = U c - m g``.

    ``c = max(cos phi cos theta, tilt_cos_min)``; the collective is
    ``U = (m g + u_1) / c`` (:func:`vertical_thrust_collective_n`).

    Returns
    -------
    A : (13, 13) ndarray
    B : (13, 4) ndarray
        Exact (like :func:`sdc_matrices`) where ``cos phi cos theta >=
        tilt_cos_min``; beyond, the vertical row leaves out the lift deficit
        ``(rho - 1) g``, ``rho = cos phi cos theta / tilt_cos_min`` (module
        docstring).
    """
    if not (0.0 < tilt_cos_min <= 1.0):
        raise ValueError(f"tilt_cos_min: must lie in (0, 1], got {tilt_cos_min!r}")
    x = _check_x(x)
    return _sdc_kernel(x, _sdc_consts(params), float(rotor_imbalance_rad_s), True, float(tilt_cos_min))


def vertical_thrust_collective_n(params: EulerModelParams, x, u1_n: float, tilt_cos_min: float = 0.2) -> float:
    """Collective ``U = (m g + u_1) / max(cos phi cos theta, tilt_cos_min)``, N (:mod:`.collective`)."""
    return tilt_compensated_collective_n(params.mass_kg * params.gravity_m_s2 + u1_n, x[6], x[7], tilt_cos_min)


def tilt_scheduled_q(weights: LqrWeights, tilt_start_rad: float = math.radians(20.0), floor: float = 1e-3):
    """A ``q_of_x`` hook that lets attitude come first when the vehicle is tilted.

    The translational weights (position, velocity, altitude integral) are
    scaled by ``k = (cos(tilt) / cos(tilt_start_rad))^2`` beyond
    ``tilt_start_rad`` (1 below it), never below ``floor`` (at and beyond
    90 deg of tilt), with ``cos(tilt) = cos phi cos theta``.  Far from level
    the CARE then spends its effort on attitude, as a pilot would, and the
    translational errors are taken up as the vehicle comes level.

    Parameters
    ----------
    weights : LqrWeights
        The constant weights it scales.
    tilt_start_rad : float
        Tilt up to which the weights are unchanged, in [0, pi/2).
    floor : float
        Smallest scale, in (0, 1] (a zero weight would leave the position
        modes undetectable and the CARE without a stabilising solution).

    Returns
    -------
    callable
        ``q_of_x(x_hat, e) -> (13, 13)``.
    """
    if not isinstance(weights, LqrWeights):
        raise TypeError(f"weights: must be an LqrWeights, got {type(weights).__name__}")
    if not (0.0 <= tilt_start_rad < math.pi / 2):
        raise ValueError(f"tilt_start_rad: must lie in [0, pi/2), got {tilt_start_rad!r}")
    if not (0.0 < floor <= 1.0):
        raise ValueError(f"floor: must lie in (0, 1], got {floor!r}")
    q0 = weights.Q
    c0 = math.cos(tilt_start_rad)
    idx = np.array(TRANSLATIONAL_STATES)

    def q_of_x(x_hat, e=None) -> np.ndarray:
        cc = math.cos(x_hat[6]) * math.cos(x_hat[7])
        k = 1.0 if cc >= c0 else max((max(cc, 0.0) / c0) ** 2, floor)
        q = q0.copy()
        q[idx, idx] *= k
        return q

    return q_of_x


# what the compiled sample does in their place (a subclass overriding one gets the reference path)
_SDRE_HOOKS = _SAMPLE_HOOKS + ("_gain_reduced", "_solve", "sdc", "rotor_imbalance_rad_s")


class SdreController(_StateFeedbackController):
    """SDRE controller (module docstring): a CARE per sample on ``A(x), B(x)``.

    Parameters
    ----------
    vehicle : sim.params.Vehicle
        The nominal model.
    weights : LqrWeights, optional
        The constant Q, R (Bryson's rule), also those of the fallback LQR.
    rate_hz : float
        Control rate, Hz.
    mixer : Mixer, optional
    q_of_x, r_of_x : callable, optional
        ``q_of_x(x_hat, e) -> (13, 13)`` and ``r_of_x(x_hat, e) -> (4, 4)``,
        symmetric positive (semi-)definite, for the augmented deviation ``e``;
        the mode's rows and columns are sliced out.  Constant when omitted
        (sliced once per weights).  With ``q_of_x`` every gain's closed loop
        is checked by its eigenvalues (the solver's guarantee assumes
        ``Q >= 0``, which a hook's ``Q`` is not known to be).
    factorization : {"vertical_thrust", "wrench"}
        The SDC form of the translational rows (module docstring).
    tilt_cos_min : float
        ``c_min`` of the vertical-thrust factorisation, in (0, 1].
    care_solver : callable, optional
        ``(A, B, Q, R) -> (P, K)`` (or an object with a ``K`` attribute),
        raising one of :data:`SOLVER_FAILURES` on failure (anything else
        propagates: a bug or a Ctrl-C is never a fallback); its ``K`` is checked each sample (shape, finite,
        ``A - B K`` Hurwitz by its eigenvalues).  By default a warm-started
        :class:`autopilot.control.riccati.CareSolver` per mode, whose
        solutions need no such check (``_gain_reduced``).
    compiled : bool
        Run the usual sample (default weights and solver, a warm start) as
        one compiled kernel (:mod:`.sample`, the default); False runs the
        reference path, kernel by kernel from Python (the oracle the
        compiled samples are tested and benchmarked against).

    Attributes
    ----------
    fallback_counts : dict
        ``{"last_good": n, "lqr": n}``: samples that used another gain.
    failure_counts : dict
        Why: ``"not_stabilizable"``, ``"care_failed"``, ``"not_hurwitz"``,
        ``"singular"`` (theta near +-90 deg or non-finite coefficients).
    """

    name = "sdre"

    def __init__(
        self,
        vehicle: Vehicle,
        weights: LqrWeights | None = None,
        rate_hz: float = 500.0,
        mixer: Mixer | None = None,
        q_of_x: Callable | None = None,
        r_of_x: Callable | None = None,
        *,
        factorization: str = "vertical_thrust",
        tilt_cos_min: float = 0.2,
        care_solver: Callable | None = None,
        compiled: bool = True,
    ):
        super().__init__(vehicle, weights, rate_hz, mixer, compiled)
        for name, fn in (("q_of_x", q_of_x), ("r_of_x", r_of_x), ("care_solver", care_solver)):
            if fn is not None and not callable(fn):
                raise TypeError(f"{name}: must be callable or None, got {type(fn).__name__}")
        if factorization not in FACTORIZATIONS:
            raise ValueError(f"factorization: must be one of {FACTORIZATIONS}, got {factorization!r}")
        if not (isinstance(tilt_cos_min, (int, float)) and 0.0 < tilt_cos_min <= 1.0):
            raise ValueError(f"tilt_cos_min: must lie in (0, 1], got {tilt_cos_min!r}")
        self.q_of_x = q_of_x
        self.r_of_x = r_of_x
        self.factorization = factorization
        self.tilt_cos_min = float(tilt_cos_min)
        self.care_solver = care_solver
        self._solvers = {mode: riccati.CareSolver() for mode in GAIN_MODES}
        self._consts = _sdc_consts(self.params)
        self._index = {
            mode: (np.array(MODE_STATES[mode], dtype=np.int64), np.array(MODE_INPUTS[mode], dtype=np.int64))
            for mode in GAIN_MODES
        }
        self._reduced_qr = self._reduce_weights()
        self.fallback_counts = {"last_good": 0, "lqr": 0}
        self.failure_counts = {"not_stabilizable": 0, "care_failed": 0, "not_hurwitz": 0, "singular": 0}
        self._last_good: dict[str, np.ndarray] = {}
        from .sample import sdre_sample  # here: sample imports this module

        self._use_compiled_sample(sdre_sample, SdreController, _SDRE_HOOKS)

    def reset(self) -> None:
        """Forget integrator, last sample, last good gains and warm starts; keep the counters."""
        super().reset()
        self._last_good.clear()
        for s in self._solvers.values():
            s.reset()

    def set_weights(self, weights: LqrWeights) -> None:
        """Replace the weights; the last good gains are dropped with the old ones."""
        super().set_weights(weights)
        self._reduced_qr = self._reduce_weights()
        self._last_good.clear()

    def _reduce_weights(self) -> dict:
        """Each mode's constant (Q, R), sliced once per weights."""
        out = {}
        for mode in GAIN_MODES:
            ss, _, ii, _ = _IX[mode]
            out[mode] = (np.ascontiguousarray(self._q[ss]), np.ascontiguousarray(self._r[ii]))
        return out

    def rotor_imbalance_rad_s(self) -> float:
        """``Omega_r = O2 + O4 - O1 - O3`` of the last commanded rotor speeds."""
        o = self.last_rotor_speed_rad_s
        return float(o[1] + o[3] - o[0] - o[2])

    def sdc(self, x_hat) -> tuple[np.ndarray, np.ndarray]:
        """``A(x), B(x)`` (13 x 13, 13 x 4) of the configured factorisation."""
        if self.factorization == "wrench":
            return sdc_matrices(self.params, x_hat, self.rotor_imbalance_rad_s())
        return sdc_matrices_vertical_thrust(self.params, x_hat, self.rotor_imbalance_rad_s(), self.tilt_cos_min)

    def _tilt_feedforward_n(self, setpoint) -> float:
        if self.factorization == "wrench":
            return super()._tilt_feedforward_n(setpoint)
        return 0.0  # the vertical-thrust collective already compensates the measured tilt

    def _collective_n(self, u0: float, x_hat: np.ndarray) -> float:
        if self.factorization == "wrench":
            return self.hover_thrust_n + u0
        return vertical_thrust_collective_n(self.params, x_hat, u0, self.tilt_cos_min)

    def _solve(self, mode, a, b, q, r):
        """(K, info, certified): ``certified`` when ``A - B K`` is known to be Hurwitz (see ``_gain_reduced``)."""
        if self.care_solver is None:
            sol = self._solvers[mode].solve(a, b, q, r)
            info = {"care_method": sol.method, "care_iterations": sol.iterations, "care_residual": sol.residual}
            return sol.K, info, True
        out = self.care_solver(a, b, q, r)
        k = out.K if hasattr(out, "K") else out[1]
        return k, {}, False

    def sdre_gain(self, mode: str, x_hat, e=None) -> tuple[np.ndarray | None, str | dict]:
        """The SDRE gain of ``mode`` at ``x_hat``.

        Returns
        -------
        (K, info) or (None, reason)
            ``K`` (4, 13) embedded like the LQR gains, with the solver's
            figures; or None and why it failed (a key of ``failure_counts``).
        """
        if mode not in GAIN_MODES:
            raise ValueError(f"mode: must be one of {GAIN_MODES}, got {mode!r}")
        k, info = self._gain_reduced(mode, _check_x(x_hat), e)
        if k is None:
            return None, info
        return _embed(k, mode), info

    def _gain_reduced(self, mode: str, x_hat: np.ndarray, e) -> tuple[np.ndarray | None, str | dict]:
        """The reduced gain of ``mode`` (rows ``MODE_INPUTS``, columns ``MODE_STATES``), or (None, reason).

        ``x_hat`` must be a C-contiguous float64 (12,) array.

        The closed loop ``A - B K`` is checked to be Hurwitz (``eigvals``)
        only when the gain comes from a ``care_solver`` hook or ``Q`` from a
        ``q_of_x`` hook.  Otherwise it is guaranteed by the solver: every
        solution of :class:`~autopilot.control.riccati.CareSolver` took at
        least one Newton-Kleinman step ``P_1 = P_0 + Delta`` whose Smith
        iteration converged, which happens only if ``A - G P_0`` is Hurwitz
        (``G = B R^-1 B^T``), and then ``A - G P_1`` is Hurwitz as well
        (Kleinman's argument, needing only ``Q >= 0`` -- true of the
        Bryson ``Q`` -- and ``R > 0``, which the solver checks): ``P_1``
        solves ``A_0^T P_1 + P_1 A_0 = -(Q + P_0 G P_0)``, so ``P_1 >= 0`` and
        ``A_1^T P_1 + P_1 A_1 = -(Q + P_1 G P_1 + Delta G Delta)``; an
        eigenvector ``A_1 v = lambda v`` with ``Re lambda >= 0`` would make
        both sides vanish, hence ``B^T P_0 v = B^T P_1 v = 0`` and
        ``A_0 v = lambda v``, contradicting ``A_0`` Hurwitz.  (Its scipy
        fallback checks the eigenvalues itself.)  The same solvers also give
        a finite ``K`` of the right shape by construction.
        """
        if abs(math.cos(x_hat[7])) < 1e-6:
            return None, "singular"
        states, inputs = self._index[mode]
        ar, br, finite = _sdc_reduced_kernel(x_hat, self._consts, self.last_rotor_speed_rad_s,
                                             self.factorization == "vertical_thrust", self.tilt_cos_min,
                                             states, inputs)  # fmt: skip
        if not finite:
            return None, "singular"
        if self.q_of_x is None and self.r_of_x is None:
            qr, rr = self._reduced_qr[mode]
        else:
            q = self._q if self.q_of_x is None else np.asarray(self.q_of_x(x_hat, e), dtype=float)
            r = self._r if self.r_of_x is None else np.asarray(self.r_of_x(x_hat, e), dtype=float)
            if q.shape != (N_AUG, N_AUG) or r.shape != (4, 4):
                raise ValueError(f"q_of_x/r_of_x: must return (13, 13) and (4, 4), got {q.shape} and {r.shape}")
            ss, _, ii, _ = _IX[mode]
            qr, rr = q[ss], r[ii]
        if not riccati.is_stabilizable(ar, br):
            return None, "not_stabilizable"
        try:
            k, info, certified = self._solve(mode, ar, br, qr, rr)
        except SOLVER_FAILURES:  # a numerical failure means: fall back (never a Ctrl-C, never a bug)
            return None, "care_failed"
        except SystemError as err:  # Ctrl-C inside a numba kernel: stop, do not fall back
            raise_if_interrupt(err)
            raise
        if certified and self.q_of_x is None:
            return k, info
        k = np.asarray(k, dtype=float)
        if k.shape != (br.shape[1], ar.shape[0]) or not np.all(np.isfinite(k)):
            return None, "care_failed"
        if np.linalg.eigvals(ar - br @ k).real.max() >= 0.0:
            return None, "not_hurwitz"
        return k, info

    def _control(self, mode, e, x_hat):
        k_red, info = self._gain_reduced(mode, x_hat, e)
        u = np.empty(4)
        fallback = None
        if k_red is None:
            self.failure_counts[info] += 1
            info = {"failure": info}
            if mode in self._last_good:
                k = self._last_good[mode]
                fallback = "last_good"
            else:
                k = self.lqr_gains[mode]
                fallback = "lqr"
            self.fallback_counts[fallback] += 1
            _feedback_kernel(k, e, 0.0, False, u)
        else:
            states, inputs = self._index[mode]
            self._last_good[mode] = _embed_feedback_kernel(np.ascontiguousarray(k_red), states, inputs, e, u)
        return u, fallback, info
