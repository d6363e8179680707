"""The flight log as ULog (PX4's log format: what Flight Review, PlotJuggler and pyulog read), one topic.

PX4 serves ``.ulg`` files to a log download (MAVSDK's ``logfile_download.py``
saves them as ``.ulog``), so ``--log-format ulog`` writes the flight log as
one: the file header, the flag bits, one format (``quadpilot_flight_log``: a
``uint64_t timestamp`` in microseconds, then every flight-log column with its
type; a text column as a ``uint8_t`` index into a fixed list named by an info
string ``enum_COLUMN``, as PX4 logs its states, 255 for a value not in it), a
few info strings (the frames and units), then one data message per row.  The format is documented at
docs.px4.io ("ULog File Format"); fields are packed in the order given, as
pyulog reads them.  Append-only, so a live log is readable up to any size.
"""

from __future__ import annotations

import struct

import numpy as np
import pyarrow as pa

__all__ = ["ULOG_MAGIC", "TOPIC", "data_messages", "header"]

ULOG_MAGIC = b"ULog\x01\x12\x35"
TOPIC = "quadpilot_flight_log"
_MSG_ID = 0


def _ulog_field(field: pa.Field) -> tuple[str, str]:
    """ULog type and numpy dtype of one column."""
    t = field.type
    if pa.types.is_dictionary(t) or pa.types.is_string(t):
        return "uint8_t", "u1"  # an index into its enum list
    if pa.types.is_boolean(t):
        return "bool", "u1"
    for check, ulog, np_type in ((pa.types.is_float32, "float", "<f4"), (pa.types.is_float64, "double", "<f8"),
                                 (pa.types.is_int32, "int32_t", "<i4"),
                                 (pa.types.is_int64, "int64_t", "<i8")):  # fmt: skip
        if check(t):
            return ulog, np_type
    raise TypeError(f"{field.name}: no ULog type for {t}")


def _message(kind: bytes, payload: bytes) -> bytes:
    return struct.pack("<HB", len(payload), kind[0]) + payload


def header(schema: pa.Schema, start_us: int, info: dict[str, str], enums: dict[str, tuple[str, ...]]) -> bytes:
    """The file's definitions: header, flag bits, the format, the info strings (``enums``' lists among them:
    ``enum_mode`` = ``"0 POSCTL, 1 ALTCTL, ..."``), the topic's subscription."""
    info = {**info, **{f"enum_{col}": ", ".join(f"{i} {v or '(none)'}" for i, v in enumerate(values)) + ", 255 other"
                       for col, values in enums.items()}}  # fmt: skip
    out = [ULOG_MAGIC + bytes([1]) + struct.pack("<Q", start_us)]
    out.append(_message(b"B", bytes(16) + bytes(24)))  # no compat/incompat flags, no appended data
    fields = ["uint64_t timestamp"] + [f"{_ulog_field(f)[0]} {f.name}" for f in schema]
    out.append(_message(b"F", f"{TOPIC}:{';'.join(fields)};".encode()))
    for key, value in info.items():
        name = f"char[{len(value.encode())}] {key}".encode()
        out.append(_message(b"I", bytes([len(name)]) + name + value.encode()))
    out.append(_message(b"A", struct.pack("<BH", 0, _MSG_ID) + TOPIC.encode()))
    return b"".join(out)


def data_messages(table: pa.Table, enums: dict[str, tuple[str, ...]]) -> bytes:
    """One ULog data message per row of ``table`` (its ``time_s`` column gives the timestamps), packed at once;
    a text column as its value's index in ``enums[column]`` (255: not there)."""
    dtypes = [(f.name, _ulog_field(f)[1]) for f in table.schema]
    row = np.dtype([("timestamp", "<u8"), *dtypes])
    msg = np.dtype([("size", "<u2"), ("kind", "u1"), ("msg_id", "<u2"), ("row", row)])
    out = np.zeros(table.num_rows, dtype=msg)
    out["size"] = 2 + row.itemsize
    out["kind"] = ord("D")
    out["msg_id"] = _MSG_ID
    rows = out["row"]
    time_s = table.column("time_s").to_numpy()
    rows["timestamp"] = np.round(time_s * 1e6).astype(np.uint64)
    for f in table.schema:
        col = table.column(f.name)
        if pa.types.is_dictionary(f.type) or pa.types.is_string(f.type):
            index = {v: i for i, v in enumerate(enums[f.name])}
            rows[f.name] = [index.get("" if v is None else v, 255) for v in col.to_pylist()]
        else:
            rows[f.name] = col.to_numpy(zero_copy_only=False)
    return out.tobytes()
