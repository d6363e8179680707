"""A mission outside the geofence, as PX4's navigator judges it: stored, "Geofence violation for waypoint N", not flown.

Sans IO: MAVLink 2 bytes both ways through `Flight`, simulated time only.
Both orders: a mission uploaded into an existing fence, and a fence uploaded
under an existing mission (PX4 checks the mission again on a new fence).
"""

from __future__ import annotations

import pytest

from autopilot.flight.fence import Geofence, Zone
from autopilot.flight.mission_feasibility import geofence_violation, jump_problem
from autopilot.flight.mode_types import MissionStep
from tests.autopilot.flight import VEHICLE, Flight, M, texts_of

FENCE, MISSION = M.MAV_MISSION_TYPE_FENCE, M.MAV_MISSION_TYPE_MISSION


def local_item(seq, command, north_m=0.0, east_m=0.0, down_m=0.0, param1=0.0, mission_type=MISSION):
    return M.MAVLink_mission_item_int_message(*VEHICLE, seq, M.MAV_FRAME_LOCAL_NED, command, 0, 1, param1, 0, 0, 0,
                                              int(north_m * 1e4), int(east_m * 1e4), down_m, mission_type)  # fmt: skip


def mission(*north_m):
    """Take off, then a waypoint 3 m up at each ``north_m``."""
    items = [local_item(0, M.MAV_CMD_NAV_TAKEOFF, down_m=-3.0)]
    items += [local_item(i + 1, M.MAV_CMD_NAV_WAYPOINT, n, 0.0, -3.0) for i, n in enumerate(north_m)]
    return items


def circle(command, radius_m, north_m=0.0):
    return [local_item(0, command, north_m, 0.0, 0.0, radius_m, FENCE)]


def upload(f: Flight, items, mission_type):
    """The MISSION_ACK, and the texts of the next tick (where the feasibility verdict goes)."""
    f.send(M.MAVLink_mission_count_message(*VEHICLE, len(items), mission_type))
    for item in items:
        replies = f.send(item)
    ack = next(m for m in replies if m.get_type() == "MISSION_ACK")
    return ack, texts_of(replies + f.step(2))


def start(f: Flight):
    acks, texts = f.command(M.MAV_CMD_MISSION_START, 0, 0)
    return acks[0].result, texts


@pytest.fixture
def flight(vehicle) -> Flight:
    f = Flight(vehicle)
    f.set_param("GF_MAX_HOR_DIST", 0.0)  # the uploaded zones alone
    f.run(2.1)
    acks, texts = f.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert acks[0].result == M.MAV_RESULT_ACCEPTED, texts
    return f


def test_a_mission_leaving_the_fence_is_stored_but_refused_as_px4_refuses_it(flight):
    f = flight
    ack, _ = upload(f, circle(M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, 10.0), FENCE)
    assert ack.type == M.MAV_MISSION_ACCEPTED
    ack, texts = upload(f, mission(5.0, 20.0), MISSION)
    assert ack.type == M.MAV_MISSION_ACCEPTED  # PX4: the upload is accepted, the navigator's check follows
    assert "Geofence violation for waypoint 3" in texts  # seq 2, counted from 1 as PX4 counts
    assert len(f.ap.protocol.missions.mission) == 3
    result, texts = start(f)
    assert result == M.MAV_RESULT_DENIED and any("Mission start denied! No valid mission" in t for t in texts)
    acks, texts = f.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, 4)  # AUTO.MISSION
    assert acks[0].result != M.MAV_RESULT_ACCEPTED
    assert any("Switching to Mission is currently not available" in t for t in texts)
    assert f.ap.protocol.missions.mission_current_msg().mission_state == M.MISSION_STATE_UNKNOWN
    # a mission inside the fence is valid again
    ack, texts = upload(f, mission(5.0, 8.0), MISSION)
    assert not any("Geofence violation" in t for t in texts)
    assert start(f)[0] == M.MAV_RESULT_ACCEPTED


def test_a_fence_uploaded_under_a_mission_makes_it_invalid_until_the_fence_goes(flight):
    f = flight
    ack, texts = upload(f, mission(4.0, 8.0), MISSION)
    assert ack.type == M.MAV_MISSION_ACCEPTED and not any("Geofence" in t for t in texts)
    ack, texts = upload(f, circle(M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, 2.0, north_m=8.0), FENCE)
    assert ack.type == M.MAV_MISSION_ACCEPTED  # the fence is stored (the failsafes enforce it)
    assert "Geofence violation for waypoint 3" in texts
    assert start(f)[0] == M.MAV_RESULT_DENIED
    replies = f.send(M.MAVLink_mission_clear_all_message(*VEHICLE, FENCE))
    assert next(m for m in replies if m.get_type() == "MISSION_ACK").type == M.MAV_MISSION_ACCEPTED
    assert start(f)[0] == M.MAV_RESULT_ACCEPTED


def test_gf_max_hor_dist_bounds_the_mission_too(vehicle):
    f = Flight(vehicle)
    f.set_param("GF_MAX_HOR_DIST", 30.0)
    ack, texts = upload(f, mission(10.0, 40.0), MISSION)
    assert ack.type == M.MAV_MISSION_ACCEPTED and "Geofence violation for waypoint 3" in texts


def test_the_check_judges_free_coordinates_at_home_and_skips_items_without_a_position():
    home = (0.0, 0.0, 0.0)
    fence = Geofence(zones=(Zone(True, centre_m=(0.0, 0.0), radius_m=5.0),))
    steps = (MissionStep(0, "takeoff", (None, None, 3.0)), MissionStep(1, "rtl"), MissionStep(2, "speed"),
             MissionStep(3, "land", (None, None, None)))  # fmt: skip
    assert geofence_violation(steps, fence, home, 0.0) is None
    assert geofence_violation(steps + (MissionStep(4, "waypoint", (6.0, 0.0, 3.0)),), fence, home, 0.0) == (
        "Geofence violation for waypoint 5")
    assert geofence_violation(steps, Geofence(max_height_m=2.0), home, 0.0) == "Geofence violation for waypoint 1"
    assert geofence_violation((MissionStep(0, "waypoint", (99.0, 0.0, 3.0)),), Geofence(), home, 0.0) is None  # off


@pytest.mark.parametrize(
    "kinds, jump, problem",
    [
        (("takeoff", "waypoint", "waypoint"), (3, 1), None),  # back to waypoint 1: fine
        (("takeoff", "waypoint"), (2, 2), "does not go back"),  # to itself
        (("takeoff", "waypoint"), (2, 5), "does not go back"),  # to a later item
        (("waypoint", "speed", "camera"), (3, 1), "loops without a waypoint"),  # no waypoint from 1 to the jump
        (("waypoint", "jump"), (2, 1), "loops without a waypoint"),  # to another jump
    ],
)
def test_do_jump_feasibility_follows_px4s_rules(kinds, jump, problem):
    steps = [MissionStep(i, k, jump_to_seq=0 if k == "jump" else None) for i, k in enumerate(kinds)]
    seq, target = jump
    steps.append(MissionStep(seq, "jump", jump_to_seq=target, repeat=0))  # even with no repeats
    got = jump_problem(steps)
    assert (got is None) if problem is None else (problem in got and f"item {seq + 1}" in got), got
