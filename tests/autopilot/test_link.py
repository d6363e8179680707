"""The IO layer: URLs, UDP endpoints against pymavlink peers, and the emulated radio.

Sockets are real, on loopback, always on ephemeral ports (bind port 0), so
these tests can run side by side.  Radio tests pass time in and never sleep.
"""

from __future__ import annotations

import asyncio
import socket

import numpy as np
import pytest
from pymavlink import mavutil
from pymavlink.dialects.v10 import common as mavlink1
from pymavlink.dialects.v20 import common as mavlink

from autopilot.wire.framing import frame_msgid, pack_frames, split_frames
from autopilot.wire.link import Link
from autopilot.wire.priority import Priority, priority_of
from autopilot.wire.udp_link import UdpEndpoint
from autopilot.wire.urls import INSTANCE_PORT_STRIDE, LinkUrl, offset_url, parse_url
from sim.radio import Radio, RadioChannel

TIMEOUT = 5.0  # generous: shared, noisy machines


# ---------------------------------------------------------------------- helpers
class _Sink:
    def __init__(self) -> None:
        self.buf = b""

    def write(self, data: bytes) -> None:
        self.buf += bytes(data)


def _packer(sysid: int = 1, compid: int = 1):
    sink = _Sink()
    mav = mavlink.MAVLink(sink, sysid, compid)

    def pack(msg) -> bytes:
        mav.send(msg)
        out, sink.buf = sink.buf, b""
        return out

    return pack


def _decode(data: bytes) -> list:
    mav = mavlink.MAVLink(None, 255, 190)
    return mav.parse_buffer(data) or []


def _heartbeat() -> mavlink.MAVLink_heartbeat_message:
    return mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_GENERIC, 0, 0, mavlink.MAV_STATE_STANDBY, 3
    )


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


async def _recv_match(conn, **kwargs):
    """pymavlink's blocking recv_match, off the event loop."""
    return await asyncio.to_thread(conn.recv_match, blocking=True, timeout=TIMEOUT, **kwargs)


# ---------------------------------------------------------------------- URLs
@pytest.mark.parametrize(
    ("url", "expected"),
    [
        ("udpout:127.0.0.1:14550", LinkUrl("udpout", "127.0.0.1", 14550, "udpout:127.0.0.1:14550")),
        ("udpin:0.0.0.0:14550", LinkUrl("udpin", "0.0.0.0", 14550, "udpin:0.0.0.0:14550")),
        ("udp:localhost:14540", LinkUrl("udpin", "localhost", 14540, "udp:localhost:14540")),
        ("UDPIN::14550", LinkUrl("udpin", "", 14550, "UDPIN::14550")),
        ("udpin:127.0.0.1:0", LinkUrl("udpin", "127.0.0.1", 0, "udpin:127.0.0.1:0")),
        ("udpout:[::1]:14550", LinkUrl("udpout", "::1", 14550, "udpout:[::1]:14550")),
    ],
)
def test_parse_url_accepts(url, expected):
    assert parse_url(url) == expected


@pytest.mark.parametrize(
    ("url", "why"),
    [
        ("", "expected SCHEME:HOST:PORT"),
        ("127.0.0.1", "expected SCHEME:HOST:PORT"),
        ("udpin:14550", "missing port"),
        ("udpin:127.0.0.1:", "is not a number"),
        ("udpin:127.0.0.1:abc", "is not a number"),
        ("udpin:127.0.0.1:-5", "is not a number"),
        ("udpin:127.0.0.1:70000", "out of range"),
        ("udpout::14550", "needs a destination host"),
        ("udpout:127.0.0.1:0", "needs a destination port"),
        ("serial:/dev/ttyUSB0:57600", "unknown scheme"),
        ("tcp:127.0.0.1:0", "tcpout needs a destination port"),
        ("tcpout::5760", "tcpout needs a destination host"),
        ("udpin:::1:14550", "IPv6 addresses in brackets"),
        ("udpin:[nothost]:14550", "not an IPv6 address"),
    ],
)
def test_parse_url_rejects_with_clear_message(url, why):
    with pytest.raises(ValueError) as info:
        parse_url(url)
    message = str(info.value)
    assert repr(url) in message  # names the URL...
    assert why in message  # ...and what is wrong with it


def test_link_rejects_bad_url_before_opening_anything():
    with pytest.raises(ValueError, match="udpout:nowhere"):
        Link(["udpin:127.0.0.1:0", "udpout:nowhere"])


def test_offset_url_adds_ten_per_instance():
    assert INSTANCE_PORT_STRIDE == 10
    assert offset_url("udpout:127.0.0.1:14550", 0) == "udpout:127.0.0.1:14550"
    assert offset_url("udpout:127.0.0.1:14550", 3) == "udpout:127.0.0.1:14580"
    assert offset_url("udp:0.0.0.0:14540", 1) == "udpin:0.0.0.0:14550"
    assert offset_url("udpout:[::1]:14550", 1) == "udpout:[::1]:14560"
    assert offset_url("udpin:127.0.0.1:0", 5) == "udpin:127.0.0.1:0"  # ephemeral stays ephemeral
    with pytest.raises(ValueError, match="beyond 65535"):
        offset_url("udpin:0.0.0.0:65530", 1)
    with pytest.raises(ValueError, match="instance number"):
        offset_url("udpin:0.0.0.0:14550", -1)
    with pytest.raises(ValueError, match="bad connection URL"):
        offset_url("bogus", 1)


# ---------------------------------------------------------------------- frames and priorities
def test_split_frames_and_msgids():
    pack = _packer()
    hb = pack(_heartbeat())
    ack = pack(mavlink.MAVLink_command_ack_message(400, 0))
    imu = pack(mavlink.MAVLink_highres_imu_message(0, *([0.0] * 13), 0))
    v1 = mavlink1.MAVLink_heartbeat_message(2, 3, 0, 0, 0, 3).pack(mavlink1.MAVLink(None, 1, 1))
    assert v1[0] == 0xFE and split_frames(v1 + hb) == [v1, hb] and frame_msgid(v1) == 0
    data = b"\x00junk" + hb + ack + imu + hb[:5]  # leading junk, trailing truncated frame
    assert split_frames(data) == [hb, ack, imu]
    assert [frame_msgid(f) for f in split_frames(data)] == [0, 77, 105]
    assert split_frames(b"") == [] and split_frames(b"\x01\x02") == []
    assert frame_msgid(b"xyz") is None


def test_pack_frames_joins_whole_frames_under_the_size_and_split_frames_undoes_it():
    pack = _packer()
    frames = [pack(mavlink.MAVLink_highres_imu_message(i, *([0.5] * 13), 0)) for i in range(40)]
    n = len(frames[0])  # all alike: same message, same payload
    datagrams = pack_frames(frames, max_bytes=10 * n + 3)
    assert [len(split_frames(d)) for d in datagrams] == [10, 10, 10, 10]  # whole frames, never split
    assert [f for d in datagrams for f in split_frames(d)] == frames  # in order, nothing lost
    assert pack_frames(frames[:1], max_bytes=n - 1) == frames[:1]  # a frame longer than the limit goes alone
    assert pack_frames([]) == []
    with pytest.raises(ValueError, match="max_bytes"):
        pack_frames(frames, max_bytes=0)


def test_pymavlink_reads_every_message_of_a_packed_datagram():
    pack = _packer()
    frames = [pack(_heartbeat()), pack(mavlink.MAVLink_command_ack_message(400, 0)),
              pack(mavlink.MAVLink_highres_imu_message(7, *([0.0] * 13), 0))]  # fmt: skip
    (datagram,) = pack_frames(frames)
    reader = mavlink.MAVLink(None)
    msgs = reader.parse_buffer(datagram)
    assert [m.get_type() for m in msgs] == ["HEARTBEAT", "COMMAND_ACK", "HIGHRES_IMU"]


def test_priorities():
    pack = _packer()
    assert priority_of(pack(mavlink.MAVLink_command_ack_message(400, 0))) == Priority.CONTROL
    assert priority_of(pack(mavlink.MAVLink_param_value_message(b"X", 1.0, 9, 1, 0))) == Priority.CONTROL
    assert priority_of(pack(mavlink.MAVLink_mission_count_message(1, 1, 3, 0))) == Priority.CONTROL
    assert priority_of(pack(_heartbeat())) == Priority.STATUS
    assert priority_of(pack(mavlink.MAVLink_attitude_message(0, 0, 0, 0, 0, 0, 0))) == Priority.TELEMETRY
    imu = pack(mavlink.MAVLink_highres_imu_message(0, *([0.0] * 13), 0))
    assert priority_of(imu) == Priority.BULK
    # A datagram is as important as its most important frame.
    assert priority_of(imu + pack(mavlink.MAVLink_command_ack_message(400, 0))) == Priority.CONTROL
    assert priority_of(b"not mavlink") == Priority.BULK


# ---------------------------------------------------------------------- sockets
async def test_udpout_talks_to_pymavlink_udpin_and_hears_its_reply():
    peer = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=255, source_component=190)
    try:
        port = peer.port.getsockname()[1]
        async with Link([f"udpout:127.0.0.1:{port}"]) as link:
            link.send(_packer(1, 1)(_heartbeat()), Priority.STATUS)
            msg = await _recv_match(peer, type="HEARTBEAT")
            assert msg is not None and msg.get_srcSystem() == 1 and msg.type == mavlink.MAV_TYPE_QUADROTOR
            # mavutil answers the address it heard from: our one socket.
            peer.mav.command_ack_send(400, 0)
            data, endpoint_id, addr = await asyncio.wait_for(link.received.get(), TIMEOUT)
            assert endpoint_id == 0 and addr[1] == port
            (ack,) = _decode(data)
            assert ack.get_type() == "COMMAND_ACK" and ack.get_srcSystem() == 255
            stats = link.stats
            assert stats.packets_out == 1 and stats.packets_in == 1 and stats.send_errors == 0
            assert stats.bytes_in == len(data)
    finally:
        peer.close()


async def test_udpin_answers_every_client():
    async with Link(["udpin:127.0.0.1:0"]) as link:
        port = link.endpoints[0].local_address[1]
        link.send(_packer()(_heartbeat()))  # nobody has spoken yet: nothing to send to, no error
        assert link.stats.unsent == 1 and link.stats.send_errors == 0
        clients = [
            mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=s, source_component=190)
            for s in (201, 202)
        ]
        try:
            for c in clients:
                c.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            heard = {}
            for _ in clients:
                data, _, addr = await asyncio.wait_for(link.received.get(), TIMEOUT)
                heard[_decode(data)[0].get_srcSystem()] = addr
            assert set(heard) == {201, 202} and len(set(heard.values())) == 2
            assert sorted(link.endpoints[0].peers) == sorted(heard.values())

            link.send(_packer()(_heartbeat()))
            for c in clients:
                msg = await _recv_match(c, type="HEARTBEAT")
                assert msg is not None and msg.get_srcSystem() == 1
            assert link.stats.packets_out == 2
        finally:
            for c in clients:
                c.close()


async def test_sending_to_a_closed_port_never_raises():
    port = _free_udp_port()  # nobody listens there: ICMP port unreachable comes back
    async with Link([f"udpout:127.0.0.1:{port}"]) as link:
        for _ in range(5):
            link.send(b"\xfd" + b"\x00" * 11)
            await asyncio.sleep(0.01)  # let the ICMP errors arrive
        assert link.endpoints[0].is_open
        # Every datagram was handed over; whatever the kernel reported was counted, not raised.
        assert link.stats.packets_out + link.stats.send_errors >= 5
        # And the socket still works once someone does listen.
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as listener:
            listener.bind(("127.0.0.1", 0))
            listener.settimeout(TIMEOUT)
            async with Link([f"udpout:127.0.0.1:{listener.getsockname()[1]}"]) as other:
                other.send(b"hello")
                data, _ = await asyncio.to_thread(listener.recvfrom, 2048)
                assert data == b"hello"


async def test_send_after_close_is_counted_not_raised():
    link = Link([f"udpout:127.0.0.1:{_free_udp_port()}"])
    await link.open()
    link.close()
    link.send(b"late")
    assert link.stats.send_errors == 1


async def test_bind_conflict_names_the_url():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as holder:
        holder.bind(("127.0.0.1", 0))
        url = f"udpin:127.0.0.1:{holder.getsockname()[1]}"
        with pytest.raises(OSError, match=url):
            await Link([url]).open()


async def test_udpin_peers_expire_but_the_last_one_stays():
    now = [100.0]
    got = []
    ep = UdpEndpoint(
        "udpin:127.0.0.1:0", on_datagram=lambda d, i, a: got.append(a), peer_timeout_s=10.0, clock=lambda: now[0]
    )
    await ep.open()
    port = ep.local_address[1]
    a = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    b = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        loop = asyncio.get_running_loop()

        async def say(sock):
            n = len(got)
            sock.sendto(b"hi", ("127.0.0.1", port))
            while len(got) == n:
                await asyncio.sleep(0.005)
                assert loop.time() < deadline
            return got[-1]

        deadline = loop.time() + TIMEOUT
        addr_a = await say(a)
        now[0] += 5.0
        addr_b = await say(b)
        assert ep.peers == [addr_a, addr_b]
        now[0] += 6.0  # a silent for 11 s, b for 6 s
        assert ep.peers == [addr_b]
        now[0] += 60.0  # b silent too, but it is the last peer heard: kept
        assert ep.peers == [addr_b]
        await say(a)  # a comes back
        assert ep.peers == [addr_a]  # ...and b, long silent, goes
    finally:
        a.close()
        b.close()
        ep.close()


async def test_link_with_several_endpoints_broadcasts_to_all():
    listeners = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(2)]
    try:
        for s in listeners:
            s.bind(("127.0.0.1", 0))
            s.settimeout(TIMEOUT)
        urls = [f"udpout:127.0.0.1:{s.getsockname()[1]}" for s in listeners]
        async with Link(urls) as link:
            link.send(b"both")
            for i, s in enumerate(listeners):
                data, addr = await asyncio.to_thread(s.recvfrom, 2048)
                assert data == b"both"
                s.sendto(b"reply%d" % i, addr)  # answer the vehicle's source port
            # Replies come back tagged with the endpoint they arrived on.
            tags = sorted([(await asyncio.wait_for(link.received.get(), TIMEOUT))[:2] for _ in listeners])
            assert tags == [(b"reply0", 0), (b"reply1", 1)]
            assert set(link.stats_by_endpoint()) == {str(parse_url(u)) for u in urls}
    finally:
        for s in listeners:
            s.close()


async def test_link_through_a_radio_delays_both_directions():
    latency = 0.05
    radio = Radio(loss=0.0, latency_s=latency, baud=None, rng=np.random.default_rng(0))
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as ground:
        ground.bind(("127.0.0.1", 0))
        ground.settimeout(TIMEOUT)
        async with Link([f"udpout:127.0.0.1:{ground.getsockname()[1]}"], radio=radio) as link:
            loop = asyncio.get_running_loop()
            t0 = loop.time()
            link.send(_packer()(_heartbeat()))
            data, vehicle_addr = await asyncio.to_thread(ground.recvfrom, 2048)
            assert loop.time() - t0 >= latency * 0.9  # the radio held it back (lower bound only)
            assert _decode(data)[0].get_type() == "HEARTBEAT"

            t1 = loop.time()
            ground.sendto(_packer(255, 190)(mavlink.MAVLink_command_ack_message(400, 0)), vehicle_addr)
            data, endpoint_id, addr = await asyncio.wait_for(link.received.get(), TIMEOUT)
            assert loop.time() - t1 >= latency * 0.9
            assert endpoint_id == 0 and addr == ground.getsockname()
            assert radio.uplink.stats.delivered == 1 and radio.downlink.stats.delivered == 1


async def test_on_receive_callback_replaces_the_queue():
    got = []
    async with Link(["udpin:127.0.0.1:0"], on_receive=lambda d, i, a: got.append((d, i))) as link:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.sendto(b"x", link.endpoints[0].local_address)
            deadline = asyncio.get_running_loop().time() + TIMEOUT
            while not got:
                await asyncio.sleep(0.005)
                assert asyncio.get_running_loop().time() < deadline
    assert got == [(b"x", 0)] and link.received.empty()


# ---------------------------------------------------------------------- the radio (sans-IO)
def test_radio_validates_its_settings():
    for kwargs in (dict(loss=-0.1), dict(loss=1.5), dict(latency_s=-1.0), dict(baud=0), dict(baud=float("inf"))):
        with pytest.raises(ValueError):
            Radio(rng=np.random.default_rng(0), **kwargs)
    with pytest.raises(ValueError, match="rng"):
        Radio(loss=0.1)


def test_radio_loss_rate_is_statistically_right():
    n, loss = 20_000, 0.3
    radio = Radio(loss=loss, latency_s=0.0, baud=None, rng=np.random.default_rng(42))
    for i in range(n):
        radio.send(b"x" * 20, Priority.TELEMETRY, now_s=i * 1e-3)
        radio.receive(b"y" * 20, Priority.CONTROL, now_s=i * 1e-3)
    down = len(radio.poll_sent(n))
    up = len(radio.poll_received(n))
    sigma = np.sqrt(loss * (1 - loss) / n)
    for delivered in (down, up):
        assert abs((1 - delivered / n) - loss) < 5 * sigma
    assert down != up  # independent random streams per direction
    assert radio.downlink.stats.lost == n - down and radio.uplink.stats.lost == n - up


def test_radio_loss_extremes():
    radio = Radio(loss=1.0, rng=np.random.default_rng(0))
    radio.send(b"x", Priority.CONTROL, 0.0)
    assert radio.poll_sent(1.0) == [] and radio.downlink.stats.lost == 1
    radio = Radio(loss=0.0)  # no rng needed without loss
    radio.send(b"x", Priority.CONTROL, 0.0, meta="m")
    assert radio.poll_sent(0.0) == [(b"x", "m")]


def test_radio_latency_without_bandwidth_limit():
    radio = Radio(latency_s=0.2)
    radio.send(b"a", Priority.BULK, now_s=1.0)
    radio.send(b"b", Priority.BULK, now_s=1.1)
    assert radio.next_event_s() == pytest.approx(1.2)
    assert radio.poll_sent(1.199) == []
    assert radio.poll_sent(1.2) == [(b"a", None)]
    assert radio.poll_sent(1.299) == []
    assert radio.poll_sent(1.3) == [(b"b", None)]
    assert radio.next_event_s() is None


def test_radio_latency_includes_air_time():
    baud, latency = 57600, 0.03
    ch = RadioChannel(latency_s=latency, baud=baud)
    sizes = [100, 50, 280]
    for k, n in enumerate(sizes):
        ch.offer(bytes([k]) * n, Priority.STATUS, now_s=0.0, meta=k)
    # Back to back on the air: each arrives latency after its last byte left.
    t_end = np.cumsum([n * 10 / baud for n in sizes])
    for k, t in enumerate(t_end):
        assert [m for _, m in ch.poll(t + latency - 1e-9)] == []
        assert [m for _, m in ch.poll(t + latency + 1e-9)] == [k]


def test_radio_is_deterministic_given_the_seed():
    def run(seed):
        radio = Radio(loss=0.2, latency_s=0.01, baud=19200, rng=np.random.default_rng(seed))
        out = []
        for i in range(3000):
            t = i * 0.002
            radio.send(bytes([i % 256]) * (20 + i % 60), Priority(i % 4), t, meta=i)
            radio.receive(bytes([i % 256]) * 30, Priority(i % 4), t, meta=-i)
            out += [m for _, m in radio.poll_sent(t)] + [m for _, m in radio.poll_received(t)]
        return out, radio.radio_status_fields()

    assert run(7) == run(7)
    assert run(7)[0] != run(8)[0]


def test_queue_evicts_lower_priority_and_refuses_when_only_higher_queued():
    ch = RadioChannel(baud=10_000, queue_s=0.1)  # 1000 bytes/s, queue 100 bytes -> minimum 560 bytes
    cap = ch.queue_capacity
    assert cap == 560
    assert ch.offer(b"A" * 50, Priority.BULK, 0.0, "on-air")  # idle: straight on the air
    for k in range(5):
        assert ch.offer(b"b" * 100, Priority.BULK, 0.0, f"bulk{k}")
    assert ch.offer(b"t" * 50, Priority.TELEMETRY, 0.0, "tele")  # 550 queued
    assert ch.queued_bytes == 550
    # A command that does not fit evicts the oldest bulk packet, not the telemetry.
    assert ch.offer(b"c" * 100, Priority.CONTROL, 0.0, "cmd")
    assert ch.stats.dropped_queue == {Priority.BULK: 1}
    # Bulk does not evict bulk: refused.
    assert not ch.offer(b"b" * 100, Priority.BULK, 0.0, "late-bulk")
    assert ch.stats.dropped_queue == {Priority.BULK: 2}
    # The transmitter serves the highest priority first, FIFO within a level.
    order = [m for _, m in ch.poll(10.0)]
    assert order == ["on-air", "cmd", "tele", "bulk1", "bulk2", "bulk3", "bulk4"]
    # Fill with commands: a further command is refused (over capacity), nothing else is lost.
    ch = RadioChannel(baud=10_000, queue_s=0.1)
    ch.offer(b"x" * 10, Priority.CONTROL, 0.0)
    while ch.offer(b"c" * 100, Priority.CONTROL, 0.0):
        pass
    assert ch.stats.dropped_queue == {Priority.CONTROL: 1}


def _stream_set():
    """A default-ish telemetry set (rates in Hz), with a priority per frame from `priority_of`."""
    pack = _packer()
    z = [0.0] * 13
    streams = [
        (1, pack(_heartbeat())),
        (1, pack(mavlink.MAVLink_sys_status_message(0, 0, 0, 500, 12000, -1, -1, 0, 0, 0, 0, 0, 0))),
        (2, pack(mavlink.MAVLink_command_ack_message(400, 0))),
        (20, pack(mavlink.MAVLink_param_value_message(b"MPC_XY_P", 0.95, 9, 250, 7))),  # a param download
        (50, pack(mavlink.MAVLink_attitude_message(0, 0.1, 0.2, 0.3, 0, 0, 0))),
        (30, pack(mavlink.MAVLink_local_position_ned_message(0, 1, 2, 3, 0, 0, 0))),
        (10, pack(mavlink.MAVLink_global_position_int_message(0, 473977420, 85455940, 500, 10, 0, 0, 0, 0))),
        (10, pack(mavlink.MAVLink_vfr_hud_message(0, 0, 0, 50, 10.0, 0))),
        (50, pack(mavlink.MAVLink_highres_imu_message(0, *z, 0))),
        (50, pack(mavlink.MAVLink_servo_output_raw_message(0, 0, *([1500] * 8)))),
        (20, pack(mavlink.MAVLink_rc_channels_message(0, 8, *([1500] * 18), 255))),
    ]
    return [(rate, frame, priority_of(frame)) for rate, frame in streams]


def test_57600_baud_radio_carries_default_telemetry_trimmed_by_priority():
    baud, latency, duration = 57600, 0.02, 20.0
    streams = _stream_set()
    capacity = baud / 10  # bytes per second, 8N1
    offered_rate = sum(rate * len(frame) for rate, frame, _ in streams)
    high_rate = sum(rate * len(frame) for rate, frame, p in streams if p >= Priority.STATUS)
    assert offered_rate > 1.15 * capacity > high_rate  # over capacity overall, not with high priority alone

    events = sorted((k / rate, j) for j, (rate, _, _) in enumerate(streams) for k in range(int(duration * rate)))
    radio = Radio(loss=0.0, latency_s=latency, baud=baud, rng=np.random.default_rng(3))
    offered = np.zeros(4, int)
    delivered = np.zeros(4, int)
    delivered_bytes = 0
    worst_high_delay = 0.0
    for t, j in events:
        _, frame, p = streams[j]
        radio.send(frame, p, t, meta=(p, t))
        offered[p] += 1
        for data, (pp, t_sent) in radio.poll_sent(t):
            delivered[pp] += 1
            delivered_bytes += len(data)
            if pp >= Priority.STATUS:
                worst_high_delay = max(worst_high_delay, t - t_sent)
    for data, (pp, _) in radio.poll_sent(duration + 10):
        delivered[pp] += 1
        delivered_bytes += len(data)

    drops = radio.downlink.stats.dropped_queue
    # Commands, acks, params and liveness all arrive: never dropped while they alone fit.
    assert delivered[Priority.CONTROL] == offered[Priority.CONTROL]
    assert delivered[Priority.STATUS] == offered[Priority.STATUS]
    assert drops.get(Priority.CONTROL, 0) == 0 and drops.get(Priority.STATUS, 0) == 0
    # The radio is used to its capacity, not beyond it.
    assert delivered_bytes <= capacity * (duration + 0.5)
    assert delivered_bytes >= 0.95 * capacity * duration
    # Trimmed by priority: bulk goes first, telemetry survives better.
    ratio = delivered / offered
    assert ratio[Priority.BULK] < ratio[Priority.TELEMETRY]
    assert drops.get(Priority.BULK, 0) > 0
    # ...and nothing waits long: the queue is bounded (0.25 s of air time by default).
    assert worst_high_delay < 0.25 + latency + 0.1


def test_high_priority_never_dropped_under_capacity_even_in_a_flood():
    baud = 19200
    capacity = baud / 10
    radio = Radio(baud=baud, rng=np.random.default_rng(0))
    high = b"H" * 40
    flood = b"f" * 200
    t, dt_high, dt_flood = 0.0, len(high) / (0.8 * capacity), len(flood) / (3.0 * capacity)  # 80% + 300%
    next_high = next_flood = 0.0
    sent_high = got_high = got_flood = 0
    while t < 30.0:
        if next_high <= next_flood:
            t = next_high
            radio.send(high, Priority.CONTROL, t)
            sent_high += 1
            next_high += dt_high
        else:
            t = next_flood
            radio.send(flood, Priority.BULK, t)
            next_flood += dt_flood
        for data, _ in radio.poll_sent(t) + (radio.poll_sent(t + 60) if t >= 30.0 else []):
            got_high += data == high
            got_flood += data == flood
    assert radio.downlink.stats.dropped_queue.get(Priority.CONTROL, 0) == 0
    assert got_high == sent_high
    assert radio.downlink.stats.dropped_queue.get(Priority.BULK, 0) > 0
    # The flood gets what is left: about 20% of the capacity.
    assert 0.1 * capacity * 30 < got_flood * len(flood) < 0.3 * capacity * 30


def test_radio_status_fields():
    radio = Radio(loss=0.5, latency_s=0.0, baud=9600, rng=np.random.default_rng(1))
    fields = radio.radio_status_fields()
    assert set(fields) == set(mavlink.MAVLink_radio_status_message.fieldnames)
    assert fields["rssi"] == fields["remrssi"] == 127 and fields["txbuf"] == 100
    assert fields["noise"] == fields["remnoise"] == 0 and fields["fixed"] == 0 and fields["rxerrors"] == 0
    for i in range(400):
        radio.receive(b"u" * 30, Priority.CONTROL, i * 0.001)
        radio.send(b"d" * 30, Priority.BULK, i * 0.001)
    fields = radio.radio_status_fields()
    assert fields["txbuf"] < 50  # the downlink queue is filling up
    assert fields["rxerrors"] == radio.uplink.stats.dropped > 100
    assert 0 <= fields["rssi"] <= 254
    # The dict packs straight into a RADIO_STATUS message.
    frame = _packer()(mavlink.MAVLink_radio_status_message(**fields))
    (msg,) = _decode(frame)
    assert msg.rxerrors == fields["rxerrors"]
    assert Radio().radio_status_fields()["rssi"] == 254  # a perfect link; 255 would mean "unknown"


def test_zero_length_packets_do_not_confuse_the_queue():
    ch = RadioChannel(baud=1000)
    ch.offer(b"x" * 100, Priority.BULK, 0.0)  # on the air for 1 s
    ch.offer(b"", Priority.BULK, 0.0, "empty")
    ch.offer(b"y", Priority.BULK, 0.0, "y")
    assert ch.next_event_s() == pytest.approx(1.0)
    assert [m for _, m in ch.poll(2.0)] == [None, "empty", "y"]
    assert ch.next_event_s() is None


async def test_manual_pump_for_a_lockstep_scheduler():
    now = [0.0]
    radio = Radio(latency_s=5.0)  # in the scheduler's time, not the wall clock's
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as ground:
        ground.bind(("127.0.0.1", 0))
        ground.settimeout(TIMEOUT)
        url = f"udpout:127.0.0.1:{ground.getsockname()[1]}"
        async with Link([url], radio=radio, auto_pump=False, clock=lambda: now[0]) as link:
            link.send(b"tick")
            now[0] = 4.9
            link.pump()
            assert radio.downlink.stats.delivered == 0
            link.pump(5.0)
            assert radio.downlink.stats.delivered == 1
            data, _ = await asyncio.to_thread(ground.recvfrom, 2048)
            assert data == b"tick"
