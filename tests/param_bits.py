"""PARAM_SET/PARAM_VALUE values in the bytewise encoding, for tests that read raw pymavlink messages."""

from __future__ import annotations

import struct

from autopilot.wire._dialect import mavlink as M


def int_param_bits(value: int) -> float:
    """An INT32 parameter value in PARAM_SET/PARAM_VALUE's float field, bytewise encoding."""
    return struct.unpack("<f", struct.pack("<i", int(value)))[0]


def param_value(msg) -> float | int:
    """Decode a PARAM_VALUE by its type (bytewise encoding, as AUTOPILOT_VERSION announces)."""
    if msg.param_type == M.MAV_PARAM_TYPE_REAL32:
        return msg.param_value
    return struct.unpack("<i", struct.pack("<f", msg.param_value))[0]


def param_name(msg) -> str:
    """A PARAM_VALUE's name without its NUL padding."""
    name = msg.param_id
    return (name.decode() if isinstance(name, bytes) else name).split("\x00")[0]
