"""Hover trim and the key figures of a vehicle (what ``quad-sim trim`` prints).

Every figure is derived from the vehicle's parameters: hover from
4 C_f Omega^2 = m g, the motor figures from eq. 5 linearised at hover, full
throttle from the motor's steady state at the full pack's open-circuit
voltage.
"""

from __future__ import annotations

import math

from .motors import mechanical_time_constant_s, steady_state
from .params import Vehicle


def hover_trim(vehicle: Vehicle) -> dict:
    """Hover trim and key figures of ``vehicle`` (what ``quad-sim trim`` prints)."""
    a, r, m, b = vehicle.airframe, vehicle.rotors, vehicle.motors, vehicle.battery
    g = vehicle.environment.gravity_m_s2
    omega_h = vehicle.hover_rotor_speed_rad_s
    v_full = b.open_circuit_voltage_v(1.0)
    v_nominal = b.cells * 3.7
    omega_full, i_full = steady_state(m, r, v_full)
    if m.model == "dc":
        thrust_full = 4 * r.thrust_coeff_n_s2 * omega_full**2
    else:
        thrust_full = 4 * r.thrust_coeff_n_s2 * r.speed_max_rad_s**2
    b_eq = m.gear_ratio**2 * m.friction_n_m_s
    i_hover = (r.drag_coeff_n_m_s2 * omega_h**2 + b_eq * omega_h) / (m.gear_efficiency * m.gear_ratio * m.torque_constant_n_m_a)
    u_hover = m.resistance_ohm * i_hover + m.back_emf_v_s_rad * m.gear_ratio * omega_h
    j = a.inertia
    # attitude: the roll angular acceleration full differential thrust gives,
    # and the time to turn 10 deg from rest with it (a bang of the double integrator)
    omega_cmd_max = min(r.speed_max_rad_s, omega_full) if m.model == "dc" else r.speed_max_rad_s
    d_torque = a.arm_length_m * r.thrust_coeff_n_s2 * (omega_cmd_max**2 - max(2 * omega_h**2 - omega_cmd_max**2, 0.0))
    alpha_max = d_torque / j[0, 0]
    return {
        "vehicle": vehicle.name,
        "mass_kg": a.mass_kg,
        "hover_rotor_speed_rad_s": omega_h,
        "hover_thrust_per_rotor_n": a.mass_kg * g / 4,
        "hover_motor_current_a": i_hover if m.model == "dc" else None,
        "hover_motor_voltage_v": u_hover if m.model == "dc" else None,
        "hover_power_w": 4 * u_hover * i_hover if m.model == "dc" else None,
        "full_throttle_rotor_speed_rad_s": omega_full if m.model == "dc" else r.speed_max_rad_s,
        "thrust_to_weight_full_throttle": thrust_full / (a.mass_kg * g),
        "thrust_to_weight_at_speed_max": 4 * r.thrust_coeff_n_s2 * r.speed_max_rad_s**2 / (a.mass_kg * g),
        "motor_electrical_time_constant_s": m.electrical_time_constant_s,
        "motor_mechanical_time_constant_open_loop_s": mechanical_time_constant_s(m, r, omega_h, closed_loop=False),
        "motor_mechanical_time_constant_closed_loop_s": (
            mechanical_time_constant_s(m, r, omega_h, closed_loop=True) if m.model == "dc" else m.time_constant_s
        ),
        "roll_angular_accel_max_rad_s2": alpha_max,
        "roll_10deg_time_s": 2 * math.sqrt(math.radians(10.0) / alpha_max),
        "battery_voltage_full_v": v_full,
        "battery_voltage_nominal_v": v_nominal,
        "battery_capacity_ah": b.capacity_ah,
    }
