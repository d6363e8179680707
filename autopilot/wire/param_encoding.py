"""Parameter values on the wire: the one float32 field of PARAM_VALUE and PARAM_SET, both ends.

The vehicle's parameter protocol (`autopilot.mavlink.params`) and the ground
station's client (`groundstation.params`) both encode and decode through this
module, so the two ends cannot disagree on a value's bytes.

Value encoding on the wire
--------------------------
PARAM_VALUE and PARAM_SET carry every value in one float32 field.  PX4 (and
the current spec) copy an integer's *bytes* into that field ("bytewise"),
ArduPilot casts the integer to float ("C cast").  We announce the PX4
autopilot type in HEARTBEAT, and MAVSDK and QGroundControl pick their decoding
from that, so the default here is bytewise.  The autopilot must declare
``MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE`` in AUTOPILOT_VERSION
(`ParamProtocol.capability_flags` returns the right bit).

Under bytewise encoding an INT32 of -1 travels as the bit pattern 0xFFFFFFFF,
which reads as a NaN float.  Python cannot carry every such NaN through a
float: converting float32 to float64 quiets signalling NaNs (bit patterns
0x7F800001-0x7FBFFFFF and 0xFF800001-0xFFBFFFFF, i.e. the INT32 values
2139095041-2143289343 and -8388607...-4194305), which changes the integer.
So this module works on the raw four bytes where it matters: outgoing
PARAM_VALUE messages for integer parameters pack their exact bytes, and
incoming PARAM_SET values are read from the frame's raw payload when the
message came off the wire (`param_value_bytes`).  `encode_param_value` /
`decode_param_value` are the float-typed conveniences; they are exact except
for those signalling-NaN patterns.
"""

from __future__ import annotations

import math
import struct

from autopilot.wire._dialect import mavlink

__all__ = [
    "BYTEWISE",
    "C_CAST",
    "ENCODING_CAPABILITY",
    "INT_TYPES",
    "Number",
    "RawParamSetMessage",
    "RawParamValueMessage",
    "check_encoding",
    "decode_param_bytes",
    "decode_param_value",
    "encode_param_bytes",
    "encode_param_value",
    "f32",
    "param_value_bytes",
]

#: Integer bytes copied into the float field (PX4, current spec).
BYTEWISE = "bytewise"
#: Integers cast to float (ArduPilot).
C_CAST = "c_cast"
_ENCODINGS = (BYTEWISE, C_CAST)

#: The AUTOPILOT_VERSION capability bit that announces each encoding.
ENCODING_CAPABILITY = {
    BYTEWISE: mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE,
    C_CAST: mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST,
}


# struct formats and ranges of the integer types that fit in the 4-byte field
INT_TYPES = {
    mavlink.MAV_PARAM_TYPE_UINT8: ("<B", 0, 0xFF),
    mavlink.MAV_PARAM_TYPE_INT8: ("<b", -0x80, 0x7F),
    mavlink.MAV_PARAM_TYPE_UINT16: ("<H", 0, 0xFFFF),
    mavlink.MAV_PARAM_TYPE_INT16: ("<h", -0x8000, 0x7FFF),
    mavlink.MAV_PARAM_TYPE_UINT32: ("<I", 0, 0xFFFFFFFF),
    mavlink.MAV_PARAM_TYPE_INT32: ("<i", -0x80000000, 0x7FFFFFFF),
}
_REAL32 = mavlink.MAV_PARAM_TYPE_REAL32

Number = int | float


def f32(value: float) -> float:
    """Round a Python float to the nearest float32 (raises OverflowError if too large)."""
    return struct.unpack("<f", struct.pack("<f", value))[0]


def check_encoding(encoding: str) -> None:
    if encoding not in _ENCODINGS:
        raise ValueError(f"unknown parameter encoding {encoding!r}; use {BYTEWISE!r} or {C_CAST!r}")


def encode_param_bytes(value: Number, param_type: int, encoding: str = BYTEWISE) -> bytes:
    """The four bytes of the ``param_value`` field for ``value``.

    Parameters
    ----------
    value : int or float
        The parameter value.  For an integer type it must be an integer that
        fits the type.
    param_type : int
        A MAV_PARAM_TYPE of at most 32 bits.
    encoding : {"bytewise", "c_cast"}
        Bytewise copies an integer's little-endian bytes (zero-padded) into
        the field; C cast stores ``float(value)``.

    Returns
    -------
    bytes
        Four bytes, little-endian, as they appear in the frame.

    Raises
    ------
    ValueError
        For a 64-bit type, an unknown type, or an integer that does not fit.
    """
    check_encoding(encoding)
    if param_type == _REAL32:
        return struct.pack("<f", float(value))
    if param_type not in INT_TYPES:
        raise ValueError(f"parameter type {param_type} cannot be encoded in a float32 field")
    fmt, low, high = INT_TYPES[param_type]
    if isinstance(value, float):
        if not value.is_integer():
            raise ValueError(f"{value!r} is not an integer")
        value = int(value)
    if not low <= value <= high:
        raise ValueError(f"{value} out of range {low}..{high} for parameter type {param_type}")
    if encoding == C_CAST:
        return struct.pack("<f", float(value))
    return struct.pack(fmt, value).ljust(4, b"\x00")


def decode_param_bytes(raw: bytes, param_type: int, encoding: str = BYTEWISE) -> Number:
    """Read a value from the four bytes of a ``param_value`` field.

    Parameters
    ----------
    raw : bytes
        The field's bytes (shorter input is zero-padded, as MAVLink 2 trims
        trailing zeros).
    param_type : int
        The MAV_PARAM_TYPE the sender declared.
    encoding : {"bytewise", "c_cast"}

    Returns
    -------
    int or float
        An int for integer types (under C cast: when the float is integral;
        otherwise the float, which a store will refuse), a float for REAL32.
        Under bytewise, UINT8/INT8 read only the low byte and 16-bit types
        the low two bytes, so garbage in the unused bytes is ignored (as
        ``mavlink_param_union_t`` does).

    Raises
    ------
    ValueError
        For a 64-bit or unknown type.
    """
    check_encoding(encoding)
    raw = bytes(raw[:4]).ljust(4, b"\x00")
    if param_type == _REAL32:
        return struct.unpack("<f", raw)[0]
    if param_type not in INT_TYPES:
        raise ValueError(f"parameter type {param_type} cannot be decoded from a float32 field")
    if encoding == C_CAST:
        as_float = struct.unpack("<f", raw)[0]
        return int(as_float) if math.isfinite(as_float) and as_float.is_integer() else as_float
    fmt, _, _ = INT_TYPES[param_type]
    size = struct.calcsize(fmt)
    return struct.unpack(fmt, raw[:size])[0]


def encode_param_value(value: Number, param_type: int, encoding: str = BYTEWISE) -> float:
    """The float to put in ``param_value`` for ``value`` (see `encode_param_bytes`).

    Exact for every REAL32 and for every integer except those whose bit
    pattern is a signalling NaN (see the module notes); use
    `encode_param_bytes` where those matter.

    Parameters
    ----------
    value : int or float
    param_type : int
        A MAV_PARAM_TYPE of at most 32 bits.
    encoding : {"bytewise", "c_cast"}

    Returns
    -------
    float

    Examples
    --------
    >>> import struct
    >>> struct.pack("<f", encode_param_value(5, mavlink.MAV_PARAM_TYPE_INT32))
    b'\\x05\\x00\\x00\\x00'
    >>> encode_param_value(5, mavlink.MAV_PARAM_TYPE_INT32, "c_cast")
    5.0
    """
    return struct.unpack("<f", encode_param_bytes(value, param_type, encoding))[0]


def decode_param_value(value: float, param_type: int, encoding: str = BYTEWISE) -> Number:
    """Read a value from the float in ``param_value`` (see `decode_param_bytes`).

    Parameters
    ----------
    value : float
        The decoded float field, e.g. ``msg.param_value``.
    param_type : int
        The MAV_PARAM_TYPE the sender declared.
    encoding : {"bytewise", "c_cast"}

    Returns
    -------
    int or float

    Examples
    --------
    >>> decode_param_value(encode_param_value(-1, mavlink.MAV_PARAM_TYPE_INT32),
    ...                    mavlink.MAV_PARAM_TYPE_INT32)
    -1
    """
    return decode_param_bytes(struct.pack("<f", value), param_type, encoding)


def param_value_bytes(msg) -> bytes:
    """The exact four bytes of the ``param_value`` field of a PARAM_SET or PARAM_VALUE.

    Read from the raw frame when the message was decoded from bytes (so
    signalling-NaN bit patterns survive), otherwise packed from the float.

    Parameters
    ----------
    msg : MAVLink_param_set_message or MAVLink_param_value_message

    Returns
    -------
    bytes
    """
    raw = getattr(msg, "_raw_value", None)
    if isinstance(raw, bytes) and len(raw) == 4:
        return raw
    buf = msg.get_msgbuf()
    if buf and buf[0] in (mavlink.PROTOCOL_MARKER_V1, mavlink.PROTOCOL_MARKER_V2) and len(buf) > 2:
        header_len = mavlink.HEADER_LEN_V2 if buf[0] == mavlink.PROTOCOL_MARKER_V2 else mavlink.HEADER_LEN_V1
        payload_len = buf[1]
        if len(buf) >= header_len + payload_len:
            # param_value is the first field on the wire in both messages
            payload = bytes(buf[header_len : header_len + min(payload_len, 4)])
            return payload.ljust(4, b"\x00")
    return struct.pack("<f", msg.param_value)


class RawParamValueMessage(mavlink.MAVLink_param_value_message):
    """PARAM_VALUE that packs the exact bytes of its value field.

    Needed for integer parameters under bytewise encoding, whose bit pattern
    may be a signalling NaN that a Python float cannot hold.  Its type, id,
    fields and CRC are those of an ordinary PARAM_VALUE.
    """

    def __init__(self, param_id: bytes, raw_value: bytes, param_type: int, param_count: int, param_index: int):
        super().__init__(param_id, struct.unpack("<f", raw_value)[0], param_type, param_count, param_index)
        self._raw_value = raw_value

    def pack(self, mav, force_mavlink1: bool = False) -> bytes:  # noqa: D102 - see class
        param_id = getattr(self, "_param_id_raw", None)
        if param_id is None:  # older pymavlink kept only the str
            param_id = str(self.param_id).encode("ascii")
        payload = self.unpacker.pack(0.0, self.param_count, self.param_index, param_id, self.param_type)
        payload = self._raw_value + payload[4:]
        return self._pack(mav, self.crc_extra, payload, force_mavlink1=force_mavlink1)


class RawParamSetMessage(mavlink.MAVLink_param_set_message):
    """PARAM_SET that packs the exact four bytes of its value (integers whose bits are a signalling NaN)."""

    def __init__(self, target_system: int, target_component: int, param_id: bytes, raw_value: bytes,
                 param_type: int):  # fmt: skip
        super().__init__(target_system, target_component, param_id, struct.unpack("<f", raw_value)[0], param_type)
        self._raw_value = raw_value

    def pack(self, mav, force_mavlink1: bool = False) -> bytes:  # noqa: D102 - see class
        param_id = getattr(self, "_param_id_raw", None)
        if not isinstance(param_id, bytes):  # older pymavlink kept only the str
            param_id = str(self.param_id).encode("ascii")
        payload = self.unpacker.pack(0.0, self.target_system, self.target_component, param_id, self.param_type)
        return self._pack(mav, self.crc_extra, self._raw_value + payload[4:], force_mavlink1=force_mavlink1)
