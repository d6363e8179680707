"""MAVLink FTP: the vehicle's read-only files (its component metadata) for any client.

MAVSDK and QGroundControl fetch the component metadata the vehicle names in
COMPONENT_METADATA over FTP; MAVProxy asks for ``@PARAM/param.pck`` on
connect (an ArduPilot file: FileNotFound, and it falls back to
PARAM_REQUEST_LIST) and lists and fetches files with its ``ftp`` module.

* `protocol`: opcodes, error codes, the payload header, building replies;
* `files`: the read-only tree of files served;
* `server`: `FtpServer`, sessions, bursts and the retry rule.
"""

from autopilot.mavlink.ftp.files import FileTree
from autopilot.mavlink.ftp.protocol import (  # noqa: F401 - the opcodes and error codes, as the spec names them
    ERR_EOF, ERR_FAIL, ERR_FILE_NOT_FOUND, ERR_FILE_PROTECTED, ERR_INVALID_DATA_SIZE, ERR_INVALID_SESSION,
    ERR_NO_SESSIONS_AVAILABLE, ERR_UNKNOWN_COMMAND, OP_ACK, OP_BURST_READ_FILE, OP_CALC_FILE_CRC32,
    OP_CREATE_DIRECTORY, OP_CREATE_FILE, OP_LIST_DIRECTORY, OP_NAK, OP_OPEN_FILE_RO, OP_OPEN_FILE_WO,
    OP_READ_FILE, OP_REMOVE_DIRECTORY, OP_REMOVE_FILE, OP_RENAME, OP_RESET_SESSIONS, OP_TERMINATE_SESSION,
    OP_TRUNCATE_FILE, OP_WRITE_FILE)  # fmt: skip
from autopilot.mavlink.ftp.protocol import HEADER, MAX_DATA, PAYLOAD_LEN, FtpRequest, parse_ftp_payload
from autopilot.mavlink.ftp.server import BURST_PACKETS, MAX_SESSIONS, FtpCounters, FtpServer

__all__ = ["BURST_PACKETS", "FileTree", "FtpCounters", "FtpRequest", "FtpServer", "HEADER", "MAX_DATA",
           "MAX_SESSIONS", "PAYLOAD_LEN", "parse_ftp_payload"]  # fmt: skip
