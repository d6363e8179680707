"""Sans-IO MAVLink 2 protocol core of the autopilot.

Pure logic on messages in and messages out, tested without sockets; the
transport (``autopilot.wire.link``) and the loop compose these pieces:

* `codec` - bytes <-> pymavlink messages, robust against any input.
* `params` - parameter definitions, store (checked writes, listeners, atomic
  TOML files) and the parameter protocol (PX4 bytewise encoding).
* `missions` - the mission protocol server (upload, download, clear,
  current item) with retries.
* `commands` - COMMAND_LONG / COMMAND_INT dispatch with exactly one ACK.
* `streams` - telemetry timing on a drift-free grid, MESSAGE_INTERVAL.
* `util` - addressing and chunked STATUSTEXT.

Every time-dependent call takes ``now_s`` (seconds) from the caller; nothing
here reads a clock.
"""

from autopilot.wire._dialect import mavlink
from autopilot.wire.codec import Codec, ParseCounters
from autopilot.mavlink.commands import Command, CommandDispatcher, CommandResult
from autopilot.mavlink.missions import MissionItem, MissionServer, basic_item_validator
from autopilot.mavlink.params import (
    ParamFileError,
    ParamProtocol,
    ParamSpec,
    ParamStore,
    decode_param_value,
    encode_param_value,
)
from autopilot.mavlink.streams import StreamScheduler
from autopilot.mavlink.util import statustext

__all__ = [
    "Codec",
    "Command",
    "CommandDispatcher",
    "CommandResult",
    "MissionItem",
    "MissionServer",
    "ParamFileError",
    "ParamProtocol",
    "ParamSpec",
    "ParamStore",
    "ParseCounters",
    "StreamScheduler",
    "basic_item_validator",
    "decode_param_value",
    "encode_param_value",
    "mavlink",
    "statustext",
]
