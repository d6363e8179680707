"""The Euler-angle model of the paper (eq. 6, as corrected in ERRATA.md).

State (12): r (m, K0 z-up), v (m/s, K0), Euler angles (phi, theta, psi) ZYX
(rad), body rates omega (rad/s, FLU).  Input: the four rotor speeds (rad/s).
It assumes a diagonal inertia tensor (the diagonal of the vehicle's J is
used) and leaves out drag and the rotors' spin-up torque: it is the model the
controllers are designed on, not the simulator's.  Its Euler kinematics are
singular at theta = +-90 deg.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .params import Vehicle


@dataclass(frozen=True)
class EulerModelParams:
    """The constants of eq. 6."""

    mass_kg: float
    gravity_m_s2: float
    arm_length_m: float  # d
    thrust_coeff_n_s2: float  # C_f
    drag_coeff_n_m_s2: float  # C_r
    rotor_inertia_kg_m2: float  # J_r
    jxx_kg_m2: float
    jyy_kg_m2: float
    jzz_kg_m2: float

    @classmethod
    def from_vehicle(cls, vehicle: Vehicle) -> EulerModelParams:
        j = vehicle.airframe.inertia
        return cls(
            mass_kg=vehicle.airframe.mass_kg,
            gravity_m_s2=vehicle.environment.gravity_m_s2,
            arm_length_m=vehicle.airframe.arm_length_m,
            thrust_coeff_n_s2=vehicle.rotors.thrust_coeff_n_s2,
            drag_coeff_n_m_s2=vehicle.rotors.drag_coeff_n_m_s2,
            rotor_inertia_kg_m2=vehicle.rotors.inertia_kg_m2,
            jxx_kg_m2=float(j[0, 0]),
            jyy_kg_m2=float(j[1, 1]),
            jzz_kg_m2=float(j[2, 2]),
        )

    @property
    def hover_rotor_speed_rad_s(self) -> float:
        return math.sqrt(self.mass_kg * self.gravity_m_s2 / (4.0 * self.thrust_coeff_n_s2))


def euler_model(x, rotor_speed_rad_s, p: EulerModelParams) -> np.ndarray:
    """dx/dt of the paper's eq. 6 (corrected).

    Parameters
    ----------
    x : (12,) r, v, (phi, theta, psi), omega.
    rotor_speed_rad_s : (4,) Omega_1..4.
    p : EulerModelParams

    Returns
    -------
    (12,) time derivative.
    """
    x = np.asarray(x, dtype=float)
    o = np.asarray(rotor_speed_rad_s, dtype=float)
    if x.shape != (12,):
        raise ValueError(f"x: must have shape (12,), got {x.shape}")
    if o.shape != (4,):
        raise ValueError(f"rotor_speed_rad_s: must have shape (4,), got {o.shape}")
    phi, theta, psi = x[6], x[7], x[8]
    wx, wy, wz = x[9], x[10], x[11]
    sq = o * o
    u = p.thrust_coeff_n_s2 * sq.sum()
    omega_r = o[1] + o[3] - o[0] - o[2]
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cpsi, spsi = math.cos(psi), math.sin(psi)
    dx = np.empty(12)
    dx[0:3] = x[3:6]
    dx[3] = (cphi * sth * cpsi + sphi * spsi) * u / p.mass_kg
    dx[4] = (cphi * sth * spsi - sphi * cpsi) * u / p.mass_kg
    dx[5] = -p.gravity_m_s2 + cphi * cth * u / p.mass_kg
    dx[6] = wx + wy * sphi * math.tan(theta) + wz * cphi * math.tan(theta)
    dx[7] = wy * cphi - wz * sphi
    dx[8] = (wy * sphi + wz * cphi) / cth
    jxx, jyy, jzz, jr = p.jxx_kg_m2, p.jyy_kg_m2, p.jzz_kg_m2, p.rotor_inertia_kg_m2
    dcf = p.arm_length_m * p.thrust_coeff_n_s2
    dx[9] = (jyy - jzz) / jxx * wy * wz + dcf / jxx * (sq[1] - sq[3]) - jr / jxx * wy * omega_r
    dx[10] = (jzz - jxx) / jyy * wz * wx + dcf / jyy * (sq[2] - sq[0]) + jr / jyy * wx * omega_r
    dx[11] = (jxx - jyy) / jzz * wx * wy + p.drag_coeff_n_m_s2 / jzz * (sq[0] + sq[2] - sq[1] - sq[3])
    return dx
