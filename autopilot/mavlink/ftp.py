"""MAVLink FTP without a file system: every request answered at once, so clients stop waiting.

The vehicle has no files to serve (no parameter file, no logs).  A client
that asks anyway (MAVProxy fetches ``@PARAM/param.pck`` over FTP as soon as
it connects, QGroundControl and MAVSDK probe for component metadata) must
get an answer at once rather than wait out its retries.  `FtpServer`
answers each FILE_TRANSFER_PROTOCOL request by the MAVLink FTP spec
(https://mavlink.io/en/services/ftp.html):

* the reply's ``seq_number`` is the request's plus one, ``req_opcode`` the
  request's opcode, ``session`` the request's session;
* a NAK (opcode 129) carries the error code in ``data[0]``, ``size`` 1;
* TerminateSession and ResetSessions are ACKed (there is never a session to
  close); ListDirectory of the root NAKs EndOfFile (an empty directory); a
  request naming any other file or directory NAKs FileNotFound; creating or
  opening for writing NAKs FileProtected (nothing is writable); a read or
  write in a session NAKs InvalidSession (none is ever open); any other
  opcode NAKs UnknownCommand.

Stateless: a retried request (same sequence number) gets the same answer,
as the spec asks.  Sans-IO: messages in, messages out.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field

from autopilot.wire._dialect import mavlink as M
from autopilot.mavlink.util import addressed_to

__all__ = ["FtpCounters", "FtpServer", "parse_ftp_payload"]

# opcodes (MAV_FTP_OPCODE)
OP_TERMINATE_SESSION, OP_RESET_SESSIONS, OP_LIST_DIRECTORY, OP_OPEN_FILE_RO, OP_READ_FILE = 1, 2, 3, 4, 5
OP_CREATE_FILE, OP_WRITE_FILE, OP_REMOVE_FILE, OP_CREATE_DIRECTORY, OP_REMOVE_DIRECTORY = 6, 7, 8, 9, 10
OP_OPEN_FILE_WO, OP_TRUNCATE_FILE, OP_RENAME, OP_CALC_FILE_CRC32, OP_BURST_READ_FILE = 11, 12, 13, 14, 15
OP_ACK, OP_NAK = 128, 129
# error codes (MAV_FTP_ERR), data[0] of a NAK
ERR_EOF, ERR_INVALID_SESSION, ERR_UNKNOWN_COMMAND, ERR_FILE_PROTECTED, ERR_FILE_NOT_FOUND = 6, 4, 7, 9, 10

#: Bytes of FILE_TRANSFER_PROTOCOL's payload, and of its header (seq, session, opcode, size, req_opcode,
#: burst_complete, padding, offset).
PAYLOAD_LEN = 251
HEADER = struct.Struct("<HBBBBBBI")

_NAMES_A_PATH = {OP_OPEN_FILE_RO, OP_REMOVE_FILE, OP_REMOVE_DIRECTORY, OP_TRUNCATE_FILE, OP_RENAME,
                 OP_CALC_FILE_CRC32}  # fmt: skip
_WRITES = {OP_CREATE_FILE, OP_CREATE_DIRECTORY, OP_OPEN_FILE_WO}
_IN_SESSION = {OP_READ_FILE, OP_BURST_READ_FILE, OP_WRITE_FILE}


@dataclass(frozen=True)
class FtpRequest:
    """The header fields of one FTP payload, and the path it names (if any)."""

    seq: int
    session: int
    opcode: int
    size: int
    offset: int
    path: str


def parse_ftp_payload(payload) -> FtpRequest | None:
    """Decode a FILE_TRANSFER_PROTOCOL payload's header; None if it is too short to hold one."""
    data = bytes(payload)
    if len(data) < HEADER.size:
        return None
    seq, session, opcode, size, _req, _burst, _pad, offset = HEADER.unpack_from(data)
    name = data[HEADER.size : HEADER.size + min(size, len(data) - HEADER.size)]
    return FtpRequest(seq, session, opcode, size, offset, name.split(b"\x00", 1)[0].decode("ascii", "replace"))


@dataclass
class FtpCounters:
    """Requests seen and what they got."""

    requests: int = 0
    acks: int = 0
    naks: int = 0
    malformed: int = 0
    ignored: int = 0  # addressed to another system or component


@dataclass
class FtpServer:
    """Answers FILE_TRANSFER_PROTOCOL requests for a vehicle that holds no files.

    Parameters
    ----------
    system_id, component_id : int
        Our address; requests for another target are ignored.
    """

    system_id: int
    component_id: int
    counters: FtpCounters = field(default_factory=FtpCounters)

    MESSAGE_TYPES = frozenset({"FILE_TRANSFER_PROTOCOL"})

    def handle(self, msg, now_s: float = 0.0) -> list:
        """The reply (one FILE_TRANSFER_PROTOCOL message) to one request, or nothing."""
        if msg.get_type() != "FILE_TRANSFER_PROTOCOL":
            return []
        if not addressed_to(msg, self.system_id, self.component_id):
            self.counters.ignored += 1
            return []
        req = parse_ftp_payload(msg.payload)
        if req is None:
            self.counters.malformed += 1
            return []
        if req.opcode >= OP_ACK:  # a reply sent to us: not a request, never answered (no loops)
            self.counters.ignored += 1
            return []
        self.counters.requests += 1
        error = self._error_for(req)
        if error is None:
            self.counters.acks += 1
            return [self._reply(msg, req, OP_ACK, b"")]
        self.counters.naks += 1
        return [self._reply(msg, req, OP_NAK, bytes((error,)))]

    @staticmethod
    def _error_for(req: FtpRequest) -> int | None:
        op = req.opcode
        if op in (OP_TERMINATE_SESSION, OP_RESET_SESSIONS):
            return None
        if op == OP_LIST_DIRECTORY:
            return ERR_EOF if req.path.strip("/") == "" else ERR_FILE_NOT_FOUND
        if op in _NAMES_A_PATH:
            return ERR_FILE_NOT_FOUND
        if op in _WRITES:
            return ERR_FILE_PROTECTED
        if op in _IN_SESSION:
            return ERR_INVALID_SESSION
        return ERR_UNKNOWN_COMMAND

    def _reply(self, msg, req: FtpRequest, opcode: int, data: bytes):
        header = HEADER.pack((req.seq + 1) & 0xFFFF, req.session, opcode, len(data), req.opcode, 0, 0, 0)
        payload = list((header + data).ljust(PAYLOAD_LEN, b"\x00"))
        return M.MAVLink_file_transfer_protocol_message(0, msg.get_srcSystem(), msg.get_srcComponent(), payload)
