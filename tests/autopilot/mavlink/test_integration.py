"""The protocol core as one vehicle, against pymavlink's own tools as the ground station.

The vehicle side is composed the way the autopilot will compose it (one
`Codec`, every protocol offered every message); the ground side uses only
pymavlink: ``mavwp.MAVWPLoader`` reads a QGC WPL 110 file into deprecated
MISSION_ITEM messages, a separate ``MAVLink`` object packs and parses.  The
link between them drops datagrams at random, so the retry paths on both sides
have to carry the transfer.
"""

from __future__ import annotations

import math
import random
import struct

import pytest

from autopilot.wire._dialect import mavlink
from autopilot.wire.codec import Codec
from autopilot.mavlink.commands import CommandDispatcher
from autopilot.mavlink.missions import MissionItem, MissionServer, basic_item_validator
from autopilot.mavlink.params import ParamProtocol, ParamSpec, ParamStore, decode_param_bytes, param_value_bytes
from autopilot.mavlink.streams import StreamScheduler

M = mavlink

WPL = """QGC WPL 110
0\t1\t3\t22\t0.000000\t0.000000\t0.000000\tnan\t47.397742\t8.545594\t10.000000\t1
1\t0\t3\t16\t0.000000\t0.000000\t0.000000\tnan\t47.398100\t8.546000\t15.000000\t1
2\t0\t2\t178\t1.000000\t5.000000\t-1.000000\t0.000000\t0.000000\t0.000000\t0.000000\t1
3\t0\t3\t19\t5.000000\t0.000000\t0.000000\tnan\t47.398500\t8.546500\t15.000000\t1
4\t0\t1\t16\t0.000000\t0.000000\t0.000000\tnan\t12.500000\t-3.250000\t-8.000000\t1
5\t0\t2\t20\t0.000000\t0.000000\t0.000000\t0.000000\t0.000000\t0.000000\t0.000000\t1
"""


class Vehicle:
    """The protocol core wired together as the autopilot will do it (minus the socket)."""

    def __init__(self) -> None:
        self.codec = Codec(1, M.MAV_COMP_ID_AUTOPILOT1)
        self.store = ParamStore(
            [
                ParamSpec("MPC_XY_P", M.MAV_PARAM_TYPE_REAL32, 0.95, 0.0, 2.0, "Position gain", "1/s"),
                ParamSpec("NAV_DLL_ACT", M.MAV_PARAM_TYPE_INT32, 0, 0, 6, "Data link loss action"),
                ParamSpec("SYS_OFFSET", M.MAV_PARAM_TYPE_INT32, -1, -(2**31), 2**31 - 1),
            ]
        )
        self.params = ParamProtocol(self.store, 1, 1)
        self.missions = MissionServer(1, 1, item_validator=basic_item_validator)
        self.streams = StreamScheduler({M.MAVLINK_MSG_ID_HEARTBEAT: 1.0, M.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0})
        self.commands = CommandDispatcher(1, 1)
        self.commands.register(M.MAV_CMD_SET_MESSAGE_INTERVAL, self.streams.handle_set_message_interval)
        self.commands.register(M.MAV_CMD_DO_SET_MISSION_CURRENT, self.missions.handle_set_mission_current)
        self.handlers = [self.params.handle, self.missions.handle, self.commands.handle]

    def receive(self, data: bytes, now_s: float) -> list[bytes]:
        out = []
        for msg in self.codec.decode(data):
            for handle in self.handlers:
                out += handle(msg, now_s)
        return self.codec.encode_many(out)

    def tick(self, now_s: float) -> list[bytes]:
        return self.codec.encode_many(self.missions.tick(now_s))


class Ground:
    """A pymavlink-only ground station end of the link."""

    def __init__(self) -> None:
        self.sent: list[bytes] = []
        self.mav = M.MAVLink(self, 255, 190)
        self.parser = M.MAVLink(None)
        self.parser.robust_parsing = True

    def write(self, data: bytes) -> None:  # the MAVLink "file"
        self.sent.append(bytes(data))

    def pack(self, msg) -> bytes:
        self.mav.send(msg)
        return self.sent.pop()

    def parse(self, data: bytes) -> list:
        return [m for m in self.parser.parse_buffer(data) or [] if not m.get_type().startswith(("BAD", "UNKNOWN"))]


class LossyLink:
    """Delivers datagrams between the two ends, dropping a fraction of them."""

    def __init__(self, vehicle: Vehicle, ground: Ground, loss: float, seed: int) -> None:
        self.vehicle, self.ground = vehicle, ground
        self.loss = loss
        self.rng = random.Random(seed)
        self.dropped = 0

    def _keep(self) -> bool:
        if self.rng.random() < self.loss:
            self.dropped += 1
            return False
        return True

    def to_vehicle(self, msg, now_s: float) -> list:
        """GCS sends ``msg``; returns what reaches the GCS in reply."""
        data = self.ground.pack(msg)
        replies = self.vehicle.receive(data, now_s) if self._keep() else []
        return self.deliver(replies)

    def deliver(self, datagrams) -> list:
        got = []
        for d in datagrams:
            if self._keep():
                got += self.ground.parse(d)
        return got


def gcs_upload(link: LossyLink, wploader, t0: float = 0.0, gcs_timeout_s: float = 1.5, limit_s: float = 120.0):
    """A ground station uploading with the spec's client behaviour: re-send on a 1.5 s silence."""
    n = wploader.count()
    count = M.MAVLink_mission_count_message(1, 1, n, 0)
    t = t0
    inbox = link.to_vehicle(count, t)
    last_sent, last_rx = count, t
    while t < t0 + limit_s:
        for msg in inbox:
            last_rx = t
            kind = msg.get_type()
            if kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
                item = wploader.wp(msg.seq)
                item.target_system, item.target_component = 1, 1
                last_sent = item
                inbox = link.to_vehicle(item, t)
                break
            if kind == "MISSION_ACK":
                if msg.type == M.MAV_MISSION_ACCEPTED:
                    return msg, t
                # the vehicle gave up (timeout): start over, as a GCS would after reporting it
                last_sent = count
                inbox = link.to_vehicle(count, t)
                break
        else:
            t += 0.01
            inbox = link.deliver(link.vehicle.tick(t))
            if not inbox and t - last_rx >= gcs_timeout_s:
                last_rx = t
                inbox = link.to_vehicle(last_sent, t)
    raise AssertionError("upload did not complete")


def gcs_download(link: LossyLink, t0: float, limit_s: float = 120.0) -> list:
    """MAVProxy-style download: ask for every missing item, re-ask on silence."""
    t = t0
    count = None
    got: dict[int, object] = {}
    while t < t0 + limit_s:
        if count is None:
            for msg in link.to_vehicle(M.MAVLink_mission_request_list_message(1, 1, 0), t):
                if msg.get_type() == "MISSION_COUNT":
                    count = msg.count
        else:
            missing = [s for s in range(count) if s not in got]
            if not missing:
                link.to_vehicle(M.MAVLink_mission_ack_message(1, 1, M.MAV_MISSION_ACCEPTED, 0), t)
                return [got[s] for s in range(count)]
            for seq in missing[:4]:
                for msg in link.to_vehicle(M.MAVLink_mission_request_int_message(1, 1, seq, 0), t):
                    if msg.get_type() == "MISSION_ITEM_INT":
                        got[msg.seq] = msg
        t += 0.2
    raise AssertionError("download did not complete")


@pytest.fixture
def wploader(tmp_path):
    from pymavlink import mavwp  # the ground side may use mavutil; the vehicle never does

    path = tmp_path / "mission.waypoints"
    path.write_text(WPL)
    loader = mavwp.MAVWPLoader(target_system=1, target_component=1)
    assert loader.load(str(path)) == 6
    return loader


def expected_items(wploader) -> list[MissionItem]:
    items = []
    for i in range(wploader.count()):
        w = wploader.wp(i)
        scale = 1e7 if w.frame == M.MAV_FRAME_GLOBAL_RELATIVE_ALT else 1e4 if w.frame == M.MAV_FRAME_LOCAL_NED else 1
        items.append(
            MissionItem(
                seq=w.seq,
                frame=w.frame,
                command=w.command,
                current=w.current,
                autocontinue=w.autocontinue,
                param1=w.param1,
                param2=w.param2,
                param3=w.param3,
                param4=w.param4,
                x=round(_f32(w.x) * scale),
                y=round(_f32(w.y) * scale),
                z=_f32(w.z),
            )
        )
    return items


def _f32(v: float) -> float:
    return struct.unpack("<f", struct.pack("<f", v))[0]


def test_mavwp_loader_upload_and_download_on_a_clean_link(wploader):
    vehicle, ground = Vehicle(), Ground()
    link = LossyLink(vehicle, ground, loss=0.0, seed=0)
    ack, _ = gcs_upload(link, wploader)
    assert ack.type == M.MAV_MISSION_ACCEPTED
    want = expected_items(wploader)
    got = [it.replace(param1=_f32(it.param1)) for it in vehicle.missions.mission]
    assert [(i.command, i.frame, i.x, i.y) for i in got] == [(i.command, i.frame, i.x, i.y) for i in want]
    assert all(math.isnan(i.param4) for i in got if i.command in (16, 19, 22))  # NaN survives
    assert vehicle.missions.current_seq == 0  # the WPL file marks item 0 current
    downloaded = gcs_download(link, 10.0)
    assert [MissionItem.from_message(m).replace(current=0) for m in downloaded] == [
        i.replace(current=0) for i in vehicle.missions.mission
    ]


@pytest.mark.parametrize("loss, seed", [(0.25, 1), (0.25, 2), (0.5, 3), (0.5, 4)])
def test_upload_and_download_survive_a_lossy_link(wploader, loss, seed):
    vehicle, ground = Vehicle(), Ground()
    link = LossyLink(vehicle, ground, loss=loss, seed=seed)
    ack, _ = gcs_upload(link, wploader)
    assert ack.type == M.MAV_MISSION_ACCEPTED
    assert len(vehicle.missions.mission) == 6
    assert link.dropped > 0
    assert vehicle.missions.counters.retries > 0 or vehicle.missions.counters.uploads_started > 1
    downloaded = gcs_download(link, 200.0)
    assert [m.command for m in downloaded] == [22, 16, 178, 19, 16, 20]


def test_parameter_session_with_bytewise_integers():
    vehicle, ground = Vehicle(), Ground()
    link = LossyLink(vehicle, ground, loss=0.0, seed=0)
    values = link.to_vehicle(M.MAVLink_param_request_list_message(1, 0), 0.0)
    table = {m.param_id: decode_param_bytes(param_value_bytes(m), m.param_type) for m in values}
    assert table == {"MPC_XY_P": pytest.approx(0.95), "NAV_DLL_ACT": 0, "SYS_OFFSET": -1}
    raw = struct.pack("<i", 3)
    set_int = M.MAVLink_param_set_message(1, 1, b"NAV_DLL_ACT", struct.unpack("<f", raw)[0], M.MAV_PARAM_TYPE_INT32)
    (echo,) = link.to_vehicle(set_int, 0.1)
    assert decode_param_bytes(param_value_bytes(echo), echo.param_type) == 3
    assert vehicle.store.get("NAV_DLL_ACT") == 3


def test_command_session():
    vehicle, ground = Vehicle(), Ground()
    link = LossyLink(vehicle, ground, loss=0.0, seed=0)
    vehicle.missions.replace_mission(
        [MissionItem(seq=i, frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command=16, z=10.0) for i in range(3)]
    )
    got = link.to_vehicle(
        M.MAVLink_command_long_message(1, 1, M.MAV_CMD_DO_SET_MISSION_CURRENT, 0, 2, 0, 0, 0, 0, 0, 0), 0
    )
    assert [m.get_type() for m in got] == ["COMMAND_ACK", "MISSION_CURRENT"]
    assert got[0].result == M.MAV_RESULT_ACCEPTED and got[1].seq == 2
    got = link.to_vehicle(
        M.MAVLink_command_long_message(1, 1, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0, 0, 200_000, 0, 0, 0, 0, 0), 0
    )
    assert got[0].result == M.MAV_RESULT_ACCEPTED
    assert vehicle.streams.get_interval(M.MAVLINK_MSG_ID_HEARTBEAT) == 200_000
    got = link.to_vehicle(M.MAVLink_command_long_message(1, 1, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, 5), 0)
    assert got[0].result == M.MAV_RESULT_UNSUPPORTED  # nothing registered yet: the autopilot will
