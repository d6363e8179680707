"""MAVLink over TCP: the stream framer (sans-IO), then real loopback TCP both ways with ephemeral ports."""

from __future__ import annotations

import asyncio
import os
import socket
import time

os.environ.setdefault("MAVLINK20", "1")

import pytest  # noqa: E402
from pymavlink import mavutil  # noqa: E402

from autopilot.wire.link import Link  # noqa: E402
from autopilot.wire.urls import parse_url  # noqa: E402
from autopilot.wire._dialect import mavlink as M  # noqa: E402
from autopilot.wire.tcp_link import MAX_WRITE_BUFFER, StreamFramer, TcpEndpoint  # noqa: E402
from tests.processes import START_TIMEOUT_S, AutopilotSubprocess  # noqa: E402


def frames(n: int) -> list[bytes]:
    mav = M.MAVLink(None, 255, 190)
    out = []
    for i in range(n):
        msg = M.MAVLink_statustext_message(M.MAV_SEVERITY_INFO, f"frame {i}".encode())
        out.append(bytes(msg.pack(mav)))
    return out


def free_tcp_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_urls():
    assert parse_url("tcp:127.0.0.1:5760").scheme == "tcpout"  # pymavlink's tcp: connects
    assert parse_url("tcpin:0.0.0.0:5760").is_server and parse_url("tcpout:h:1").is_tcp
    with pytest.raises(ValueError, match="tcpout needs a destination port"):
        parse_url("tcpout:127.0.0.1:0")


@pytest.mark.parametrize("cut", range(1, 40))
def test_a_frame_cut_anywhere_comes_out_whole(cut):
    a, b = frames(2)
    framer = StreamFramer()
    stream = b"\x00junk" + a + b
    got = framer.feed(stream[:cut]) + framer.feed(stream[cut:])
    assert got == [a, b] and framer.skipped_bytes == 5 and framer.pending_bytes == 0


def test_byte_by_byte_and_garbage_between_frames():
    fs = frames(3)
    stream = fs[0] + b"\x11\x22" + fs[1] + fs[2][:5]
    framer = StreamFramer()
    got = [f for byte in stream for f in framer.feed(bytes([byte]))]
    assert got == fs[:2] and framer.pending_bytes == 5 and framer.feed(fs[2][5:]) == [fs[2]]


async def test_tcpin_serves_one_client_at_a_time_and_reassembles_split_frames():
    got: list[tuple[bytes, tuple]] = []
    link = Link(["tcpin:127.0.0.1:0"], on_receive=lambda d, e, a: got.append((d, a)))
    async with link:
        ep = link.endpoints[0]
        assert isinstance(ep, TcpEndpoint)
        port = ep.local_address[1]
        first = socket.create_connection(("127.0.0.1", port))
        first.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        second = socket.create_connection(("127.0.0.1", port))
        a, b = frames(2)
        first.sendall(a[:7])  # one frame in two TCP segments, apart in time
        await asyncio.sleep(0.2)
        first.sendall(a[7:] + b[:3])
        await asyncio.sleep(0.2)
        first.sendall(b[3:])
        second.sendall(a)  # waits: the first client is served
        for _ in range(50):
            if len(got) >= 2 and ep.waiting == 1:
                break
            await asyncio.sleep(0.05)
        assert [d for d, _ in got] == [a, b]
        assert ep.waiting == 1
        link.send(b)  # to the served client only
        first.settimeout(5)
        assert first.recv(4096) == b
        first.close()  # the first leaves: the second is served, its waiting bytes read
        for _ in range(50):
            if len(got) == 3:
                break
            await asyncio.sleep(0.05)
        assert got[2][0] == a and ep.waiting == 0
        second.close()


async def test_a_slow_reader_is_dropped_and_counted_never_blocks():
    link = Link(["tcpin:127.0.0.1:0"])
    async with link:
        port = link.endpoints[0].local_address[1]
        reader = socket.create_connection(("127.0.0.1", port))  # never reads
        reader.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        await asyncio.sleep(0.1)
        chunk = b"".join(frames(20))
        for _ in range(4 * (MAX_WRITE_BUFFER + 4 * 1024 * 1024) // len(chunk)):
            link.send(chunk)  # returns at once every time: nothing waits for the reader
        stats = link.stats
        assert stats.send_errors > 0 and stats.packets_out > 0
        assert link.endpoints[0]._active.transport.get_write_buffer_size() <= MAX_WRITE_BUFFER
        reader.close()


@pytest.mark.e2e
def test_tcpout_connects_and_reconnects_when_the_peer_goes_away(tmp_path):
    """quad-autopilot --mavlink tcpout: against pymavlink's tcpin listener, twice (the listener restarts)."""
    port = free_tcp_port()
    udp_sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    udp_sink.bind(("127.0.0.1", 0))
    ap = AutopilotSubprocess(tmp_path, udp_sink.getsockname()[1], "--mavlink", f"tcpout:127.0.0.1:{port}",
                             speedup=1, log_dir=False)  # fmt: skip
    try:
        for _ in range(2):
            listener = mavutil.mavlink_connection(f"tcpin:127.0.0.1:{port}", source_system=255, source_component=190)
            try:
                hb = listener.wait_heartbeat(timeout=START_TIMEOUT_S)
                assert hb is not None and hb.get_srcSystem() == 1, ap.stderr()
                listener.mav.param_request_read_send(1, 1, b"MIS_TAKEOFF_ALT", -1)
                assert listener.recv_match(type="PARAM_VALUE", blocking=True, timeout=10) is not None
            finally:
                listener.close()
        assert ap.alive(), ap.stderr()
    finally:
        ap.stop()
        udp_sink.close()


@pytest.fixture(scope="module")
def tcpin(tmp_path_factory):
    """One ``quad-autopilot --mavlink tcpin`` for the module's clients, one after the other: (process, port)."""
    port = free_tcp_port()
    udp_sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    udp_sink.bind(("127.0.0.1", 0))
    ap = AutopilotSubprocess(tmp_path_factory.mktemp("tcpin"), udp_sink.getsockname()[1], "--mavlink",
                             f"tcpin:127.0.0.1:{port}", speedup=1, log_dir=False)  # fmt: skip
    try:
        yield ap, port
    finally:
        ap.stop()
        udp_sink.close()


@pytest.mark.e2e
def test_pymavlink_tcp_client_flies_against_tcpin(tcpin):
    """pymavlink's mavutil tcp: (a real third-party client) against quad-autopilot --mavlink tcpin."""
    ap, port = tcpin
    conn = None
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        while conn is None:
            try:
                conn = mavutil.mavlink_connection(f"tcp:127.0.0.1:{port}", source_system=255, source_component=190,
                                                  autoreconnect=False)  # fmt: skip
            except OSError:
                assert ap.alive() and time.monotonic() < deadline, ap.stderr()
                time.sleep(0.5)
        hb = conn.wait_heartbeat(timeout=20)
        assert hb is not None and hb.get_srcSystem() == 1, ap.stderr()
        conn.mav.param_request_read_send(1, 1, b"MIS_TAKEOFF_ALT", -1)
        value = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=10)
        assert value is not None and value.param_value == pytest.approx(2.5)
        conn.mav.command_long_send(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
                                   0, 0, 0, 0, 0, 0)  # fmt: skip
        ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=10)
        assert ack is not None and ack.result == M.MAV_RESULT_ACCEPTED
        # a stream of telemetry, parsed by pymavlink without a bad frame
        kinds = set()
        end = time.monotonic() + 3
        while time.monotonic() < end:
            m = conn.recv_match(blocking=True, timeout=1)
            if m is not None:
                kinds.add(m.get_type())
        assert {"HEARTBEAT", "ATTITUDE", "SYS_STATUS"} <= kinds and "BAD_DATA" not in kinds, kinds
    finally:
        if conn is not None:
            conn.close()


@pytest.mark.e2e
async def test_the_ground_station_client_connects_over_tcp(tcpin):
    """VehicleClient.connect("tcp:...") (what quad-gcs and quad-mission --connect use) against tcpin.

    The same tcpin autopilot as the pymavlink test's: a second client after the first one left.
    """
    from groundstation.client import VehicleClient

    ap, port = tcpin
    client = None
    deadline = time.monotonic() + START_TIMEOUT_S
    while client is None:  # until the autopilot listens (tcpout retries the connection meanwhile)
        try:
            client = await VehicleClient.connect(f"tcp:127.0.0.1:{port}", timeout_s=5)
        except (TimeoutError, OSError, ConnectionError):
            assert ap.alive() and time.monotonic() < deadline, ap.stderr()
    async with client:
        assert await client.get_param("MIS_TAKEOFF_ALT", timeout_s=3) == pytest.approx(2.5)
        assert (await client.set_param("MIS_TAKEOFF_ALT", 3.0)).value == pytest.approx(3.0)
