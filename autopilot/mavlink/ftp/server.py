"""The MAVLink FTP server: read sessions on a read-only `FileTree`, with the spec's retry rule.

Supported, as PX4's MavlinkFTP and ArduPilot's GCS_FTP answer them
(https://mavlink.io/en/services/ftp.html): ListDirectory (``F<name>\\t<size>``
and ``D<name>`` entries, paged by entry ``offset``, NAK EndOfFile past the
last), OpenFileRO (ACK with the file size), ReadFile, BurstReadFile,
CalcFileCRC32, TerminateSession, ResetSessions.  Everything is read-only:
creating, writing, removing or renaming NAKs FileProtected (FileNotFound for
a path that names nothing); other opcodes NAK UnknownCommand (MAVProxy's
ListDirectoryWithTime then falls back to ListDirectory).

Sessions: the session id is the client's (MAVProxy picks a random one,
pymavlink counts, MAVSDK uses 0), kept per client system and component; an
OpenFileRO on a session id already open replaces it.  At most
`MAX_SESSIONS` are open; the least recently used is closed to make room, so
a client that vanished mid-transfer never blocks the next one.  ResetSessions
closes the requesting client's sessions; TerminateSession of a session that
is not open is ACKed too (closing is idempotent).

Retries: a request identical to the client's previous one (same sequence
number and content: its reply was lost) gets the same replies again rather
than being acted on twice, so a retried OpenFileRO or TerminateSession does
not fail on the state its first copy changed.

Bursts: up to `BURST_PACKETS` ACKs of ``min(size, 239)`` bytes from the
requested offset, sequence numbers request + 1, + 2, ...; the last packet of
each burst has ``burst_complete`` set (ArduPilot's way: a short one tells
MAVProxy and pymavlink the file ended there, MAVSDK stops at the size the open
reported); a burst from the end of the file is one NAK EndOfFile.  (PX4
follows the last packet with a NAK EndOfFile, which MAVSDK, already
terminating, logs as an ignored reply.)  Sans-IO: messages in, messages out.
"""

from __future__ import annotations

import struct
from collections import OrderedDict
from dataclasses import dataclass, field

from autopilot.mavlink.component_metadata import mavlink_crc32
from autopilot.mavlink.ftp import protocol as P
from autopilot.mavlink.ftp.files import FileTree
from autopilot.mavlink.util import addressed_to

__all__ = ["BURST_PACKETS", "FtpCounters", "FtpServer", "MAX_SESSIONS"]

#: Data packets in one burst (PX4 streams 35 kB, ArduPilot fills its link buffer).
BURST_PACKETS = 64
#: Read sessions open at once, over all clients.
MAX_SESSIONS = 8
#: Clients whose last request is remembered for the retry rule.
_REMEMBERED_CLIENTS = 16

_WRITES = {P.OP_CREATE_FILE, P.OP_CREATE_DIRECTORY, P.OP_OPEN_FILE_WO}
_CHANGES_A_PATH = {P.OP_REMOVE_FILE, P.OP_REMOVE_DIRECTORY, P.OP_TRUNCATE_FILE, P.OP_RENAME}


@dataclass
class FtpCounters:
    """Requests seen and what they got."""

    requests: int = 0
    acks: int = 0
    naks: int = 0
    malformed: int = 0
    ignored: int = 0  # addressed to another system or component, or a reply
    retries: int = 0  # a repeated request answered from the remembered replies
    burst_packets: int = 0
    sessions_evicted: int = 0


@dataclass
class _Session:
    path: str
    content: bytes


@dataclass
class FtpServer:
    """Answers FILE_TRANSFER_PROTOCOL requests with the files of ``files``.

    Parameters
    ----------
    system_id, component_id : int
        Our address; requests for another target are ignored.
    files : FileTree
        What is served (empty by default: every open NAKs FileNotFound).
    """

    system_id: int
    component_id: int
    files: FileTree = field(default_factory=FileTree)
    counters: FtpCounters = field(default_factory=FtpCounters)
    _sessions: OrderedDict = field(default_factory=OrderedDict, init=False, repr=False)
    _last: OrderedDict = field(default_factory=OrderedDict, init=False, repr=False)

    MESSAGE_TYPES = frozenset({"FILE_TRANSFER_PROTOCOL"})

    @property
    def open_sessions(self) -> int:
        return len(self._sessions)

    def handle(self, msg, now_s: float = 0.0) -> list:
        """The replies (one, or a burst) to one request, or nothing."""
        if msg.get_type() != "FILE_TRANSFER_PROTOCOL":
            return []
        if not addressed_to(msg, self.system_id, self.component_id):
            self.counters.ignored += 1
            return []
        raw = bytes(msg.payload)
        req = P.parse_ftp_payload(raw)
        if req is None:
            self.counters.malformed += 1
            return []
        if req.opcode >= P.OP_ACK:  # a reply sent to us: not a request, never answered (no loops)
            self.counters.ignored += 1
            return []
        client = (msg.get_srcSystem(), msg.get_srcComponent())
        remembered = self._last.get(client)
        if remembered is not None and remembered[0] == raw:
            self.counters.retries += 1
            self._last.move_to_end(client)
            return list(remembered[1])
        self.counters.requests += 1
        replies = self._answer(msg, req, client)
        for r in replies:
            if bytes(r.payload)[3] == P.OP_ACK:
                self.counters.acks += 1
            else:
                self.counters.naks += 1
        self._last[client] = (raw, tuple(replies))
        self._last.move_to_end(client)
        while len(self._last) > _REMEMBERED_CLIENTS:
            self._last.popitem(last=False)
        return replies

    # ------------------------------------------------------------ one request
    def _answer(self, msg, req: P.FtpRequest, client) -> list:
        op = req.opcode
        if req.size > P.MAX_DATA:
            return [P.nak(msg, req, P.ERR_INVALID_DATA_SIZE)]
        if op == P.OP_TERMINATE_SESSION:
            self._sessions.pop((*client, req.session), None)
            return [P.reply_message(msg, req, P.OP_ACK)]
        if op == P.OP_RESET_SESSIONS:
            for key in [k for k in self._sessions if k[:2] == client]:
                del self._sessions[key]
            return [P.reply_message(msg, req, P.OP_ACK)]
        if op == P.OP_LIST_DIRECTORY:
            return [self._list(msg, req)]
        if op == P.OP_OPEN_FILE_RO:
            return [self._open(msg, req, client)]
        if op in (P.OP_READ_FILE, P.OP_BURST_READ_FILE):
            session = self._sessions.get((*client, req.session))
            if session is None:
                return [P.nak(msg, req, P.ERR_INVALID_SESSION)]
            self._sessions.move_to_end((*client, req.session))
            if op == P.OP_READ_FILE:
                return [self._read(msg, req, session.content)]
            return self._burst(msg, req, session.content)
        if op == P.OP_CALC_FILE_CRC32:
            content = self.files.read(req.path)
            if content is None:
                return [P.nak(msg, req, P.ERR_FILE_NOT_FOUND)]
            return [P.reply_message(msg, req, P.OP_ACK, struct.pack("<I", mavlink_crc32(content)))]
        if op in _WRITES:
            return [P.nak(msg, req, P.ERR_FILE_PROTECTED)]
        if op in _CHANGES_A_PATH:
            exists = self.files.read(req.path) is not None or self.files.listing(req.path) is not None
            return [P.nak(msg, req, P.ERR_FILE_PROTECTED if exists else P.ERR_FILE_NOT_FOUND)]
        if op == P.OP_WRITE_FILE:
            in_session = (*client, req.session) in self._sessions
            return [P.nak(msg, req, P.ERR_FILE_PROTECTED if in_session else P.ERR_INVALID_SESSION)]
        return [P.nak(msg, req, P.ERR_UNKNOWN_COMMAND)]

    def _list(self, msg, req: P.FtpRequest):
        entries = self.files.listing(req.path)
        if entries is None:
            return P.nak(msg, req, P.ERR_FILE_NOT_FOUND)
        if req.offset >= len(entries):
            return P.nak(msg, req, P.ERR_EOF)
        data = b""
        for name, size in entries[req.offset :]:
            entry = (b"D" + name.encode("ascii", "replace") if size is None
                     else b"F" + name.encode("ascii", "replace") + b"\t%d" % size) + b"\x00"  # fmt: skip
            if len(data) + len(entry) > P.MAX_DATA:
                break
            data += entry
        return P.reply_message(msg, req, P.OP_ACK, data)

    def _open(self, msg, req: P.FtpRequest, client):
        content = self.files.read(req.path)
        if content is None:
            return P.nak(msg, req, P.ERR_FILE_NOT_FOUND)
        key = (*client, req.session)
        self._sessions.pop(key, None)
        while len(self._sessions) >= MAX_SESSIONS:
            self._sessions.popitem(last=False)
            self.counters.sessions_evicted += 1
        self._sessions[key] = _Session(req.path, content)
        return P.reply_message(msg, req, P.OP_ACK, struct.pack("<I", len(content)))

    @staticmethod
    def _chunk(req: P.FtpRequest) -> int:
        return req.size if 1 <= req.size <= P.MAX_DATA else P.MAX_DATA

    def _read(self, msg, req: P.FtpRequest, content: bytes):
        if req.offset >= len(content):
            return P.nak(msg, req, P.ERR_EOF)
        data = content[req.offset : req.offset + self._chunk(req)]
        return P.reply_message(msg, req, P.OP_ACK, data, offset=req.offset)

    def _burst(self, msg, req: P.FtpRequest, content: bytes) -> list:
        if req.offset >= len(content):
            return [P.nak(msg, req, P.ERR_EOF, offset=len(content), burst_complete=True)]
        chunk, offset, out = self._chunk(req), req.offset, []
        while offset < len(content) and len(out) < BURST_PACKETS:
            data = content[offset : offset + chunk]
            out.append((offset, data))
            offset += len(data)
        replies = [P.reply_message(msg, req, P.OP_ACK, data, seq_step=i + 1, offset=at,
                                   burst_complete=i == len(out) - 1)
                   for i, (at, data) in enumerate(out)]  # fmt: skip
        self.counters.burst_packets += len(replies)
        return replies
