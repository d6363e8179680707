"""The prediction's matrices: the model discretised per step and rotated to the estimated heading.

The hover model (:mod:`autopilot.estimation.model`) is the heading-0
linearisation; with ``yaw_scheduling`` its horizontal rows (and the steady
gains, and a fixed covariance) are rotated with the estimated heading,
again whenever it moved by 0.5 deg.  ``thrust_projection`` adds the
nonlinear thrust's difference to the linear prediction
(:meth:`Prediction.thrust_projection_error`).
"""

from __future__ import annotations

import math

import numpy as np

from .kernels import wrap_scalar

__all__ = ["RESCHEDULE_YAW_RAD", "Prediction", "steady_covariance"]

RESCHEDULE_YAW_RAD = math.radians(0.5)  # re-rotate the model when the heading moved this much
_MAX_CACHED_STEPS = 64  # a free-running caller with jittery dt: keep the discretisation cache small


def steady_covariance(steady: dict, n: int) -> np.ndarray:
    """Eq. 14's fixed ``P`` (the designs' a-priori ``dlqe`` covariance), inf on the states no group observes.

    Each state takes its block from the fastest group that observes it (the
    slower designs, which lump the faster groups in, give the cross terms).
    """
    p = np.zeros((n, n))
    seen = np.zeros(n, dtype=bool)
    for sg in sorted(steady.values(), key=lambda g: g.period_s, reverse=True):
        p[np.ix_(sg.states, sg.states)] = sg.p_prior
        seen[sg.states] = True
    p[~seen, ~seen] = math.inf
    return p


def _rotated(p: np.ndarray, t: np.ndarray | None) -> np.ndarray:
    """``T P T^T`` of a covariance whose unobserved states have an infinite variance (and no correlations)."""
    if t is None:
        return p
    unseen = np.isinf(np.diag(p))
    finite = p.copy()
    finite[unseen, unseen] = 0.0
    out = t @ finite @ t.T
    out[unseen, unseen] = math.inf
    return out


class Prediction:
    """``Phi``, ``Gamma`` and ``Q`` at the scheduled heading and step, and the steady gains rotated with them.

    Parameters
    ----------
    model : EstimatorModel
    rate_hz : float
        Nominal prediction rate; its step is discretised at once, others on first use (cached).
    steady : dict of SteadyGain or None
        The steady gains at heading 0 (None: the time-varying filter).
    h, r : dict of str to ndarray
        Each group's ``H`` and level-flight ``R`` (for the steady ``K H`` and ``K R K^T``).
    fixed_p : ndarray or None
        Eq. 14's fixed covariance at heading 0 (None: the covariance is propagated).
    mass_kg, gravity_m_s2 : float
        For the thrust projection.

    Attributes
    ----------
    phi, gamma, qd : ndarray
        The scheduled model.
    gain, kh, krk : dict of str to ndarray
        Per group (steady filter only): ``K``, ``K H`` and ``K R K^T`` at the scheduled heading.
    dt_s : float
        The scheduled step (NaN before the first).
    """

    def __init__(self, model, rate_hz: float, steady, h, r, fixed_p, mass_kg: float, gravity_m_s2: float):
        self.model = model
        self.nominal_dt = 1.0 / rate_hz
        self.steady = steady
        self.fixed_p = fixed_p
        self._h, self._r = h, r
        self._mass_kg, self._gravity_m_s2 = mass_kg, gravity_m_s2
        self._disc = {}
        self.discretization(self.nominal_dt)
        self.forget()

    def forget(self) -> None:
        """Nothing scheduled: the next :meth:`schedule` computes the matrices."""
        self.yaw = math.nan
        self.dt_s = math.nan

    def discretization(self, dt_s: float):
        """``(Phi, Gamma, Q)`` of the heading-0 model for ``dt_s`` (cached)."""
        d = self._disc.get(dt_s)
        if d is None:
            if len(self._disc) > _MAX_CACHED_STEPS:
                self._disc = {self.nominal_dt: self._disc[self.nominal_dt]}
            d = self._disc[dt_s] = self.model.discretize(dt_s)
        return d

    def schedule(self, yaw: float, dt_s: float, p: np.ndarray) -> None:
        """Rotate the model (and the steady gains) to heading ``yaw`` when it, or ``dt_s``, moved.

        With a fixed covariance ``p`` (the estimator's) is rewritten in place to it at that heading.
        """
        if dt_s == self.dt_s and abs(wrap_scalar(yaw - self.yaw)) < RESCHEDULE_YAW_RAD:
            return
        phi, gamma, qd = self.discretization(dt_s)
        if yaw == 0.0:
            self.phi, self.gamma, self.qd = phi, gamma, qd
            t = None
        else:
            t = self.model.heading_rotation(yaw)
            self.phi, self.gamma, self.qd = t @ phi @ t.T, t @ gamma, t @ qd @ t.T
        if self.fixed_p is not None:
            p[:, :] = _rotated(self.fixed_p, t)
        if self.steady is not None:
            # per group: K, K H and K R K^T (R at level flight; the ultrasonic's is rescaled per reading)
            self.gain, self.kh, self.krk = {}, {}, {}
            for g, sg in self.steady.items():
                k = sg.gain
                if t is not None:
                    k = t @ k
                    if g == "position":
                        k = k @ self.model.measurement_rotation(g, yaw).T
                self.gain[g] = k
                self.kh[g] = k @ self._h[g]
                self.krk[g] = k @ self._r[g] @ k.T
        self.yaw, self.dt_s = yaw, dt_s

    def steady_terms(self, group: str, nu: np.ndarray, r: np.ndarray):
        """The steady filter's ``(K nu, K H, K R K^T)`` of one accepted group at the scheduled heading.

        The ultrasonic's ``R`` follows the attitude: its ``K R K^T`` is rescaled to ``r``.
        """
        krk = self.krk[group]
        if group == "ultrasonic":
            krk = krk * (r[0, 0] / self._r[group][0, 0])
        return self.gain[group].dot(nu), self.kh[group], krk

    def thrust_projection_error(self, x: np.ndarray, thrust_n: float) -> np.ndarray:
        """Nonlinear minus linearised acceleration of the thrust at the attitude of ``x``, m/s^2 (K0).

        The hover model has ``v' = g (theta cos psi + phi sin psi, ...)`` and
        ``vz' = (U - m g) / m``; the rigid body has ``v' = R(eta) e3 U / m - g e3``.
        At 60 deg of roll the two differ by half the weight: the linear
        prediction then believes the vehicle holds altitude while it falls.
        """
        phi, theta, psi = float(x[6]), float(x[7]), float(x[8])
        cphi, sphi = math.cos(phi), math.sin(phi)
        cth, sth = math.cos(theta), math.sin(theta)
        cpsi, spsi = math.cos(psi), math.sin(psi)
        a = thrust_n / self._mass_kg
        g = self._gravity_m_s2
        nonlinear = np.array([
            (cphi * sth * cpsi + sphi * spsi) * a,
            (cphi * sth * spsi - sphi * cpsi) * a,
            cphi * cth * a - g,
        ])  # fmt: skip
        linear = np.array([g * (theta * cpsi + phi * spsi), g * (theta * spsi - phi * cpsi), a - g])
        return nonlinear - linear
