"""Physics a reviewer can trust: the rigid body, its rotors and the Euler model."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.environment import Toss, WindAndTosses
from sim.euler_model import EulerModelParams, euler_model
from sim.plant import Plant, initial_state
from sim.rigid_body import (
    angular_momentum_inertial,
    kinetic_energy,
    rigid_body_derivative,
    rotor_wrench,
)
from sim.rotations import euler_to_quat, quat_to_euler

G = 9.80665


def lag_vehicle(vehicle, **airframe):
    """The vehicle with the first-order rotor model (rotor speed is the input)."""
    v = vehicle.replace(motors=dataclasses.replace(vehicle.motors, model="first_order"))
    if airframe:
        v = v.replace(airframe=dataclasses.replace(v.airframe, **airframe))
    return v


def full_inertia_vehicle(vehicle):
    j = ((7.5e-3, 4.0e-4, -2.0e-4), (4.0e-4, 8.0e-3, 3.0e-4), (-2.0e-4, 3.0e-4, 1.3e-2))
    return vehicle.replace(airframe=dataclasses.replace(vehicle.airframe, inertia_kg_m2=j))


# ------------------------------------------------------------ hover and fall
@pytest.mark.parametrize("model", ["dc", "first_order"])
def test_hover_trim_holds_the_vehicle_still(vehicle, model):
    v = vehicle.replace(motors=dataclasses.replace(vehicle.motors, model=model))
    plant = Plant(v, state=initial_state(v, position_m=(1.0, -2.0, 3.0)))
    omega_h = v.hover_rotor_speed_rad_s
    for _ in range(3000):
        truth = plant.step([omega_h] * 4)
    assert np.allclose(truth.position_m, [1.0, -2.0, 3.0], atol=1e-6)
    assert np.allclose(truth.velocity_m_s, 0.0, atol=1e-6)
    assert np.allclose(truth.omega_rad_s, 0.0, atol=1e-9)
    assert np.allclose(truth.rotor_speed_rad_s, omega_h, rtol=1e-6)
    assert np.allclose(truth.specific_force_m_s2, [0.0, 0.0, G], atol=1e-6)
    assert not truth.on_ground


def test_free_fall_at_g_with_rotors_stopped(vehicle):
    vehicle = lag_vehicle(vehicle, linear_drag_n_s_m=(0.0, 0.0, 0.0))  # in vacuo: no drag
    plant = Plant(vehicle, state=initial_state(vehicle, position_m=(0, 0, 100.0), rotor_speed_rad_s=[0] * 4))
    for _ in range(2000):
        truth = plant.step([0.0] * 4)
    t = truth.time_s
    assert t == pytest.approx(2.0)
    assert truth.position_m[2] == pytest.approx(100.0 - 0.5 * G * t * t, abs=1e-9)
    assert truth.velocity_m_s[2] == pytest.approx(-G * t, abs=1e-9)
    assert np.allclose(truth.specific_force_m_s2, 0.0, atol=1e-12)  # an accelerometer in free fall reads 0


# ------------------------------------------------------------ torques
def _derivative(vehicle, omega_rotor, omega_body=(0.0, 0.0, 0.0), euler=(0.0, 0.0, 0.0), rotor_accel=(0, 0, 0, 0)):
    r, a = vehicle.rotors, vehicle.airframe
    state = np.zeros(13)
    state[6:10] = euler_to_quat(*euler)
    state[10:13] = omega_body
    thrust, torque = rotor_wrench(
        np.asarray(omega_rotor, float), state[10:13], np.asarray(rotor_accel, float),
        r.thrust_coeff_n_s2, r.drag_coeff_n_m_s2, a.arm_length_m, r.inertia_kg_m2,
    )  # fmt: skip
    j = a.inertia
    return rigid_body_derivative(state, thrust, torque, np.zeros(3), a.mass_kg, j, np.linalg.inv(j), G)


def test_pure_roll_torque_gives_the_angular_acceleration_of_j(vehicle):
    o = vehicle.hover_rotor_speed_rad_s
    d = _derivative(vehicle, [o, o + 10, o, o - 10])
    torque = vehicle.airframe.arm_length_m * vehicle.rotors.thrust_coeff_n_s2 * ((o + 10) ** 2 - (o - 10) ** 2)
    assert d[10] == pytest.approx(torque / vehicle.airframe.inertia[0, 0], rel=1e-12)
    assert d[11] == pytest.approx(0.0, abs=1e-12)
    # the differential leaves the yaw balance: (o+10)^2 + (o-10)^2 > 2 o^2 on the CCW pair
    assert d[12] < 0


def test_pure_yaw_torque_gives_the_angular_acceleration_of_j(vehicle):
    o = vehicle.hover_rotor_speed_rad_s
    d = _derivative(vehicle, [o + 10, o - 10, o + 10, o - 10])
    cr = vehicle.rotors.drag_coeff_n_m_s2
    torque = cr * (2 * (o + 10) ** 2 - 2 * (o - 10) ** 2)
    assert d[12] == pytest.approx(torque / vehicle.airframe.inertia[2, 2], rel=1e-12)
    assert d[10] == pytest.approx(0.0, abs=1e-12) and d[11] == pytest.approx(0.0, abs=1e-12)


def test_full_inertia_tensor_couples_the_axes(vehicle):
    v = full_inertia_vehicle(vehicle)
    o = v.hover_rotor_speed_rad_s
    d = _derivative(v, [o, o + 10, o, o - 10])
    torque = np.array([v.airframe.arm_length_m * v.rotors.thrust_coeff_n_s2 * ((o + 10) ** 2 - (o - 10) ** 2), 0, 0])
    torque[2] = v.rotors.drag_coeff_n_m_s2 * (2 * o * o - (o + 10) ** 2 - (o - 10) ** 2)
    assert np.allclose(d[10:13], np.linalg.solve(v.airframe.inertia, torque), rtol=1e-12)
    assert abs(d[11]) > 0  # products of inertia: a roll torque also pitches


def test_gyroscopic_torque_has_the_papers_sign(vehicle):
    # eq. 6 (ERRATA): w_x' contains -(Jr/Jxx) w_y Omega_r, w_y' contains +(Jr/Jyy) w_x Omega_r,
    # with Omega_r = O2 + O4 - O1 - O3.  Pick O2 = O4 > O1 = O3 with equal squares on the
    # roll and pitch pairs so that only the gyroscopic term is left.
    o_a, o_b = 200.0, 220.0
    rotors = [o_a, o_b, o_a, o_b]
    omega_r = 2 * o_b - 2 * o_a
    jr = vehicle.rotors.inertia_kg_m2
    jxx, jyy = vehicle.airframe.inertia[0, 0], vehicle.airframe.inertia[1, 1]
    d = _derivative(vehicle, rotors, omega_body=(0.0, 0.5, 0.0))
    assert d[10] == pytest.approx(-jr / jxx * 0.5 * omega_r, rel=1e-9)  # 13-state: rates at 10:13
    assert d[10] < 0
    d = _derivative(vehicle, rotors, omega_body=(0.5, 0.0, 0.0))
    assert d[11] == pytest.approx(+jr / jyy * 0.5 * omega_r, rel=1e-9)


def test_rotor_spin_up_reaction_turns_the_body_against_the_rotor(vehicle):
    # speeding up the CCW rotors (2, 4) pushes the body clockwise (negative yaw)
    o = vehicle.hover_rotor_speed_rad_s
    d0 = _derivative(vehicle, [o] * 4)
    d1 = _derivative(vehicle, [o] * 4, rotor_accel=(0.0, 100.0, 0.0, 100.0))
    assert d1[12] - d0[12] == pytest.approx(-200.0 * vehicle.rotors.inertia_kg_m2 / vehicle.airframe.inertia[2, 2])


# ------------------------------------------------------------ conservation
def _tumble(vehicle, omega0, seconds=2.0, rate_hz=1000.0):
    """Torque-free tumble in free fall (no drag, no rotors): returns start and end state."""
    v = lag_vehicle(vehicle, linear_drag_n_s_m=(0.0, 0.0, 0.0))
    x0 = initial_state(v, position_m=(0, 0, 1000.0), velocity_m_s=(1.0, -2.0, 3.0), euler_rad=(0.3, -0.2, 1.0),
                       omega_rad_s=omega0, rotor_speed_rad_s=[0] * 4)  # fmt: skip
    plant = Plant(v, rate_hz=rate_hz, state=x0)
    for _ in range(int(seconds * rate_hz)):
        plant.step([0.0] * 4)
    return v, x0, plant.state_vector


def _energy(v, x):
    a = v.airframe
    return kinetic_energy(x[0:13], a.mass_kg, a.inertia) + a.mass_kg * G * x[2]


@settings(max_examples=20)
@given(st.tuples(*[st.floats(-6.0, 6.0)] * 3))
def test_energy_and_angular_momentum_are_conserved(vehicle, omega0):
    v, x0, x1 = _tumble(full_inertia_vehicle(vehicle), omega0)
    j = v.airframe.inertia
    e0, e1 = _energy(v, x0), _energy(v, x1)
    assert e1 == pytest.approx(e0, rel=1e-8, abs=1e-10)
    h0, h1 = angular_momentum_inertial(x0[0:13], j), angular_momentum_inertial(x1[0:13], j)
    assert np.allclose(h1, h0, rtol=1e-7, atol=1e-10)
    assert np.linalg.norm(x1[6:10]) == pytest.approx(1.0, abs=1e-12)


def test_intermediate_axis_tumble_conserves_too(vehicle):
    # rotation about the intermediate principal axis is unstable: a demanding case
    v, x0, x1 = _tumble(full_inertia_vehicle(vehicle), (0.01, 8.0, 0.01), seconds=5.0)
    j = v.airframe.inertia
    assert _energy(v, x1) == pytest.approx(_energy(v, x0), rel=1e-7)
    assert np.allclose(angular_momentum_inertial(x1[0:13], j), angular_momentum_inertial(x0[0:13], j), rtol=1e-6)


# ------------------------------------------------------------ full model vs Euler model
def _full_derivative_as_euler(vehicle, x12, omega_rotor):
    """The full model's derivative expressed in the Euler model's 12 states."""
    state = np.zeros(13)
    state[0:6] = x12[0:6]
    state[6:10] = euler_to_quat(*x12[6:9])
    state[10:13] = x12[9:12]
    r, a = vehicle.rotors, vehicle.airframe
    thrust, torque = rotor_wrench(omega_rotor, state[10:13], np.zeros(4), r.thrust_coeff_n_s2,
                                  r.drag_coeff_n_m_s2, a.arm_length_m, r.inertia_kg_m2)  # fmt: skip
    j = a.inertia
    d = rigid_body_derivative(state, thrust, torque, np.zeros(3), a.mass_kg, j, np.linalg.inv(j), G)
    # Euler-angle rates by differentiating the angles of q along dq/dt
    h = 1e-7
    e_plus = quat_to_euler((state[6:10] + h * d[6:10]) / np.linalg.norm(state[6:10] + h * d[6:10]))
    e_minus = quat_to_euler((state[6:10] - h * d[6:10]) / np.linalg.norm(state[6:10] - h * d[6:10]))
    de = (e_plus - e_minus) / (2 * h)
    de[2] = math.remainder(e_plus[2] - e_minus[2], 2 * math.pi) / (2 * h)
    return np.concatenate((d[0:6], de, d[10:13]))


@settings(max_examples=60)
@given(
    st.tuples(st.floats(-1.4, 1.4), st.floats(-1.3, 1.3), st.floats(-3.1, 3.1)),
    st.tuples(*[st.floats(-3.0, 3.0)] * 3),
    st.tuples(*[st.floats(100.0, 330.0)] * 4),
)
def test_full_and_euler_models_agree_away_from_gimbal_lock(vehicle, euler, rates, rotors):
    x12 = np.zeros(12)
    x12[3:6] = (0.5, -0.3, 0.2)
    x12[6:9] = euler
    x12[9:12] = rates
    rotors = np.asarray(rotors)
    p = EulerModelParams.from_vehicle(vehicle)
    expected = euler_model(x12, rotors, p)
    got = _full_derivative_as_euler(vehicle, x12, rotors)
    scale = np.maximum(np.abs(expected), 1.0)
    assert np.all(np.abs(got - expected) / scale < 1e-5), (got, expected)


def test_full_and_euler_trajectories_agree(vehicle):
    """Integrated side by side for 1 s from a tilted, rotating state: same trajectory."""
    v = lag_vehicle(vehicle, linear_drag_n_s_m=(0.0, 0.0, 0.0))  # eq. 6 has no drag
    p = EulerModelParams.from_vehicle(v)
    omega = np.array([230.0, 228.0, 222.0, 226.0])
    x0 = initial_state(v, position_m=(0, 0, 50.0), euler_rad=(0.3, -0.2, 0.5), omega_rad_s=(0.4, -0.3, 0.2),
                       rotor_speed_rad_s=omega)  # fmt: skip
    plant = Plant(v, state=x0)
    x12 = np.concatenate((x0[0:6], quat_to_euler(x0[6:10]), x0[10:13]))
    dt = 1e-3
    for _ in range(1000):
        truth = plant.step(omega)  # the lag holds omega: rotors stay at the command
        k1 = euler_model(x12, omega, p)
        k2 = euler_model(x12 + 0.5 * dt * k1, omega, p)
        k3 = euler_model(x12 + 0.5 * dt * k2, omega, p)
        k4 = euler_model(x12 + dt * k3, omega, p)
        x12 = x12 + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    full = truth.euler_state()
    assert np.allclose(full[0:6], x12[0:6], atol=1e-6)
    assert np.allclose(full[6:9], x12[6:9], atol=1e-7)
    assert np.allclose(full[9:12], x12[9:12], atol=1e-7)


# ------------------------------------------------------------ ground
def test_resting_on_the_ground(vehicle):
    plant = Plant(vehicle)
    for _ in range(500):
        truth = plant.step([vehicle.rotors.speed_min_rad_s] * 4)
    assert truth.on_ground
    assert truth.position_m[2] == pytest.approx(vehicle.airframe.landing_gear_height_m)
    assert np.allclose(truth.specific_force_m_s2, [0, 0, G])


def test_a_dropped_vehicle_never_sinks_and_lands(vehicle):
    plant = Plant(vehicle, state=initial_state(vehicle, position_m=(0, 0, 1.0), euler_rad=(0.2, 0.1, 0.7),
                                              rotor_speed_rad_s=[0] * 4))  # fmt: skip
    lowest = np.inf
    for _ in range(1500):
        truth = plant.step([0.0] * 4)
        lowest = min(lowest, truth.position_m[2])
    assert lowest >= vehicle.airframe.landing_gear_height_m
    assert truth.on_ground
    assert np.allclose(truth.velocity_m_s, 0) and np.allclose(truth.omega_rad_s, 0)
    assert quat_to_euler(truth.quaternion)[2] == pytest.approx(0.7, abs=1e-9)  # sits level, heading kept


def test_takeoff_leaves_the_ground(vehicle):
    plant = Plant(vehicle)
    for _ in range(1000):
        truth = plant.step([1.1 * vehicle.hover_rotor_speed_rad_s] * 4)
    assert not truth.on_ground and truth.velocity_m_s[2] > 0.5


# ------------------------------------------------------------ disturbances and determinism
def test_a_scheduled_toss_gives_the_impulse_it_carries(vehicle):
    v = lag_vehicle(vehicle, linear_drag_n_s_m=(0.0, 0.0, 0.0))
    toss = Toss(time_s=0.1, torque_n_m=(0.05, 0.0, 0.0), duration_s=0.05)
    env = WindAndTosses(v.environment, np.random.default_rng(0), schedule=[toss])
    plant = Plant(v, environment=env, state=initial_state(v, position_m=(0, 0, 5.0)))
    for _ in range(300):
        truth = plant.step([v.hover_rotor_speed_rad_s] * 4)
    # angular impulse / Jxx: 0.05 N m * 0.05 s / 7.5e-3
    assert truth.omega_rad_s[0] == pytest.approx(0.05 * 0.05 / 7.5e-3, rel=0.02)
    assert env.tosses_applied == 1


def test_wind_pushes_through_drag(vehicle):
    v = lag_vehicle(vehicle, linear_drag_n_s_m=(0.25, 0.25, 0.25))
    v = v.replace(environment=dataclasses.replace(v.environment, wind_mean_m_s=(2.0, 0.0, 0.0)))
    env = WindAndTosses(v.environment, np.random.default_rng(0))
    plant = Plant(v, environment=env, state=initial_state(v, position_m=(0, 0, 5.0)))
    truth = plant.step([v.hover_rotor_speed_rad_s] * 4)
    assert truth.velocity_m_s[0] == pytest.approx(0.25 * 2.0 / v.airframe.mass_kg * 1e-3, rel=1e-3)


def _gusty_flight(vehicle, seed, steps=3000):
    v = vehicle.replace(environment=dataclasses.replace(
        vehicle.environment, turbulence_sigma_m_s=1.0, toss_rate_per_s=2.0,
        wind_mean_m_s=(1.0, 0.5, 0.0)))  # fmt: skip
    v = v.replace(airframe=dataclasses.replace(v.airframe, linear_drag_n_s_m=(0.2, 0.2, 0.2)))
    plant = Plant(v, environment=WindAndTosses(v.environment, np.random.default_rng(seed)),
                  state=initial_state(v, position_m=(0, 0, 20.0)))  # fmt: skip
    for _ in range(steps):
        plant.step([v.hover_rotor_speed_rad_s] * 4)
    return plant.state_vector, plant.environment.tosses_applied


def test_seeded_runs_repeat_bit_for_bit(vehicle):
    a, na = _gusty_flight(vehicle, 42)
    b, nb = _gusty_flight(vehicle, 42)
    c, _ = _gusty_flight(vehicle, 43)
    assert np.array_equal(a, b) and na == nb and na > 0
    assert not np.array_equal(a, c)


def test_bad_inputs_are_refused(vehicle):
    plant = Plant(vehicle)
    with pytest.raises(ValueError, match="rotor_speed_cmd_rad_s"):
        plant.step([np.nan, 0, 0, 0])
    with pytest.raises(ValueError, match="rate_hz"):
        Plant(vehicle, rate_hz=0)
    with pytest.raises(TypeError, match="rng"):
        WindAndTosses(vehicle.environment, rng=42)
