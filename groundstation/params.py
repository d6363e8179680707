"""Parameter values on the wire, ground-station side: PARAM_VALUE in, PARAM_SET out.

PARAM_VALUE and PARAM_SET carry every value in one float32 field.  PX4 (and
quadpilot's autopilot) copy an integer's bytes into it ("bytewise"), ArduPilot
casts the integer to float ("C cast").  The vehicle says which in
AUTOPILOT_VERSION's capability bits (``PARAM_ENCODE_BYTEWISE`` /
``PARAM_ENCODE_C_CAST``); without that, ArduPilot (by HEARTBEAT) means C cast
and anything else bytewise.

Under bytewise encoding some integers travel as bit patterns that are
signalling NaNs, which a Python float cannot carry unchanged; so values are
read from the frame's raw bytes when the message came off the wire, and
PARAM_SET packs the exact bytes.  The bytes themselves are encoded and
decoded by ``autopilot.wire.param_encoding``, the module the vehicle's
parameter protocol uses too, so the two ends cannot disagree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from autopilot.wire._dialect import mavlink
from autopilot.wire.param_encoding import (
    BYTEWISE,
    C_CAST,
    INT_TYPES,
    RawParamSetMessage,
    decode_param_bytes,
    encode_param_bytes,
    f32,
    param_value_bytes,
)

__all__ = [
    "BYTEWISE",
    "C_CAST",
    "ParamValue",
    "decode_param_value",
    "encoding_from_capabilities",
    "param_set_message",
    "values_equal",
]

_REAL32 = mavlink.MAV_PARAM_TYPE_REAL32


@dataclass(frozen=True)
class ParamValue:
    """One parameter as the vehicle reported it.

    Attributes
    ----------
    name : str
    value : int or float
        Decoded by ``param_type`` (an int for integer types).
    param_type : int
        MAV_PARAM_TYPE.
    index : int
        The vehicle's ``param_index`` (-1 if it did not say).
    count : int
        The vehicle's ``param_count``.
    """

    name: str
    value: int | float
    param_type: int
    index: int
    count: int

    @property
    def is_integer(self) -> bool:
        return self.param_type != _REAL32


def encoding_from_capabilities(capabilities: int | None, ardupilot: bool) -> str:
    """The encoding a vehicle uses: from AUTOPILOT_VERSION ``capabilities`` if it says, else by autopilot type."""
    if capabilities is not None:
        if capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE:
            return BYTEWISE
        if capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST:
            return C_CAST
    return C_CAST if ardupilot else BYTEWISE


def _name(raw) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", errors="replace")
    return str(raw).split("\x00", 1)[0]


def decode_param_value(msg, encoding: str = BYTEWISE) -> ParamValue:
    """A PARAM_VALUE message, decoded by its type under ``encoding``.

    Raises
    ------
    ValueError
        For a 64-bit or unknown ``param_type`` (they do not fit the float field).
    """
    kind = msg.param_type
    if kind != _REAL32 and kind not in INT_TYPES:
        raise ValueError(f"parameter {_name(msg.param_id)}: type {kind} does not fit PARAM_VALUE's float field")
    value = decode_param_bytes(param_value_bytes(msg), kind, encoding)
    return ParamValue(_name(msg.param_id), value, kind, int(msg.param_index), int(msg.param_count))


def param_set_message(target_system: int, target_component: int, name: str, value: int | float, param_type: int,
                      encoding: str = BYTEWISE):  # fmt: skip
    """PARAM_SET for ``name = value`` of ``param_type``, encoded exactly.

    Raises
    ------
    ValueError
        A name that is not 1-16 ASCII characters, a non-integer or out-of-range
        value for an integer type, a non-finite value, or an unknown type.
    """
    if not isinstance(name, str) or not 1 <= len(name) <= 16 or not name.isascii():
        raise ValueError(f"parameter name must be 1-16 ASCII characters, got {name!r}")
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"parameter {name}: value must be a number, got {value!r}")
    if param_type == _REAL32 and not math.isfinite(value):
        raise ValueError(f"parameter {name}: value must be finite, got {value!r}")
    if param_type != _REAL32 and param_type not in INT_TYPES:
        raise ValueError(f"parameter {name}: type {param_type} does not fit PARAM_SET's float field")
    if param_type != _REAL32 and isinstance(value, float) and not math.isfinite(value):
        raise ValueError(f"parameter {name} is an integer; got {value!r}")
    try:
        raw = encode_param_bytes(value, param_type, encoding)
    except ValueError as err:
        raise ValueError(f"parameter {name}: {err}") from None
    return RawParamSetMessage(target_system, target_component, name.encode("ascii"), raw, param_type)


def values_equal(a: int | float, b: int | float, param_type: int) -> bool:
    """Whether two values of ``param_type`` are the same (REAL32 compared at float32 precision)."""
    if param_type == _REAL32:
        fa, fb = f32(float(a)), f32(float(b))
        return fa == fb or (math.isnan(fa) and math.isnan(fb))
    return a == b
