"""The mission executor, RTL's phases and the stream-loss failsafes, each driven directly on a mode machine.

The machine is armed and put in the air by hand and the estimate placed where
the test wants it: no vehicle, no controller, no ticking of the whole machine.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from autopilot.flight.modes import (
    Estimate,
    LandedState,
    MissionStep,
    Mode,
    ModeConfig,
    ModeMachine,
    OffboardTarget,  # fmt: skip
    Sticks,
)

G = 0.1
CFG = ModeConfig(geofence_radius_m=50.0, geofence_altitude_m=30.0)


def airborne(config=CFG, at=(0.0, 0.0, 3.0)) -> ModeMachine:
    """A machine armed, in the air at ``at``, holding in LOITER."""
    m = ModeMachine(config, position_sensor=True, ground_z_m=G, hover_thrust_n=9.81)
    m.update(0.0, Estimate(np.array([0.0, 0.0, G]), np.zeros(3), np.zeros(3), position_valid=True))
    assert m.arm([]).ok
    m._last_estimate = Estimate(np.array(at, dtype=float), np.zeros(3), np.zeros(3), position_valid=True)
    m.landed_state = LandedState.IN_AIR
    m.nav.valid = False  # the carrot was on the ground: the hold starts from the estimate
    assert m.hold().ok
    assert m.nav.carrot.position.tolist() == list(at)
    m.drain_events()
    return m


def at_goal(m: ModeMachine) -> Estimate:
    """The carrot jumped to its goal and the vehicle there."""
    m.nav.carrot.position = m.nav.goal.copy()
    return Estimate(m.nav.goal.copy(), np.zeros(3), np.zeros(3), position_valid=True)


def test_markers_and_speed_steps_are_done_as_they_begin():
    m = airborne()
    m.set_mission((MissionStep(0, "home"), MissionStep(1, "speed", speed_m_s=4.0),
                   MissionStep(2, "waypoint", (5.0, 0.0, 3.0))))  # fmt: skip
    assert m.start_mission().ok
    assert m.missions.index == 2 and m.drain_reached() == [0, 1]
    assert m.cruise_speed_m_s == 4.0
    assert m.nav.goal.tolist() == [5.0, 0.0, 3.0]


def test_a_waypoint_holds_for_its_time_then_the_mission_finishes_holding():
    m = airborne()
    m.set_mission((MissionStep(0, "waypoint", (5.0, 0.0, None), hold_s=2.0),))
    assert m.start_mission().ok
    assert m.nav.goal.tolist() == [5.0, 0.0, 3.0]  # None keeps the altitude
    est = at_goal(m)
    m._now = 10.0
    m.missions.tick(est)
    assert m.drain_reached() == []  # holding
    m._now = 11.99
    m.missions.tick(est)
    assert m.drain_reached() == []
    m._now = 12.0
    m.missions.tick(est)
    assert m.drain_reached() == [0] and not m.missions.running
    assert m.mode == Mode.LOITER and ("INFO", "Mission finished") in m.drain_events()


def test_a_mission_started_on_the_ground_climbs_first():
    m = ModeMachine(CFG, position_sensor=True, ground_z_m=G, hover_thrust_n=9.81)
    m.update(0.0, Estimate(np.array([0.0, 0.0, G]), np.zeros(3), np.zeros(3), position_valid=True))
    assert m.arm([]).ok
    m.set_mission((MissionStep(0, "waypoint", (5.0, 0.0, 4.0)),))
    assert m.start_mission().ok
    assert m.landed_state == LandedState.TAKEOFF and m.missions.implicit_takeoff
    assert m.nav.goal.tolist() == [0.0, 0.0, 4.0]  # above MIS_TAKEOFF_ALT (2.5 m): the step's altitude
    m.missions.tick(at_goal(m))
    assert m.landed_state == LandedState.IN_AIR and not m.missions.implicit_takeoff
    assert m.nav.goal.tolist() == [5.0, 0.0, 4.0] and m.drain_reached() == []


def test_a_land_step_flies_over_its_point_then_lands_and_is_reached_on_touchdown():
    m = airborne()
    m.set_mission((MissionStep(0, "land", (2.0, 1.0, None)),))
    assert m.start_mission().ok
    assert m.nav.goal.tolist() == [2.0, 1.0, 3.0]
    m.missions.tick(at_goal(m))
    assert m.nav.descending and m.landed_state == LandedState.LANDING
    m.landed_state = LandedState.ON_GROUND
    m.missions.tick(at_goal(m))
    assert m.drain_reached() == [0]


def test_rtl_climbs_returns_descends_and_is_done_on_the_ground():
    m = airborne(at=(10.0, 0.0, 3.0))
    assert m.return_to_launch().ok
    assert m.rtl.phase == "climb" and m.nav.goal.tolist() == [10.0, 0.0, G + CFG.rtl_altitude_m]
    m.rtl.step(True)
    assert m.rtl.phase == "return" and m.nav.goal.tolist() == [0.0, 0.0, G + CFG.rtl_altitude_m]
    m.rtl.step(False)
    assert m.rtl.phase == "return"
    m.rtl.step(True)
    assert m.rtl.phase == "descend" and m.nav.descending
    m.landed_state = LandedState.ON_GROUND
    m.rtl.step(False)
    assert m.rtl.phase == "done"


def test_rtl_stays_below_the_fence_ceiling_and_lands_at_the_nearest_rally_point():
    m = airborne(replace(CFG, geofence_altitude_m=4.0, rtl_altitude_m=10.0), at=(10.0, 0.0, 3.0))
    m.rally_points_m = ((8.0, 0.0, G),)
    assert m.return_to_launch().ok
    assert m.nav.goal[2] == pytest.approx(G + 4.0 - 0.5)
    assert ("INFO", "RTL: landing at the nearest rally point") in m.drain_events()
    m.rtl.step(True)
    assert m.nav.goal[:2].tolist() == [8.0, 0.0]


@pytest.mark.parametrize("action, mode, text", [
    (5, Mode.LOITER, "Offboard setpoints lost: holding"),
    (4, Mode.LAND, "Offboard setpoints lost: landing"),
    (3, Mode.RTL, "Offboard setpoints lost: returning"),
    (0, Mode.POSCTL, "Offboard setpoints lost: position hold"),
    (1, Mode.ALTCTL, "Offboard setpoints lost: altitude hold"),
    (2, Mode.LOITER, "Offboard setpoints lost: holding"),  # PX4's "manual" is not offered: hold
])  # fmt: skip
def test_offboard_loss_flies_com_obl_rc_act(action, mode, text):
    m = airborne(replace(CFG, offboard_loss_action=action))
    m.offboard_setpoint(OffboardTarget(position_m=(0.0, 0.0, 3.0)), 0.0)
    assert m.set_mode(Mode.OFFBOARD).ok
    m.drain_events()
    m.stream_loss.offboard_timed_out()
    assert m.mode == mode and m.offboard_lost
    assert m.drain_events()[0] == ("WARNING", text)


def test_rc_timeout_releases_the_sticks_and_manual_falls_back_to_altctl():
    m = airborne()
    m.sticks(Sticks(), 0.0)
    assert m.set_mode(Mode.MANUAL).ok
    m.drain_events()
    m.stream_loss.rc_timed_out()
    assert m.pilot.sticks is None and m.rc_lost and m.mode == Mode.ALTCTL
    assert m.drain_events()[0] == ("WARNING", "RC lost in manual: holding altitude")


def test_a_parameter_change_reaches_the_setpoint_generator():
    m = airborne()
    m.config = replace(m.config, cruise_speed_m_s=5.0, land_speed_m_s=0.7)  # as the vehicle does on PARAM_SET
    assert m.nav.config is m.config and m.cruise_speed_m_s == 5.0
    assert m.land().ok
    m.nav.move(0.1, m.cruise_speed_m_s, m.config.climb_speed_m_s)
    assert m.nav.carrot.velocity[2] == pytest.approx(-0.7)
