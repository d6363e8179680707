"""DO_ORBIT, fence and rally plans, body-frame setpoints, MANUAL_CONTROL and failure injection, in a real `Autopilot`.

Sans IO: MAVLink 2 bytes both ways through `Flight`, simulated time only.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.flight.modes import Mode
from tests.autopilot.flight import VEHICLE, Flight, M

VELOCITY_ONLY = 0b110111000111  # vx, vy, vz used; yaw ignored, yaw rate ignored
VELOCITY_YAW_RATE = 0b010111000111  # vx, vy, vz and yaw rate


@pytest.fixture
def flight(vehicle) -> Flight:
    f = Flight(vehicle)
    f.take_off()
    return f


def ack_of(f: Flight, replies, command: int):
    return next(m for m in replies if m.get_type() == "COMMAND_ACK" and m.command == command)


def truth(f: Flight) -> np.ndarray:
    return np.asarray(f.world.truth.position_m, dtype=float)


def test_do_orbit_circles_the_centre_and_reports_its_status(flight):
    f = flight
    home = f.ap.options.home
    start = truth(f)
    # centre 4 m north of the vehicle, radius 3 m, 1.5 m/s, front to centre; altitude AMSL = ground + 3 m
    lat = home[0] + (start[0] + 4.0 - f.ap.protocol.origin_m[0]) / 111_320.0
    lon = home[1] - (start[1] - f.ap.protocol.origin_m[1]) / (111_320.0 * math.cos(math.radians(home[0])))
    # framed as MAVSDK frames it (GLOBAL_RELATIVE_ALT), with its AMSL altitude
    msg = M.MAVLink_command_int_message(*VEHICLE, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_CMD_DO_ORBIT, 0, 0, 3.0, 1.5,
                                        0, math.nan, int(lat * 1e7), int(lon * 1e7), home[2] + 3.0)  # fmt: skip
    replies = f.send(msg)
    assert ack_of(f, replies, M.MAV_CMD_DO_ORBIT).result == M.MAV_RESULT_ACCEPTED
    assert f.ap.modes.mode == Mode.ORBIT
    f.run_until(lambda: f.ap.modes.orbit.circling, 20.0, "on the circle")
    centre = np.array(f.ap.modes.orbit.spec.centre_m)
    t0 = f.ap.time_s
    radii, angles = [], []
    while f.ap.time_s < t0 + 2 * math.pi * 3.0 / 1.5:  # one lap
        f.step(25)
        p = truth(f)
        radii.append(math.hypot(*(p[0:2] - centre)))
        angles.append(math.atan2(p[1] - centre[1], p[0] - centre[0]))
    assert 2.4 < min(radii) and max(radii) < 3.6, (min(radii), max(radii))
    swept = sum(math.remainder(b - a, 2 * math.pi) for a, b in zip(angles, angles[1:], strict=False))
    assert swept < -1.5 * math.pi  # clockwise seen from above (K0 angle falling), most of a lap at 1.5 m/s
    status = f.last("ORBIT_EXECUTION_STATUS")
    assert status.radius == pytest.approx(3.0) and status.frame == M.MAV_FRAME_GLOBAL
    assert status.x == int(lat * 1e7) or abs(status.x - lat * 1e7) <= 2
    assert status.z == pytest.approx(home[2] + 3.0, abs=0.01)


def test_reposition_with_an_amsl_altitude_is_flown(flight):
    f = flight
    home = f.ap.options.home
    replies = f.send(M.MAVLink_command_long_message(*VEHICLE, M.MAV_CMD_DO_REPOSITION, 0, -1, 1, 0, math.nan,
                                                    math.nan, math.nan, home[2] + 4.0))  # fmt: skip
    assert ack_of(f, replies, M.MAV_CMD_DO_REPOSITION).result == M.MAV_RESULT_ACCEPTED
    f.run(10.0)
    assert truth(f)[2] - f.ap.ground_z_m == pytest.approx(4.0, abs=0.3)


def upload(f: Flight, items, mission_type):
    f.send(M.MAVLink_mission_count_message(*VEHICLE, len(items), mission_type))
    for item in items:
        f.step()  # an item a control period, as over a link (a burst in one period meets the receive budget)
        replies = f.send(item)
    return next(m for m in replies if m.get_type() == "MISSION_ACK")


def test_fence_plan_uploaded_is_enforced_by_the_failsafe(flight):
    f = flight
    f.set_param("GF_MAX_HOR_DIST", 0.0)
    p = truth(f) - f.ap.protocol.origin_m
    n, e = p[0], -p[1]
    # an inclusion circle of 3 m around the vehicle, in LOCAL_NED: the vehicle is inside
    item = M.MAVLink_mission_item_int_message(*VEHICLE, 0, M.MAV_FRAME_LOCAL_NED,
                                              M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, 0, 1, 3.0, 0, 0, 0,
                                              int(n * 1e4), int(e * 1e4), 0.0, M.MAV_MISSION_TYPE_FENCE)  # fmt: skip
    assert upload(f, [item], M.MAV_MISSION_TYPE_FENCE).type == M.MAV_MISSION_ACCEPTED
    assert f.ap.health.sensors_present() & M.MAV_SYS_STATUS_GEOFENCE
    # a reposition 6 m north is outside the inclusion circle: refused
    replies = f.send(M.MAVLink_set_position_target_local_ned_message(0, *VEHICLE, M.MAV_FRAME_LOCAL_NED,
                                                                     0b110111111000, n + 6, e, -p[2], 0, 0, 0,
                                                                     0, 0, 0, 0, 0))  # fmt: skip
    assert any("outside the geofence" in m.text for m in replies if m.get_type() == "STATUSTEXT")
    # PX4 (v1.14 on) leaves out a new zone that home or, flying with a GF_ACTION, the vehicle would violate:
    # an exclusion circle where the vehicle hovers (over home) is accepted and left out, and nothing happens
    item.command = M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
    assert upload(f, [item], M.MAV_MISSION_TYPE_FENCE).type == M.MAV_MISSION_ACCEPTED
    f.run(1.0)  # (announcements go out at the next tick)
    assert any("Geofence invalid, doesn't contain Home position" in t for t in f.texts())
    assert f.ap.modes.fence_zones == ()
    assert f.ap.modes.mode != Mode.RTL
    # 6 m north of home, an exclusion circle of 3 m around the vehicle (home outside it): with GF_ACTION on it
    # is left out for the vehicle's position; uploaded with GF_ACTION 0 it is kept, and turning the action on
    # finds the vehicle inside it: the failsafe returns
    home = f.ap.options.home
    lat = home[0] + (n + 6.0) / 111_320.0
    lon = home[1] + e / (111_320.0 * math.cos(math.radians(home[0])))
    replies = f.send(M.MAVLink_command_int_message(*VEHICLE, M.MAV_FRAME_GLOBAL, M.MAV_CMD_DO_REPOSITION, 0, 0, -1,
                                                   1, 0, math.nan, int(lat * 1e7), int(lon * 1e7), math.nan))  # fmt: skip
    assert ack_of(f, replies, M.MAV_CMD_DO_REPOSITION).result == M.MAV_RESULT_ACCEPTED
    f.run(10.0)
    q = truth(f) - f.ap.protocol.origin_m
    assert q[0] == pytest.approx(n + 6, abs=0.5)
    item = M.MAVLink_mission_item_int_message(*VEHICLE, 0, M.MAV_FRAME_LOCAL_NED,
                                              M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, 0, 1, 3.0, 0, 0, 0,
                                              int(q[0] * 1e4), int(-q[1] * 1e4), 0.0, M.MAV_MISSION_TYPE_FENCE)  # fmt: skip
    assert upload(f, [item], M.MAV_MISSION_TYPE_FENCE).type == M.MAV_MISSION_ACCEPTED
    f.run(0.1)
    assert any("Geofence invalid, doesn't contain current vehicle position" in t for t in f.texts())
    assert f.ap.modes.fence_zones == () and f.ap.modes.mode != Mode.RTL
    f.set_param("GF_ACTION", 0)
    assert upload(f, [item], M.MAV_MISSION_TYPE_FENCE).type == M.MAV_MISSION_ACCEPTED
    assert len(f.ap.modes.fence_zones) == 1
    f.set_param("GF_ACTION", 3)
    f.run_until(lambda: f.ap.modes.mode == Mode.RTL, 2.0, "geofence RTL")
    assert any("geofence breached (inside an exclusion zone)" in t for t in f.texts())


def test_rally_point_uploaded_is_where_rtl_lands(flight):
    f = flight
    p = truth(f) - f.ap.protocol.origin_m
    rally_n, rally_e = p[0] + 4.0, -p[1] + 1.0
    item = M.MAVLink_mission_item_int_message(*VEHICLE, 0, M.MAV_FRAME_LOCAL_NED, M.MAV_CMD_NAV_RALLY_POINT, 0, 1,
                                              0, 0, 0, 0, int(rally_n * 1e4), int(rally_e * 1e4), 0.0,
                                              M.MAV_MISSION_TYPE_RALLY)  # fmt: skip
    assert upload(f, [item], M.MAV_MISSION_TYPE_RALLY).type == M.MAV_MISSION_ACCEPTED
    # fly 3 m north (nearer the rally point than home), then RTL
    replies = f.send(M.MAVLink_set_position_target_local_ned_message(0, *VEHICLE, M.MAV_FRAME_LOCAL_NED,
                                                                     0b110111111000, p[0] + 3, -p[1], -p[2],
                                                                     0, 0, 0, 0, 0, 0, 0, 0))  # fmt: skip
    f.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6, 0)
    f.run(5.0)
    acks, texts = f.command(M.MAV_CMD_NAV_RETURN_TO_LAUNCH)
    assert acks[0].result == M.MAV_RESULT_ACCEPTED, texts
    f.run_until(lambda: not f.ap.modes.armed, 60.0, "landed and disarmed")
    q = truth(f) - f.ap.protocol.origin_m
    assert math.hypot(q[0] - rally_n, -q[1] - rally_e) < 0.6
    assert replies == [] or all(m.get_type() != "STATUSTEXT" for m in replies)


def test_body_frame_velocity_turns_with_the_heading_and_yaw_rate_turns(flight):
    f = flight
    yaw0 = float(f.ap.onboard.last_x_hat[8])  # K0 yaw
    start = truth(f)
    sp = M.MAVLink_set_position_target_local_ned_message(0, *VEHICLE, M.MAV_FRAME_BODY_NED, VELOCITY_ONLY, 0, 0, 0,
                                                         1.0, 0.0, 0.0, 0, 0, 0, 0, 0)  # fmt: skip
    for _ in range(10):
        f.send(sp)
        f.run(0.1)
    acks, texts = f.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6, 0)
    assert acks[0].result == M.MAV_RESULT_ACCEPTED, texts
    for _ in range(30):
        f.send(sp)
        f.run(0.1)
    d = truth(f) - start
    heading = math.atan2(d[1], d[0])
    assert math.hypot(d[0], d[1]) > 1.5
    assert abs(math.remainder(heading - yaw0, 2 * math.pi)) < 0.3  # forward = where the nose points
    # a yaw rate of 30 deg/s clockwise (NED, positive) for 2 s turns the heading by about -60 deg in K0
    turn = M.MAVLink_set_position_target_local_ned_message(0, *VEHICLE, M.MAV_FRAME_BODY_NED, VELOCITY_YAW_RATE,
                                                           0, 0, 0, 0, 0, 0, 0, 0, 0, 0, math.radians(30))  # fmt: skip
    for _ in range(20):
        f.send(turn)
        f.run(0.1)
    f.send(M.MAVLink_set_position_target_local_ned_message(0, *VEHICLE, M.MAV_FRAME_BODY_NED, VELOCITY_ONLY,
                                                           0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0))  # fmt: skip
    f.run(1.5)
    turned = math.remainder(float(f.ap.onboard.last_x_hat[8]) - yaw0, 2 * math.pi)
    assert turned == pytest.approx(-math.radians(60), abs=math.radians(12))
    # land after offboard is accepted
    acks, texts = f.command(M.MAV_CMD_NAV_LAND)
    assert acks[0].result == M.MAV_RESULT_ACCEPTED, texts


def test_manual_control_from_mavsdk_system_245_drives_posctl(vehicle):
    f = Flight(vehicle, sysid=245)
    f.take_off()
    f.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 3, 0)  # POSCTL
    assert f.ap.modes.mode == Mode.POSCTL
    start = truth(f)
    for _ in range(30):  # full pitch forward, throttle centred
        f.send(M.MAVLink_manual_control_message(1, 1000, 0, 500, 0, 0))
        f.run(0.1)
    assert math.hypot(*(truth(f) - start)[0:2]) > 2.0
    # for another system: ignored
    before = f.ap.protocol.counters.manual_control
    f.send(M.MAVLink_manual_control_message(7, 1000, 0, 500, 0, 0))
    assert f.ap.protocol.counters.manual_control == before


def test_inject_failure_needs_sys_failure_en_and_sets_the_sim_fault(vehicle):
    f = Flight(vehicle)
    f.run(0.5)
    acks, _ = f.command(M.MAV_CMD_INJECT_FAILURE, M.FAILURE_UNIT_SENSOR_GPS, M.FAILURE_TYPE_OFF, 0)
    assert acks[0].result == M.MAV_RESULT_DENIED
    f.set_param("SYS_FAILURE_EN", 1)
    acks, _ = f.command(M.MAV_CMD_INJECT_FAILURE, M.FAILURE_UNIT_SENSOR_GPS, M.FAILURE_TYPE_OFF, 0)
    assert acks[0].result == M.MAV_RESULT_ACCEPTED and f.ap.params.get("SIM_GPS_FAIL") == 1
    acks, _ = f.command(M.MAV_CMD_INJECT_FAILURE, M.FAILURE_UNIT_SYSTEM_MOTOR, M.FAILURE_TYPE_OFF, 2)
    assert acks[0].result == M.MAV_RESULT_ACCEPTED and f.ap.params.get("SIM_ENGINE_FAIL") == 2
    acks, _ = f.command(M.MAV_CMD_INJECT_FAILURE, M.FAILURE_UNIT_SENSOR_GPS, M.FAILURE_TYPE_OK, 0)
    assert acks[0].result == M.MAV_RESULT_ACCEPTED and f.ap.params.get("SIM_GPS_FAIL") == 0
    acks, _ = f.command(M.MAV_CMD_INJECT_FAILURE, M.FAILURE_UNIT_SENSOR_BARO, M.FAILURE_TYPE_GARBAGE, 0)
    assert acks[0].result == M.MAV_RESULT_UNSUPPORTED


def test_gyro_calibration_re_estimates_the_bias_at_rest_and_reports_as_px4(vehicle):
    f = Flight(vehicle)
    f.run(2.5)
    imu = f.world.sensors.imu
    f.set_param("SIM_GYR_BIAS_Z", 0.05)  # a bias step after the power-up calibration: the fusion has not learnt it
    f.run(0.2)
    error_before = np.abs(imu.fusion_gyro_bias_estimate_rad_s - imu.gyro_bias_rad_s).max()
    acks, _ = f.command(M.MAV_CMD_PREFLIGHT_CALIBRATION, 1, 0, 0, 0, 0, 0, 0)
    assert acks[0].result == M.MAV_RESULT_ACCEPTED
    f.run_until(lambda: any("[cal] calibration done: gyro" in t for t in f.texts()), 5.0, "calibration done")
    texts = [t for t in f.texts() if t.startswith("[cal]")]
    assert texts[0] == "[cal] calibration started: 2 gyro" and "[cal] progress <50>" in texts
    error_after = np.abs(imu.fusion_gyro_bias_estimate_rad_s - imu.gyro_bias_rad_s).max()
    assert error_before > 0.04 and error_after < 0.005, (error_before, error_after)
    acks, _ = f.command(M.MAV_CMD_PREFLIGHT_CALIBRATION, 0, 0, 1, 0, 0, 0, 0)  # ground pressure: not simulated
    assert acks[0].result == M.MAV_RESULT_UNSUPPORTED


def test_global_position_is_not_reported_ok_before_arming_is_possible(vehicle):
    """MAVSDK's examples arm as soon as SYS_STATUS's GPS bit is healthy: it must not be before the estimator settled."""
    f = Flight(vehicle)
    f.run(1.0)
    assert f.ap.health.gps_fix and not f.ap.health.sensor_health() & M.MAV_SYS_STATUS_SENSOR_GPS
    assert "estimator not settled" in f.ap.preflight_problems()
    f.run(1.5)
    assert f.ap.health.sensor_health() & M.MAV_SYS_STATUS_SENSOR_GPS and not f.ap.preflight_problems()


def test_a_mission_with_mavsdks_camera_gimbal_and_delay_items_is_flown_and_the_camera_is_told(flight):
    """What MAVSDK's mission plugin uploads for a MissionItem's gimbal angle, camera action and loiter time."""
    f = flight
    p = truth(f) - f.ap.protocol.origin_m
    n, e, d = p[0], -p[1], -p[2]

    def item(seq, command, *params, frame=M.MAV_FRAME_MISSION, x=0, y=0, z=0.0):
        p4 = list(params) + [0.0] * (4 - len(params))
        return M.MAVLink_mission_item_int_message(*VEHICLE, seq, frame, command, 0, 1, *p4, x, y, z,
                                                  M.MAV_MISSION_TYPE_MISSION)  # fmt: skip

    def waypoint(seq, dn):
        return item(seq, M.MAV_CMD_NAV_WAYPOINT, 0, 0.5, 0, math.nan, frame=M.MAV_FRAME_LOCAL_NED,
                    x=int((n + dn) * 1e4), y=int(e * 1e4), z=d)  # fmt: skip

    gimbal_flags = M.GIMBAL_MANAGER_FLAGS_ROLL_LOCK | M.GIMBAL_MANAGER_FLAGS_PITCH_LOCK
    items = [
        waypoint(0, 2.0),
        item(1, M.MAV_CMD_DO_CHANGE_SPEED, 1, 1.0, -1, 0),
        item(2, M.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE, -2, -2, -1, -1),
        item(3, M.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, 20.0, 60.0, math.nan, math.nan, x=gimbal_flags),
        item(4, M.MAV_CMD_NAV_DELAY, 2.0, -1, -1, -1),
        item(5, M.MAV_CMD_IMAGE_START_CAPTURE, 0, 0, 1, 0),  # one photo
        waypoint(6, 4.0),
        item(7, M.MAV_CMD_VIDEO_START_CAPTURE, 0, 0),
        item(8, M.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE, -3, -3, -1, -1),
    ]
    assert upload(f, items, M.MAV_MISSION_TYPE_MISSION).type == M.MAV_MISSION_ACCEPTED
    assert upload(f, [item(0, M.MAV_CMD_NAV_DELAY, -1, 12, 0, 0)], M.MAV_MISSION_TYPE_MISSION).type == (
        M.MAV_MISSION_INVALID_PARAM1)  # a delay until 12:00 is not flown
    assert upload(f, items, M.MAV_MISSION_TYPE_MISSION).type == M.MAV_MISSION_ACCEPTED
    acks, texts = f.command(M.MAV_CMD_MISSION_START)
    assert acks[0].result == M.MAV_RESULT_ACCEPTED, texts
    out = f.run_until(lambda: f.ap.modes.mode == Mode.LOITER, 40.0, "the mission flown, then the hold")
    times, t = {}, 0.0  # each item reached, at the simulated time of the ATTITUDE before it (50 Hz)
    for m in out:
        if m.get_type() == "ATTITUDE":
            t = m.time_boot_ms / 1000.0
        elif m.get_type() == "MISSION_ITEM_REACHED":
            times[m.seq] = t
    assert sorted(times) == list(range(len(items)))
    assert 2.0 - 0.1 <= times[4] - times[3] <= 2.0 + 0.1  # the delay held where waypoint 0 left it, 2 s
    to_camera = [m for m in out if m.get_type() == "COMMAND_LONG" and m.target_component == M.MAV_COMP_ID_CAMERA]
    assert [(m.command, m.target_system, m.param3) for m in to_camera] == [
        (M.MAV_CMD_IMAGE_START_CAPTURE, f.ap.options.system_id, 1.0), (M.MAV_CMD_VIDEO_START_CAPTURE,
                                                                         f.ap.options.system_id, 0.0)]  # fmt: skip
    assert not any(m.get_type() == "COMMAND_LONG" and m.command in (M.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
                                                                    M.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE)
                   for m in out)  # no gimbal fitted: passed over, as PX4 without one  # fmt: skip
    assert math.dist(truth(f)[0:2], (p[0] + 4.0 + f.ap.protocol.origin_m[0], p[1] + f.ap.protocol.origin_m[1])) < 0.6


def test_heartbeat_base_mode_carries_px4s_mode_flags(flight):
    """PX4's get_mavlink_navigation_mode: AUTO/GUIDED/STABILIZE in the auto modes, MANUAL_INPUT in the stick ones."""
    f = flight
    custom, armed = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, M.MAV_MODE_FLAG_SAFETY_ARMED
    auto = M.MAV_MODE_FLAG_AUTO_ENABLED | M.MAV_MODE_FLAG_GUIDED_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED
    manual = M.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED
    f.run(1.1)
    assert f.ap.modes.mode == Mode.LOITER and f.last("HEARTBEAT").base_mode == custom | armed | auto
    for main, flags in ((3, manual | M.MAV_MODE_FLAG_GUIDED_ENABLED), (2, manual), (4, auto)):  # POSCTL, ALTCTL
        acks, texts = f.command(M.MAV_CMD_DO_SET_MODE, custom, main, 3 if main == 4 else 0)
        assert acks[0].result == M.MAV_RESULT_ACCEPTED, texts
        f.run(1.1)
        hb = f.last("HEARTBEAT")
        assert (hb.custom_mode >> 16 & 0xFF, hb.base_mode) == (main, custom | armed | flags)


def test_do_jump_repeats_its_legs_then_goes_on_and_a_jump_back_for_ever_loops(flight):
    """PX4's DO_JUMP (param1 target, param2 repeats); -1 for ever, as MAVProxy's ``wp loop`` writes it."""
    f = flight
    p = truth(f) - f.ap.protocol.origin_m
    n, e, d = p[0], -p[1], -p[2]

    def wp(seq, dn, de=0.0):
        return M.MAVLink_mission_item_int_message(*VEHICLE, seq, M.MAV_FRAME_LOCAL_NED, M.MAV_CMD_NAV_WAYPOINT, 0, 1,
                                                  0, 0.3, 0, math.nan, int((n + dn) * 1e4), int((e + de) * 1e4), d,
                                                  M.MAV_MISSION_TYPE_MISSION)  # fmt: skip

    def jump(seq, target, repeat):
        return M.MAVLink_mission_item_int_message(*VEHICLE, seq, M.MAV_FRAME_MISSION, M.MAV_CMD_DO_JUMP, 0, 1,
                                                  target, repeat, 0, 0, 0, 0, 0, M.MAV_MISSION_TYPE_MISSION)  # fmt: skip

    assert upload(f, [wp(0, 1.5), wp(1, 0.0), jump(2, 0, 2), wp(3, 0.0, 1.5)], M.MAV_MISSION_TYPE_MISSION).type == (
        M.MAV_MISSION_ACCEPTED)
    acks, texts = f.command(M.MAV_CMD_MISSION_START)
    assert acks[0].result == M.MAV_RESULT_ACCEPTED, texts
    out = f.run_until(lambda: f.ap.modes.mode == Mode.LOITER, 60.0, "the mission with its two jumps, then the hold")
    events = [("reached", m.seq) if m.get_type() == "MISSION_ITEM_REACHED" else ("current", m.seq)
              for m in out if m.get_type() in ("MISSION_ITEM_REACHED", "MISSION_CURRENT")]  # fmt: skip
    reached = [seq for kind, seq in events if kind == "reached"]
    assert reached == [0, 1, 0, 1, 0, 1, 2, 3]  # twice back, then the jump is passed over
    after_jumps = [events[k + 1] for k, ev in enumerate(events[:-1]) if ev == ("reached", 1)][:2]
    assert after_jumps == [("current", 0), ("current", 0)]  # MISSION_CURRENT says where it flies: item 0 again
    origin = f.ap.protocol.origin_m
    assert math.dist(truth(f)[0:2], (p[0] + origin[0], p[1] - 1.5 + origin[1])) < 0.5  # at item 3, 1.5 m east

    # for ever (MAVProxy's `wp loop`): round and round until the pilot takes over
    assert upload(f, [wp(0, 1.5), wp(1, 0.0), jump(2, 0, -1)], M.MAV_MISSION_TYPE_MISSION).type == (
        M.MAV_MISSION_ACCEPTED)
    f.command(M.MAV_CMD_MISSION_START)
    out = f.run(25.0)
    assert [m.seq for m in out if m.get_type() == "MISSION_ITEM_REACHED"].count(1) >= 3
    assert f.ap.modes.mode == Mode.MISSION

    # a jump forward is stored but refused, as PX4's feasibility check does
    assert upload(f, [wp(0, 1.5), jump(1, 2, 1), wp(2, 0.0)], M.MAV_MISSION_TYPE_MISSION).type == (
        M.MAV_MISSION_ACCEPTED)
    out = f.run(0.1)
    assert any("DO_JUMP at item 2 does not go back" in t for t in f.texts()[-3:]), f.texts()[-3:]
    acks, texts = f.command(M.MAV_CMD_MISSION_START)
    assert acks[0].result == M.MAV_RESULT_DENIED


def test_a_mission_loiter_unlim_holds_there_for_ever_never_reached_as_px4(flight):
    f = flight
    p = truth(f) - f.ap.protocol.origin_m
    n, e, d = p[0], -p[1], -p[2]
    item = M.MAVLink_mission_item_int_message(*VEHICLE, 0, M.MAV_FRAME_LOCAL_NED, M.MAV_CMD_NAV_LOITER_UNLIM, 0, 1,
                                              0, 0, 0, math.nan, int((n + 2.0) * 1e4), int(e * 1e4), d,
                                              M.MAV_MISSION_TYPE_MISSION)  # fmt: skip
    after = M.MAVLink_mission_item_int_message(*VEHICLE, 1, M.MAV_FRAME_LOCAL_NED, M.MAV_CMD_NAV_WAYPOINT, 0, 1,
                                               0, 0, 0, math.nan, int(n * 1e4), int(e * 1e4), d,
                                               M.MAV_MISSION_TYPE_MISSION)  # fmt: skip
    assert upload(f, [item, after], M.MAV_MISSION_TYPE_MISSION).type == M.MAV_MISSION_ACCEPTED
    f.command(M.MAV_CMD_MISSION_START)
    out = f.run(20.0)
    assert not [m for m in out if m.get_type() == "MISSION_ITEM_REACHED"]
    assert f.ap.modes.mode == Mode.MISSION and f.ap.modes.mission_index == 0
    assert math.dist(truth(f)[0:2], (p[0] + 2.0 + f.ap.protocol.origin_m[0], p[1] + f.ap.protocol.origin_m[1])) < 0.3


def test_do_set_cam_trigg_dist_takes_a_photo_every_metre_then_stops_as_px4s_camera_trigger(flight):
    f = flight
    p = truth(f) - f.ap.protocol.origin_m
    n, e, d = p[0], -p[1], -p[2]

    def item(seq, command, p1=0.0, p3=0.0, dn=None):
        frame = M.MAV_FRAME_MISSION if dn is None else M.MAV_FRAME_LOCAL_NED
        x, z = (0, 0.0) if dn is None else (int((n + dn) * 1e4), d)
        return M.MAVLink_mission_item_int_message(*VEHICLE, seq, frame, command, 0, 1, p1, 0.3 if dn is not None
                                                  else 0, p3, math.nan if dn is not None else 0, x,
                                                  int(e * 1e4) if dn is not None else 0, z,
                                                  M.MAV_MISSION_TYPE_MISSION)  # fmt: skip

    items = [item(0, M.MAV_CMD_DO_SET_CAM_TRIGG_DIST, 1.0, 1.0), item(1, M.MAV_CMD_NAV_WAYPOINT, dn=4.0),
             item(2, M.MAV_CMD_DO_SET_CAM_TRIGG_DIST, 0.0), item(3, M.MAV_CMD_NAV_WAYPOINT, dn=0.0)]  # fmt: skip
    assert upload(f, items, M.MAV_MISSION_TYPE_MISSION).type == M.MAV_MISSION_ACCEPTED
    f.command(M.MAV_CMD_MISSION_START)
    out = f.run_until(lambda: f.ap.modes.mode == Mode.LOITER, 40.0, "the two legs")
    photos = [m for m in out if m.get_type() == "COMMAND_LONG" and m.command == M.MAV_CMD_IMAGE_START_CAPTURE]
    triggers = [m for m in out if m.get_type() == "CAMERA_TRIGGER"]
    assert all(m.target_component == M.MAV_COMP_ID_CAMERA and m.param3 == 1 for m in photos)
    # one at once, then one at 1, 2, 3 and 4 m of the 4 m leg (the carrot brakes onto its end at MPC_ACC_HOR:
    # the vehicle is there, not 0.3 m short, when item 2 stops the trigger); none on the way back
    assert len(photos) == len(triggers) == 5
    assert [m.seq for m in triggers] == [0, 1, 2, 3, 4]
    assert not any(m.get_type() == "COMMAND_LONG" and m.command == M.MAV_CMD_DO_SET_CAM_TRIGG_DIST for m in out)


def test_do_set_home_moves_home_rtl_lands_there_and_arming_keeps_it_as_px4(flight):
    f = flight
    f.run(1.1)
    h = f.last("HOME_POSITION")
    lat = h.latitude / 1e7 + 3.0 / 111_320.0  # 3 m north of the old home, at its altitude (AMSL)
    # as QGroundControl sends it: COMMAND_INT (COMMAND_LONG's float32 latitude is 0.4 m coarse), AMSL
    replies = f.send(M.MAVLink_command_int_message(*VEHICLE, M.MAV_FRAME_GLOBAL, M.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0,
                                                   0, math.nan, round(lat * 1e7), h.longitude, h.altitude / 1e3))
    assert ack_of(f, replies, M.MAV_CMD_DO_SET_HOME).result == M.MAV_RESULT_ACCEPTED
    f.run(2.1)
    moved = f.last("HOME_POSITION")
    assert abs(moved.latitude - lat * 1e7) <= 1 and moved.longitude == h.longitude
    assert moved.altitude == pytest.approx(h.altitude, abs=1) and moved.x == pytest.approx(h.x + 3.0, abs=0.01)
    acks, texts = f.command(M.MAV_CMD_DO_SET_HOME, 0, 0, 0, math.nan, lat, h.longitude / 1e7, math.nan)
    assert acks[0].result == M.MAV_RESULT_DENIED and any("latitude, longitude and altitude" in t for t in texts)
    acks, _ = f.command(M.MAV_CMD_NAV_RETURN_TO_LAUNCH)
    assert acks[0].result == M.MAV_RESULT_ACCEPTED
    f.run_until(lambda: not f.ap.modes.armed, 60.0, "RTL to the new home, landed, disarmed")
    home_m = f.ap.modes.home_m
    assert math.dist(truth(f)[0:2], home_m[0:2]) < 0.3 and home_m[0] == pytest.approx(truth(f)[0], abs=0.3)
    f.run(2.1)  # the pre-arm checks again
    acks, texts = f.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert acks[0].result == M.MAV_RESULT_ACCEPTED, texts
    assert f.ap.modes.home_m == pytest.approx(home_m)  # a home set by hand stays when the vehicle arms
    acks, _ = f.command(M.MAV_CMD_DO_SET_HOME, 1)  # here
    assert acks[0].result == M.MAV_RESULT_ACCEPTED and f.ap.modes.home_m == pytest.approx(
        f.ap.modes.estimated_position())
