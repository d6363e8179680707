"""Mission items in the AMSL frames, the ArduPilot-style home row, and DO_LAND_START, sans IO.

The vehicle is a real `Autopilot` driven through MAVLink bytes (`tests.autopilot.test_vehicle_protocol.Ground`),
simulated time only.
"""

from __future__ import annotations

import math

import pytest

from autopilot.wire.mission_item import MissionItem
from autopilot.mavlink.vehicle import MAV_RESULT_CANCELLED
from autopilot.flight.modes import Mode
from sim import frames
from tests.autopilot.flight import VEHICLE, M, texts_of
from tests.autopilot.test_vehicle_protocol import ACCEPT_M, Ground

REL = M.MAV_FRAME_GLOBAL_RELATIVE_ALT


@pytest.fixture
def ground(vehicle) -> Ground:
    return Ground(vehicle)


def home_geodetic(ground: Ground) -> tuple[float, float, float]:
    """Home as HOME_POSITION reports it: latitude, longitude (deg), altitude AMSL (m)."""
    ground.run_until(lambda m: m.get_type() == "HOME_POSITION", 3, "HOME_POSITION")
    h = ground.last("HOME_POSITION")
    return h.latitude / 1e7, h.longitude / 1e7, h.altitude / 1e3


def at(home, north_m: float, east_m: float) -> tuple[float, float]:
    lat, lon, _ = frames.ned_to_geodetic(north_m, east_m, 0.0, home[0], home[1], home[2])
    return lat, lon


def wire_item(seq, command, frame, lat, lon, z, current=0, param2=ACCEPT_M) -> MissionItem:
    return MissionItem(seq=seq, frame=frame, command=command, current=current, param1=0.0, param2=param2,
                       param4=math.nan, x=int(round(lat * 1e7)), y=int(round(lon * 1e7)), z=z)  # fmt: skip


def upload(ground: Ground, items: list[MissionItem]) -> None:
    replies = ground.send(M.MAVLink_mission_count_message(*VEHICLE, len(items), M.MAV_MISSION_TYPE_MISSION))
    for it in items:
        (request,) = [m for m in replies if m.get_type() == "MISSION_REQUEST_INT"]
        assert request.seq == it.seq
        replies = ground.send(it.to_message(*VEHICLE))
    (ack,) = [m for m in replies if m.get_type() == "MISSION_ACK"]
    assert ack.type == M.MAV_MISSION_ACCEPTED, texts_of(ground.log)[-3:]


def mavproxy_mission(home) -> list[MissionItem]:
    """What MAVProxy's ``wp load`` sends for a file it wrote: the home row (frame 0, AMSL), waypoints (frame 3), a land."""
    wp1, wp2 = at(home, 3.0, 0.0), at(home, 3.0, 3.0)
    return [
        wire_item(0, M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_GLOBAL, home[0], home[1], home[2], current=1, param2=0.0),
        wire_item(1, M.MAV_CMD_NAV_WAYPOINT, REL, *wp1, 3.0),
        wire_item(2, M.MAV_CMD_NAV_WAYPOINT, REL, *wp2, 3.0),
        wire_item(3, M.MAV_CMD_NAV_LAND, REL, *wp2, 0.0),
    ]


# ---------------------------------------------------------------------- the AMSL conversion
@pytest.mark.parametrize("frame", [M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT])
def test_amsl_item_flies_where_the_same_relative_item_does(ground, frame):
    home = home_geodetic(ground)
    lat, lon = at(home, 4.0, -2.0)
    protocol = ground.ap.protocol
    amsl = wire_item(1, M.MAV_CMD_NAV_WAYPOINT, frame, lat, lon, home[2] + 5.0)
    rel = wire_item(1, M.MAV_CMD_NAV_WAYPOINT, REL, lat, lon, 5.0)
    (s_amsl,), (s_rel,) = protocol.mission_steps((amsl,)), protocol.mission_steps((rel,))
    assert s_amsl.kind == "waypoint"
    assert s_amsl.target_m == pytest.approx(s_rel.target_m, abs=1e-3)
    home_k0 = ground.ap.modes.home_m
    # K0 is x north, y west, z up: 4 m north, 2 m west, 5 m above home
    assert s_amsl.target_m == pytest.approx((home_k0[0] + 4.0, home_k0[1] + 2.0, home_k0[2] + 5.0), abs=0.02)


def test_amsl_takeoff_altitude_is_not_mistaken_for_the_default(ground):
    """A relative takeoff at 0 m means "the default altitude"; an AMSL one is an altitude like any other."""
    home = home_geodetic(ground)
    protocol = ground.ap.protocol
    amsl = wire_item(0, M.MAV_CMD_NAV_TAKEOFF, M.MAV_FRAME_GLOBAL, 0.0, 0.0, home[2] + 4.0)
    (step,) = protocol.mission_steps((amsl.replace(x=0, y=0),))
    assert step.target_m[2] == pytest.approx(ground.ap.modes.home_m[2] + 4.0, abs=0.01)
    (default,) = protocol.mission_steps((wire_item(0, M.MAV_CMD_NAV_TAKEOFF, REL, 0.0, 0.0, 0.0).replace(x=0, y=0),))
    assert default.target_m[2] is None


def test_home_row_is_a_marker_and_other_amsl_items_are_flown(ground):
    home = home_geodetic(ground)
    steps = ground.ap.protocol.mission_steps(tuple(mavproxy_mission(home)))
    assert [s.kind for s in steps] == ["home", "waypoint", "waypoint", "land"]
    # only item 0 is the home row: an AMSL waypoint elsewhere in the mission is a waypoint
    later = wire_item(1, M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_GLOBAL, home[0], home[1], home[2] + 3.0)
    assert ground.ap.protocol.mission_steps((later,))[0].kind == "waypoint"


def test_mavproxy_style_mission_is_flown_from_the_ground(ground):
    """The home row is reported reached at once (not flown), then the rest is flown and the vehicle lands."""
    home = home_geodetic(ground)
    upload(ground, mavproxy_mission(home))
    ground.settle_and_arm()
    since = len(ground.log)
    ack, texts = ground.command(M.MAV_CMD_MISSION_START, 0, 0)
    assert ack.result == M.MAV_RESULT_ACCEPTED, texts
    ground.run_until(lambda m: m.get_type() == "MISSION_ITEM_REACHED" and m.seq == 3, 40, "the land item")
    msgs = ground.log[since:]
    assert [m.seq for m in msgs if m.get_type() == "MISSION_ITEM_REACHED"] == [0, 1, 2, 3]
    top = max(m.relative_alt for m in msgs if m.get_type() == "GLOBAL_POSITION_INT") / 1e3
    assert top > 2.5  # climbed to the waypoints' 3 m: the home row (at ground level) did not hold it down
    ground.run_until(lambda m: m.get_type() == "HEARTBEAT" and not m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED, 10,
                     "auto-disarm after landing")  # fmt: skip
    pos = ground.last("GLOBAL_POSITION_INT")
    n, e, _ = frames.geodetic_to_ned(pos.lat / 1e7, pos.lon / 1e7, 0.0, home[0], home[1], 0.0)
    assert math.hypot(n - 3.0, e - 3.0) < ACCEPT_M + 0.2  # landed at the land item


# ---------------------------------------------------------------------- DO_LAND_START
def test_land_start_without_a_landing_is_cancelled_as_px4(ground):
    home = home_geodetic(ground)
    upload(ground, [wire_item(0, M.MAV_CMD_NAV_WAYPOINT, REL, *at(home, 2.0, 0.0), 3.0)])
    ack, texts = ground.command(M.MAV_CMD_DO_LAND_START, *[0.0] * 7)
    assert ack.result == MAV_RESULT_CANCELLED
    assert any("planned mission landing not available" in t for t in texts), texts
    upload(ground, [])  # and with no mission at all
    ack, texts = ground.command(M.MAV_CMD_DO_LAND_START, *[0.0] * 7)
    assert ack.result == MAV_RESULT_CANCELLED


def test_land_start_denied_while_disarmed(ground):
    home = home_geodetic(ground)
    upload(ground, mavproxy_mission(home))
    ack, texts = ground.command(M.MAV_CMD_DO_LAND_START, *[0.0] * 7)
    assert ack.result == M.MAV_RESULT_DENIED and any("not armed" in t for t in texts), texts


@pytest.mark.parametrize("marker", [True, False])
def test_land_start_jumps_to_the_landing_sequence(ground, marker):
    """From LOITER after a takeoff: DO_LAND_START flies the mission from its marker (else its NAV_LAND) and lands."""
    home = home_geodetic(ground)
    far, approach, pad = at(home, 6.0, 0.0), at(home, 0.0, 3.0), at(home, 0.0, 3.0)
    items = [wire_item(0, M.MAV_CMD_NAV_WAYPOINT, REL, *far, 3.0)]
    if marker:
        items.append(wire_item(1, M.MAV_CMD_DO_LAND_START, M.MAV_FRAME_MISSION, 0.0, 0.0, 0.0).replace(x=0, y=0))
        items.append(wire_item(2, M.MAV_CMD_NAV_WAYPOINT, REL, *approach, 2.0))
    items.append(wire_item(len(items), M.MAV_CMD_NAV_LAND, REL, *pad, 0.0))
    upload(ground, items)
    ground.take_off()
    assert ground.ap.modes.mode == Mode.LOITER
    since = len(ground.log)
    ack, texts = ground.command(M.MAV_CMD_DO_LAND_START, *[0.0] * 7)
    assert ack.result == M.MAV_RESULT_ACCEPTED, texts
    assert ground.ap.modes.mode == Mode.MISSION
    start = 1  # the marker, or (without one) the NAV_LAND itself
    last = len(items) - 1
    ground.run_until(lambda m: m.get_type() == "MISSION_ITEM_REACHED" and m.seq == last, 30, "the land item")
    reached = [m.seq for m in ground.log[since:] if m.get_type() == "MISSION_ITEM_REACHED"]
    assert reached == list(range(start, last + 1))  # item 0 (6 m north) never flown
    currents = [m.seq for m in ground.log[since:] if m.get_type() == "MISSION_CURRENT"]
    assert currents and min(currents) == start and sorted(currents) == currents, currents
    north = [m.x for m in ground.log[since:] if m.get_type() == "LOCAL_POSITION_NED"]
    assert max(north) < 1.5
