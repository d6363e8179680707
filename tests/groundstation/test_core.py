"""The ground station's sans-IO core, without sockets: telemetry, link health, events, and the transactions.

The vehicle side is the autopilot's own protocol pieces (MissionServer,
ParamProtocol, CommandDispatcher) behind a seeded lossy channel that moves
encoded bytes in simulated time, so retries and timeouts are exercised
deterministically and fast.
"""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from autopilot.wire._dialect import mavlink as M
from autopilot.wire.codec import Codec
from autopilot.mavlink.commands import CommandDispatcher, CommandResult
from autopilot.mavlink.missions import MissionServer, basic_item_validator
from autopilot.mavlink.params import ParamProtocol
from autopilot.mavlink.util import statustext
from autopilot.parameters import make_store
from groundstation.core import ClientCore
from groundstation.errors import CommandError, CommandTimeout, MissionError, MissionTimeout, ParamError
from groundstation.missions import Mission, MissionItem, as_transmitted
from groundstation.modes import mode_name, set_mode_params
from groundstation.params import decode_param_value, param_set_message
from groundstation.transactions import (
    CommandTransaction,
    MissionClear,
    MissionDownload,
    MissionUpload,
    ParamList,
    ParamRead,
    ParamSet,
)

VEHICLE = (1, 1)
PX4_POSCTL = 3 << 16


def heartbeat(custom_mode=PX4_POSCTL, armed=False, autopilot=M.MAV_AUTOPILOT_PX4):
    base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (M.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
    return M.MAVLink_heartbeat_message(M.MAV_TYPE_QUADROTOR, autopilot, base, custom_mode, M.MAV_STATE_STANDBY, 3)


class FakeVehicle:
    """The autopilot's protocol pieces, sans IO, with a codec: bytes in, bytes out."""

    def __init__(self):
        self.codec = Codec(*VEHICLE)
        self.missions = MissionServer(*VEHICLE, item_validator=basic_item_validator)
        self.store = make_store()
        self.params = ParamProtocol(self.store, *VEHICLE)
        self.commands = CommandDispatcher(*VEHICLE)
        self.commands_seen: list = []
        self.commands.register(M.MAV_CMD_COMPONENT_ARM_DISARM, self._arm)
        self.commands.register(M.MAV_CMD_REQUEST_MESSAGE, lambda c, t: CommandResult.accepted())
        self.next_heartbeat = 0.0

    def _arm(self, cmd, now_s):
        self.commands_seen.append(cmd)
        if cmd.param2 == 21196:
            return CommandResult.accepted()
        return CommandResult.denied("Arming denied: not ready")

    def receive(self, data: bytes, now_s: float) -> list[bytes]:
        out = []
        for msg in self.codec.decode(data):
            kind = msg.get_type()
            if kind in MissionServer.MESSAGE_TYPES:
                replies = self.missions.handle(msg, now_s)
            elif kind in ParamProtocol.MESSAGE_TYPES:
                replies = self.params.handle(msg, now_s)
            elif kind in CommandDispatcher.MESSAGE_TYPES:
                replies = self.commands.handle(msg, now_s)
            else:
                replies = []
            out += [self.codec.encode(r) for r in replies]
        return out

    def tick(self, now_s: float) -> list[bytes]:
        msgs = self.missions.tick(now_s)
        if now_s >= self.next_heartbeat:
            msgs.append(heartbeat())
            self.next_heartbeat = now_s + 1.0
        return [self.codec.encode(m) for m in msgs]


class LossyChannel:
    """Both directions: each datagram lost with probability ``loss``, else delivered after ``latency_s``."""

    def __init__(self, loss: float, latency_s: float, rng: np.random.Generator):
        self.loss, self.latency_s, self.rng = loss, latency_s, rng
        self.in_flight: list[tuple[float, str, bytes]] = []
        self.sent = {"up": 0, "down": 0}
        self.lost = {"up": 0, "down": 0}

    def send(self, direction: str, data: bytes, now_s: float) -> None:
        self.sent[direction] += 1
        if self.rng.random() < self.loss:
            self.lost[direction] += 1
            return
        self.in_flight.append((now_s + self.latency_s, direction, data))

    def due(self, now_s: float):
        ready = [p for p in self.in_flight if p[0] <= now_s]
        self.in_flight = [p for p in self.in_flight if p[0] > now_s]
        return ready


def run(core: ClientCore, vehicle: FakeVehicle, transaction, *, loss=0.0, latency_s=0.005, seed=0, limit_s=120.0,
        dt=0.01):  # fmt: skip
    """Run ``transaction`` to its end in simulated time; returns (transaction, channel, time taken)."""
    channel = LossyChannel(loss, latency_s, np.random.default_rng(seed))
    now = 0.0
    for d in vehicle.tick(now):
        for m in core.receive(d, now):  # the vehicle is known (and has our heartbeat)
            channel.send("up", core.encode(m), now)
    for m in core.submit(transaction, now):
        channel.send("up", core.encode(m), now)
    while not transaction.done:
        now += dt
        assert now < limit_s, f"{transaction.label} did not finish in {limit_s} s of simulated time"
        for _, direction, data in channel.due(now):
            if direction == "up":
                for reply in vehicle.receive(data, now):
                    channel.send("down", reply, now)
            else:
                for m in core.receive(data, now):
                    channel.send("up", core.encode(m), now)
        for d in vehicle.tick(now):
            channel.send("down", d, now)
        for m in core.tick(now):
            channel.send("up", core.encode(m), now)
    return transaction, channel, now


def mission_items(n: int) -> list:
    items = [MissionItem(M.MAV_CMD_NAV_TAKEOFF, M.MAV_FRAME_LOCAL_NED, 0, 0, 0, math.nan, 0, 0, -3)]
    for i in range(1, n):
        items.append(MissionItem(M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 0.5 * (i % 3), 0.4, 0,
                                 math.nan, 47.3977 + i * 1e-5, 8.5455 - i * 2e-5, 3 + (i % 4)))  # fmt: skip
    return [it.to_mission_item_int(seq, *VEHICLE) for seq, it in enumerate(items)]


@pytest.fixture
def core():
    return ClientCore()


# ---------------------------------------------------------------------- discovery, telemetry, link health
def test_first_vehicle_heartbeat_is_adopted_and_gcs_and_own_echo_ignored(core):
    gcs = Codec(254, 190)
    core.receive(gcs.encode(M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 4, 3)), 0.0)
    assert core.vehicle is None and core.other_traffic == 1
    me = Codec(255, 190)
    core.receive(me.encode(heartbeat()), 0.0)
    assert core.vehicle is None
    v = Codec(7, 1)
    core.receive(v.encode(heartbeat(PX4_POSCTL, armed=True)), 0.5)
    assert core.vehicle == (7, 1)
    s = core.state
    assert s.mode == "POSCTL" and s.armed and s.link.connected
    assert [e.text for e in core.events] == ["Vehicle 7/1 found"]


def test_our_heartbeat_goes_out_when_the_vehicle_is_found_before_any_command(core):
    """Issue 13: a listening client's first-tick HEARTBEAT has nowhere to go; the vehicle must hear one at once.

    Otherwise the first command (the arm of ``quad-mission run``) reaches a
    vehicle that still counts its GCS link as lost.
    """
    core.tick(0.0)  # the first tick's heartbeat (sent nowhere by a socket that has no peer yet)
    replies = core.receive(Codec(1, 1).encode(heartbeat()), 0.3)
    assert [m.get_type() for m in replies] == ["HEARTBEAT"] and replies[0].type == M.MAV_TYPE_GCS
    assert not [m for m in core.tick(0.35) if m.get_type() == "HEARTBEAT"]  # 1 Hz from the one just sent
    assert [m.get_type() for m in core.tick(1.31) if m.get_type() == "HEARTBEAT"] == ["HEARTBEAT"]
    assert not [m for m in core.receive(Codec(1, 1).encode(heartbeat()), 1.4) if m.get_type() == "HEARTBEAT"]


def test_target_system_picks_the_vehicle():
    core = ClientCore(target_system=2)
    core.receive(Codec(1, 1).encode(heartbeat()), 0.0)
    assert core.vehicle is None
    core.receive(Codec(2, 1).encode(heartbeat()), 0.0)
    assert core.vehicle == (2, 1)


def test_telemetry_records_in_si_units(core):
    v = Codec(*VEHICLE)
    feed = [
        heartbeat((4 << 16) | (4 << 24), armed=True),
        M.MAVLink_attitude_message(1500, 0.1, -0.2, 1.5, 0.01, 0.02, 0.03),
        M.MAVLink_local_position_ned_message(1500, 1.0, 2.0, -3.0, 0.1, 0.2, -0.3),
        M.MAVLink_global_position_int_message(1500, 473977420, 85455940, 491000, 3000, 10, 20, -30, 9000),
        M.MAVLink_home_position_message(473977420, 85455940, 488000, 0.0, 0.0, 0.0, [1, 0, 0, 0], 0, 0, 0, 0),
        M.MAVLink_distance_sensor_message(1500, 2, 400, 305, M.MAV_DISTANCE_SENSOR_ULTRASOUND, 0, 25, 255),
        M.MAVLink_servo_output_raw_message(0, 0, 1500, 1510, 1520, 1530, 0, 0, 0, 0),
        M.MAVLink_actuator_output_status_message(0, 0b1111, [600.0, 601.0, 602.0, 603.0] + [0.0] * 28),
        M.MAVLink_named_value_float_message(1500, b"ctrl_us", 85.0),
        M.MAVLink_named_value_float_message(1500, b"ctrl_sdre", 1.0),
        M.MAVLink_named_value_float_message(1500, b"ctrl_fb", 2.0),
        M.MAVLink_extended_sys_state_message(M.MAV_VTOL_STATE_MC, M.MAV_LANDED_STATE_IN_AIR),
        M.MAVLink_battery_status_message(0, 0, 0, 32767, [11100] + [65535] * 9, 520, -1, -1, 87),
        M.MAVLink_mission_current_message(2, 5, 3, 1),
        M.MAVLink_mission_item_reached_message(1),
    ]
    for i, m in enumerate(feed):
        core.receive(v.encode(m), 1.0 + i * 0.01)
    s = core.state
    assert s.mode == "AUTO.MISSION"
    assert s.attitude.pitch_rad == pytest.approx(-0.2) and s.attitude.time_boot_s == 1.5
    assert s.position_ned_m == pytest.approx((1.0, 2.0, -3.0))
    assert s.altitude_m == pytest.approx(3.0)  # above home, GLOBAL_POSITION_INT
    assert s.global_position.latitude_deg == pytest.approx(47.397742) and s.global_position.heading_deg == 90.0
    assert s.ultrasonic_m == pytest.approx(3.05)
    assert s.rotors.pwm_us == (1500, 1510, 1520, 1530) and s.rotors.actuator == (600.0, 601.0, 602.0, 603.0)
    assert s.controller.name == "SDRE" and s.controller.solve_time_us == 85.0 and s.controller.fallbacks == 2
    assert s.landed_state == "IN_AIR"
    assert s.battery.voltage_v == pytest.approx(11.1) and s.battery.current_a == pytest.approx(5.2)
    assert s.battery.remaining_fraction == pytest.approx(0.87)
    assert s.mission.current_seq == 2 and s.mission.total == 5 and s.mission.reached == {1}


def test_sim_state_position_from_its_degE7_extensions(core):
    """SIM_STATE's float lat/lon are float32 (0.4 m steps at 47 deg): the MAVLink 2 lat_int/lon_int win."""
    v = Codec(*VEHICLE)
    lat, lon = 47.3977421, 8.5455941
    msg = M.MAVLink_sim_state_message(1, 0, 0, 0, 0.0, 0.0, 0.0, 0, 0, -9.8, 0, 0, 0, lat, lon, 488.0, 0, 0,
                                      0, 0, 0, round(lat * 1e7), round(lon * 1e7))  # fmt: skip
    core.receive(v.encode(heartbeat()), 0.0)
    core.receive(v.encode(msg), 0.1)
    sim = core.state.sim
    assert sim.latitude_deg == pytest.approx(lat, abs=1e-9) and sim.longitude_deg == pytest.approx(lon, abs=1e-9)
    float32_lat = struct.unpack("<f", struct.pack("<f", lat))[0]
    assert abs(float32_lat - lat) * 111e3 > 0.01  # what the float field alone would have said, metres off
    no_ext = M.MAVLink_sim_state_message(1, 0, 0, 0, 0.0, 0.0, 0.0, 0, 0, -9.8, 0, 0, 0, lat, lon, 488.0, 0, 0,
                                         0, 0, 0, 0, 0)  # fmt: skip
    core.receive(v.encode(no_ext), 0.2)  # a sender without the extensions: the float fields
    assert core.state.sim.latitude_deg == pytest.approx(float32_lat)


def test_distance_sensor_out_of_range_reads_none(core):
    v = Codec(*VEHICLE)
    core.receive(v.encode(heartbeat()), 0.0)
    core.receive(v.encode(M.MAVLink_distance_sensor_message(0, 2, 400, 401, 0, 0, 25, 255)), 0.1)
    assert core.state.distance_sensor is not None and core.state.ultrasonic_m is None


def test_packets_lost_counted_from_sequence_numbers(core):
    v = Codec(*VEHICLE)
    frames = [v.encode(M.MAVLink_attitude_message(i, 0, 0, 0, 0, 0, 0)) for i in range(300)]
    core.receive(v.encode(heartbeat()), 0.0)  # seq 300 % 256 comes after, so: adopt with a separate codec
    core2 = ClientCore()
    core2.receive(Codec(*VEHICLE).encode(heartbeat()), 0.0)
    keep = [f for i, f in enumerate(frames) if i % 10 != 3]  # lose 30 of 300, across the 255 -> 0 wrap
    for f in keep:
        core2.receive(f, 0.1)
    link = core2.state.link
    assert link.packets_lost == 30
    assert link.packets_received == 1 + 270
    assert link.loss_fraction == pytest.approx(30 / 301)
    # a duplicate is not a loss
    core2.receive(keep[-1], 0.2)
    assert core2.state.link.packets_lost == 30


def test_restart_detected_from_time_boot_ms_and_not_counted_as_loss(core):
    old = Codec(*VEHICLE)
    for _ in range(40):
        old.encode(heartbeat())  # the old process's sequence numbers are well on
    core.receive(old.encode(heartbeat()), 0.0)
    core.receive(old.encode(M.MAVLink_attitude_message(60_000, 0, 0, 0, 0, 0, 0)), 0.1)
    core.receive(M.MAVLink_param_value_message(b"QP_CTRL", 0, M.MAV_PARAM_TYPE_INT32, 1, 0), 0.1)  # no frame: skip
    new = Codec(*VEHICLE)  # a new process: seq from 0, clock from 0
    out = core.receive(new.encode(heartbeat()), 5.0)
    assert out == []
    out = core.receive(new.encode(M.MAVLink_attitude_message(300, 0, 0, 0, 0, 0, 0)), 5.1)
    link = core.state.link
    assert link.restarts == 1
    assert link.packets_lost == 0
    assert any("restarted" in e.text for e in core.events)
    assert [m.get_type() for m in out] == ["COMMAND_LONG"]  # AUTOPILOT_VERSION asked again
    # a packet a little late is no restart
    core.receive(new.encode(M.MAVLink_attitude_message(200, 0, 0, 0, 0, 0, 0)), 5.2)
    assert core.state.link.restarts == 1


def test_link_lost_and_regained_events(core):
    v = Codec(*VEHICLE)
    core.receive(v.encode(heartbeat()), 0.0)
    core.tick(1.0)
    assert core.state.link.connected
    core.tick(3.5)
    assert not core.state.link.connected and core.state.link.link_losses == 1
    core.receive(v.encode(heartbeat()), 4.0)
    assert core.state.link.connected
    assert [e.text.split(" (")[0] for e in core.events if e.kind == "link"] == [
        "Vehicle 1/1 found", "Vehicle link lost", "Vehicle link regained"]  # fmt: skip


def test_gcs_heartbeat_at_1_hz_and_repeats(core):
    sent = []
    t = 0.0
    while t < 3.0:
        sent += [(t, m.get_type()) for m in core.tick(t)]
        t += 0.05
    assert [k for _, k in sent].count("HEARTBEAT") == 3
    core.receive(Codec(*VEHICLE).encode(heartbeat()), 3.0)
    core.set_repeat("rc", lambda: M.MAVLink_rc_channels_override_message(1, 1, *[65535] * 8), 0.1)
    kinds = []
    t = 3.0
    while t < 4.0 - 1e-9:
        kinds += [m.get_type() for m in core.tick(t)]
        t += 0.02
    assert kinds.count("RC_CHANNELS_OVERRIDE") == 10
    assert core.clear_repeat("rc") and not core.clear_repeat("rc")


def test_statustext_chunks_joined_and_acks_named(core):
    v = Codec(*VEHICLE)
    core.receive(v.encode(heartbeat()), 0.0)
    long_text = "Mission refused: item 3: frame 8 not supported for NAV_WAYPOINT, use LOCAL_NED or GLOBAL_RELATIVE_ALT"
    for m in statustext(long_text, M.MAV_SEVERITY_WARNING):
        core.receive(v.encode(m), 0.1)
    core.receive(v.encode(M.MAVLink_command_ack_message(400, M.MAV_RESULT_DENIED, 0, 0, 255, 190)), 0.2)
    texts = [e for e in core.events if e.kind == "text"]
    assert texts[-1].text == long_text and texts[-1].severity_name == "WARNING"
    ack = core.events[-1]
    assert ack.kind == "ack" and ack.refused and ack.result_name == "DENIED"
    assert ack.text == "COMPONENT_ARM_DISARM: DENIED"


def test_incomplete_chunked_text_is_flushed(core):
    v = Codec(*VEHICLE)
    core.receive(v.encode(heartbeat()), 0.0)
    chunks = statustext("x" * 120)
    core.receive(v.encode(chunks[0]), 0.1)  # the rest lost
    core.tick(3.0)
    assert core.events[-1].text == "x" * 50 + " [...]"


def test_hostile_bytes_and_nan_fields_are_counted_not_raised(core):
    rng = np.random.default_rng(7)
    v = Codec(*VEHICLE)
    core.receive(v.encode(heartbeat()), 0.0)
    good = v.encode(M.MAVLink_attitude_message(10, math.nan, math.inf, -math.inf, math.nan, 0, 0))
    core.receive(good, 0.0)
    for i in range(3000):
        kind = i % 4
        if kind == 0:
            data = rng.bytes(int(rng.integers(1, 300)))
        elif kind == 1:
            data = good[: int(rng.integers(1, len(good)))]  # truncated
        elif kind == 2:
            b = bytearray(good)
            b[int(rng.integers(10, len(b)))] ^= 0xFF  # bad CRC
            data = bytes(b)
        else:
            data = v.encode(M.MAVLink_global_position_int_message(i, 2**31 - 1, -(2**31), 0, 0, 0, 0, 0, 65535))
        core.receive(data, 0.001 * i)
        core.tick(0.001 * i)
    s = core.state
    assert s.link.bad_packets > 1500
    assert s.global_position.heading_deg is None
    assert core.handler_errors == 0
    assert math.isnan(s.attitude.roll_rad) and s.attitude.pitch_rad == math.inf  # kept as sent: NaN is data


def test_modes_decode_and_encode():
    assert mode_name(M.MAV_AUTOPILOT_PX4, 1, (4 << 16) | (3 << 24)) == "AUTO.LOITER"
    assert mode_name(M.MAV_AUTOPILOT_GENERIC, 1, 6 << 16) == "OFFBOARD"
    assert mode_name(M.MAV_AUTOPILOT_ARDUPILOTMEGA, 1, 4) == "GUIDED"
    assert set_mode_params("hold", M.MAV_AUTOPILOT_PX4) == (1.0, 4.0, 3.0)
    assert set_mode_params("HOLD", M.MAV_AUTOPILOT_ARDUPILOTMEGA) == (1.0, 5.0, 0.0)
    assert set_mode_params("mission", None) == (1.0, 4.0, 4.0)
    with pytest.raises(ValueError, match="unknown flight mode 'warp'.*POSCTL"):
        set_mode_params("warp", M.MAV_AUTOPILOT_PX4)


# ---------------------------------------------------------------------- commands
def test_command_retried_with_confirmation_until_acked(core):
    vehicle = FakeVehicle()
    # a realisation with several lost attempts (the GCS heartbeat sent on discovery shifts the draws)
    t, channel, _ = run(core, vehicle, CommandTransaction(400, (1, 21196)), loss=0.5, seed=10)
    assert t.error is None and t.result.result == M.MAV_RESULT_ACCEPTED
    confirmations = [c.confirmation for c in vehicle.commands_seen]
    assert confirmations == sorted(confirmations) and len(set(confirmations)) == len(confirmations)
    assert t.attempts == max(confirmations) + 1 or t.attempts > len(confirmations)


def test_command_refusal_carries_result_and_reason(core):
    t, _, took = run(core, FakeVehicle(), CommandTransaction(400, (1,)))
    assert isinstance(t.error, CommandError) and not isinstance(t.error, CommandTimeout)
    assert t.error.result == M.MAV_RESULT_DENIED and t.error.result_name == "DENIED"
    assert t.error.reason == "Arming denied: not ready"
    assert "COMPONENT_ARM_DISARM: DENIED: Arming denied" in str(t.error)
    assert took < 0.1  # the reason arrived with the ACK: no need to wait the grace time


def test_command_unsupported_and_timeout(core):
    t, _, _ = run(core, FakeVehicle(), CommandTransaction(M.MAV_CMD_DO_FLIGHTTERMINATION, (1,)))
    assert t.error.result == M.MAV_RESULT_UNSUPPORTED
    t, channel, took = run(core, FakeVehicle(), CommandTransaction(400, (1,), timeout_s=0.5, retries=2), loss=0.999999)
    assert isinstance(t.error, CommandTimeout) and isinstance(t.error, TimeoutError)
    assert t.error.result is None and t.attempts == 3
    assert channel.sent["up"] >= 3


def test_command_in_progress_stops_retries_until_final_ack(core):
    core.receive(Codec(*VEHICLE).encode(heartbeat()), 0.0)
    v = Codec(*VEHICLE)
    t = CommandTransaction(M.MAV_CMD_DO_SET_MODE, (1, 4, 4), timeout_s=0.5)
    core.submit(t, 0.0)
    core.receive(v.encode(M.MAVLink_command_ack_message(176, M.MAV_RESULT_IN_PROGRESS, 10, 0, 255, 190)), 0.1)
    resent = [m for now in np.arange(0.2, 5.0, 0.1) for m in core.tick(float(now)) if m.get_type() == "COMMAND_LONG"]
    assert resent == [] and not t.done and t.progress == 10
    core.receive(v.encode(M.MAVLink_command_ack_message(176, M.MAV_RESULT_ACCEPTED, 100, 0, 255, 190)), 5.0)
    assert t.done and t.error is None


def test_ack_for_another_gcs_is_not_ours(core):
    core.receive(Codec(*VEHICLE).encode(heartbeat()), 0.0)
    t = CommandTransaction(400, (1,))
    core.submit(t, 0.0)
    core.receive(Codec(*VEHICLE).encode(M.MAVLink_command_ack_message(400, 0, 0, 0, 254, 190)), 0.1)
    assert not t.done


# ---------------------------------------------------------------------- parameters
def test_param_read_set_and_refusal(core):
    vehicle = FakeVehicle()
    t, _, _ = run(core, vehicle, ParamRead("MPC_XY_CRUISE"))
    assert t.result.value == pytest.approx(5.0) and not t.result.is_integer  # PX4's default
    t, _, _ = run(core, vehicle, ParamSet("QP_CTRL", 1, M.MAV_PARAM_TYPE_INT32), loss=0.4, seed=1)
    assert t.error is None and t.result.value == 1 and vehicle.store.get("QP_CTRL") == 1
    t, _, _ = run(core, vehicle, ParamSet("QP_CTRL", 7, M.MAV_PARAM_TYPE_INT32))
    assert isinstance(t.error, ParamError) and t.error.actual == 1 and "outside" in t.error.reason
    t, _, _ = run(core, vehicle, ParamRead("NO_SUCH"))
    assert isinstance(t.error, ParamError) and "no such parameter" in str(t.error)
    assert core.params["QP_CTRL"].value == 1  # every PARAM_VALUE lands in the cache


def test_param_list_complete_under_loss(core):
    vehicle = FakeVehicle()
    t, channel, _ = run(core, vehicle, ParamList(), loss=0.3, seed=5)
    assert t.error is None
    assert list(t.result) == list(vehicle.store.names)
    assert {k: v.value for k, v in t.result.items()} == pytest.approx(vehicle.store.values())
    assert channel.lost["down"] > 5


def test_param_encoding_exact_for_nan_patterns():
    for value in (-1, 2**31 - 1, 2139095041, -8388607, 0):
        msg = param_set_message(1, 1, "X", value, M.MAV_PARAM_TYPE_INT32)
        frame = Codec(255, 190).encode(msg)
        decoded = Codec(1, 1).decode(frame)[0]
        raw = bytes(decoded.get_msgbuf()[10:14])
        assert struct.unpack("<i", raw)[0] == value
        echo = M.MAVLink_param_value_message(b"X", 0.0, M.MAV_PARAM_TYPE_INT32, 1, 0)
        buf = bytearray(Codec(1, 1).encode(echo))
        buf[10:14] = raw  # the same bits in a PARAM_VALUE (CRC no longer matters: decode from the buffer)
        echo._msgbuf = bytes(buf)
        assert decode_param_value(echo).value == value
    with pytest.raises(ValueError, match="out of range"):
        param_set_message(1, 1, "X", 2**31, M.MAV_PARAM_TYPE_INT32)
    with pytest.raises(ValueError, match="integer"):
        param_set_message(1, 1, "X", 1.5, M.MAV_PARAM_TYPE_INT32)


# ---------------------------------------------------------------------- missions
@pytest.mark.parametrize("loss", [0.0, 0.2, 0.4])
def test_mission_upload_then_download_equal_under_loss(core, loss):
    vehicle = FakeVehicle()
    items = mission_items(30)
    t, channel, _ = run(core, vehicle, MissionUpload(items), loss=loss, seed=11)
    assert t.error is None and t.result == 30
    assert len(vehicle.missions.mission) == 30
    t, _, _ = run(core, vehicle, MissionDownload(), loss=loss, seed=12)
    assert t.error is None
    back = Mission(tuple(MissionItem.from_mission_item_int(m) for m in t.result))
    sent = Mission(tuple(MissionItem.from_mission_item_int(m) for m in items))
    assert back == as_transmitted(sent) and back != sent  # float32 on the wire
    if loss:
        assert channel.lost["up"] + channel.lost["down"] > 10


def test_mission_refusal_names_result_and_item(core):
    items = mission_items(5)
    items[3].frame = M.MAV_FRAME_BODY_FRD  # the vehicle does not fly that frame
    t, _, _ = run(core, FakeVehicle(), MissionUpload(items))
    assert isinstance(t.error, MissionError)
    assert t.error.result == M.MAV_MISSION_UNSUPPORTED_FRAME and t.error.result_name == "UNSUPPORTED_FRAME"
    assert t.error.seq == 3 and "frame" in t.error.reason


def test_mission_timeout_without_vehicle_answers(core):
    t, channel, took = run(core, FakeVehicle(), MissionUpload(mission_items(3), retries=3), loss=0.999999)
    assert isinstance(t.error, MissionTimeout) and "MISSION_COUNT" in str(t.error)
    assert took == pytest.approx(1.5 * 4, abs=0.05)


def test_mission_clear_and_empty_download(core):
    vehicle = FakeVehicle()
    run(core, vehicle, MissionUpload(mission_items(4)))
    t, _, _ = run(core, vehicle, MissionClear(), loss=0.3, seed=2)
    assert t.error is None and vehicle.missions.mission == ()
    t, _, _ = run(core, vehicle, MissionDownload())
    assert t.result == []


def test_tlog_replay_drives_the_core(tmp_path):
    """Recorded traffic (a .tlog read back with pymavlink) feeds the core deterministically."""
    from pymavlink import mavutil

    from autopilot.sitl.tlog import TlogWriter

    path = tmp_path / "flight.tlog"
    v = Codec(*VEHICLE)
    clock = iter(range(1_000_000, 2_000_000, 10_000))
    writer = TlogWriter(path, clock_us=lambda: next(clock))
    writer.write(v.encode(heartbeat(armed=True)))
    for i in range(20):
        writer.write(v.encode(M.MAVLink_local_position_ned_message(i * 50, 0, 0, -0.1 * i, 0, 0, -0.5)))
    for m in statustext("Takeoff complete", M.MAV_SEVERITY_INFO):
        writer.write(v.encode(m))
    writer.close()
    core = ClientCore()
    log = mavutil.mavlink_connection(str(path))
    while (msg := log.recv_match()) is not None:
        core.receive(msg, msg._timestamp)
    log.close()
    s = core.state
    assert s.armed and s.altitude_m == pytest.approx(1.9)
    assert core.events[-1].text == "Takeoff complete"
    assert s.link.packets_received == 22 and s.link.packets_lost == 0


_VALID_TRAFFIC = [
    heartbeat(),
    M.MAVLink_attitude_message(10, 0.1, 0.2, 0.3, 0, 0, 0),
    M.MAVLink_global_position_int_message(10, 473977420, 85455940, 488000, 0, 0, 0, 0, 0),
    M.MAVLink_statustext_message(4, b"x" * 50, 3, 0),
    M.MAVLink_statustext_message(4, b"end", 3, 1),
    M.MAVLink_command_ack_message(400, 0, 0, 0, 255, 190),
    M.MAVLink_param_value_message(b"QP_CTRL", 0.0, M.MAV_PARAM_TYPE_INT32, 42, 0),
    M.MAVLink_mission_request_int_message(255, 190, 0, 0),
    M.MAVLink_mission_ack_message(255, 190, 0, 0),
    M.MAVLink_named_value_float_message(10, b"ctrl_sdre", 1.0),
    M.MAVLink_mission_item_reached_message(2),
    M.MAVLink_extended_sys_state_message(0, 2),
]


@settings(max_examples=300)
@given(st.lists(st.tuples(st.integers(0, len(_VALID_TRAFFIC) - 1), st.integers(0, 300), st.integers(0, 255),
                          st.booleans()), min_size=1, max_size=40))  # fmt: skip
def test_fuzz_mutated_valid_traffic_never_raises(mutations):
    """Valid frames with a byte changed or cut short, with transactions in flight: counted, never raised."""
    v = Codec(*VEHICLE)
    core = ClientCore()
    core.receive(v.encode(heartbeat()), 0.0)
    for t in (CommandTransaction(400, (1,)), ParamList(), MissionUpload(mission_items(3)), MissionDownload()):
        core.submit(t, 0.0)
    for i, (which, pos, xor, cut) in enumerate(mutations):
        frame = bytearray(v.encode(_VALID_TRAFFIC[which]))
        pos %= len(frame)
        if cut:
            frame = frame[:pos]
        else:
            frame[pos] ^= xor
        now = 0.01 * (i + 1)
        core.receive(bytes(frame), now)
        core.tick(now)
    assert core.handler_errors == 0
    s = core.state
    assert s.link.packets_received + s.link.bad_packets >= 1
