"""MAVLink FTP on the wire: opcodes, error codes, the payload header, and building replies.

The FILE_TRANSFER_PROTOCOL payload (https://mavlink.io/en/services/ftp.html)
is a 12-byte header (seq_number, session, opcode, size, req_opcode,
burst_complete, padding, offset) followed by up to 239 bytes of data.  A reply
carries ``seq_number`` + 1 (per packet of a burst: + 1, + 2, ...), the
request's opcode as ``req_opcode`` and ACK (128) or NAK (129) as ``opcode``; a
NAK's ``data[0]`` is the error code.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from autopilot.wire._dialect import mavlink as M

__all__ = ["FtpRequest", "HEADER", "MAX_DATA", "PAYLOAD_LEN", "parse_ftp_payload", "reply_message"]

# opcodes (MAV_FTP_OPCODE)
OP_TERMINATE_SESSION, OP_RESET_SESSIONS, OP_LIST_DIRECTORY, OP_OPEN_FILE_RO, OP_READ_FILE = 1, 2, 3, 4, 5
OP_CREATE_FILE, OP_WRITE_FILE, OP_REMOVE_FILE, OP_CREATE_DIRECTORY, OP_REMOVE_DIRECTORY = 6, 7, 8, 9, 10
OP_OPEN_FILE_WO, OP_TRUNCATE_FILE, OP_RENAME, OP_CALC_FILE_CRC32, OP_BURST_READ_FILE = 11, 12, 13, 14, 15
OP_ACK, OP_NAK = 128, 129
# error codes (MAV_FTP_ERR), data[0] of a NAK
ERR_FAIL, ERR_INVALID_DATA_SIZE, ERR_INVALID_SESSION, ERR_NO_SESSIONS_AVAILABLE = 1, 3, 4, 5
ERR_EOF, ERR_UNKNOWN_COMMAND, ERR_FILE_PROTECTED, ERR_FILE_NOT_FOUND = 6, 7, 9, 10

#: Bytes of FILE_TRANSFER_PROTOCOL's payload, of its header, and of the data after the header.
PAYLOAD_LEN = 251
HEADER = struct.Struct("<HBBBBBBI")
MAX_DATA = PAYLOAD_LEN - HEADER.size  # 239


@dataclass(frozen=True)
class FtpRequest:
    """The header fields of one FTP payload, its data, and the path the data names (if any)."""

    seq: int
    session: int
    opcode: int
    size: int
    offset: int
    data: bytes

    @property
    def path(self) -> str:
        """The data up to its first NUL, as text (paths are ASCII on the wire)."""
        return self.data.split(b"\x00", 1)[0].decode("ascii", "replace")


def parse_ftp_payload(payload) -> FtpRequest | None:
    """Decode a FILE_TRANSFER_PROTOCOL payload's header; None if it is too short to hold one."""
    raw = bytes(payload)
    if len(raw) < HEADER.size:
        return None
    seq, session, opcode, size, _req, _burst, _pad, offset = HEADER.unpack_from(raw)
    data = raw[HEADER.size : HEADER.size + min(size, len(raw) - HEADER.size)]
    return FtpRequest(seq, session, opcode, size, offset, data)


def reply_message(msg, req: FtpRequest, opcode: int, data: bytes = b"", *, seq_step: int = 1,
                  offset: int = 0, burst_complete: bool = False):  # fmt: skip
    """One FILE_TRANSFER_PROTOCOL reply to ``req`` (received in ``msg``), addressed to its sender.

    ``seq_step`` is added to the request's sequence number (1 for a single
    reply; 1, 2, ... for the packets of a burst), modulo 2^16.
    """
    header = HEADER.pack((req.seq + seq_step) & 0xFFFF, req.session, opcode, len(data), req.opcode,
                         int(burst_complete), 0, offset)  # fmt: skip
    payload = list((header + data).ljust(PAYLOAD_LEN, b"\x00"))
    return M.MAVLink_file_transfer_protocol_message(0, msg.get_srcSystem(), msg.get_srcComponent(), payload)


def nak(msg, req: FtpRequest, error: int, **kw):
    """A NAK carrying ``error`` in ``data[0]``."""
    return reply_message(msg, req, OP_NAK, bytes((error,)), **kw)
