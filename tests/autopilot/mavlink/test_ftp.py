"""MAVLink FTP: the vehicle's read-only files, sans-IO over real MAVLink bytes and against pymavlink's client."""

from __future__ import annotations

import struct
import time

import pytest

from autopilot.mavlink import ftp
from autopilot.mavlink.component_metadata import GENERAL_PATH
from autopilot.wire._dialect import mavlink
from tests.autopilot.mavlink.conftest import Wire, types

BIG = bytes(range(256)) * 70  # 17 920 bytes: more than one burst of 64 x 239
FILES = ftp.FileTree({"/etc/extras/a.json": b'{"x": 1}\n', "/etc/extras/big.bin": BIG, "/etc/readme": b"r"})


def request(opcode: int, data: bytes = b"", seq: int = 7, session: int = 0, offset: int = 0, size=None,
            target=(1, 1)):  # fmt: skip
    size = len(data) if size is None else size
    payload = ftp.HEADER.pack(seq, session, opcode, size, 0, 0, 0, offset) + data
    return mavlink.MAVLink_file_transfer_protocol_message(0, *target, list(payload.ljust(ftp.PAYLOAD_LEN, b"\0")))


def header(msg):
    """(seq, session, opcode, size, req_opcode, burst_complete, offset) of a reply."""
    seq, session, opcode, size, req_opcode, burst, _pad, offset = ftp.HEADER.unpack_from(bytes(msg.payload))
    return seq, session, opcode, size, req_opcode, burst, offset


def data_of(msg) -> bytes:
    size = header(msg)[3]
    return bytes(msg.payload)[ftp.HEADER.size : ftp.HEADER.size + size]


def error_of(msg) -> int:
    assert header(msg)[2] == ftp.OP_NAK, header(msg)
    return data_of(msg)[0]


@pytest.fixture
def server() -> ftp.FtpServer:
    return ftp.FtpServer(1, 1, FILES)


@pytest.mark.parametrize(
    ("opcode", "path", "error"),
    [
        (ftp.OP_OPEN_FILE_RO, b"@PARAM/param.pck?withdefaults=1", ftp.ERR_FILE_NOT_FOUND),  # MAVProxy on connect
        (ftp.OP_LIST_DIRECTORY, b"/APM/LOGS", ftp.ERR_FILE_NOT_FOUND),
        (ftp.OP_LIST_DIRECTORY, b"/etc/extras/a.json", ftp.ERR_FILE_NOT_FOUND),  # a file is not a directory
        (ftp.OP_OPEN_FILE_RO, b"/etc/../etc/readme", ftp.ERR_FILE_NOT_FOUND),  # never out of the root
        (ftp.OP_CALC_FILE_CRC32, b"/x", ftp.ERR_FILE_NOT_FOUND),
        (ftp.OP_CREATE_FILE, b"/x", ftp.ERR_FILE_PROTECTED),
        (ftp.OP_REMOVE_FILE, b"/etc/readme", ftp.ERR_FILE_PROTECTED),  # read-only
        (ftp.OP_REMOVE_FILE, b"/nothing", ftp.ERR_FILE_NOT_FOUND),
        (ftp.OP_BURST_READ_FILE, b"", ftp.ERR_INVALID_SESSION),
        (ftp.OP_READ_FILE, b"", ftp.ERR_INVALID_SESSION),
        (16, b"/", ftp.ERR_UNKNOWN_COMMAND),  # ListDirectoryWithTime (an extension): MAVProxy falls back
        (0, b"", ftp.ERR_UNKNOWN_COMMAND),
    ],
)
def test_requests_get_a_nak_with_the_spec_error(wire, server, opcode, path, error):
    (reply,) = wire.exchange(server.handle, request(opcode, path, seq=41, session=3))
    assert (reply.target_system, reply.target_component) == (wire.gcs.srcSystem, wire.gcs.srcComponent)
    assert header(reply)[:5] == (42, 3, ftp.OP_NAK, 1, opcode) and error_of(reply) == error
    assert server.counters.naks == 1


def test_an_empty_tree_lists_an_empty_root_and_oversized_data_is_refused(wire):
    server = ftp.FtpServer(1, 1)
    (reply,) = wire.exchange(server.handle, request(ftp.OP_LIST_DIRECTORY, b"/"))
    assert error_of(reply) == ftp.ERR_EOF
    (reply,) = wire.exchange(server.handle, request(ftp.OP_OPEN_FILE_RO, b"/f", size=240))
    assert error_of(reply) == ftp.ERR_INVALID_DATA_SIZE


def test_directories_list_in_pages_by_entry_offset_then_end_of_file(wire, server):
    (root,) = wire.exchange(server.handle, request(ftp.OP_LIST_DIRECTORY, b"/"))
    assert header(root)[2] == ftp.OP_ACK and data_of(root) == b"Detc\0"
    (extras,) = wire.exchange(server.handle, request(ftp.OP_LIST_DIRECTORY, b"etc/extras/", seq=8))
    assert data_of(extras) == b"Fa.json\t9\0Fbig.bin\t17920\0"
    (rest,) = wire.exchange(server.handle, request(ftp.OP_LIST_DIRECTORY, b"/etc", seq=9, offset=1))
    assert data_of(rest) == b"Freadme\t1\0"
    (end,) = wire.exchange(server.handle, request(ftp.OP_LIST_DIRECTORY, b"/etc", seq=10, offset=2))
    assert error_of(end) == ftp.ERR_EOF


def test_open_read_crc_and_terminate(wire, server):
    (opened,) = wire.exchange(server.handle, request(ftp.OP_OPEN_FILE_RO, b"/etc/extras/big.bin", seq=1, session=9))
    assert header(opened)[:3] == (2, 9, ftp.OP_ACK) and struct.unpack("<I", data_of(opened)) == (len(BIG),)
    (part,) = wire.exchange(server.handle, request(ftp.OP_READ_FILE, seq=2, session=9, offset=1000, size=100))
    assert data_of(part) == BIG[1000:1100] and header(part)[6] == 1000
    (full,) = wire.exchange(server.handle, request(ftp.OP_READ_FILE, seq=3, session=9, offset=17900, size=0))
    assert data_of(full) == BIG[17900:]  # size 0: as much as fits
    (eof,) = wire.exchange(server.handle, request(ftp.OP_READ_FILE, seq=4, session=9, offset=len(BIG)))
    assert error_of(eof) == ftp.ERR_EOF
    (crc,) = wire.exchange(server.handle, request(ftp.OP_CALC_FILE_CRC32, b"/etc/extras/a.json", seq=5))
    assert struct.unpack("<I", data_of(crc)) == (reference_crc32(b'{"x": 1}\n'),)
    (done,) = wire.exchange(server.handle, request(ftp.OP_TERMINATE_SESSION, seq=6, session=9))
    assert header(done)[2] == ftp.OP_ACK and server.open_sessions == 0
    (gone,) = wire.exchange(server.handle, request(ftp.OP_READ_FILE, seq=7, session=9))
    assert error_of(gone) == ftp.ERR_INVALID_SESSION


def reference_crc32(data: bytes) -> int:
    """PX4's generate_crc.py CRC32, bit by bit: reflected 0xEDB88320, zero seed, no final inversion."""
    crc = 0
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = (crc >> 1) ^ (0xEDB88320 if crc & 1 else 0)
    return crc


def burst(wire, server, offset: int, seq: int, session: int = 4, size: int = 239) -> list:
    return wire.exchange(server.handle, request(ftp.OP_BURST_READ_FILE, seq=seq, session=session, offset=offset,
                                                size=size))  # fmt: skip


def test_burst_read_to_end_of_file(wire, server):
    """Bursts of 64 packets with consecutive sequence numbers, the last marked complete; then EndOfFile."""
    wire.exchange(server.handle, request(ftp.OP_OPEN_FILE_RO, b"/etc/extras/big.bin", seq=1, session=4))
    first = burst(wire, server, 0, seq=2)
    assert len(first) == ftp.BURST_PACKETS and types(first) == ["FILE_TRANSFER_PROTOCOL"] * len(first)
    assert [header(m)[0] for m in first] == list(range(3, 3 + len(first)))
    assert [header(m)[5] for m in first] == [0] * (len(first) - 1) + [1]  # burst_complete on the last only
    got = b"".join(data_of(m) for m in first)
    assert [header(m)[6] for m in first] == list(range(0, len(got), 239))
    second = burst(wire, server, len(got), seq=100)
    assert {header(m)[2] for m in second} == {ftp.OP_ACK} and header(second[-1])[5] == 1
    assert 0 < header(second[-1])[3] < 239  # a short last packet: the end (MAVProxy's and pymavlink's test)
    assert got + b"".join(data_of(m) for m in second) == BIG
    (past,) = burst(wire, server, len(BIG), seq=200)
    assert error_of(past) == ftp.ERR_EOF and header(past)[5] == 1


def test_burst_honours_the_requested_packet_size(wire, server):
    wire.exchange(server.handle, request(ftp.OP_OPEN_FILE_RO, b"/etc/extras/a.json", seq=1, session=4))
    packets = burst(wire, server, 0, seq=2, size=4)
    assert [data_of(m) for m in packets] == [b'{"x"', b": 1}", b"\n"] and header(packets[-1])[5] == 1


def test_a_repeated_request_gets_the_same_reply_not_a_second_action(wire, server):
    """The spec's retry rule: the reply was lost, so the same sequence number comes again."""
    open_req = request(ftp.OP_OPEN_FILE_RO, b"/etc/extras/a.json", seq=65535, session=2)
    first = wire.exchange(server.handle, open_req)
    again = wire.exchange(server.handle, open_req)
    assert bytes(first[0].payload) == bytes(again[0].payload) and header(first[0])[0] == 0  # seq wraps
    assert header(again[0])[2] == ftp.OP_ACK and server.counters.retries == 1 and server.open_sessions == 1
    stop = request(ftp.OP_TERMINATE_SESSION, seq=0, session=2)
    assert [header(m)[2] for m in wire.exchange(server.handle, stop) + wire.exchange(server.handle, stop)] == [
        ftp.OP_ACK, ftp.OP_ACK]  # fmt: skip
    one_burst = request(ftp.OP_BURST_READ_FILE, seq=5, session=2)
    wire.exchange(server.handle, request(ftp.OP_OPEN_FILE_RO, b"/etc/extras/a.json", seq=4, session=2))
    assert [bytes(m.payload) for m in wire.exchange(server.handle, one_burst)] == [
        bytes(m.payload) for m in wire.exchange(server.handle, one_burst)]  # fmt: skip


def test_sessions_are_per_client_reset_closes_only_the_senders_and_the_oldest_make_room(server):
    gcs_a, gcs_b = Wire(gcs=(255, 190)), Wire(gcs=(245, 158))
    for w in (gcs_a, gcs_b):
        (ack,) = w.exchange(server.handle, request(ftp.OP_OPEN_FILE_RO, b"/etc/readme", seq=1, session=0))
        assert header(ack)[2] == ftp.OP_ACK
    (reset,) = gcs_a.exchange(server.handle, request(ftp.OP_RESET_SESSIONS, seq=2))
    assert header(reset)[2] == ftp.OP_ACK
    (closed,) = gcs_a.exchange(server.handle, request(ftp.OP_READ_FILE, seq=3, session=0))
    (still,) = gcs_b.exchange(server.handle, request(ftp.OP_READ_FILE, seq=3, session=0))
    assert error_of(closed) == ftp.ERR_INVALID_SESSION and data_of(still) == b"r"
    for session in range(1, ftp.MAX_SESSIONS + 1):  # one more than fits, with gcs_b's session 0
        gcs_a.exchange(server.handle, request(ftp.OP_OPEN_FILE_RO, b"/etc/readme", seq=10 + session, session=session))
    assert server.open_sessions == ftp.MAX_SESSIONS and server.counters.sessions_evicted == 1
    (evicted,) = gcs_b.exchange(server.handle, request(ftp.OP_READ_FILE, seq=4, session=0))
    assert error_of(evicted) == ftp.ERR_INVALID_SESSION


def test_other_targets_replies_and_short_payloads_are_not_answered(server):
    assert server.handle(request(ftp.OP_OPEN_FILE_RO, b"/f", target=(2, 1))) == []
    assert server.handle(request(ftp.OP_NAK)) == []  # a reply is never answered (two servers cannot loop)
    short = mavlink.MAVLink_file_transfer_protocol_message(0, 1, 1, [0] * ftp.PAYLOAD_LEN)
    short.payload = [0, 0, 4]
    assert server.handle(short) == [] and server.counters.malformed == 1


def test_vehicle_protocol_serves_its_metadata_files(vehicle):
    from tests.autopilot.test_vehicle_protocol import Ground

    ground = Ground(vehicle)
    replies = [m for m in ground.send(request(ftp.OP_OPEN_FILE_RO, b"@PARAM/param.pck")) if m.get_type() != "STATUSTEXT"]
    assert types(replies) == ["FILE_TRANSFER_PROTOCOL"] and error_of(replies[0]) == ftp.ERR_FILE_NOT_FOUND
    (listing,) = [m for m in ground.send(request(ftp.OP_LIST_DIRECTORY, b"/etc/extras", seq=8))
                  if m.get_type() == "FILE_TRANSFER_PROTOCOL"]  # fmt: skip
    names = [e.split(b"\t")[0] for e in data_of(listing).split(b"\0") if e]
    assert names == [b"Fcomponent_general.json", b"Fparameters.json.xz"]


@pytest.mark.e2e
def test_pymavlink_ftp_client_lists_and_fetches_over_udp(tmp_path):
    """pymavlink's own MAVFTP client, over real UDP: FileNotFound for ArduPilot's file, our files in full."""
    mavftp = pytest.importorskip("pymavlink.mavftp")
    from tests.autopilot.test_autopilot_e2e import AutopilotProcess

    ap = AutopilotProcess(tmp_path, speedup=1, log_dir=False)
    try:
        ap.connect()
        client = mavftp.MAVFTP(ap.gcs.conn, 1, 1)
        client.cmd_get(["@PARAM/param.pck"])
        ret = client.process_ftp_reply("OpenFileRO", timeout=10)
        assert ret.error_code == mavftp.FtpError.FileNotFound, ret.error_code
        listing = client.cmd_list(["/etc/extras"])
        assert listing.error_code == mavftp.FtpError.Success
        assert sorted(e.name for e in client.list_result) == ["component_general.json", "parameters.json.xz"]
        local = tmp_path / "general.json"
        client.cmd_get([GENERAL_PATH, str(local)])
        ret = client.process_ftp_reply("OpenFileRO", timeout=10)
        assert ret.error_code == mavftp.FtpError.Success, ret.error_code
        from autopilot.mavlink.component_metadata import ComponentMetadata
        from autopilot.parameters import SPECS

        assert local.read_bytes() == ComponentMetadata.from_specs(SPECS).files[GENERAL_PATH]
    finally:
        ap.stop()


@pytest.mark.e2e
def test_mavproxys_ftp_module_lists_fetches_and_checks_the_crc(tmp_path, monkeypatch):
    """MAVProxy's ``ftp`` module as its users type it, against ``quad-autopilot`` already up.

    (Started together with a vehicle that takes more than ~10 s to come up, MAVProxy prints "FTP: request
    timed out" on connect: its parameter module starts an FTP download at once, and with a ``udpin`` master
    every request before the vehicle's first packet goes nowhere; the vehicle never sees them.)
    """
    from autopilot.mavlink.component_metadata import PARAMETER_PATH, ComponentMetadata, mavlink_crc32
    from autopilot.parameters import SPECS
    from tests.autopilot import test_mavproxy as tm
    from tests.autopilot.test_autopilot_e2e import AutopilotProcess

    files = ComponentMetadata.from_specs(SPECS).files
    port = tm.free_udp_port()
    ap = AutopilotProcess(tmp_path / "ap", speedup=1, log_dir=False, extra_urls=(f"udpout:127.0.0.1:{port}",))
    mp = None
    try:
        ap.connect()
        monkeypatch.setattr(tm, "MODULES", tm.MODULES + ",ftp")
        mp = tm.MavProxy(tmp_path / "mp", f"udpin:127.0.0.1:{port}")
        mp.expect(r"online system 1", timeout=30, pump=ap.gcs.poll)
        mp.expect(r"Received \d+ parameters", timeout=30, pump=ap.gcs.poll)
        mp.send("ftp list /etc/extras")
        mp.expect(r"Total size", timeout=20, pump=ap.gcs.poll)
        listing = mp.output()[mp._seen:]
        assert f"component_general.json\t{len(files[GENERAL_PATH])}" in listing, listing
        assert f"parameters.json.xz\t{len(files[PARAMETER_PATH])}" in listing, listing
        mp.send(f"ftp get {PARAMETER_PATH} params.json.xz")
        mp.expect(r"Wrote \d+ bytes to params.json.xz", timeout=20, pump=ap.gcs.poll)
        # MAVProxy prints "Wrote N bytes" before its file is flushed: under load the test read 3,107 of 3,148
        got, deadline = tmp_path / "mp" / "params.json.xz", time.monotonic() + 10.0
        while (not got.exists() or got.stat().st_size < len(files[PARAMETER_PATH])) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert got.read_bytes() == files[PARAMETER_PATH]
        mp.send(f"ftp crc {PARAMETER_PATH}")
        crc = mp.expect(r"crc: \S+ 0x([0-9a-f]{8})", timeout=20, pump=ap.gcs.poll)
        assert int(crc.group(1), 16) == mavlink_crc32(files[PARAMETER_PATH])
        assert "timed out" not in mp.output(), mp.output()[-2000:]
    finally:
        if mp is not None:
            mp.stop()
        ap.stop()
