"""Hover linearisation of the Euler model (paper eq. 16, as corrected in ERRATA.md).

State x (12): r (m, K0 z-up), v (m/s), (phi, theta, psi) (rad), omega (rad/s, FLU).

Two input choices:

* ``"wrench"``: deviation of the collective thrust and body torques from hover,
  ``w = [U - m g (N), tau_x, tau_y, tau_z (N m)]``; the mixer turns a wrench
  into rotor speeds.  This is what the controllers use: the allocation is
  exact (``U, tau`` are linear in ``Omega^2``) so the linear model only
  approximates the rigid body, not the rotors.
* ``"rotor_speed"``: ``u_i = Omega_i - Omega_h``, the paper's form.

Both come analytically and by a central-difference Jacobian of
:func:`sim.euler_model.euler_model`; the tests prove they agree.
"""

from __future__ import annotations

import math

import numpy as np

from sim.euler_model import EulerModelParams, euler_model

N_STATE = 12
N_INPUT = 4
STATE_NAMES = ("x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw", "p", "q", "r")
INPUT_KINDS = ("wrench", "rotor_speed")


def allocation_matrix(p: EulerModelParams) -> np.ndarray:
    """M with ``[U, tau_x, tau_y, tau_z] = M @ Omega^2`` (paper eq. 3)."""
    cf, cr, dcf = p.thrust_coeff_n_s2, p.drag_coeff_n_m_s2, p.arm_length_m * p.thrust_coeff_n_s2
    return np.array(
        [
            [cf, cf, cf, cf],
            [0.0, dcf, 0.0, -dcf],
            [-dcf, 0.0, dcf, 0.0],
            [cr, -cr, cr, -cr],
        ]
    )


def hover_wrench(p: EulerModelParams) -> np.ndarray:
    """The wrench that holds hover: ``[m g, 0, 0, 0]``."""
    return np.array([p.mass_kg * p.gravity_m_s2, 0.0, 0.0, 0.0])


def hover_linearization(p: EulerModelParams, inputs: str = "wrench", yaw_rad: float = 0.0):
    """Analytic (A, B) of the Euler model at hover.

    Parameters
    ----------
    p : EulerModelParams
    inputs : {"wrench", "rotor_speed"}
        Input deviation the B matrix is for (see the module docstring).
    yaw_rad : float
        Heading of the hover point; the horizontal rows rotate with it.

    Returns
    -------
    A : (12, 12) ndarray
    B : (12, 4) ndarray
    """
    if inputs not in INPUT_KINDS:
        raise ValueError(f"inputs: must be one of {INPUT_KINDS}, got {inputs!r}")
    g, m = p.gravity_m_s2, p.mass_kg
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    a = np.zeros((N_STATE, N_STATE))
    a[0:3, 3:6] = np.eye(3)
    # v_x = g (theta cos psi + phi sin psi), v_y = g (theta sin psi - phi cos psi)
    a[3, 6], a[3, 7] = g * s, g * c
    a[4, 6], a[4, 7] = -g * c, g * s
    a[6:9, 9:12] = np.eye(3)
    b_w = np.zeros((N_STATE, N_INPUT))
    b_w[5, 0] = 1.0 / m
    b_w[9, 1] = 1.0 / p.jxx_kg_m2
    b_w[10, 2] = 1.0 / p.jyy_kg_m2
    b_w[11, 3] = 1.0 / p.jzz_kg_m2
    if inputs == "wrench":
        return a, b_w
    # d(wrench)/d(Omega) at hover = M diag(2 Omega_h)
    return a, b_w @ allocation_matrix(p) * (2.0 * p.hover_rotor_speed_rad_s)


def wrench_to_rotor_speed(p: EulerModelParams, wrench) -> np.ndarray:
    """Rotor speeds (rad/s) that produce ``wrench`` = [U, tau] (absolute, not deviation).

    Negative squared speeds (an unreachable wrench) are clipped to zero.
    """
    sq = np.linalg.solve(allocation_matrix(p), np.asarray(wrench, dtype=float))
    return np.sqrt(np.maximum(sq, 0.0))


def numerical_jacobian(f, x0, u0, eps_x: float = 1e-6, eps_u: float = 1e-6, relative: bool = False):
    """Central-difference Jacobians of ``f(x, u)`` at ``(x0, u0)``.

    Parameters
    ----------
    eps_x, eps_u : float
        Step sizes; with ``relative`` the step of component ``i`` is
        ``eps * max(1, |value_i|)`` (for states of very different scales).

    Returns
    -------
    A : (n, n) = df/dx, B : (n, m) = df/du
    """
    x0 = np.asarray(x0, dtype=float)
    u0 = np.asarray(u0, dtype=float)
    n, m = x0.size, u0.size
    a = np.empty((n, n))
    b = np.empty((n, m))
    for i in range(n):
        h = eps_x * max(1.0, abs(x0[i])) if relative else eps_x
        dx = np.zeros(n)
        dx[i] = h
        a[:, i] = (f(x0 + dx, u0) - f(x0 - dx, u0)) / (2 * h)
    for j in range(m):
        h = eps_u * max(1.0, abs(u0[j])) if relative else eps_u
        du = np.zeros(m)
        du[j] = h
        b[:, j] = (f(x0, u0 + du) - f(x0, u0 - du)) / (2 * h)
    return a, b


def numerical_hover_linearization(p: EulerModelParams, inputs: str = "wrench", yaw_rad: float = 0.0):
    """(A, B) at hover by central differences of :func:`sim.euler_model.euler_model`."""
    if inputs not in INPUT_KINDS:
        raise ValueError(f"inputs: must be one of {INPUT_KINDS}, got {inputs!r}")
    x0 = np.zeros(N_STATE)
    x0[8] = yaw_rad
    if inputs == "rotor_speed":
        u0 = np.full(4, p.hover_rotor_speed_rad_s)
        return numerical_jacobian(lambda x, u: euler_model(x, u, p), x0, u0, eps_u=1e-3)
    w0 = hover_wrench(p)
    return numerical_jacobian(
        lambda x, w: euler_model(x, wrench_to_rotor_speed(p, w), p), x0, w0, eps_u=1e-4
    )
