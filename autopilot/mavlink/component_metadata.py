"""Component metadata, as PX4 serves it: COMPONENT_METADATA names a general JSON file served over FTP.

The component information protocol
(https://mavlink.io/en/services/component_information.html): a client asks
with MAV_CMD_REQUEST_MESSAGE for COMPONENT_METADATA (397; the deprecated
COMPONENT_INFORMATION, 395, is answered too), whose ``uri`` names the general
metadata file (``general.schema.json``) on the vehicle's MAVLink FTP; that
file lists each metadata type with its own ``uri`` and ``fileCrc``.  Ours
lists COMP_METADATA_TYPE_PARAMETER: ``parameters.json.xz``, PX4's parameter
metadata format (``parameter.schema.json``: name, type, shortDesc, units,
min, max, default, group), generated at start-up from the parameter
table (`autopilot.parameters` with `autopilot.wire.param_meta`'s units and
descriptions; no second copy).

The files sit under ``/etc/extras/`` as on PX4.  The general file is served
uncompressed, so its CRC is that of the file named, which is also what PX4
computes (over the uncompressed JSON, though PX4 serves the ``.xz``).  Every
CRC is PX4's and ArduPilot's CRC32 (the reflected 0xEDB88320 table from a zero
seed, no final inversion: `mavlink_crc32`), the one FTP's CalcFileCRC32 also
reports.

pymavlink's dialect (2.4.50) lacks both messages, so they are defined here
from the spec's field lists and registered with the decoder; the CRC extra
is computed from the fields the way pymavlink's generator does.
"""

from __future__ import annotations

import functools
import json
import lzma
import struct
import zlib
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from pymavlink.generator.mavcrc import x25crc

from autopilot.wire._dialect import mavlink as M

__all__ = ["ComponentMetadata", "GENERAL_PATH", "PARAMETER_PATH", "mavlink_crc32", "parameter_metadata"]

MSG_ID_COMPONENT_INFORMATION = 395
MSG_ID_COMPONENT_METADATA = 397
COMP_METADATA_TYPE_GENERAL = 0
COMP_METADATA_TYPE_PARAMETER = 1

#: Where the files are, on the vehicle's FTP (PX4's places).
GENERAL_PATH = "/etc/extras/component_general.json"
PARAMETER_PATH = "/etc/extras/parameters.json.xz"
#: Format versions: the smallest each schema accepts.
GENERAL_VERSION = 1
PARAMETER_VERSION = 3

_TYPE_NAMES = {M.MAV_PARAM_TYPE_REAL32: "Float", M.MAV_PARAM_TYPE_INT32: "Int32", M.MAV_PARAM_TYPE_UINT8: "Uint8"}


def mavlink_crc32(data: bytes, crc: int = 0) -> int:
    """PX4's and ArduPilot's CRC32 of ``data``, continuing from ``crc`` (zero seed, no final inversion).

    zlib computes the same reflected CRC but inverts before and after; seeding
    it with the inverted value and inverting its result cancels both.
    """
    return zlib.crc32(data, crc ^ 0xFFFFFFFF) ^ 0xFFFFFFFF


# ---------------------------------------------------------------- the two messages
def _crc_extra(name: str, fields: Iterable[tuple[str, str, int]]) -> int:
    """The CRC extra of a message from its (base type, name, array length) fields in wire order."""
    crc = x25crc((name + " ").encode())
    for base_type, field_name, array_len in fields:
        crc.accumulate_str(base_type + " ")
        crc.accumulate_str(field_name + " ")
        if array_len:
            crc.accumulate([array_len])
    return (crc.crc & 0xFF) ^ (crc.crc >> 8)


def _message_class(msg_id: int, name: str, fields: tuple[tuple[str, str, int], ...]):
    """A pymavlink message class for ``fields`` (already in wire order: uint32s, then char arrays)."""
    fmt = "<" + "".join(f"{n}s" if n else "I" for _t, _f, n in fields)
    names = [f for _t, f, _n in fields]
    wire = struct.Struct(fmt)

    class Message(M.MAVLink_message):
        id = msg_id
        msgname = name
        fieldnames = names
        ordered_fieldnames = names
        fieldtypes = [f"char[{n}]" if n else "uint32_t" for _t, _f, n in fields]
        fielddisplays_by_name: dict = {}
        fieldenums_by_name: dict = {}
        fieldunits_by_name: dict = {"time_boot_ms": "ms"}
        native_format = bytearray(b"<" + b"".join(b"c" if n else b"I" for _t, _f, n in fields))
        orders = list(range(len(fields)))
        lengths = [1] * len(fields)
        array_lengths = [n for _t, _f, n in fields]
        crc_extra = _crc_extra(name, fields)
        instance_field = None
        instance_offset = -1
        unpacker = wire

        def __init__(self, *values):
            M.MAVLink_message.__init__(self, msg_id, name)
            self._fieldnames = names
            self._instance_field = None
            self._instance_offset = -1
            for field_name, value in zip(names, values, strict=True):
                setattr(self, field_name, value.decode("ascii", "replace") if isinstance(value, bytes) else value)

        def pack(self, mav, force_mavlink1: bool = False) -> bytes:
            values = [getattr(self, f) for f in names]
            packed = wire.pack(*[v.encode("ascii") if isinstance(v, str) else v for v in values])
            return self._pack(mav, self.crc_extra, packed, force_mavlink1=force_mavlink1)

    Message.__name__ = Message.__qualname__ = f"MAVLink_{name.lower()}_message"
    return Message


ComponentMetadataMessage = _message_class(MSG_ID_COMPONENT_METADATA, "COMPONENT_METADATA",
                                          (("uint32_t", "time_boot_ms", 0), ("uint32_t", "file_crc", 0),
                                           ("char", "uri", 100)))  # fmt: skip
ComponentInformationMessage = _message_class(
    MSG_ID_COMPONENT_INFORMATION, "COMPONENT_INFORMATION",
    (("uint32_t", "time_boot_ms", 0), ("uint32_t", "general_metadata_file_crc", 0),
     ("uint32_t", "peripherals_metadata_file_crc", 0), ("char", "general_metadata_uri", 100),
     ("char", "peripherals_metadata_uri", 100)))  # fmt: skip
for _cls in (ComponentMetadataMessage, ComponentInformationMessage):
    M.mavlink_map.setdefault(_cls.id, _cls)  # decoding (a newer pymavlink's own class wins)
del _cls


# ---------------------------------------------------------------- the files
def _number(spec, value):
    """A bound or default as JSON: a REAL32's as the shortest decimal of its float32 (0.1, not 0.10000000149)."""
    return float(str(np.float32(value))) if spec.param_type == M.MAV_PARAM_TYPE_REAL32 else int(value)


def parameter_metadata(specs) -> dict:
    """PX4's parameter metadata (``parameter.schema.json``) of ``specs`` (`ParamSpec`s), in table order.

    The group is the name's prefix before the first underscore (``MPC``, ``KF``, ...).
    """
    out = []
    for spec in specs:
        entry = {"name": spec.name, "type": _TYPE_NAMES[spec.param_type], "shortDesc": spec.description,
                 "default": _number(spec, spec.default), "min": _number(spec, spec.min),
                 "max": _number(spec, spec.max), "group": spec.name.split("_", 1)[0]}  # fmt: skip
        if spec.unit:
            entry["units"] = spec.unit
        out.append(entry)
    return {"version": PARAMETER_VERSION, "parameters": out}


def _json_bytes(obj) -> bytes:
    return json.dumps(obj, indent=1, allow_nan=False).encode("utf-8") + b"\n"


@functools.lru_cache(maxsize=4)
def _files(specs: tuple) -> tuple[bytes, bytes]:
    """(the general file, the xz parameter file) for ``specs``: a pure function of them, cached."""
    params = lzma.compress(_json_bytes(parameter_metadata(specs)), preset=9)
    general = {"version": GENERAL_VERSION, "metadataTypes": [
        {"type": COMP_METADATA_TYPE_PARAMETER, "uri": "mftp:/" + PARAMETER_PATH,
         "fileCrc": mavlink_crc32(params)}]}  # fmt: skip
    return _json_bytes(general), params


@dataclass(frozen=True)
class ComponentMetadata:
    """The metadata files of one component and the message naming them.

    Build it with `from_specs`; ``files`` (path to content) go to the FTP
    server, `message` answers MAV_CMD_REQUEST_MESSAGE.
    """

    files: dict
    general_crc: int

    @classmethod
    def from_specs(cls, specs) -> ComponentMetadata:
        """The general and parameter files for a vehicle with parameters ``specs``.

        The files are made once per set of specs in a process (compressing the
        parameter file costs a tenth of a second, and a start builds several
        vehicles with the same parameters).
        """
        general_bytes, params = _files(tuple(specs))
        return cls({GENERAL_PATH: general_bytes, PARAMETER_PATH: params}, mavlink_crc32(general_bytes))

    @property
    def general_uri(self) -> str:
        return "mftp:/" + GENERAL_PATH

    def message(self, msg_id: int, now_s: float):
        """COMPONENT_METADATA or COMPONENT_INFORMATION (by ``msg_id``) naming the general file."""
        boot_ms = int(max(now_s, 0.0) * 1000) & 0xFFFFFFFF
        if msg_id == MSG_ID_COMPONENT_METADATA:
            return ComponentMetadataMessage(boot_ms, self.general_crc, self.general_uri)
        if msg_id == MSG_ID_COMPONENT_INFORMATION:
            return ComponentInformationMessage(boot_ms, self.general_crc, 0, self.general_uri, "")
        raise ValueError(f"msg_id {msg_id}: not COMPONENT_METADATA (397) or COMPONENT_INFORMATION (395)")

    MESSAGE_IDS = frozenset({MSG_ID_COMPONENT_METADATA, MSG_ID_COMPONENT_INFORMATION})
