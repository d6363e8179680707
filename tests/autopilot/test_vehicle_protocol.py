"""`VehicleProtocol` inside a real `Autopilot`, sans IO: bytes in with `receive`, control samples with `step`.

The ground station is a separate pymavlink ``MAVLink`` object (its own
sequence numbers, its own parser), so every message crosses real MAVLink 2
bytes both ways; no sockets, no threads, simulated time only.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.flight.modes import Mode
from autopilot.autopilot import AutopilotOptions
from sim import frames
from tests.autopilot.flight import UINT16_MAX, VEHICLE, Flight, M, rc_override, texts_of

INT16_MAX = 32767
POSITION_ONLY = 0b110111111000
#: How near a position target counts as there (also MISSION_ITEM param2, the acceptance radius), m.
#: Generous: these tests are about the protocol, and with the IMU fusion gains of sim/vehicles/default.toml
#: at the time of writing (kp 0.2, ki 0.005) the attitude estimate keeps a ~2 deg bias for tens of seconds
#: after start, which holds the vehicle ~0.35 m off its position setpoint (NAV_ACC_RAD is 0.3 m).
ACCEPT_M = 0.6


class Ground(Flight):
    """`Flight` as the protocol tests drive it: no GCS heartbeat of its own, one ACK per command, and waits
    for messages rather than states (an intruder with another system id sends through ``sink``)."""

    def __init__(self, vehicle, position_sensor: bool = True, sysid: int = 255):
        super().__init__(vehicle, AutopilotOptions(position_sensor=position_sensor), heartbeat=False, sysid=sysid)
        self.sink = self.mav.file

    def command(self, command: int, *params: float, mav=None):
        """COMMAND_LONG; (its one ACK, the STATUSTEXTs) of the immediate replies."""
        acks, texts = super().command(command, *params, mav=mav)
        assert len(acks) == 1, (acks, texts)
        return acks[0], texts

    def run_until(self, pred, max_s: float, what: str = "") -> list:
        """Step until ``pred(msg)`` holds for a message; all messages up to then."""
        out = []
        for _ in range(int(max_s * self.ap.rate_hz)):
            msgs = self.step()
            out += msgs
            if any(pred(m) for m in msgs):
                return out
        raise AssertionError(f"not within {max_s} s simulated: {what}; texts {texts_of(self.log)[-10:]}")

    def settle_and_arm(self) -> None:
        self.run(2.1)  # the estimator's start-up (pre-arm check)
        ack, texts = self.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert ack.result == M.MAV_RESULT_ACCEPTED, texts

    def take_off(self) -> None:
        self.settle_and_arm()
        ack, _ = self.command(M.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 7)
        assert ack.result == M.MAV_RESULT_ACCEPTED
        self.run_until(lambda m: m.get_type() == "STATUSTEXT" and "Takeoff complete" in m.text, 15, "takeoff")

    def next_heartbeat(self):
        """The next HEARTBEAT (1 Hz)."""
        msgs = self.run_until(lambda m: m.get_type() == "HEARTBEAT", 1.5, "HEARTBEAT")
        return msgs[-1] if msgs[-1].get_type() == "HEARTBEAT" else self.last("HEARTBEAT")


@pytest.fixture
def ground(vehicle) -> Ground:
    return Ground(vehicle)


# ---------------------------------------------------------------------- arming
def test_arming_waits_for_the_estimator_to_settle(ground):
    ground.run(0.5)
    ack, texts = ground.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert ack.result == M.MAV_RESULT_DENIED
    assert any("estimator not settled" in t for t in texts), texts
    status = ground.last("SYS_STATUS")
    assert not status.onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK
    ground.run(1.7)
    assert ground.last("SYS_STATUS").onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK
    ack, texts = ground.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert ack.result == M.MAV_RESULT_ACCEPTED, texts
    ack, _ = ground.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)  # again: idempotent
    assert ack.result == M.MAV_RESULT_ACCEPTED


# ---------------------------------------------------------------------- RC override and manual control
def test_rc_override_from_any_system_by_default_and_only_mav_gcs_sysid_when_set(ground, vehicle):
    """PX4 checks only the target; MAVSDK sends as system 245. MAV_GCS_SYSID N > 0 admits system N only."""
    mavsdk_like = M.MAVLink(ground.sink, 245, 190)
    ground.send(rc_override(1600, 1400, 1700, 1500), mavsdk_like)
    assert ground.ap.protocol.counters.rc_override == 1 and ground.ap.protocol.counters.rc_refused_sysid == 0
    assert ground.ap.protocol.sticks_us[:4] == (1600, 1400, 1700, 1500)
    assert ground.ap.modes.sticks_active
    assert ground.ap.params.set("MAV_GCS_SYSID", 255).accepted
    intruder = M.MAVLink(ground.sink, 42, 190)
    assert ground.send(rc_override(1500, 1500, 1500, 1500), intruder) == []
    assert ground.ap.protocol.counters.rc_refused_sysid == 1
    assert ground.ap.protocol.counters.rc_override == 1
    assert ground.ap.protocol.sticks_us[:4] == (1600, 1400, 1700, 1500)
    ground.send(rc_override(1550, 1400, 1700, 1500))  # system 255
    assert ground.ap.protocol.counters.rc_override == 2


def test_rc_override_zero_releases_uint16_max_ignores(ground):
    p = ground.ap.protocol
    ground.send(rc_override(1600, 1400, 1700, 1550, 1200))
    assert p.sticks_us[:5] == (1600, 1400, 1700, 1550, 1200)
    ground.send(rc_override(UINT16_MAX, 1450))  # ch1 unchanged, ch2 new, 3-8 unchanged
    assert p.sticks_us[:5] == (1600, 1450, 1700, 1550, 1200)
    ground.send(rc_override(0, UINT16_MAX, UINT16_MAX, UINT16_MAX, 0))  # ch1 and ch5 released
    assert p.sticks_us[:5] == (0, 1450, 1700, 1550, 0)
    # channels 9-18: 0 and UINT16_MAX ignore, UINT16_MAX - 1 releases
    ch = [UINT16_MAX] * 8 + [1300] + [0] * 9
    ground.send(M.MAVLink_rc_channels_override_message(*VEHICLE, *ch))
    assert p.sticks_us[8] == 1300
    ch[8] = 0
    ground.send(M.MAVLink_rc_channels_override_message(*VEHICLE, *ch))
    ch[8] = UINT16_MAX
    ground.send(M.MAVLink_rc_channels_override_message(*VEHICLE, *ch))
    assert p.sticks_us[8] == 1300
    ch[8] = UINT16_MAX - 1
    ground.send(M.MAVLink_rc_channels_override_message(*VEHICLE, *ch))
    assert p.sticks_us[8] == 0
    # the sticks are what RC_CHANNELS reports
    ground.run(0.3)
    rc = ground.last("RC_CHANNELS")
    assert (rc.chan1_raw, rc.chan2_raw, rc.chan3_raw, rc.chan4_raw, rc.chan5_raw) == (0, 1450, 1700, 1550, 0)
    # all four sticks released: no RC input any more
    assert ground.ap.modes.sticks_active
    ground.send(rc_override(0, 0, 0, 0))
    assert not ground.ap.modes.sticks_active


def test_rc_override_times_out(ground):
    ground.send(rc_override(1500, 1500, 1500, 1500))
    assert ground.ap.modes.sticks_active
    ground.run(ground.ap.modes.config.rc_timeout_s + 0.1)
    assert not ground.ap.modes.sticks_active


def test_manual_control_gives_rc_input_for_manual_mode(ground):
    ground.run(2.1)
    ack, _ = ground.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 1)  # PX4 MANUAL
    assert ack.result == M.MAV_RESULT_ACCEPTED
    assert ground.next_heartbeat().custom_mode == 1 << 16
    ack, texts = ground.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert ack.result == M.MAV_RESULT_DENIED and any("RC input" in t for t in texts), texts
    # MANUAL_CONTROL for another vehicle: ignored, counted (PX4 checks the target only)
    ground.send(M.MAVLink_manual_control_message(7, 0, 0, 500, 0, 0))
    assert ground.ap.protocol.counters.rc_refused_sysid == 1 and not ground.ap.modes.sticks_active
    # from any system (MAVSDK's 245): x pitch, y roll, z throttle (0..1000), r yaw; INT16_MAX = axis invalid
    ground.send(M.MAVLink_manual_control_message(1, 200, -400, 300, INT16_MAX, 0), M.MAVLink(ground.sink, 245, 190))
    assert ground.ap.protocol.counters.manual_control == 1
    sticks = ground.ap.modes._sticks
    assert (sticks.pitch, sticks.roll, sticks.throttle, sticks.yaw) == pytest.approx((0.2, -0.4, 0.3, 0.0))
    ack, texts = ground.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert ack.result == M.MAV_RESULT_ACCEPTED, texts


# ---------------------------------------------------------------------- offboard setpoints
def test_non_finite_setpoint_refused_with_statustext(ground):
    nan = math.nan
    replies = ground.send(M.MAVLink_set_position_target_local_ned_message(
        0, *VEHICLE, M.MAV_FRAME_LOCAL_NED, POSITION_ONLY, nan, 0.0, -2.0, 0, 0, 0, 0, 0, 0, 0, 0))  # fmt: skip
    texts = texts_of(replies)
    assert any("non-finite" in t for t in texts), texts
    assert ground.ap.protocol.counters.setpoints_refused == 1
    assert not ground.ap.modes.offboard_active
    # NaN in a field the type mask ignores is fine
    replies = ground.send(M.MAVLink_set_position_target_local_ned_message(
        0, *VEHICLE, M.MAV_FRAME_LOCAL_NED, POSITION_ONLY, 1.0, 0.0, -2.0, nan, nan, nan, nan, nan, nan, nan, nan))  # fmt: skip
    assert replies == []
    assert ground.ap.protocol.counters.setpoints == 1
    assert ground.ap.modes.offboard_active
    # attitude targets too
    replies = ground.send(M.MAVLink_set_attitude_target_message(0, *VEHICLE, 0, [nan, 0, 0, 0], 0, 0, 0, 0.5))
    assert any("quaternion" in t for t in texts_of(replies)), replies
    assert ground.ap.protocol.counters.setpoints_refused == 2


# ---------------------------------------------------------------------- DO_REPOSITION
def test_command_int_do_reposition_flies_to_lat_lon(ground):
    ground.take_off()
    lat0, lon0, alt0 = ground.ap.options.home
    lat, lon, _ = frames.ned_to_geodetic(2.0, 1.0, 0.0, lat0, lon0, alt0)  # 2 m north, 1 m east of the origin
    msg = M.MAVLink_command_int_message(*VEHICLE, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_DO_REPOSITION, 0, 0,
                                        -1, 0, 0, math.nan, int(round(lat * 1e7)), int(round(lon * 1e7)), 3.0)  # fmt: skip
    replies = ground.send(msg)
    acks = [m for m in replies if m.get_type() == "COMMAND_ACK"]
    assert len(acks) == 1 and acks[0].result == M.MAV_RESULT_ACCEPTED, replies
    assert acks[0].command == M.MAV_CMD_DO_REPOSITION

    def settled_there(m):  # (the position loop overshoots a 2 m move by ~0.7 m and rings: wait it out)
        return (m.get_type() == "LOCAL_POSITION_NED" and math.dist((m.x, m.y, m.z), (2.0, 1.0, -3.0)) < ACCEPT_M
                and math.hypot(m.vx, m.vy, m.vz) < 0.1)  # fmt: skip

    ground.run_until(settled_there, 20, "settled at the reposition target")
    ground.run(0.1)
    local, gp = ground.last("LOCAL_POSITION_NED"), ground.last("GLOBAL_POSITION_INT")
    n, e, d = frames.geodetic_to_ned(gp.lat / 1e7, gp.lon / 1e7, gp.alt / 1e3, lat0, lon0, alt0)
    assert (n, e, d) == pytest.approx((local.x, local.y, local.z), abs=0.03)  # one position, two frames
    north, east, _ = frames.geodetic_to_ned(lat, lon, alt0, lat0, lon0, alt0)
    assert math.hypot(n - north, e - east) < ACCEPT_M  # GLOBAL_POSITION_INT near the commanded lat/lon
    assert gp.relative_alt == pytest.approx(3000, abs=150)
    assert ground.ap.modes.mode == Mode.LOITER
    # latitude without longitude: refused
    bad = M.MAVLink_command_int_message(*VEHICLE, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_DO_REPOSITION, 0, 0,
                                        -1, 0, 0, math.nan, int(round(lat * 1e7)), 0x7FFFFFFF, 3.0)  # fmt: skip
    replies = ground.send(bad)
    assert [m.result for m in replies if m.get_type() == "COMMAND_ACK"] == [M.MAV_RESULT_DENIED]
    assert any(m.get_type() == "STATUSTEXT" for m in replies)


# ---------------------------------------------------------------------- missions
MISSION = [  # LOCAL_NED (x, y metres; z down): take off to 1.5 m, two waypoints
    (M.MAV_CMD_NAV_TAKEOFF, 0.0, 0.0, -1.5),
    (M.MAV_CMD_NAV_WAYPOINT, 1.0, 0.0, -1.5),
    (M.MAV_CMD_NAV_WAYPOINT, 1.0, 1.0, -2.0),
]


def upload(ground: Ground, items=MISSION) -> None:
    replies = ground.send(M.MAVLink_mission_count_message(*VEHICLE, len(items), M.MAV_MISSION_TYPE_MISSION))
    for seq, (command, x, y, z) in enumerate(items):
        (request,) = [m for m in replies if m.get_type() == "MISSION_REQUEST_INT"]
        assert request.seq == seq
        replies = ground.send(M.MAVLink_mission_item_int_message(
            *VEHICLE, seq, M.MAV_FRAME_LOCAL_NED, command, 0, 1, 0, ACCEPT_M, 0, math.nan, int(round(x * 1e4)),
            int(round(y * 1e4)), z, M.MAV_MISSION_TYPE_MISSION))  # fmt: skip
    (ack,) = [m for m in replies if m.get_type() == "MISSION_ACK"]
    assert ack.type == M.MAV_MISSION_ACCEPTED


def fly_mission(ground: Ground, max_s: float = 25.0) -> list:
    """Step until the mission finishes; the messages of the flight."""
    return ground.run_until(lambda m: m.get_type() == "STATUSTEXT" and "Mission finished" in m.text, max_s,
                            "mission finished")  # fmt: skip


def check_flown(ground: Ground, since: int) -> None:
    """The mission flown, judged by what the vehicle sent since ``ground.log[since]``."""
    fly_mission(ground)
    msgs = ground.log[since:]
    reached = [m.seq for m in msgs if m.get_type() == "MISSION_ITEM_REACHED"]
    assert reached == [0, 1, 2]
    currents = [m.seq for m in msgs if m.get_type() == "MISSION_CURRENT"]
    assert currents[0] == 0 and currents[-1] == 2, currents
    assert sorted(currents) == currents and {0, 1, 2} <= set(currents)  # in order, never back
    # each item reached where it is
    local = [m for m in msgs if m.get_type() == "LOCAL_POSITION_NED"]
    pos = local[-1]
    assert math.dist((pos.x, pos.y, pos.z), MISSION[-1][1:]) < ACCEPT_M + 0.1
    ground.run_until(lambda m: m.get_type() == "MISSION_CURRENT", 1.5, "MISSION_CURRENT")
    assert ground.last("MISSION_CURRENT").mission_state == M.MISSION_STATE_COMPLETE
    assert ground.ap.modes.mode == Mode.LOITER  # holding after the last item


def test_mission_upload_start_reached_in_order(ground):
    upload(ground)
    ground.run(0.1)
    assert ground.last("MISSION_CURRENT").total == len(MISSION)
    assert ground.last("MISSION_CURRENT").mission_state == M.MISSION_STATE_NOT_STARTED
    ground.settle_and_arm()
    since = len(ground.log)
    ack, texts = ground.command(M.MAV_CMD_MISSION_START, 0, 0)
    assert ack.result == M.MAV_RESULT_ACCEPTED, texts
    assert ground.next_heartbeat().custom_mode == (4 << 16) | (4 << 24)  # AUTO/MISSION
    assert ground.last("MISSION_CURRENT").mission_state == M.MISSION_STATE_ACTIVE
    check_flown(ground, since)


def test_mavsdk_mission_start_via_do_set_mode(ground):
    upload(ground)
    ground.settle_and_arm()
    since = len(ground.log)
    ack, texts = ground.command(M.MAV_CMD_DO_SET_MODE, 129, 4, 4)  # MAVSDK: custom | safety armed, AUTO, MISSION
    assert ack.result == M.MAV_RESULT_ACCEPTED, texts
    assert ground.next_heartbeat().custom_mode == (4 << 16) | (4 << 24)
    check_flown(ground, since)


def test_mission_start_refused_without_position_sensor(vehicle):
    ground = Ground(vehicle, position_sensor=False)
    upload(ground)
    ground.settle_and_arm()
    ack, texts = ground.command(M.MAV_CMD_MISSION_START, 0, 0)
    assert ack.result == M.MAV_RESULT_DENIED and any("position sensor" in t for t in texts), texts


def test_outputs_are_valid_frames_from_the_autopilot(ground):
    msgs = ground.run(1.5)
    assert msgs and all((m.get_srcSystem(), m.get_srcComponent()) == VEHICLE for m in msgs)
    kinds = {m.get_type() for m in msgs}
    assert {"HEARTBEAT", "SYS_STATUS", "ATTITUDE", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT",
            "EXTENDED_SYS_STATE", "MISSION_CURRENT"} <= kinds  # fmt: skip
    assert "RADIO_STATUS" not in kinds  # no radio emulated: nothing to report
    seqs = [m.get_seq() for m in msgs]
    assert all((b - a) % 256 == 1 for a, b in zip(seqs, seqs[1:], strict=False))
    assert np.isfinite([m.roll for m in msgs if m.get_type() == "ATTITUDE"]).all()


def test_disarm_in_flight_needs_the_force_magic(ground):
    ground.take_off()
    ack, texts = ground.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0)
    assert ack.result == M.MAV_RESULT_DENIED and any("flying" in t for t in texts), texts
    ack, texts = ground.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 12345)  # not the magic number
    assert ack.result == M.MAV_RESULT_DENIED
    ack, _ = ground.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    hb = ground.next_heartbeat()
    assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    assert "Disarmed in flight" in ground.texts()
    # it falls; on the ground it says so
    ground.run_until(lambda m: m.get_type() == "EXTENDED_SYS_STATE" and m.landed_state == M.MAV_LANDED_STATE_ON_GROUND,
                     5, "ON_GROUND after the fall")  # fmt: skip


# ---------------------------------------------------------------------- offboard flight, requests, RTL
def test_offboard_velocity_and_attitude_targets(ground):
    ground.take_off()
    ground.run(2.0)  # settled after the 3 m/s climb's stop
    start = ground.last("LOCAL_POSITION_NED")
    velocity_only = 0b110111000111  # type_mask: velocity given; position, accel, yaw, yaw rate ignored
    north = M.MAVLink_set_position_target_local_ned_message(0, *VEHICLE, M.MAV_FRAME_LOCAL_NED, velocity_only,
                                                            0, 0, 0, 0.5, 0, 0, 0, 0, 0, 0, 0)  # fmt: skip
    assert ground.send(north) == []
    ack, texts = ground.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6)
    assert ack.result == M.MAV_RESULT_ACCEPTED, texts
    for _ in range(30):  # 3 s of setpoints at 10 Hz
        ground.send(north)
        ground.run(0.1)
    pos = ground.last("LOCAL_POSITION_NED")
    assert pos.vx == pytest.approx(0.5, abs=0.15)
    assert pos.x - start.x == pytest.approx(1.25, abs=0.4)  # 3 s at 0.5 m/s, less the acceleration
    assert pos.z == pytest.approx(start.z, abs=0.15)  # vz 0: the altitude is kept
    # an attitude target: 10 deg roll right (MAVLink NED/FRD quaternion), hover thrust
    roll = math.radians(10.0)
    q = [math.cos(roll / 2), math.sin(roll / 2), 0.0, 0.0]
    tilt = M.MAVLink_set_attitude_target_message(0, *VEHICLE, 0b00000111, q, 0, 0, 0, 0.5)  # body rates ignored
    for _ in range(5):
        assert ground.send(tilt) == []
        ground.run(0.1)
    assert ground.ap.modes.mode == Mode.OFFBOARD
    assert ground.last("ATTITUDE").roll == pytest.approx(roll, abs=math.radians(3))
    assert ground.last("LOCAL_POSITION_NED").vy > 0.1  # rolled right: accelerating east
    # the stream stops: OFFBOARD gives up and holds
    ground.run(ground.ap.modes.config.offboard_timeout_s + 0.2)
    assert ground.ap.modes.mode == Mode.LOITER
    assert any("Offboard setpoints lost" in t for t in ground.texts())


def test_request_message_and_message_interval(ground):
    ground.run(0.2)
    ack, _ = ground.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_HOME_POSITION)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    home = [m for m in ground.step(1) if m.get_type() == "HOME_POSITION"]
    assert len(home) == 1 and home[0].latitude == round(ground.ap.options.home[0] * 1e7)
    # not streamed by default, but available on request
    ack, _ = ground.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_SYSTEM_TIME)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    assert [m.get_type() for m in ground.step(1) if m.get_type() == "SYSTEM_TIME"] == ["SYSTEM_TIME"]
    # no radio is emulated: RADIO_STATUS is not promised
    ack, _ = ground.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_RADIO_STATUS)
    assert ack.result == M.MAV_RESULT_DENIED
    # a message the autopilot does not produce at all
    ack, _ = ground.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_WIND_COV)
    assert ack.result == M.MAV_RESULT_DENIED
    # the interval, asked and changed
    replies = ground.send(M.MAVLink_command_long_message(*VEHICLE, M.MAV_CMD_GET_MESSAGE_INTERVAL, 0,
                                                         M.MAVLINK_MSG_ID_ATTITUDE, 0, 0, 0, 0, 0, 0))  # fmt: skip
    (interval,) = [m for m in replies if m.get_type() == "MESSAGE_INTERVAL"]
    assert interval.interval_us == 20_000  # 50 Hz
    ack, _ = ground.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, -1)  # off
    assert ack.result == M.MAV_RESULT_ACCEPTED
    assert not [m for m in ground.run(0.5) if m.get_type() == "ATTITUDE"]


def test_highres_imu_asked_faster_than_the_imu_sends_each_sample_once_stamped_with_its_own_time(ground, vehicle):
    # MAVSDK's telemetry.set_rate_imu(200) (MAVSDK-Python's highres_imu.py) on the 100 Hz IMU: as PX4's stream,
    # which sends on a new sample only, every message is a new sample, its time_usec the sample's
    imu_hz = vehicle.sensors.imu.rate_hz
    ground.run(0.5)
    ack, _ = ground.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_HIGHRES_IMU, 5_000)  # 200 Hz
    assert ack.result == M.MAV_RESULT_ACCEPTED
    ground.run(0.2)
    imu = [m for m in ground.run(2.0) if m.get_type() == "HIGHRES_IMU"]
    stamps = [m.time_usec for m in imu]
    assert len(set(stamps)) == len(stamps) and stamps == sorted(stamps)  # no sample twice
    assert len(imu) == pytest.approx(2.0 * imu_hz, abs=2)  # every sample, at the IMU's rate
    assert set(np.diff(stamps)) == {round(1e6 / imu_hz)}  # stamped at the sample, on the IMU's own clock
    assert ground.ap.time_s * 1e6 - stamps[-1] <= 1e6 / imu_hz + 5_000  # the newest sample, at the next 5 ms slot


def test_return_to_launch_and_change_speed(ground):
    # NAV_ACC_RAD: RTL's return leg ends within it of home (generous: see ACCEPT_M)
    replies = ground.send(M.MAVLink_param_set_message(*VEHICLE, b"NAV_ACC_RAD", ACCEPT_M, M.MAV_PARAM_TYPE_REAL32))
    assert [m.param_value for m in replies if m.get_type() == "PARAM_VALUE"] == [pytest.approx(ACCEPT_M)]
    assert ground.ap.modes.config.acceptance_radius_m == pytest.approx(ACCEPT_M)
    ground.take_off()
    ack, _ = ground.command(M.MAV_CMD_DO_CHANGE_SPEED, 1, 1.5, -1)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    assert ground.ap.modes.cruise_speed_m_s == 1.5
    ack, texts = ground.command(M.MAV_CMD_DO_CHANGE_SPEED, 1, 99.0, -1)
    assert ack.result == M.MAV_RESULT_DENIED and texts
    ack, _ = ground.command(M.MAV_CMD_NAV_RETURN_TO_LAUNCH)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    ack, _ = ground.command(M.MAV_CMD_NAV_RETURN_TO_LAUNCH)  # again: idempotent
    assert ack.result == M.MAV_RESULT_ACCEPTED
    hb = ground.next_heartbeat()
    assert hb.custom_mode == (4 << 16) | (5 << 24)  # AUTO/RTL
    # climbs to RTL_RETURN_ALT (5 m), comes back (it is home already), lands and disarms
    ground.run_until(lambda m: m.get_type() == "GLOBAL_POSITION_INT" and m.relative_alt > 4800, 10, "RTL climb")
    ground.run_until(lambda m: m.get_type() == "HEARTBEAT" and not m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED, 20,
                     "disarmed after RTL")  # fmt: skip
    assert "Disarmed after landing" in ground.texts()


def test_generic_identity_keeps_the_px4_mode_layout():
    from autopilot.wire._dialect import mavlink as mav
    from autopilot.autopilot import AutopilotOptions
    from autopilot.sitl.simulated_vehicle import SimulatedVehicle
    from sim.params import load_vehicle

    ap = SimulatedVehicle(load_vehicle("default"), AutopilotOptions(identity="generic"))
    decoder = mav.MAVLink(None)
    decoder.robust_parsing = True
    beats = []
    for _ in range(600):
        for data in ap.step():
            for m in decoder.parse_buffer(data) or ():
                if m.get_type() == "HEARTBEAT":
                    beats.append(m)
    assert beats and all(b.autopilot == mav.MAV_AUTOPILOT_GENERIC for b in beats)
    assert beats[0].custom_mode == (2 << 16)  # ALTCTL in PX4's layout (no position sensor)


def test_sdre_options_are_parameters_and_rebuild_the_controller():
    from autopilot.control.sdre import SdreController
    from autopilot.autopilot import AutopilotOptions
    from autopilot.sitl.simulated_vehicle import SimulatedVehicle
    from sim.params import load_vehicle

    sim = SimulatedVehicle(load_vehicle("default"), AutopilotOptions(controller="sdre"))
    ap = sim.autopilot
    before = ap.onboard.controller
    assert isinstance(before, SdreController) and before.q_of_x is None
    assert ap.params.set("SDRE_TILT_Q", 1).accepted
    after = ap.onboard.controller
    assert after is not before and after.q_of_x is not None  # the tilt-scheduled Q(x) hook
    assert ap.params.set("SDRE_FACTOR", 1).accepted
    assert ap.onboard.controller.factorization == "wrench"
    assert not ap.params.set("SDRE_FACTOR", 2).accepted  # out of range
    for _ in range(50):
        sim.step()  # and it keeps flying the loop
