"""The geometric SE(3) controller (Lee, Leok and McClamroch 2010) and the tilt-compensated LQR baseline."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.control.interface import Controller, Setpoint
from autopilot.control.lqr import LqrController
from autopilot.control.se3 import Se3Controller, Se3Gains
from autopilot.sitl.headless import FlightCase, fly
from sim.params import load_vehicle

VEHICLE = load_vehicle("default")
DEG = math.pi / 180.0
GAINS = Se3Gains(position_n_m=(2.0, 2.0, 4.0), velocity_n_s_m=(1.0, 1.0, 2.0), attitude_n_m_rad=(3.0, 3.0, 1.0),
                 rate_n_m_s_rad=(0.5, 0.5, 0.2))  # fmt: skip


def test_the_control_of_a_fixed_state_is_the_hand_computed_one():
    """Rolled 30 deg, off the setpoint and moving, position mode; every step written out (z up, FLU)."""
    ctrl = Se3Controller(VEHICLE, GAINS)
    m, g = VEHICLE.airframe.mass_kg, VEHICLE.environment.gravity_m_s2
    j = np.asarray(VEHICLE.airframe.inertia_kg_m2, dtype=float)
    x = np.array([0.5, -0.3, 1.8, 0.1, 0.2, -0.3, 30 * DEG, 0.0, 0.0, 0.5, -0.2, 0.1])
    out = ctrl.compute(0.0, x, Setpoint(mode="position", position_m=(0.0, 0.0, 2.0)), 0.0)
    # F = -Kx e_x - Kv e_v + m g e3, e_x = (0.5, -0.3, -0.2), e_v = (0.1, 0.2, -0.3)
    force = np.array([-2 * 0.5 - 1 * 0.1, 2 * 0.3 - 1 * 0.2, 4 * 0.2 + 2 * 0.3 + m * g])
    c, s = math.cos(30 * DEG), math.sin(30 * DEG)
    rot = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])  # Rx(30 deg), body to K0
    f = force[1] * -s + force[2] * c  # F . R e3, R e3 = (0, -sin, cos)
    b3 = force / np.linalg.norm(force)
    b2 = np.array([0.0, b3[2], -b3[1]]) / math.hypot(b3[1], b3[2])  # b3 x (1, 0, 0)
    b1 = np.cross(b2, b3)
    rot_d = np.column_stack((b1, b2, b3))
    err = rot_d.T @ rot - rot.T @ rot_d
    e_r = 0.5 * np.array([err[2, 1], err[0, 2], err[1, 0]])
    w = x[9:12]
    moment = -np.array([3.0, 3.0, 1.0]) * e_r - np.array([0.5, 0.5, 0.2]) * w + np.cross(w, j @ w)
    np.testing.assert_allclose(out.wrench_demand, np.r_[f, moment], rtol=1e-12, atol=1e-12)
    # the signs of the z-up frames: below the setpoint it pushes up; rolled right-side-down it rolls back
    assert f > m * g * c and moment[0] < 0
    assert isinstance(ctrl, Controller)


def test_at_hover_it_is_the_altitude_mode_lqr():
    """The default gains are the LQR's at hover: for a small error the two ask for the same wrench."""
    se3, lqr = Se3Controller(VEHICLE), LqrController(VEHICLE)
    sp = Setpoint(mode="altitude", position_m=(0.0, 0.0, 2.0))
    x = np.array([0.3, -0.2, 1.99, 0.05, 0.02, 0.01, 0.2 * DEG, -0.1 * DEG, 0.3 * DEG, 0.01, -0.02, 0.005])
    a, b = se3.compute(0.0, x, sp, 0.0).wrench_demand, lqr.compute(0.0, x, sp, 0.0).wrench_demand
    np.testing.assert_allclose(a, b, rtol=2e-3, atol=1e-5)


def test_altitude_mode_ignores_the_horizontal_state():
    ctrl = Se3Controller(VEHICLE)
    sp = Setpoint(mode="altitude", position_m=(0.0, 0.0, 2.0))
    x = np.zeros(12)
    x[2] = 2.0
    level = ctrl.compute(0.0, x, sp, 0.0).wrench_demand
    x[[0, 1, 3, 4]] = (5.0, -3.0, 1.0, 2.0)
    np.testing.assert_array_equal(ctrl.compute(0.0, x, sp, 0.0).wrench_demand, level)


@pytest.mark.parametrize(("roll_deg", "alt0_m"), [(90.0, 2.0), (150.0, 10.0)])
def test_it_recovers_on_the_true_state_from_large_angles(roll_deg, alt0_m):
    """Beyond 90 deg the law cuts the thrust (``F . R e3 < 0``) until the vehicle has turned back: from 150 deg
    it falls 4.5 m on the way, so that start is given the height (from 2 m it touches the ground)."""
    r = fly(FlightCase(controller="se3", estimator="truth", roll0_deg=roll_deg, alt0_m=alt0_m, duration_s=6.0),
            VEHICLE)  # fmt: skip
    assert r.recovered, r
    assert r.final_state["euler_deg"][0] == pytest.approx(0.0, abs=2.0)


def test_bad_gains_and_arguments_are_named():
    with pytest.raises(ValueError, match="position_n_m"):
        Se3Gains(position_n_m=(1.0, -1.0, 1.0), velocity_n_s_m=(1, 1, 1), attitude_n_m_rad=(1, 1, 1),
                 rate_n_m_s_rad=(1, 1, 1))  # fmt: skip
    with pytest.raises(ValueError, match="max_tilt_rad"):
        Se3Controller(VEHICLE, max_tilt_rad=2.0)
    with pytest.raises(ValueError, match="horizontal_rad_s"):
        Se3Gains.from_lqr(VEHICLE, horizontal_rad_s=0.0)
    with pytest.raises(ValueError, match="x_hat"):
        Se3Controller(VEHICLE).compute(0.0, np.zeros(11), Setpoint(), 0.0)


# ---------------------------------------------------------------- tilt-compensated LQR
def test_the_tilt_compensated_lqr_divides_its_collective_by_the_tilt_cosine():
    sp = Setpoint(mode="altitude", position_m=(0.0, 0.0, 2.0))
    plain, tc = LqrController(VEHICLE), LqrController(VEHICLE, tilt_compensation=True)
    for roll, pitch in ((0.0, 0.0), (40 * DEG, 0.0), (20 * DEG, 30 * DEG), (85 * DEG, 0.0), (170 * DEG, 0.0)):
        x = np.zeros(12)
        x[2], x[6], x[7] = 1.9, roll, pitch
        a, b = plain.compute(0.0, x, sp, 0.0).wrench_demand, tc.compute(0.0, x, sp, 0.0).wrench_demand
        np.testing.assert_allclose(b[1:], a[1:])  # the same torques
        assert b[0] == pytest.approx(a[0] / max(math.cos(roll) * math.cos(pitch), 0.2), rel=1e-12)
    assert not LqrController(VEHICLE).tilt_compensation
    with pytest.raises(ValueError, match="tilt_cos_min"):
        LqrController(VEHICLE, tilt_compensation=True, tilt_cos_min=0.0)


def test_the_tilt_compensated_lqr_loses_less_height_in_a_40_deg_recovery():
    plain = fly(FlightCase(controller="lqr", roll0_deg=40.0, duration_s=3.0), VEHICLE)
    tc = fly(FlightCase(controller="lqr-tc", roll0_deg=40.0, duration_s=3.0), VEHICLE)
    assert plain.recovered and tc.recovered
    assert tc.worst_altitude_loss_m < 0.5 * plain.worst_altitude_loss_m
