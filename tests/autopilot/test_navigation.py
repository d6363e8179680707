"""Geofence zones, rally points and orbit: the geometry, the mode machine flying them, the mission protocol storing them.

Sans IO: the mode machine is flown by the lagging fake vehicle of
``test_modes``; the protocol tests use pymavlink messages straight into
`MissionServer`.  Simulated time only.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from autopilot.flight.fence import (HOME_OUTSIDE, POSITION_OUTSIDE, Geofence, Zone, check_fence_plan, point_in_polygon,
                                    usable_zones, zones_from_plan)
from autopilot.flight.orbit import FRONT_TO_CENTRE, Orbit, OrbitSpec
from autopilot.flight.rally import check_rally_plan, rtl_destination
from autopilot.wire._dialect import mavlink as M
from autopilot.wire.mission_item import MissionItem
from autopilot.mavlink.missions import FENCE, MISSION, RALLY, MissionServer
from autopilot.flight.modes import PX4_MODES, LandedState, Mode, Result, mode_from_px4_main_sub
from tests.autopilot.test_modes import CFG, DT, G, Sim

SQUARE = ((0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0))


def local_item(seq, command, n, e, param1=0.0, mission_type=FENCE, z=0.0):
    return MissionItem(seq=seq, frame=M.MAV_FRAME_LOCAL_NED, command=command, param1=param1,
                       x=int(n * 1e4), y=int(e * 1e4), z=z, mission_type=mission_type)  # fmt: skip


def to_k0(item):
    n, e, d = item.coordinates()
    return n, -e, -d


# ---------------------------------------------------------------------- geometry
def test_point_in_polygon_inside_outside_and_concave():
    assert point_in_polygon(5.0, 5.0, SQUARE)
    assert not point_in_polygon(11.0, 5.0, SQUARE)
    assert not point_in_polygon(-0.1, 5.0, SQUARE)
    concave = ((0, 0), (10, 0), (10, 10), (5, 2), (0, 10))  # a notch from the top
    assert point_in_polygon(1.0, 1.0, concave)
    assert not point_in_polygon(5.0, 8.0, concave)  # in the notch


def test_geofence_inside_every_inclusion_zone_no_exclusion_zone_and_the_simple_limits():
    home = (0.0, 0.0, G)
    inc_a = Zone(True, vertices_m=SQUARE)
    inc_b = Zone(True, centre_m=(30.0, 0.0), radius_m=5.0)
    exc = Zone(False, centre_m=(5.0, 5.0), radius_m=1.0)
    f = Geofence(zones=(inc_a, inc_b, exc))
    assert f.violation((31.0, 1.0, 2.0), home, G) == "outside an inclusion zone"  # PX4 v1.14 on: all of them
    assert f.violation((20.0, 0.0, 2.0), home, G) == "outside an inclusion zone"
    f = Geofence(zones=(inc_a, Zone(True, centre_m=(8.0, 0.0), radius_m=5.0), exc))  # two overlapping
    assert f.violation((5.0, 0.5, 2.0), home, G) is None  # inside both
    assert f.violation((2.0, 2.0, 2.0), home, G) == "outside an inclusion zone"  # inside one
    f = Geofence(zones=(inc_a, exc))
    assert f.violation((2.0, 2.0, 2.0), home, G) is None
    assert f.violation((5.2, 5.2, 2.0), home, G) == "inside an exclusion zone"
    f = Geofence(max_radius_m=8.0, max_height_m=5.0, zones=(exc,))
    assert f.violation((9.0, 0.0, 2.0), home, G) == "beyond its radius"
    assert f.violation((0.0, 0.0, G + 5.5), home, G) == "above its ceiling"
    assert f.violation((9.0, 0.0, 2.0), home, G, horizontal=False) is None  # no position sensor
    assert not Geofence().enabled and Geofence(zones=(exc,)).enabled


def test_a_new_plan_leaves_out_a_zone_that_home_or_the_flying_vehicle_would_violate():
    inc = Zone(True, vertices_m=SQUARE)
    exc = Zone(False, centre_m=(5.0, 5.0), radius_m=1.0)
    assert usable_zones((inc, exc)) == ((inc, exc), [])  # nothing known: kept
    assert usable_zones((inc, exc), home_xy_m=(2.0, 2.0)) == ((inc, exc), [])
    assert usable_zones((inc, exc), home_xy_m=(20.0, 2.0)) == ((exc,), [HOME_OUTSIDE])
    assert usable_zones((inc, exc), home_xy_m=(5.0, 5.0)) == ((inc,), [HOME_OUTSIDE])
    assert usable_zones((inc, exc), (2.0, 2.0), position_xy_m=(5.2, 5.0)) == ((inc,), [POSITION_OUTSIDE])
    assert usable_zones((inc, exc), (20.0, 2.0), (5.2, 5.0)) == ((), [HOME_OUTSIDE, POSITION_OUTSIDE])


def test_fence_plan_checked_and_converted():
    poly = [local_item(i, M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, n, e, 4) for i, (n, e) in enumerate(SQUARE)]
    circle = local_item(4, M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, 5.0, 5.0, 2.0)
    assert check_fence_plan(poly + [circle])[0] == M.MAV_MISSION_ACCEPTED
    assert check_fence_plan(poly[:3])[0] == M.MAV_MISSION_INVALID  # 4 vertices announced, 3 sent
    assert check_fence_plan([replace(circle, param1=-1.0)])[0] == M.MAV_MISSION_INVALID_PARAM1
    no_circle = local_item(5, M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, 0.0, 0.0, 0.0)  # MAVSDK's "no circle"
    assert check_fence_plan(poly + [no_circle])[0] == M.MAV_MISSION_ACCEPTED
    assert len(zones_from_plan(poly + [no_circle], to_k0)[0]) == 1
    assert check_fence_plan([replace(circle, command=M.MAV_CMD_NAV_WAYPOINT)])[0] == M.MAV_MISSION_UNSUPPORTED
    zones, _ = zones_from_plan(poly + [circle], to_k0)
    assert zones[0].inclusion and zones[0].vertices_m[1] == (10.0, 0.0) and zones[0].vertices_m[2] == (10.0, -10.0)
    assert not zones[1].inclusion and zones[1].centre_m == (5.0, -5.0) and zones[1].radius_m == 2.0


def test_rtl_goes_to_the_nearest_rally_point_only_when_nearer_than_home():
    home = (0.0, 0.0, G)
    rally = ((20.0, 0.0, G), (0.0, -40.0, G))
    assert rtl_destination((18.0, 1.0, 5.0), home, rally) == (20.0, 0.0, G)
    assert rtl_destination((3.0, 0.0, 5.0), home, rally) == home  # home is nearer
    assert rtl_destination((3.0, -30.0, 5.0), home, rally) == (0.0, -40.0, G)
    assert rtl_destination((3.0, -30.0, 5.0), home, ()) == home
    bad = local_item(0, M.MAV_CMD_NAV_WAYPOINT, 1, 1, mission_type=RALLY)
    assert check_rally_plan([bad])[0] == M.MAV_MISSION_UNSUPPORTED


def test_orbit_geometry_keeps_radius_speed_and_direction():
    spec = OrbitSpec((10.0, 0.0), 5.0, 4.0, 2.0, clockwise=True)
    o = Orbit(spec, (20.0, 0.0, 5.0), 0.0)
    assert o.point() == pytest.approx([14.0, 0.0, 5.0])  # the nearest point of the circle
    angles = []
    for _ in range(100):
        p, v = o.advance(0.01)
        assert math.hypot(p[0] - 10.0, p[1]) == pytest.approx(4.0)
        assert np.linalg.norm(v) == pytest.approx(2.0)
        angles.append(o.angle_rad)
    assert angles[-1] == pytest.approx(-2.0 / 4.0 * 1.0)  # 1 s at 0.5 rad/s, clockwise (angle falling)
    # seen from above (north up, east right) clockwise: from north of the centre it moves east (K0 y falls)
    assert v[1] < 0
    assert o.yaw((14.0, 0.0, 5.0), v, 0.0) == pytest.approx(math.pi)  # front to the centre: facing south
    assert OrbitSpec((0, 0), 5.0, 0.5, 1.0).check() is not None  # below PX4's 1 m
    assert OrbitSpec((0, 0), 5.0, 5.0, 11.0).check() is not None  # above PX4's 10 m/s


def test_orbit_mode_number_is_px4_posctl_orbit():
    assert PX4_MODES[Mode.ORBIT] == (3, 1)
    assert mode_from_px4_main_sub(3, 1) == Mode.ORBIT and mode_from_px4_main_sub(3, 0) == Mode.POSCTL


# ---------------------------------------------------------------------- the mode machine flying them
def test_mode_machine_orbits_the_circle_front_to_centre():
    sim = Sim().flying_at(2.5)
    spec = OrbitSpec((6.0, 0.0), G + 3.0, 3.0, 1.5, clockwise=False, yaw_behaviour=FRONT_TO_CENTRE)
    assert sim.mm.start_orbit(spec).ok
    assert sim.mm.mode == Mode.ORBIT
    assert sim.run(20.0, until=lambda s: s.mm.orbit.circling)
    radii, start = [], len(sim.log)
    sim.run(2 * math.pi * 3.0 / 1.5)  # one lap
    for _, _, mode, _, _, p, _ in sim.log[start:]:
        assert mode == Mode.ORBIT
        radii.append(math.hypot(p[0] - 6.0, p[1]))
    assert min(radii) > 2.6 and max(radii) < 3.4  # the fake lags 0.15 m behind the circle
    assert abs(sim.fake.p[2] - (G + 3.0)) < 0.05
    heading_to_centre = math.atan2(-sim.fake.p[1], 6.0 - sim.fake.p[0])
    assert abs(math.remainder(sim.fake.e[2] - heading_to_centre, 2 * math.pi)) < 0.15
    assert sim.mm.hold().ok and sim.mm.mode == Mode.LOITER


def test_orbit_refused_on_the_ground_and_across_the_fence():
    sim = Sim()
    sim.tick()
    assert sim.mm.start_orbit(OrbitSpec((0.0, 0.0), 3.0, 2.0, 1.0)).result == Result.DENIED  # not flying
    sim = Sim(config=replace(CFG, geofence_radius_m=10.0)).flying_at(2.5)
    out = sim.mm.start_orbit(OrbitSpec((8.0, 0.0), 3.0, 4.0, 1.0))
    assert out.result == Result.DENIED and "geofence" in out.reason


def test_fence_zone_refuses_reposition_into_an_exclusion_zone():
    sim = Sim(config=replace(CFG, geofence_radius_m=0.0, geofence_altitude_m=0.0)).flying_at(2.5)
    sim.mm.fence_zones = (Zone(False, centre_m=(10.0, 0.0), radius_m=3.0),)
    assert sim.mm.reposition(10.0, 1.0, 3.0, None).result == Result.DENIED
    assert sim.mm.reposition(10.0, 5.0, 3.0, None).ok
    assert sim.mm.fence_violation((10.0, 1.0, 3.0)) == "inside an exclusion zone"


def test_rtl_lands_at_the_nearest_rally_point():
    sim = Sim(config=replace(CFG, geofence_radius_m=0.0)).flying_at(2.5)
    sim.mm.rally_points_m = ((8.0, 0.0, G), (-30.0, 0.0, G))
    assert sim.mm.reposition(7.0, 0.0, G + 2.5, None).ok
    sim.run(8.0)
    assert sim.mm.return_to_launch().ok
    assert sim.run(60.0, until=lambda s: s.mm.landed_state == LandedState.ON_GROUND)
    assert math.hypot(sim.fake.p[0] - 8.0, sim.fake.p[1]) < 0.3
    assert "RTL: landing at the nearest rally point" in sim.texts()


# ---------------------------------------------------------------------- the mission protocol storing them
def upload(server: MissionServer, items, mission_type, now=0.0):
    out = server.handle(msg(M.MAVLink_mission_count_message(1, 1, len(items), mission_type)), now)
    for item in items:
        assert out[-1].get_type() == "MISSION_REQUEST_INT" and out[-1].mission_type == mission_type
        out = server.handle(msg(item.to_message(1, 1)), now)
    return next(m for m in out if m.get_type() == "MISSION_ACK")


_mav = M.MAVLink(None, 255, 190)


def msg(m):
    """A message as it arrives: packed by a ground station (system 255) and parsed."""
    return _mav.decode(bytearray(m.pack(_mav)))


def test_mission_server_stores_fence_and_rally_apart_from_the_mission():
    plans = {}
    server = MissionServer(1, 1, plan_validators={FENCE: check_fence_plan, RALLY: check_rally_plan},
                           on_new_plan=lambda t, items: plans.__setitem__(t, items))  # fmt: skip
    wp = local_item(0, M.MAV_CMD_NAV_WAYPOINT, 1, 1, mission_type=MISSION, z=-2.0)
    assert upload(server, [wp], MISSION).type == M.MAV_MISSION_ACCEPTED
    poly = [local_item(i, M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, n, e, 4) for i, (n, e) in enumerate(SQUARE)]
    assert upload(server, poly, FENCE).type == M.MAV_MISSION_ACCEPTED
    rally = [local_item(0, M.MAV_CMD_NAV_RALLY_POINT, 5, 5, mission_type=RALLY)]
    assert upload(server, rally, RALLY).type == M.MAV_MISSION_ACCEPTED
    assert len(server.mission) == 1 and len(plans[FENCE]) == 4 and len(plans[RALLY]) == 1
    # download the fence back
    out = server.handle(msg(M.MAVLink_mission_request_list_message(1, 1, FENCE)), 1.0)
    assert out[0].count == 4
    back = server.handle(msg(M.MAVLink_mission_request_int_message(1, 1, 2, FENCE)), 1.0)[0]
    assert back.mission_type == FENCE and back.command == M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
    assert back.x == poly[2].x and back.y == poly[2].y
    # an incomplete polygon is refused and the stored fence kept
    ack = upload(server, poly[:3], FENCE)
    assert ack.type == M.MAV_MISSION_INVALID and len(server.plan(FENCE)) == 4
    # clearing the fence leaves the mission and the rally points
    out = server.handle(msg(M.MAVLink_mission_clear_all_message(1, 1, FENCE)), 2.0)
    assert out[0].type == M.MAV_MISSION_ACCEPTED and plans[FENCE] == () and len(server.mission) == 1
    assert len(server.plan(RALLY)) == 1
    server.handle(msg(M.MAVLink_mission_clear_all_message(1, 1, M.MAV_MISSION_TYPE_ALL)), 3.0)
    assert server.mission == () and server.plan(RALLY) == ()


def test_mission_server_without_plan_validators_refuses_fence_items():
    server = MissionServer(1, 1)
    out = server.handle(msg(M.MAVLink_mission_count_message(1, 1, 1, FENCE)), 0.0)
    assert out[0].type == M.MAV_MISSION_UNSUPPORTED


_ = DT  # the fake's period, imported for the reader


# ---------------------------------------------------------------------- follow target
def test_follow_target_keeps_distance_side_and_height_and_faces_the_target():
    from autopilot.flight.follow import FollowConfig

    follow = FollowConfig(height_m=4.0, distance_m=3.0, angle_rad=math.pi, responsiveness=0.0, max_speed_m_s=3.0)
    sim = Sim(config=replace(CFG, follow=follow)).flying_at(2.5)
    assert sim.mm.set_mode(Mode.FOLLOW).ok and sim.mm.mode == Mode.FOLLOW
    target = np.array([5.0, 0.0, G])

    def report(s):  # the target walks north at 1 m/s, reported at 5 Hz
        if round(s.t / DT) % 100 == 0:
            target[0] += 0.2
            s.mm.target.report(target.copy(), (1.0, 0.0, 0.0), s.t, 0.0)

    sim.each = report
    sim.run(20.0)
    p = sim.fake.p
    assert p[0] == pytest.approx(target[0] - 3.0, abs=0.5)  # behind it (180 deg from its course)
    assert p[1] == pytest.approx(0.0, abs=0.2)
    assert p[2] == pytest.approx(sim.mm.home_m[2] + 4.0, abs=0.1)  # FLW_TGT_HT above home
    assert abs(math.remainder(sim.fake.e[2], 2 * math.pi)) < 0.1  # facing north, at the target
    # reports stop: after the timeout the vehicle holds
    sim.each = None
    sim.run(4.0)
    held = sim.fake.p.copy()
    sim.run(2.0)
    assert np.linalg.norm(sim.fake.p - held) < 0.1 and sim.mm.mode == Mode.FOLLOW


def test_follow_mode_is_px4_auto_follow_target():
    assert PX4_MODES[Mode.FOLLOW] == (4, 8) and mode_from_px4_main_sub(4, 8) == Mode.FOLLOW
