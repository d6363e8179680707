"""The setpoint generator (the carrot) and the pilot's inputs, on their own."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.flight.mode_types import ModeConfig, OffboardTarget, Sticks
from autopilot.flight.orbit import Orbit, OrbitSpec
from autopilot.flight.pilot_inputs import PilotInputs
from autopilot.flight.setpoints import BELOW_GROUND_M, SetpointGenerator, manual_setpoint, manual_thrust

G = 0.1
DT = 0.002
CFG = ModeConfig(geofence_radius_m=50.0, geofence_altitude_m=30.0)


def generator(p=(0.0, 0.0, 2.0), config=CFG) -> SetpointGenerator:
    nav = SetpointGenerator(config, G)
    nav.reset(p, 0.0)
    return nav


def fly(nav: SetpointGenerator, seconds: float, horizontal_m_s: float, climb_m_s: float) -> int:
    """Move for ``seconds``; the sample at which the carrot reached its goal (-1: not)."""
    for k in range(round(seconds / DT)):
        nav.move(DT, horizontal_m_s, climb_m_s)
        if np.array_equal(nav.carrot.position, nav.goal):
            return k + 1
    return -1


def test_the_carrot_moves_at_the_horizontal_speed_on_a_straight_line():
    nav = generator()
    # 10 m at 2 m/s, speeding up and braking at MPC_ACC_HOR: 2 v/a + (L - v^2/a)/v = 5.67 s, dominates 1 m up
    # at 3 m/s
    a = CFG.horizontal_accel_m_s2
    nav.set_goal([10.0, 0.0, 3.0])
    nav.move(DT, 2.0, 3.0)
    assert np.linalg.norm(nav.carrot.velocity[:2]) == pytest.approx(a * DT)  # from rest: a dt after one sample
    assert nav.carrot.velocity[2] == pytest.approx(a * DT / 10.0)  # the vertical is stretched to arrive together
    for _ in range(round(1.0 / DT)):
        nav.move(DT, 2.0, 3.0)
    assert np.linalg.norm(nav.carrot.velocity[:2]) == pytest.approx(2.0)  # cruising after v/a = 0.67 s
    assert nav.carrot.velocity[2] == pytest.approx(2.0 / 10.0)
    assert (fly(nav, 6.0, 2.0, 3.0) + round(1.0 / DT) + 1) * DT == pytest.approx(2 * 2.0 / a + (10.0 - 4.0 / a) / 2.0,
                                                                               abs=3 * DT)  # fmt: skip
    assert np.all(nav.carrot.velocity == 0.0)


def test_climb_descent_and_land_speeds():
    nav = generator()
    nav.set_goal([0.0, 0.0, 5.0])
    assert fly(nav, 2.0, 2.0, 3.0) * DT == pytest.approx(1.0, abs=2 * DT)  # 3 m at 3 m/s
    nav.set_goal([0.0, 0.0, 2.0])
    assert fly(nav, 3.0, 2.0, 3.0) * DT == pytest.approx(3.0 / CFG.descent_speed_m_s, abs=2 * DT)
    nav.set_goal([0.0, 0.0, 1.5], descending=True)
    assert fly(nav, 2.0, 2.0, 3.0) * DT == pytest.approx(0.5 / CFG.land_speed_m_s, abs=2 * DT)


def test_arrival_needs_the_carrot_there_and_the_vehicle_near():
    nav = generator()
    nav.set_goal([1.0, 0.0, 2.0])
    assert not nav.arrived(np.array([1.0, 0.0, 2.0]), None, True, True)  # the carrot is not there yet
    fly(nav, 2.0, 2.0, 3.0)  # (1 m from rest to rest at 3 m/s^2: 2 sqrt(L/a) = 1.15 s)
    assert nav.arrived(np.array([0.8, 0.0, 2.0]), None, True, True)  # within NAV_ACC_RAD 0.3 m
    assert not nav.arrived(np.array([0.6, 0.0, 2.0]), None, True, True)
    assert nav.arrived(np.array([0.6, 0.0, 2.0]), 0.5, True, True)  # the step's own radius
    assert nav.arrived(np.array([0.0, 0.0, 2.0]), None, False, True)  # by altitude only
    assert nav.arrived(np.array([0.0, 0.0, 2.0]), None, True, False)  # no position sensor: altitude only
    assert not nav.arrived(np.array([1.0, 0.0, 2.2]), None, True, True)  # 0.2 m above: outside 0.15


def test_hold_on_the_ground_and_in_the_air():
    nav = generator()
    nav.set_goal([5.0, 0.0, 2.0])
    nav.move(DT, 2.0, 3.0)
    nav.hold(True, [9.0, 9.0, 9.0])
    assert np.array_equal(nav.goal, nav.carrot.position) and np.all(nav.carrot.velocity == 0)
    # stopped where it was (one sample from rest at MPC_ACC_HOR: a dt^2), not at the estimate
    assert nav.carrot.position[0] == pytest.approx(CFG.horizontal_accel_m_s2 * DT * DT)
    nav.hold(False, [3.0, 4.0, 9.0], yaw_rad=1.0)
    assert nav.carrot.position.tolist() == [3.0, 4.0, G] and nav.yaw_rad == 1.0


def test_sticks_move_the_carrot_but_not_through_the_fence():
    nav = generator((49.9, 0.0, 29.9))
    full = Sticks(pitch=1.0, throttle=1.0)  # full forward, full climb
    for _ in range(500):
        nav.stick_move(full, DT, horizontal=True, home_m=np.array([0.0, 0.0, G]))
    assert nav.carrot.position[2] <= G + 30.0 + 1e-9
    assert math.hypot(*nav.carrot.position[:2]) <= 50.0 + 1e-9
    nav = generator()
    for _ in range(500):
        nav.stick_move(full, DT, horizontal=False, home_m=np.array([0.0, 0.0, G]))
    assert nav.carrot.position[:2].tolist() == [0.0, 0.0] and nav.carrot.position[2] > 2.5  # ALTCTL: height only


def test_offboard_velocity_is_clipped_and_never_buries_the_carrot():
    nav = generator()
    nav.offboard_move(OffboardTarget(velocity_m_s=(100.0, 0.0, 0.0)), 0.1)
    assert nav.carrot.position[0] == pytest.approx(2.0)  # 20 m/s for 0.1 s
    nav.offboard_move(OffboardTarget(velocity_m_s=(0.0, 0.0, -50.0)), 1.0)
    assert nav.carrot.position[2] == G - BELOW_GROUND_M and nav.carrot.velocity[2] == 0.0
    nav.offboard_move(OffboardTarget(position_m=(1.0, 2.0, 3.0), yaw_rad=0.5), DT)
    assert nav.carrot.position.tolist() == [1.0, 2.0, 3.0] and nav.yaw_rad == 0.5
    assert np.array_equal(nav.goal, nav.carrot.position)


def test_the_same_hold_reuses_its_setpoint():
    nav = generator()
    a, b = nav.position_setpoint(True), nav.position_setpoint(True)
    assert a is b and a.mode == "position" and a.position_m == (0.0, 0.0, 2.0)
    assert nav.position_setpoint(False).mode == "altitude"


def test_orbit_reaches_the_circle_then_runs_round_it():
    nav = generator((0.0, 0.0, 3.0))
    orbit = Orbit(OrbitSpec(centre_m=(10.0, 0.0), z_m=3.0, radius_m=4.0, speed_m_s=2.0), nav.carrot.position, 0.0)
    nav.set_goal(orbit.point())
    fly(nav, 5.0, 2.0, 3.0)
    assert nav.orbit_move(orbit, nav.carrot.position.copy(), DT, True) and orbit.circling
    before = nav.carrot.position.copy()
    assert not nav.orbit_move(orbit, before, 0.1, True)
    assert np.linalg.norm(nav.carrot.position - before) == pytest.approx(0.2, rel=0.01)  # 2 m/s for 0.1 s
    assert math.hypot(nav.carrot.position[0] - 10.0, nav.carrot.position[1]) == pytest.approx(4.0)


def test_manual_setpoint_is_the_sticks():
    assert manual_thrust(Sticks(throttle=0.5), 9.81) == pytest.approx(9.81)
    sp = manual_setpoint(Sticks(throttle=0.0), 0.3, ModeConfig(), 9.81)
    assert sp.mode == "attitude" and sp.thrust_n == 0.0 and sp.yaw_rad == 0.3


def test_pilot_inputs_are_cleaned_and_time_out():
    p = PilotInputs()
    p.set_sticks(Sticks(roll=3.0, pitch=math.nan, yaw=-2.0, throttle=math.inf), 1.0)
    assert p.sticks == Sticks(roll=1.0, pitch=0.0, yaw=-1.0, throttle=0.5)
    assert p.sticks_live(1.5, 0.5) and not p.sticks_live(1.51, 0.5)
    p.set_sticks(None, 2.0)
    assert p.sticks is None and p.sticks_time == -math.inf
    p.set_offboard(OffboardTarget(position_m=(1.0, math.nan, 0.0), velocity_m_s=(0.0, 0.0, 1.0), thrust_n=-3.0), 4.0)
    assert p.offboard.position_m is None and p.offboard.velocity_m_s == (0.0, 0.0, 1.0) and p.offboard.thrust_n == 0.0
    assert p.offboard_live(4.5, 0.5) and not p.offboard_live(4.6, 0.5)
