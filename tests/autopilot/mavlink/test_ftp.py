"""MAVLink FTP: every request answered at once (a vehicle with no files), sans-IO and against pymavlink's client."""

from __future__ import annotations

import pytest

from autopilot.mavlink import ftp
from autopilot.wire._dialect import mavlink
from tests.autopilot.mavlink.conftest import types


def request(opcode: int, path: bytes = b"", seq: int = 7, session: int = 0, target=(1, 1)):
    payload = ftp.HEADER.pack(seq, session, opcode, len(path), 0, 0, 0, 0) + path
    return mavlink.MAVLink_file_transfer_protocol_message(0, *target, list(payload.ljust(ftp.PAYLOAD_LEN, b"\0")))


def reply_header(msg):
    seq, session, opcode, size, req_opcode, _burst, _pad, _offset = ftp.HEADER.unpack_from(bytes(msg.payload))
    return seq, session, opcode, size, req_opcode, bytes(msg.payload)[ftp.HEADER.size]


@pytest.mark.parametrize(
    ("opcode", "path", "error"),
    [
        (ftp.OP_OPEN_FILE_RO, b"@PARAM/param.pck?withdefaults=1", ftp.ERR_FILE_NOT_FOUND),  # MAVProxy on connect
        (ftp.OP_LIST_DIRECTORY, b"/", ftp.ERR_EOF),  # an empty root
        (ftp.OP_LIST_DIRECTORY, b"/APM/LOGS", ftp.ERR_FILE_NOT_FOUND),
        (ftp.OP_CALC_FILE_CRC32, b"/x", ftp.ERR_FILE_NOT_FOUND),
        (ftp.OP_CREATE_FILE, b"/x", ftp.ERR_FILE_PROTECTED),
        (ftp.OP_BURST_READ_FILE, b"", ftp.ERR_INVALID_SESSION),
        (16, b"/", ftp.ERR_UNKNOWN_COMMAND),  # ListDirectoryWithTime (an extension): MAVProxy falls back
        (0, b"", ftp.ERR_UNKNOWN_COMMAND),
    ],
)
def test_requests_get_a_nak_with_the_spec_error(wire, opcode, path, error):
    server = ftp.FtpServer(1, 1)
    (reply,) = wire.exchange(server.handle, request(opcode, path, seq=41, session=3))
    assert (reply.target_system, reply.target_component) == (wire.gcs.srcSystem, wire.gcs.srcComponent)
    assert reply_header(reply) == (42, 3, ftp.OP_NAK, 1, opcode, error)
    assert server.counters.naks == 1


def test_session_resets_are_acked_and_retries_get_the_same_answer(wire):
    server = ftp.FtpServer(1, 1)
    for op in (ftp.OP_TERMINATE_SESSION, ftp.OP_RESET_SESSIONS):
        (reply,) = wire.exchange(server.handle, request(op))
        assert reply_header(reply)[2] == ftp.OP_ACK
    first = wire.exchange(server.handle, request(ftp.OP_OPEN_FILE_RO, b"/f", seq=65535))
    again = wire.exchange(server.handle, request(ftp.OP_OPEN_FILE_RO, b"/f", seq=65535))
    assert bytes(first[0].payload) == bytes(again[0].payload) and reply_header(first[0])[0] == 0  # seq wraps


def test_other_targets_replies_and_short_payloads_are_not_answered():
    server = ftp.FtpServer(1, 1)
    assert server.handle(request(ftp.OP_OPEN_FILE_RO, b"/f", target=(2, 1))) == []
    assert server.handle(request(ftp.OP_NAK)) == []  # a reply is never answered (two servers cannot loop)
    short = mavlink.MAVLink_file_transfer_protocol_message(0, 1, 1, [0] * ftp.PAYLOAD_LEN)
    short.payload = [0, 0, 4]
    assert server.handle(short) == [] and server.counters.malformed == 1


def test_vehicle_protocol_routes_ftp(vehicle):
    from tests.autopilot.test_vehicle_protocol import Ground

    ground = Ground(vehicle)
    (reply,) = [m for m in ground.send(request(ftp.OP_OPEN_FILE_RO, b"@PARAM/param.pck")) if m.get_type() != "STATUSTEXT"]
    assert types([reply]) == ["FILE_TRANSFER_PROTOCOL"] and reply_header(reply)[2:] == (
        ftp.OP_NAK, 1, ftp.OP_OPEN_FILE_RO, ftp.ERR_FILE_NOT_FOUND)


def test_pymavlink_ftp_client_gets_file_not_found(tmp_path):
    """pymavlink's own MAVFTP client, over real UDP: its `get` ends with FileNotFound, not a timeout."""
    mavftp = pytest.importorskip("pymavlink.mavftp")
    from tests.autopilot.test_autopilot_e2e import AutopilotProcess

    ap = AutopilotProcess(tmp_path, speedup=1, log_dir=False)
    try:
        ap.connect()
        client = mavftp.MAVFTP(ap.gcs.conn, 1, 1)
        client.cmd_get(["@PARAM/param.pck"])
        ret = client.process_ftp_reply("OpenFileRO", timeout=10)
        assert ret.error_code == mavftp.FtpError.FileNotFound, ret.error_code
        listing = client.cmd_list(["/"])  # runs its own reply loop: an empty root (NAK EndOfFile)
        assert listing.error_code == mavftp.FtpError.Success and client.list_result == []
    finally:
        ap.stop()
