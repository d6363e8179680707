"""DC motors (paper eq. 5, with the load term of ERRATA.md) and their power stage.

Per motor, referred to the rotor side of a gearbox of ratio ``r`` (motor
speed = r * rotor speed) and efficiency ``eta``::

    L di/dt            = u - R i - K_b r Omega
    J_eq dOmega/dt     = eta r K_T i - B_eq Omega - C_r Omega^2
    J_eq = J_r + r^2 J_m,   B_eq = r^2 B

The power stage (an ESC) applies ``u = duty * V_bus`` and closes a speed loop:
feed-forward of the steady-state voltage for the commanded speed plus a
proportional term on the speed error.

The electrical time constant L/R (~0.1 ms) is far below a 1 ms plant step, so
the current is advanced with the exact exponential solution of its linear ODE
over the step (rotor speed frozen): unconditionally stable, exact at steady
state.  The mechanical part is integrated with the rigid body.

``model = "first_order"`` replaces all of this by the paper's simplification,
dOmega/dt = (Omega_cmd - Omega) / tau.
"""

from __future__ import annotations

import math

import numpy as np
from sim.kernel_cache import njit

_jit = njit()


@_jit
def esc_voltage(omega_cmd, omega, v_bus, r, k_t, k_b, eta, r_gear, b_eq, c_r, kp):
    """Motor voltages (V) the power stage applies for rotor-speed commands.

    Feed-forward: the steady-state voltage that holds ``omega_cmd`` against
    drag and friction; feedback: ``kp`` volts per rad/s of speed error.
    The result is clipped to what a unidirectional stage can give, [0, v_bus].
    """
    u = np.empty(4)
    for i in range(4):
        oc = omega_cmd[i]
        i_ff = (c_r * oc * oc + b_eq * oc) / (eta * r_gear * k_t)
        v = r * i_ff + k_b * r_gear * oc + kp * (oc - omega[i])
        if v < 0.0:
            v = 0.0
        elif v > v_bus:
            v = v_bus
        u[i] = v
    return u


@_jit
def advance_current(current, u, omega, dt, r, inductance, k_b, r_gear, i_max):
    """Exact current after ``dt`` for L di/dt = u - R i - K_b r Omega (Omega frozen), A.

    Clipped to the power stage's limit ``i_max``.
    """
    decay = math.exp(-dt * r / inductance)
    out = np.empty(4)
    for i in range(4):
        i_ss = (u[i] - k_b * r_gear * omega[i]) / r
        v = i_ss + (current[i] - i_ss) * decay
        if v > i_max:
            v = i_max
        elif v < -i_max:
            v = -i_max
        out[i] = v
    return out


@_jit
def rotor_acceleration_dc(omega, current, k_t, eta, r_gear, b_eq, c_r, j_eq):
    """dOmega/dt of the geared DC motors driving their rotors, rad/s^2."""
    out = np.empty(4)
    for i in range(4):
        o = omega[i]
        out[i] = (eta * r_gear * k_t * current[i] - b_eq * o - c_r * o * o) / j_eq
    return out


@_jit
def rotor_acceleration_lag(omega, omega_cmd, tau):
    """dOmega/dt of the first-order rotor-speed lag, rad/s^2."""
    return (omega_cmd - omega) / tau


def steady_state(motors, rotors, voltage_v: float) -> tuple[float, float]:
    """Rotor speed (rad/s) and current (A) a motor settles at on a fixed voltage.

    Solves ``eta r K_T i = B_eq Omega + C_r Omega^2`` with
    ``i = (u - K_b r Omega) / R`` for Omega >= 0.
    """
    r_gear, eta = motors.gear_ratio, motors.gear_efficiency
    b_eq = r_gear**2 * motors.friction_n_m_s
    k = eta * r_gear * motors.torque_constant_n_m_a / motors.resistance_ohm
    # C_r O^2 + (B_eq + k K_b r) O - k u = 0
    a2 = rotors.drag_coeff_n_m_s2
    a1 = b_eq + k * motors.back_emf_v_s_rad * r_gear
    a0 = -k * voltage_v
    omega = (-a1 + math.sqrt(a1 * a1 - 4 * a2 * a0)) / (2 * a2)
    current = (voltage_v - motors.back_emf_v_s_rad * r_gear * omega) / motors.resistance_ohm
    return omega, current


def equivalent_inertia_kg_m2(motors, rotors) -> float:
    """Rotor-side inertia of rotor plus geared armature, J_r + r^2 J_m."""
    return rotors.inertia_kg_m2 + motors.gear_ratio**2 * motors.inertia_kg_m2


def mechanical_time_constant_s(motors, rotors, omega_rad_s: float, closed_loop: bool) -> float:
    """Time constant of the rotor speed about ``omega_rad_s`` (linearised), s.

    Open loop (fixed voltage): back-EMF damping, friction and drag slope.
    Closed loop: the power stage's speed gain adds ``k kp`` of damping.
    """
    r_gear, eta = motors.gear_ratio, motors.gear_efficiency
    k = eta * r_gear * motors.torque_constant_n_m_a / motors.resistance_ohm
    damping = (
        k * motors.back_emf_v_s_rad * r_gear
        + r_gear**2 * motors.friction_n_m_s
        + 2 * rotors.drag_coeff_n_m_s2 * omega_rad_s
    )
    if closed_loop:
        damping += k * motors.speed_loop_gain_v_s_rad
    return equivalent_inertia_kg_m2(motors, rotors) / damping
