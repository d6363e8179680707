"""DC motors, their power stage and the battery."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.motors import advance_current, mechanical_time_constant_s, steady_state
from sim.plant import Plant, initial_state
from sim.trim import hover_trim


def _step_response(vehicle, omega0, omega1, seconds=0.5, rate_hz=1000.0):
    plant = Plant(vehicle, rate_hz=rate_hz, state=initial_state(vehicle, position_m=(0, 0, 1000.0),
                                                               rotor_speed_rad_s=[omega0] * 4))  # fmt: skip
    t, w, i = [], [], []
    for _ in range(int(seconds * rate_hz)):
        truth = plant.step([omega1] * 4)
        t.append(truth.time_s)
        w.append(truth.rotor_speed_rad_s[0])
        i.append(truth.motor_current_a[0])
    return np.array(t), np.array(w), np.array(i)


def _time_to_63_percent(t, w, w0, w1):
    target = w0 + (1 - np.exp(-1)) * (w1 - w0)
    k = int(np.argmax(w >= target))
    # linear interpolation between samples
    return t[k - 1] + (target - w[k - 1]) / (w[k] - w[k - 1]) * (t[k] - t[k - 1])


def test_motor_reaches_its_steady_speed_with_the_expected_time_constant(vehicle):
    oh = vehicle.hover_rotor_speed_rad_s
    t, w, _ = _step_response(vehicle, oh, oh + 5.0)
    assert w[-1] == pytest.approx(oh + 5.0, abs=1e-3)  # feed-forward: no steady error
    expected = mechanical_time_constant_s(vehicle.motors, vehicle.rotors, oh + 2.5, closed_loop=True)
    # the step starts at t = dt and the time constant is of the linearised loop
    assert _time_to_63_percent(t, w, oh, oh + 5.0) == pytest.approx(expected, rel=0.1)


def test_open_loop_motor_settles_at_the_analytic_speed_and_time_constant(vehicle):
    """Without the speed loop, a fixed voltage: the steady speed solves eq. 5 with the drag load."""
    m = dataclasses.replace(vehicle.motors, speed_loop_gain_v_s_rad=0.0)
    v = vehicle.replace(motors=m)
    oh = v.hover_rotor_speed_rad_s
    # with kp = 0 the stage applies the feed-forward voltage of the command: a voltage step
    t, w, i = _step_response(v, oh, oh + 5.0, seconds=1.0)
    assert w[-1] == pytest.approx(oh + 5.0, abs=1e-3)
    expected = mechanical_time_constant_s(m, v.rotors, oh + 2.5, closed_loop=False)
    assert _time_to_63_percent(t, w, oh, oh + 5.0) == pytest.approx(expected, rel=0.1)
    u_hover = hover_trim(v)["hover_motor_voltage_v"]
    omega_ss, current_ss = steady_state(m, v.rotors, u_hover)
    assert omega_ss == pytest.approx(oh, rel=1e-9)
    assert current_ss == pytest.approx(hover_trim(v)["hover_motor_current_a"], rel=1e-9)


def test_the_stiff_current_is_integrated_stably(vehicle):
    """L/R = 0.17 ms against a 1 ms step: the exponential update stays exact, 1 kHz matches 20 kHz."""
    assert vehicle.motors.electrical_time_constant_s < 0.5e-3
    oh = vehicle.hover_rotor_speed_rad_s
    t1, w1, i1 = _step_response(vehicle, oh, 300.0, seconds=0.3, rate_hz=1000.0)
    t2, w2, i2 = _step_response(vehicle, oh, 300.0, seconds=0.3, rate_hz=20000.0)
    assert np.all(np.isfinite(i1)) and np.abs(i1).max() <= vehicle.motors.current_max_a
    # same speed trajectory at both rates (sampled at 1 kHz)
    assert np.allclose(w1, w2[19::20], rtol=0, atol=0.5)
    # no sawtooth: the current changes monotonically once the speed error has decayed
    tail = np.diff(i1[100:])
    assert np.all(tail <= 1e-9) or np.all(tail >= -1e-9)


@settings(max_examples=50)
@given(st.floats(0.0, 12.6), st.floats(0.0, 400.0), st.floats(-10.0, 10.0), st.floats(1e-5, 1e-2))
def test_exponential_current_update_never_overshoots_its_target(vehicle, u, omega, i0, dt):
    m = vehicle.motors
    out = advance_current(np.full(4, i0), np.full(4, u), np.full(4, omega), dt,
                          m.resistance_ohm, m.inductance_h, m.back_emf_v_s_rad, m.gear_ratio, 1e9)  # fmt: skip
    i_ss = (u - m.back_emf_v_s_rad * m.gear_ratio * omega) / m.resistance_ohm
    lo, hi = min(i0, i_ss), max(i0, i_ss)
    assert np.all(out >= lo - 1e-9) and np.all(out <= hi + 1e-9)


def test_current_limit_holds(vehicle):
    t, w, i = _step_response(vehicle, 0.0, 400.0, seconds=0.2)
    assert np.abs(i).max() == pytest.approx(vehicle.motors.current_max_a)  # it saturates ...
    assert np.all(np.abs(i) <= vehicle.motors.current_max_a + 1e-12)  # ... and never beyond


def test_first_order_model_lags_with_its_time_constant(vehicle):
    v = vehicle.replace(motors=dataclasses.replace(vehicle.motors, model="first_order"))
    oh = v.hover_rotor_speed_rad_s
    t, w, _ = _step_response(v, oh, oh + 20.0, seconds=0.5)
    assert _time_to_63_percent(t, w, oh, oh + 20.0) == pytest.approx(v.motors.time_constant_s, rel=0.05)


def test_full_throttle_is_limited_by_the_battery(vehicle):
    t, w, _ = _step_response(vehicle, vehicle.hover_rotor_speed_rad_s, 2000.0, seconds=2.0)
    full = hover_trim(vehicle)["full_throttle_rotor_speed_rad_s"]
    # sag under load and the drawn charge keep it a little below the open-circuit figure
    assert 0.9 * full < w[-1] < full


# ------------------------------------------------------------ battery
def test_battery_voltage_sags_with_current_and_charge_is_drawn(vehicle):
    oh = vehicle.hover_rotor_speed_rad_s
    plant = Plant(vehicle, state=initial_state(vehicle, position_m=(0, 0, 2.0)))
    truth = plant.step([oh] * 4)
    b = vehicle.battery
    assert truth.battery_current_a > 1.0
    charge_ah = 0.0
    for _ in range(10000):
        truth = plant.step([oh] * 4)
        charge_ah += truth.battery_current_a * plant.dt_s / 3600
    ocv = b.open_circuit_voltage_v(truth.battery_soc)
    assert truth.battery_voltage_v == pytest.approx(ocv - b.internal_resistance_ohm * truth.battery_current_a, abs=0.01)
    assert 1.0 - truth.battery_soc == pytest.approx(charge_ah / b.capacity_ah, rel=1e-3)
    # pack current = duty x motor current summed: power balance of the stage
    u = hover_trim(vehicle)["hover_motor_voltage_v"]
    assert truth.battery_current_a == pytest.approx(4 * u * truth.motor_current_a[0] / truth.battery_voltage_v, rel=0.02)


def test_open_circuit_voltage_curve(vehicle):
    b = vehicle.battery
    assert b.open_circuit_voltage_v(1.0) == pytest.approx(12.6)
    assert b.open_circuit_voltage_v(0.0) == pytest.approx(3 * 3.27)
    socs = np.linspace(0, 1, 50)
    v = [b.open_circuit_voltage_v(s) for s in socs]
    assert np.all(np.diff(v) >= 0)


def test_trim_figures(vehicle):
    trim = hover_trim(vehicle)
    assert trim["hover_thrust_per_rotor_n"] * 4 == pytest.approx(vehicle.airframe.mass_kg * 9.80665)
    assert 4 * vehicle.rotors.thrust_coeff_n_s2 * trim["hover_rotor_speed_rad_s"] ** 2 == pytest.approx(
        vehicle.airframe.mass_kg * 9.80665
    )
    assert trim["thrust_to_weight_full_throttle"] > 1.5
    assert trim["motor_electrical_time_constant_s"] < trim["motor_mechanical_time_constant_open_loop_s"]
