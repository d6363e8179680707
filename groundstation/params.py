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
PARAM_SET packs the exact bytes.  (The vehicle side has its own copy of this
in ``autopilot.mavlink.params``, which the ground station may not import:
the two ends share only MAVLink.)
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

from autopilot.mavlink._dialect import mavlink

__all__ = [
    "BYTEWISE",
    "C_CAST",
    "ParamValue",
    "decode_param_value",
    "encoding_from_capabilities",
    "param_set_message",
    "values_equal",
]

BYTEWISE = "bytewise"
C_CAST = "c_cast"

_REAL32 = mavlink.MAV_PARAM_TYPE_REAL32
_INT_FORMATS = {
    mavlink.MAV_PARAM_TYPE_UINT8: ("<B", 0, 0xFF),
    mavlink.MAV_PARAM_TYPE_INT8: ("<b", -0x80, 0x7F),
    mavlink.MAV_PARAM_TYPE_UINT16: ("<H", 0, 0xFFFF),
    mavlink.MAV_PARAM_TYPE_INT16: ("<h", -0x8000, 0x7FFF),
    mavlink.MAV_PARAM_TYPE_UINT32: ("<I", 0, 0xFFFFFFFF),
    mavlink.MAV_PARAM_TYPE_INT32: ("<i", -0x80000000, 0x7FFFFFFF),
}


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


def _raw_value(msg) -> bytes:
    """The four bytes of ``param_value`` as they were on the wire (packed from the float otherwise)."""
    buf = msg.get_msgbuf()
    if buf and buf[0] in (mavlink.PROTOCOL_MARKER_V1, mavlink.PROTOCOL_MARKER_V2) and len(buf) > 2:
        header = mavlink.HEADER_LEN_V2 if buf[0] == mavlink.PROTOCOL_MARKER_V2 else mavlink.HEADER_LEN_V1
        if len(buf) >= header + buf[1]:
            return bytes(buf[header : header + min(buf[1], 4)]).ljust(4, b"\x00")  # param_value comes first
    return struct.pack("<f", msg.param_value)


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
    raw = _raw_value(msg)
    kind = msg.param_type
    if kind == _REAL32:
        value: int | float = struct.unpack("<f", raw)[0]
    elif kind in _INT_FORMATS:
        fmt = _INT_FORMATS[kind][0]
        if encoding == C_CAST:
            f = struct.unpack("<f", raw)[0]
            value = int(f) if math.isfinite(f) and f.is_integer() else f
        else:
            value = struct.unpack(fmt, raw[: struct.calcsize(fmt)])[0]
    else:
        raise ValueError(f"parameter {_name(msg.param_id)}: type {kind} does not fit PARAM_VALUE's float field")
    return ParamValue(_name(msg.param_id), value, kind, int(msg.param_index), int(msg.param_count))


class _ParamSetMessage(mavlink.MAVLink_param_set_message):
    """PARAM_SET that packs the exact four bytes of its value (integers whose bits are a signalling NaN)."""

    def __init__(self, target_system: int, target_component: int, name: bytes, raw: bytes, param_type: int):
        super().__init__(target_system, target_component, name, struct.unpack("<f", raw)[0], param_type)
        self._raw_value = raw

    def pack(self, mav, force_mavlink1: bool = False) -> bytes:  # noqa: D102 - see class
        payload = self.unpacker.pack(0.0, self.target_system, self.target_component, self._param_id_raw_bytes(),
                                     self.param_type)  # fmt: skip
        return self._pack(mav, self.crc_extra, self._raw_value + payload[4:], force_mavlink1=force_mavlink1)

    def _param_id_raw_bytes(self) -> bytes:
        raw = getattr(self, "_param_id_raw", None)
        return raw if isinstance(raw, bytes) else str(self.param_id).encode("ascii")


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
    if param_type == _REAL32:
        if not math.isfinite(value):
            raise ValueError(f"parameter {name}: value must be finite, got {value!r}")
        raw = struct.pack("<f", float(value))
    elif param_type in _INT_FORMATS:
        fmt, low, high = _INT_FORMATS[param_type]
        if isinstance(value, float):
            if not (math.isfinite(value) and value.is_integer()):
                raise ValueError(f"parameter {name} is an integer; got {value!r}")
            value = int(value)
        if not low <= value <= high:
            raise ValueError(f"parameter {name}: {value} out of range {low}..{high} for its type")
        raw = struct.pack("<f", float(value)) if encoding == C_CAST else struct.pack(fmt, value).ljust(4, b"\x00")
    else:
        raise ValueError(f"parameter {name}: type {param_type} does not fit PARAM_SET's float field")
    return _ParamSetMessage(target_system, target_component, name.encode("ascii"), raw, param_type)


def values_equal(a: int | float, b: int | float, param_type: int) -> bool:
    """Whether two values of ``param_type`` are the same (REAL32 compared at float32 precision)."""
    if param_type == _REAL32:
        fa, fb = (struct.unpack("<f", struct.pack("<f", float(v)))[0] for v in (a, b))
        return fa == fb or (math.isnan(fa) and math.isnan(fb))
    return a == b
