"""Mission files: QGroundControl ``QGC WPL 110`` text and ``.plan`` JSON.

This module reads and writes the two mission file formats that
QGroundControl, Mission Planner and MAVProxy exchange, holds missions in a
small immutable data model, and converts mission items to and from the
MAVLink 2 ``MISSION_ITEM_INT`` message, through the wire model the vehicle
stores (``autopilot.wire.mission_item.MissionItem``: :meth:`MissionItem.to_wire`,
:meth:`MissionItem.from_wire`).

Formats
-------
``QGC WPL 110`` (``.waypoints``, ``.txt``)
    First line ``QGC WPL 110``; then one row per item with twelve
    tab-separated columns ``INDEX CURRENT_WP COORD_FRAME COMMAND PARAM1
    PARAM2 PARAM3 PARAM4 PARAM5/X/LATITUDE PARAM6/Y/LONGITUDE
    PARAM7/Z/ALTITUDE AUTOCONTINUE`` (mavlink.io, "File Formats").  By the
    convention that Mission Planner and ArduPilot follow, **row 0 is the home
    position**, not a place to fly: it is read into :attr:`Mission.home` and
    written from it.  A home row at latitude 0, longitude 0 (what Mission
    Planner writes when it knows no home) reads as "no home", and a mission
    without home is written with such a row.  Blank lines and lines starting
    with ``#`` (pymavlink writes comments that way) are skipped; columns may be
    separated by any whitespace, as pymavlink's reader accepts.  Floats are
    written in plain positional notation with the shortest digits that
    round-trip exactly; NaN is written ``NaN``.
``.plan`` (QGroundControl JSON)
    ``{"fileType": "Plan", "version": 1, "groundStation": ..., "mission":
    {...}, "geoFence": {...}, "rallyPoints": {...}}``; ``mission`` has
    ``version`` 2, ``firmwareType``, ``vehicleType``, ``cruiseSpeed``,
    ``hoverSpeed``, ``plannedHomePosition`` ``[lat, lon, AMSL alt]`` and
    ``items``.  A ``SimpleItem`` has ``autoContinue``, ``command``,
    ``doJumpId``, ``frame``, ``params`` (seven numbers; ``null`` stands for
    NaN) and ``type``.  ``ComplexItem`` entries (survey, corridor scan,
    structure scan) are rejected: they are QGroundControl-side generators,
    not MAVLink items.  Geofence and rally points are not part of this data
    model; non-empty ones are ignored with a :class:`UserWarning`.  The
    same "latitude 0, longitude 0 means no home" rule applies to
    ``plannedHomePosition``.

Data model
----------
A :class:`MissionItem` mirrors one MAVLink mission item.  For the global
frames (``MAV_FRAME_GLOBAL``, ``MAV_FRAME_GLOBAL_RELATIVE_ALT`` and their
``_INT`` variants) ``x``/``y`` are latitude/longitude in degrees and ``z`` the
altitude in metres (AMSL for ``GLOBAL(_INT)``, above home for ``RELATIVE_ALT``).
For ``MAV_FRAME_LOCAL_NED`` ``x``/``y``/``z`` are north/east/down in metres.
``MAV_FRAME_MISSION`` carries no position and is only allowed for the
non-positional commands.  NaN means "use the default / current value" as in
MAVLink; equality of items treats NaN as equal to NaN so that missions compare
by content.

Supported commands: ``MAV_CMD_NAV_WAYPOINT`` (16), ``MAV_CMD_NAV_LOITER_TIME``
(19), ``MAV_CMD_NAV_RETURN_TO_LAUNCH`` (20), ``MAV_CMD_NAV_LAND`` (21),
``MAV_CMD_NAV_TAKEOFF`` (22) and ``MAV_CMD_DO_CHANGE_SPEED`` (178).
"""

from __future__ import annotations

import json
import math
import operator
import os
import re
import struct
import warnings
from dataclasses import dataclass, fields
from decimal import Decimal
from pathlib import Path
from typing import Any

from autopilot.wire._dialect import mavlink
from autopilot.wire.mission_item import AMSL_FRAMES as _AMSL_FRAMES
from autopilot.wire.mission_item import INT32_MAX, scale_coordinate, unscale_coordinate, xy_scale
from autopilot.wire.mission_item import MissionItem as WireItem
from sim.frames import EARTH_RADIUS_M as _EARTH_RADIUS_M
from sim.frames import geodetic_to_ned, ned_to_geodetic

__all__ = [
    "AMSL_FRAMES",
    "COMMAND_NAMES",
    "EARTH_RADIUS_M",
    "FRAME_NAMES",
    "Home",
    "Mission",
    "MissionFileError",
    "MissionItem",
    "MissionProblem",
    "format_plan",
    "format_wpl",
    "from_mission_item_int",
    "global_to_local",
    "local_to_global",
    "parse_plan",
    "parse_wpl",
    "read_mission",
    "to_mission_item_int",
    "as_transmitted",
    "validate",
    "write_mission",
]

# --------------------------------------------------------------------------
# Constants
# --------------------------------------------------------------------------

NAV_WAYPOINT = mavlink.MAV_CMD_NAV_WAYPOINT  # 16
NAV_LOITER_TIME = mavlink.MAV_CMD_NAV_LOITER_TIME  # 19
NAV_RETURN_TO_LAUNCH = mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH  # 20
NAV_LAND = mavlink.MAV_CMD_NAV_LAND  # 21
NAV_TAKEOFF = mavlink.MAV_CMD_NAV_TAKEOFF  # 22
DO_CHANGE_SPEED = mavlink.MAV_CMD_DO_CHANGE_SPEED  # 178
DO_LAND_START = mavlink.MAV_CMD_DO_LAND_START  # 189

FRAME_GLOBAL = mavlink.MAV_FRAME_GLOBAL  # 0
FRAME_LOCAL_NED = mavlink.MAV_FRAME_LOCAL_NED  # 1
FRAME_MISSION = mavlink.MAV_FRAME_MISSION  # 2
FRAME_GLOBAL_RELATIVE_ALT = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT  # 3
FRAME_GLOBAL_INT = mavlink.MAV_FRAME_GLOBAL_INT  # 5
FRAME_GLOBAL_RELATIVE_ALT_INT = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT  # 6

#: Supported commands and their MAVLink names.
COMMAND_NAMES: dict[int, str] = {
    NAV_WAYPOINT: "MAV_CMD_NAV_WAYPOINT",
    NAV_LOITER_TIME: "MAV_CMD_NAV_LOITER_TIME",
    NAV_RETURN_TO_LAUNCH: "MAV_CMD_NAV_RETURN_TO_LAUNCH",
    NAV_LAND: "MAV_CMD_NAV_LAND",
    NAV_TAKEOFF: "MAV_CMD_NAV_TAKEOFF",
    DO_CHANGE_SPEED: "MAV_CMD_DO_CHANGE_SPEED",
    DO_LAND_START: "MAV_CMD_DO_LAND_START",
}

#: Supported frames and their MAVLink names.
FRAME_NAMES: dict[int, str] = {
    FRAME_GLOBAL: "MAV_FRAME_GLOBAL",
    FRAME_LOCAL_NED: "MAV_FRAME_LOCAL_NED",
    FRAME_MISSION: "MAV_FRAME_MISSION",
    FRAME_GLOBAL_RELATIVE_ALT: "MAV_FRAME_GLOBAL_RELATIVE_ALT",
    FRAME_GLOBAL_INT: "MAV_FRAME_GLOBAL_INT",
    FRAME_GLOBAL_RELATIVE_ALT_INT: "MAV_FRAME_GLOBAL_RELATIVE_ALT_INT",
}

GLOBAL_FRAMES = frozenset({FRAME_GLOBAL, FRAME_GLOBAL_INT, FRAME_GLOBAL_RELATIVE_ALT, FRAME_GLOBAL_RELATIVE_ALT_INT})
#: Global frames whose altitude is above mean sea level (the vehicle's own set).
AMSL_FRAMES = _AMSL_FRAMES
LOCAL_FRAMES = frozenset({FRAME_LOCAL_NED})
#: Commands whose x/y/z are a position the vehicle flies to.
POSITIONAL_COMMANDS = frozenset({NAV_WAYPOINT, NAV_LOITER_TIME, NAV_LAND, NAV_TAKEOFF})

#: Equatorial radius of the WGS-84 ellipsoid, used by the flat-earth conversions
#: :func:`local_to_global` and :func:`global_to_local` (those of :mod:`sim.frames`).
EARTH_RADIUS_M = _EARTH_RADIUS_M

_MAX_LOCAL_M = INT32_MAX / xy_scale(FRAME_LOCAL_NED)  # ~214.7 km: MISSION_ITEM_INT's reach

_DEFAULT_CRUISE_SPEED = 15.0  # QGroundControl's defaults
_DEFAULT_HOVER_SPEED = 5.0

WPL_HEADER = "QGC WPL 110"

# Per command, per param (1..4): (name, NaN allowed, check) where check
# returns an error message for a non-NaN finite value, or None.


def _non_negative(v: float) -> str | None:
    return None if v >= 0 else f"must be >= 0, got {v!r}"


def _speed_type(v: float) -> str | None:
    return None if v in (0.0, 1.0, 2.0, 3.0) else f"speed type must be 0, 1, 2 or 3, got {v!r}"


def _speed(v: float) -> str | None:
    if v >= 0 or v in (-1.0, -2.0):
        return None
    return f"speed must be >= 0 m/s, or -1 (no change) or -2 (default), got {v!r}"


_ParamRule = tuple[str, bool, Any]
_PARAM_RULES: dict[int, tuple[_ParamRule, _ParamRule, _ParamRule, _ParamRule]] = {
    NAV_WAYPOINT: (
        ("hold time (s)", True, _non_negative),
        ("acceptance radius (m)", True, _non_negative),
        ("pass radius (m)", True, None),
        ("yaw (deg)", True, None),
    ),
    NAV_LOITER_TIME: (
        ("loiter time (s)", False, _non_negative),
        ("heading required", True, None),
        ("radius (m)", True, None),
        ("xtrack location", True, None),
    ),
    NAV_RETURN_TO_LAUNCH: (
        ("param1 (unused)", True, None),
        ("param2 (unused)", True, None),
        ("param3 (unused)", True, None),
        ("param4 (unused)", True, None),
    ),
    NAV_LAND: (
        ("abort altitude (m)", True, None),
        ("precision land mode", True, None),
        ("param3 (unused)", True, None),
        ("yaw (deg)", True, None),
    ),
    NAV_TAKEOFF: (
        ("pitch (deg)", True, None),
        ("param2 (unused)", True, None),
        ("param3", True, None),
        ("yaw (deg)", True, None),
    ),
    DO_CHANGE_SPEED: (
        ("speed type", False, _speed_type),
        ("speed (m/s)", False, _speed),
        ("throttle (%)", True, None),
        ("param4", True, None),
    ),
    DO_LAND_START: (
        ("param1 (unused)", True, None),
        ("param2 (unused)", True, None),
        ("param3 (unused)", True, None),
        ("param4 (unused)", True, None),
    ),
}

# --------------------------------------------------------------------------
# Errors and problems
# --------------------------------------------------------------------------


class MissionFileError(ValueError):
    """A mission file cannot be read.

    Attributes
    ----------
    path : str
        The file (or ``"<string>"`` for text parsed directly).
    location : int or str
        Where in the file: a 1-based line number for ``QGC WPL`` files, a
        JSON path such as ``"mission.items[3].params[4]"`` for ``.plan``
        files (or ``"line L, column C"`` for a JSON syntax error).
    field : str
        The offending field, e.g. ``"param1"``, ``"x"``, ``"command"``,
        ``"header"``, ``"fileType"``.
    message : str
        What is wrong, in words.

    Notes
    -----
    ``str(err)`` holds all four: ``"path: line 3: param1: ..."``, or
    ``"path: mission.items[2].command: ..."`` when the JSON path ends with the field.
    """

    def __init__(self, path: str, location: int | str, field: str, message: str):
        self.path = str(path)
        self.location = location
        self.field = field
        self.message = message
        where = f"line {location}" if isinstance(location, int) else str(location)
        if where != field and not where.endswith(f".{field}"):  # a JSON path already ends with its field
            where = f"{where}: {field}"
        super().__init__(f"{self.path}: {where}: {message}")


@dataclass(frozen=True)
class MissionProblem:
    """One problem that :func:`validate` found.

    Attributes
    ----------
    index : int or None
        Index of the offending item in :attr:`Mission.items`, or ``None``
        for the home position or the mission as a whole.
    field : str
        Name of the offending field (a :class:`MissionItem` or
        :class:`Home` attribute, or ``"items"``).
    message : str
        What is wrong, in words.
    """

    index: int | None
    field: str
    message: str

    def __str__(self) -> str:
        where = "home" if self.index is None else f"item {self.index}"
        if self.field == "items":
            where = "mission"
        return f"{where}: {self.field}: {self.message}"


# --------------------------------------------------------------------------
# Data model
# --------------------------------------------------------------------------


def _as_float(name: str, value: Any) -> float:
    if isinstance(value, (bool, str, bytes)):
        raise TypeError(f"{name} must be a number, got {value!r}")
    return float(value)


def _as_int(name: str, value: Any) -> int:
    if isinstance(value, bool):
        raise TypeError(f"{name} must be an integer, got {value!r}")
    try:
        return operator.index(value)
    except TypeError:
        raise TypeError(f"{name} must be an integer, got {value!r}") from None


def _nan_key(value: Any) -> Any:
    """Map NaN to a sentinel so that NaN compares equal to NaN."""
    if isinstance(value, float) and math.isnan(value):
        return ("NaN",)
    return value


class _NanEqual:
    """Mixin: dataclass equality and hashing in which NaN equals NaN."""

    __slots__ = ()

    def _key(self) -> tuple[Any, ...]:
        return tuple(_nan_key(getattr(self, f.name)) for f in fields(self))  # type: ignore[arg-type]

    def __eq__(self, other: object) -> bool:
        if other.__class__ is not self.__class__:
            return NotImplemented
        return self._key() == other._key()  # type: ignore[attr-defined]

    def __hash__(self) -> int:
        return hash((self.__class__.__name__, self._key()))


@dataclass(frozen=True, eq=False)
class MissionItem(_NanEqual):
    """One mission item, as in MAVLink ``MISSION_ITEM(_INT)``.

    Parameters
    ----------
    command : int
        ``MAV_CMD`` value, e.g. 16 for ``MAV_CMD_NAV_WAYPOINT``.
    frame : int
        ``MAV_FRAME`` value, e.g. 3 for ``MAV_FRAME_GLOBAL_RELATIVE_ALT``.
    param1, param2, param3, param4 : float
        Command parameters 1-4 (NaN allowed where the command allows it,
        meaning "default"/"unchanged").  For ``NAV_WAYPOINT`` param1 is the
        hold time (s) and param2 the acceptance radius (m).
    x, y, z : float
        Parameters 5-7.  Global frames: latitude (deg), longitude (deg) and
        altitude (m; relative to home for ``GLOBAL_RELATIVE_ALT``).
        ``MAV_FRAME_LOCAL_NED``: north, east, down (m).
    autocontinue : bool, optional
        Continue to the next item when this one completes (default True).

    Notes
    -----
    Construction coerces numbers (``int`` for command/frame, ``float`` for
    the rest) but does not check them; use :func:`validate`.  Equality
    treats NaN as equal to NaN.
    """

    command: int
    frame: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: float
    y: float
    z: float
    autocontinue: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "command", _as_int("command", self.command))
        object.__setattr__(self, "frame", _as_int("frame", self.frame))
        for name in ("param1", "param2", "param3", "param4", "x", "y", "z"):
            object.__setattr__(self, name, _as_float(name, getattr(self, name)))
        object.__setattr__(self, "autocontinue", bool(self.autocontinue))

    @property
    def params(self) -> tuple[float, float, float, float, float, float, float]:
        """The seven parameters ``(param1, ..., param4, x, y, z)``."""
        return (self.param1, self.param2, self.param3, self.param4, self.x, self.y, self.z)

    @property
    def is_global(self) -> bool:
        """True if the frame is a global (latitude/longitude) frame."""
        return self.frame in GLOBAL_FRAMES

    @property
    def is_local(self) -> bool:
        """True if the frame is ``MAV_FRAME_LOCAL_NED``."""
        return self.frame in LOCAL_FRAMES

    @property
    def is_positional(self) -> bool:
        """True if x/y/z are a position the vehicle flies to."""
        return self.command in POSITIONAL_COMMANDS

    def to_mission_item_int(
        self,
        seq: int,
        target_system: int,
        target_component: int,
        mission_type: int = mavlink.MAV_MISSION_TYPE_MISSION,
        current: int = 0,
    ) -> mavlink.MAVLink_mission_item_int_message:
        """Build the MAVLink 2 ``MISSION_ITEM_INT`` message for this item.

        Parameters
        ----------
        seq : int
            Sequence number of the item (0 is home in ArduPilot missions).
        target_system, target_component : int
            Addressee.
        mission_type : int, optional
            ``MAV_MISSION_TYPE`` (default ``MAV_MISSION_TYPE_MISSION``).
        current : int, optional
            The message's ``current`` flag (default 0).

        Returns
        -------
        pymavlink.dialects.v20.common.MAVLink_mission_item_int_message
            ``x``/``y`` are degrees * 1e7 for the global frames and metres *
            1e4 for ``MAV_FRAME_LOCAL_NED``, rounded to the nearest integer;
            for ``MAV_FRAME_MISSION`` they are sent unscaled.  NaN x/y become
            ``INT32_MAX``, which MAVLink reserves for "not set".

        Raises
        ------
        ValueError
            If the frame is not supported or a scaled x/y does not fit int32.
        """
        return self.to_wire(seq, current, mission_type).to_message(target_system, target_component)

    def to_wire(self, seq: int, current: int = 0, mission_type: int = mavlink.MAV_MISSION_TYPE_MISSION) -> WireItem:
        """This item in MISSION_ITEM_INT's representation (`autopilot.wire.mission_item.MissionItem`).

        Raises
        ------
        ValueError
            If the frame is not supported or a scaled x/y does not fit int32.
        """
        _check_frame(self.frame)
        return WireItem(seq, self.frame, self.command, current, int(self.autocontinue), self.param1, self.param2,
                        self.param3, self.param4, _encode_xy("x", self.x, self.frame),
                        _encode_xy("y", self.y, self.frame), self.z, mission_type)  # fmt: skip

    @classmethod
    def from_wire(cls, item: WireItem) -> MissionItem:
        """The file model of a MISSION_ITEM_INT-representation item (``INT32_MAX`` x/y read as NaN).

        Raises
        ------
        ValueError
            If the item's frame is not supported.
        """
        _check_frame(item.frame)
        return cls(item.command, item.frame, item.param1, item.param2, item.param3, item.param4,
                   _decode_xy(item.x, item.frame), _decode_xy(item.y, item.frame), item.z,
                   bool(item.autocontinue))  # fmt: skip

    @classmethod
    def from_mission_item_int(cls, msg: Any) -> MissionItem:
        """Build an item from a ``MISSION_ITEM_INT`` message.

        Parameters
        ----------
        msg : MAVLink_mission_item_int_message
            A received (or built) message; ``seq``, ``current`` and the target
            fields are not part of the item and are ignored.

        Returns
        -------
        MissionItem
            With x/y descaled per frame (see :meth:`to_mission_item_int`),
            ``INT32_MAX`` read back as NaN.  Parameters and z keep the float32
            precision of the message.

        Raises
        ------
        ValueError
            If the message's frame is not supported.
        """
        return cls.from_wire(WireItem.from_message(msg))


@dataclass(frozen=True, eq=False)
class Home(_NanEqual):
    """The home position.

    Parameters
    ----------
    latitude_deg, longitude_deg : float
        WGS-84 latitude and longitude in degrees.
    altitude_m : float
        Altitude above mean sea level in metres.
    """

    latitude_deg: float
    longitude_deg: float
    altitude_m: float

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(self, f.name, _as_float(f.name, getattr(self, f.name)))


@dataclass(frozen=True)
class Mission:
    """A mission: an ordered sequence of items and an optional home.

    Parameters
    ----------
    items : tuple of MissionItem
        The items to fly, in order (the home position is not among them).
    home : Home or None, optional
        The home position, or None if unknown.
    """

    items: tuple[MissionItem, ...]
    home: Home | None = None

    def __post_init__(self) -> None:
        items = tuple(self.items)
        for i, item in enumerate(items):
            if not isinstance(item, MissionItem):
                raise TypeError(f"items[{i}] must be a MissionItem, got {type(item).__name__}")
        if self.home is not None and not isinstance(self.home, Home):
            raise TypeError(f"home must be a Home or None, got {type(self.home).__name__}")
        object.__setattr__(self, "items", items)


# --------------------------------------------------------------------------
# MISSION_ITEM_INT scaling
# --------------------------------------------------------------------------


def _check_frame(frame: int) -> None:
    if frame not in FRAME_NAMES:
        raise ValueError(f"unsupported frame {frame} for MISSION_ITEM_INT; supported: {_frame_list()}")


def _encode_xy(name: str, value: float, frame: int) -> int:
    if math.isnan(value):
        return INT32_MAX
    try:
        scaled = scale_coordinate(frame, value)
    except ValueError as exc:
        raise ValueError(f"{name}: {exc}") from None
    # INT32_MAX itself means "not set", so a value may not map onto it.
    if not -INT32_MAX <= scaled < INT32_MAX:
        raise ValueError(f"{name}={value!r} scaled by {xy_scale(frame):g} does not fit in int32")
    return scaled


def _decode_xy(value: int, frame: int) -> float:
    if value == INT32_MAX:
        return math.nan
    return unscale_coordinate(frame, value)


def _f32(value: float) -> float:
    try:
        return struct.unpack("<f", struct.pack("<f", value))[0]
    except OverflowError:
        return math.copysign(math.inf, value)


def as_transmitted(mission: Mission) -> Mission:
    """The mission as it arrives after MISSION_ITEM_INT: params and z in float32, x/y on the 1e-7 deg / 1e-4 m grid.

    What a download of an upload equals (MAVLink carries no more precision).

    Raises
    ------
    ValueError
        If an item cannot be encoded (see :meth:`MissionItem.to_mission_item_int`).
    """
    items = []
    for seq, it in enumerate(mission.items):
        wire = it.to_wire(seq)
        items.append(MissionItem.from_wire(wire.replace(
            param1=_f32(wire.param1), param2=_f32(wire.param2), param3=_f32(wire.param3),
            param4=_f32(wire.param4), z=_f32(wire.z))))  # fmt: skip
    return Mission(tuple(items), mission.home)


def to_mission_item_int(
    item: MissionItem,
    seq: int,
    target_system: int,
    target_component: int,
    mission_type: int = mavlink.MAV_MISSION_TYPE_MISSION,
    current: int = 0,
) -> mavlink.MAVLink_mission_item_int_message:
    """Build a ``MISSION_ITEM_INT`` message; see :meth:`MissionItem.to_mission_item_int`."""
    return item.to_mission_item_int(seq, target_system, target_component, mission_type, current)


def from_mission_item_int(msg: Any) -> MissionItem:
    """Build a :class:`MissionItem` from a message; see :meth:`MissionItem.from_mission_item_int`."""
    return MissionItem.from_mission_item_int(msg)


# --------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------


def _command_list() -> str:
    return ", ".join(f"{c} ({n.removeprefix('MAV_CMD_')})" for c, n in sorted(COMMAND_NAMES.items()))


def _frame_list() -> str:
    return ", ".join(f"{f} ({n.removeprefix('MAV_FRAME_')})" for f, n in sorted(FRAME_NAMES.items()))


def _item_problems(item: MissionItem) -> list[tuple[str, str]]:
    """Return ``(field, message)`` pairs for everything wrong with ``item``."""
    problems: list[tuple[str, str]] = []
    if item.command not in COMMAND_NAMES:
        return [("command", f"unknown or unsupported command {item.command}; supported: {_command_list()}")]
    name = COMMAND_NAMES[item.command].removeprefix("MAV_CMD_")
    if item.frame not in FRAME_NAMES:
        return [("frame", f"unsupported frame {item.frame}; supported: {_frame_list()}")]
    positional = item.command in POSITIONAL_COMMANDS
    if positional and item.frame == FRAME_MISSION:
        problems.append(("frame", f"{name} needs a position, so frame 2 (MISSION) is not allowed; use 0, 1, 3, 5 or 6"))

    for i, (label, nan_ok, check) in enumerate(_PARAM_RULES[item.command], start=1):
        field = f"param{i}"
        v = getattr(item, field)
        if math.isnan(v):
            if not nan_ok:
                problems.append((field, f"{name} {label} must be finite, got NaN"))
        elif math.isinf(v):
            problems.append((field, f"{name} {label} must be finite, got {v!r}"))
        elif check is not None and (msg := check(v)) is not None:
            problems.append((field, f"{name} {label} {msg}"))

    is_global = item.frame in GLOBAL_FRAMES
    is_local = item.frame in LOCAL_FRAMES
    labels = {
        "x": "latitude" if is_global else "north" if is_local else "x",
        "y": "longitude" if is_global else "east" if is_local else "y",
        "z": "altitude" if is_global else "down" if is_local else "z",
    }
    for field in ("x", "y", "z"):
        v = getattr(item, field)
        label = labels[field]
        if math.isnan(v):
            if positional:
                problems.append((field, f"{name} {label} must be finite, got NaN"))
            continue
        if math.isinf(v):
            problems.append((field, f"{label} must be finite, got {v!r}"))
            continue
        if field == "z":
            continue
        if is_global:
            limit = 90.0 if field == "x" else 180.0
            if not -limit <= v <= limit:
                problems.append((field, f"{label} {v!r} out of range [-{limit:g}, {limit:g}] degrees"))
        elif is_local:
            if not abs(v) < _MAX_LOCAL_M:
                problems.append(
                    (field, f"{label} {v!r} m is too far for MISSION_ITEM_INT (|{label}| < {_MAX_LOCAL_M:g} m)")
                )
        elif not abs(v) < INT32_MAX:
            problems.append((field, f"{v!r} does not fit in int32"))
    return problems


def _home_problems(home: Home) -> list[tuple[str, str]]:
    problems: list[tuple[str, str]] = []
    for field, limit in (("latitude_deg", 90.0), ("longitude_deg", 180.0), ("altitude_m", None)):
        v = getattr(home, field)
        if not math.isfinite(v):
            problems.append((field, f"home {field} must be finite, got {v!r}"))
        elif limit is not None and not -limit <= v <= limit:
            problems.append((field, f"home {field} {v!r} out of range [-{limit:g}, {limit:g}]"))
    return problems


def validate(mission: Mission) -> list[MissionProblem]:
    """Check a mission against what this autopilot and the file formats support.

    Parameters
    ----------
    mission : Mission
        The mission to check.

    Returns
    -------
    list of MissionProblem
        Empty if the mission is valid.  Checked: supported command and
        frame (``MAV_FRAME_MISSION`` only for the non-positional
        ``RETURN_TO_LAUNCH`` and ``DO_CHANGE_SPEED``); finite parameters,
        with NaN allowed where the command gives it a meaning (yaw, hold
        time, radii; not the loiter time or the DO_CHANGE_SPEED speed type
        and speed); hold, loiter time and acceptance radius >= 0;
        latitude/longitude/altitude finite for positional items; latitude
        in [-90, 90], longitude in [-180, 180]; local x/y within the
        int32 range of ``MISSION_ITEM_INT`` (about 214 km); home finite
        and in range; at most 65535 items including home.
    """
    problems: list[MissionProblem] = []
    if mission.home is not None:
        problems.extend(MissionProblem(None, f, m) for f, m in _home_problems(mission.home))
    for i, item in enumerate(mission.items):
        problems.extend(MissionProblem(i, f, m) for f, m in _item_problems(item))
    if len(mission.items) + 1 > 65535:
        problems.append(MissionProblem(None, "items", f"too many items ({len(mission.items)}); seq is uint16"))
    return problems


def _home_or_none(lat: float, lon: float, alt: float) -> Home | None:
    if lat == 0.0 and lon == 0.0:
        return None
    return Home(lat, lon, alt)


# --------------------------------------------------------------------------
# QGC WPL 110
# --------------------------------------------------------------------------

_WPL_COLUMNS = (
    ("index", int),
    ("current", int),
    ("frame", int),
    ("command", int),
    ("param1", float),
    ("param2", float),
    ("param3", float),
    ("param4", float),
    ("x", float),
    ("y", float),
    ("z", float),
    ("autocontinue", int),
)
_INT_RE = re.compile(r"[+-]?\d+\Z")
_FLOAT_RE = re.compile(r"[+-]?(\d+\.?\d*([eE][+-]?\d+)?|\.\d+([eE][+-]?\d+)?|nan|inf|infinity)\Z", re.IGNORECASE)


def _fmt_float(v: float) -> str:
    """Shortest exact decimal in positional notation; NaN as ``NaN``."""
    if math.isnan(v):
        return "NaN"
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return format(Decimal(repr(v)), "f")


def parse_wpl(text: str, path: str = "<string>") -> Mission:
    """Parse a ``QGC WPL 110`` waypoint file.

    Parameters
    ----------
    text : str
        The file's content.
    path : str, optional
        Name used in error messages.

    Returns
    -------
    Mission
        Row 0 becomes :attr:`Mission.home` (None if it is at latitude 0,
        longitude 0); rows 1.. become the items.

    Raises
    ------
    MissionFileError
        On the first problem found, with the 1-based line number as
        ``location``: wrong header, wrong column count, a non-numeric field,
        an index out of sequence, a row 0 that is not a home position, or
        any item problem that :func:`validate` reports.
    """
    lines = text.splitlines()
    header = lines[0].lstrip("\ufeff").strip() if lines else ""
    if header != WPL_HEADER:
        if header.startswith("QGC WPL"):
            msg = f"unsupported waypoint file version {header!r}; only {WPL_HEADER!r} is supported"
        else:
            msg = f"expected first line {WPL_HEADER!r}, got {header[:40]!r}"
        raise MissionFileError(path, 1, "header", msg)

    home: Home | None = None
    items: list[MissionItem] = []
    seq = 0
    for lineno, raw in enumerate(lines[1:], start=2):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        cols = line.split()
        if len(cols) != len(_WPL_COLUMNS):
            raise MissionFileError(
                path, lineno, "row", f"expected {len(_WPL_COLUMNS)} tab-separated columns, got {len(cols)}"
            )
        values: dict[str, Any] = {}
        for col, ((name, kind), token) in enumerate(zip(_WPL_COLUMNS, cols, strict=True), start=1):
            if kind is int:
                if not _INT_RE.match(token):
                    raise MissionFileError(path, lineno, name, f"column {col}: expected an integer, got {token!r}")
                values[name] = int(token)
            else:
                if not _FLOAT_RE.match(token):
                    raise MissionFileError(path, lineno, name, f"column {col}: expected a number, got {token!r}")
                values[name] = float(token)
        if values["index"] != seq:
            raise MissionFileError(path, lineno, "index", f"expected index {seq}, got {values['index']}")
        for name in ("current", "autocontinue"):
            if values[name] not in (0, 1):
                raise MissionFileError(path, lineno, name, f"must be 0 or 1, got {values[name]}")

        if seq == 0:
            # Home row.  Mission Planner once wrote command 0 there; pymavlink
            # accepts that too.
            if values["command"] not in (0, NAV_WAYPOINT):
                raise MissionFileError(
                    path,
                    lineno,
                    "command",
                    f"row 0 must be the home position (command 16, NAV_WAYPOINT), got command {values['command']}",
                )
            if values["frame"] not in GLOBAL_FRAMES:
                raise MissionFileError(
                    path, lineno, "frame", f"row 0 (home) must be in a global frame (0, 3, 5 or 6), got {values['frame']}"
                )
            lat, lon, alt = values["x"], values["y"], values["z"]
            for field, v, limit, label in (("x", lat, 90.0, "latitude"), ("y", lon, 180.0, "longitude")):
                if not math.isfinite(v):
                    raise MissionFileError(path, lineno, field, f"home {label} must be finite, got {v!r}")
                if not -limit <= v <= limit:
                    raise MissionFileError(
                        path, lineno, field, f"home {label} {v!r} out of range [-{limit:g}, {limit:g}] degrees"
                    )
            if not math.isfinite(alt):
                raise MissionFileError(path, lineno, "z", f"home altitude must be finite, got {alt!r}")
            home = _home_or_none(lat, lon, alt)
        else:
            item = MissionItem(
                command=values["command"],
                frame=values["frame"],
                param1=values["param1"],
                param2=values["param2"],
                param3=values["param3"],
                param4=values["param4"],
                x=values["x"],
                y=values["y"],
                z=values["z"],
                autocontinue=bool(values["autocontinue"]),
            )
            problems = _item_problems(item)
            if problems:
                field, message = problems[0]
                raise MissionFileError(path, lineno, field, message)
            items.append(item)
        seq += 1
    return Mission(tuple(items), home)


def format_wpl(mission: Mission, home: Home | None = None) -> str:
    """Format a mission as ``QGC WPL 110`` text.

    Parameters
    ----------
    mission : Mission
        The mission.  It is not validated here (see :func:`write_mission`).
    home : Home, optional
        Home to write in row 0 instead of ``mission.home``.

    Returns
    -------
    str
        Header, a home row 0 (``0 1 0 16 0 0 0 0 lat lon alt 1``, all zero
        when there is no home, as Mission Planner writes it) and one
        tab-separated row per item, each ending in ``\\n``.
    """
    home = home if home is not None else mission.home
    lines = [WPL_HEADER]
    lat, lon, alt = (home.latitude_deg, home.longitude_deg, home.altitude_m) if home else (0.0, 0.0, 0.0)
    rows: list[tuple[Any, ...]] = [(0, 1, FRAME_GLOBAL, NAV_WAYPOINT, 0.0, 0.0, 0.0, 0.0, lat, lon, alt, 1)]
    for seq, it in enumerate(mission.items, start=1):
        rows.append((seq, 0, it.frame, it.command, *it.params, int(it.autocontinue)))
    for row in rows:
        ints = "\t".join(str(v) for v in row[:4])
        floats = "\t".join(_fmt_float(v) for v in row[4:11])
        lines.append(f"{ints}\t{floats}\t{row[11]}")
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------
# QGroundControl .plan
# --------------------------------------------------------------------------

_PARAM_FIELDS = ("param1", "param2", "param3", "param4", "x", "y", "z")
_PLAN_FIELD_KEYS = {"command": "command", "frame": "frame", "autocontinue": "autoContinue"}


def _reject_constant(name: str) -> Any:
    raise ValueError(f"{name} is not valid JSON")


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _is_integer(v: Any) -> bool:
    return (isinstance(v, int) and not isinstance(v, bool)) or (isinstance(v, float) and v.is_integer())


def _json_type(v: Any) -> str:
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "a boolean"
    if isinstance(v, (int, float)):
        return "a number"
    if isinstance(v, str):
        return "a string"
    if isinstance(v, list):
        return "an array"
    return "an object"


class _PlanReader:
    def __init__(self, path: str):
        self.path = path

    def error(self, location: str, field: str, message: str) -> MissionFileError:
        return MissionFileError(self.path, location, field, message)

    def require(self, obj: dict[str, Any], key: str, where: str, check, expected: str) -> Any:
        loc = f"{where}.{key}" if where else key
        if key not in obj:
            raise self.error(loc, key, f"missing required key {key!r}")
        value = obj[key]
        if not check(value):
            raise self.error(loc, key, f"expected {expected}, got {_json_type(value)} {value!r}"[:200])
        return value

    def optional(self, obj: dict[str, Any], key: str, where: str, check, expected: str) -> None:
        if key in obj and not check(obj[key]):
            raise self.error(f"{where}.{key}", key, f"expected {expected}, got {_json_type(obj[key])}")

    def read(self, text: str) -> Mission:
        try:
            doc = json.loads(text, parse_constant=_reject_constant)
        except json.JSONDecodeError as exc:
            raise self.error(f"line {exc.lineno}, column {exc.colno}", "json", f"not valid JSON: {exc.msg}") from None
        except ValueError as exc:
            raise self.error("<root>", "json", f"not valid JSON: {exc}") from None
        if not isinstance(doc, dict):
            raise self.error("<root>", "json", f"expected a JSON object, got {_json_type(doc)}")

        file_type = self.require(doc, "fileType", "", lambda v: isinstance(v, str), "a string")
        if file_type != "Plan":
            raise self.error("fileType", "fileType", f"expected 'Plan', got {file_type!r}")
        version = self.require(doc, "version", "", _is_number, "a number")
        if version != 1:
            raise self.error("version", "version", f"unsupported Plan file version {version!r}; expected 1")
        self.require(doc, "groundStation", "", lambda v: isinstance(v, str), "a string")
        mission = self.require(doc, "mission", "", lambda v: isinstance(v, dict), "an object")
        for key in ("geoFence", "rallyPoints"):
            self.optional(doc, key, "", lambda v: isinstance(v, dict), "an object")
        self._warn_ignored(doc)

        mversion = self.require(mission, "version", "mission", _is_number, "a number")
        if mversion != 2:
            raise self.error("mission.version", "version", f"unsupported mission version {mversion!r}; expected 2")
        self.require(mission, "firmwareType", "mission", _is_integer, "an integer (MAV_AUTOPILOT)")
        self.optional(mission, "vehicleType", "mission", _is_integer, "an integer (MAV_TYPE)")
        self.optional(mission, "cruiseSpeed", "mission", _is_number, "a number")
        self.optional(mission, "hoverSpeed", "mission", _is_number, "a number")
        home = self._home(mission)
        raw_items = self.require(mission, "items", "mission", lambda v: isinstance(v, list), "an array")
        items = tuple(self._item(raw, f"mission.items[{i}]") for i, raw in enumerate(raw_items))
        return Mission(items, home)

    def _warn_ignored(self, doc: dict[str, Any]) -> None:
        fence = doc.get("geoFence") or {}
        rally = doc.get("rallyPoints") or {}
        if fence.get("polygons") or fence.get("circles") or fence.get("polygon"):
            warnings.warn(f"{self.path}: geoFence is not supported and was ignored", UserWarning, stacklevel=4)
        if rally.get("points"):
            warnings.warn(f"{self.path}: rallyPoints are not supported and were ignored", UserWarning, stacklevel=4)

    def _home(self, mission: dict[str, Any]) -> Home | None:
        where = "mission.plannedHomePosition"
        php = self.require(
            mission,
            "plannedHomePosition",
            "mission",
            lambda v: isinstance(v, list) and len(v) == 3,
            "an array [latitude, longitude, altitude]",
        )
        for j, (v, label, limit) in enumerate(
            zip(php, ("latitude", "longitude", "altitude"), (90.0, 180.0, None), strict=True)
        ):
            if not _is_number(v):
                raise self.error(f"{where}[{j}]", label, f"home {label} must be a number, got {_json_type(v)}")
            if limit is not None and not -limit <= v <= limit:
                raise self.error(f"{where}[{j}]", label, f"home {label} {v!r} out of range [-{limit:g}, {limit:g}]")
        return _home_or_none(float(php[0]), float(php[1]), float(php[2]))

    def _item(self, raw: Any, where: str) -> MissionItem:
        if not isinstance(raw, dict):
            raise self.error(where, "item", f"expected an object, got {_json_type(raw)}")
        kind = self.require(raw, "type", where, lambda v: isinstance(v, str), "a string")
        if kind == "ComplexItem":
            sub = raw.get("complexItemType", "?")
            raise self.error(
                f"{where}.type",
                "type",
                f"ComplexItem ({sub!r}) is not supported; only SimpleItem. "
                "Convert it in QGroundControl or export the mission as a QGC WPL 110 .waypoints file",
            )
        if kind != "SimpleItem":
            raise self.error(f"{where}.type", "type", f"unknown item type {kind!r}; expected 'SimpleItem'")
        auto = self.require(raw, "autoContinue", where, lambda v: isinstance(v, bool), "true or false")
        command = self.require(raw, "command", where, _is_integer, "an integer (MAV_CMD)")
        frame = self.require(raw, "frame", where, _is_integer, "an integer (MAV_FRAME)")
        self.optional(raw, "doJumpId", where, _is_integer, "an integer")
        params = self.require(
            raw, "params", where, lambda v: isinstance(v, list) and len(v) == 7, "an array of 7 numbers or nulls"
        )
        values: list[float] = []
        for j, v in enumerate(params):
            if v is None:
                values.append(math.nan)
            elif _is_number(v):
                values.append(float(v))
            else:
                raise self.error(
                    f"{where}.params[{j}]", _PARAM_FIELDS[j], f"expected a number or null, got {_json_type(v)} {v!r}"
                )
        item = MissionItem(int(command), int(frame), *values, autocontinue=auto)
        problems = _item_problems(item)
        if problems:
            field, message = problems[0]
            if field in _PARAM_FIELDS:
                loc = f"{where}.params[{_PARAM_FIELDS.index(field)}]"
            else:
                loc = f"{where}.{_PLAN_FIELD_KEYS.get(field, field)}"
            raise self.error(loc, field, message)
        return item


def parse_plan(text: str, path: str = "<string>") -> Mission:
    """Parse a QGroundControl ``.plan`` file.

    Parameters
    ----------
    text : str
        The file's content.
    path : str, optional
        Name used in error messages.

    Returns
    -------
    Mission
        Items from ``mission.items`` (``null`` params read as NaN), home from
        ``mission.plannedHomePosition`` (None at latitude 0, longitude 0).
        ``cruiseSpeed``, ``hoverSpeed``, ``firmwareType``, ``vehicleType``,
        QGroundControl's display-only item keys (``Altitude``,
        ``AltitudeMode``, ``AMSLAltAboveTerrain``) and ``doJumpId`` are
        checked for type but not kept.

    Raises
    ------
    MissionFileError
        On the first problem found, with a JSON path such as
        ``"mission.items[3].params[4]"`` as ``location``: invalid JSON (then
        the location is ``"line L, column C"``), ``fileType`` not
        ``"Plan"``, unsupported versions, missing or mistyped keys, a
        ``ComplexItem``, or any item problem that :func:`validate` reports.

    Warns
    -----
    UserWarning
        If the plan has a non-empty geofence or rally points, which are
        ignored.
    """
    return _PlanReader(path).read(text)


def _json_float(v: float) -> float | None:
    return None if math.isnan(v) else v


def format_plan(
    mission: Mission,
    home: Home | None = None,
    *,
    firmware_type: int = mavlink.MAV_AUTOPILOT_GENERIC,
    vehicle_type: int = mavlink.MAV_TYPE_QUADROTOR,
    cruise_speed: float = _DEFAULT_CRUISE_SPEED,
    hover_speed: float = _DEFAULT_HOVER_SPEED,
    ground_station: str = "quadpilot",
) -> str:
    """Format a mission as a QGroundControl ``.plan`` JSON document.

    Parameters
    ----------
    mission : Mission
        The mission.  It is not validated here (see :func:`write_mission`).
    home : Home, optional
        Home to write as ``plannedHomePosition`` instead of ``mission.home``;
        with neither, ``[0, 0, 0]`` is written.
    firmware_type : int, optional
        ``MAV_AUTOPILOT`` for ``firmwareType`` (default generic, 0).
    vehicle_type : int, optional
        ``MAV_TYPE`` for ``vehicleType`` (default quadrotor, 2).
    cruise_speed, hover_speed : float, optional
        Default speeds in m/s (QGroundControl's defaults, 15 and 5).
    ground_station : str, optional
        Value of ``groundStation``.

    Returns
    -------
    str
        JSON with keys sorted and 4-space indentation, as QGroundControl
        writes it; NaN params as ``null``; ``doJumpId`` numbered from 1;
        empty ``geoFence`` and ``rallyPoints`` (version 2).

    Raises
    ------
    ValueError
        If a value is infinite (JSON has no infinity).
    """
    home = home if home is not None else mission.home
    php = [home.latitude_deg, home.longitude_deg, home.altitude_m] if home else [0.0, 0.0, 0.0]
    items = [
        {
            "autoContinue": it.autocontinue,
            "command": it.command,
            "doJumpId": i,
            "frame": it.frame,
            "params": [_json_float(p) for p in it.params],
            "type": "SimpleItem",
        }
        for i, it in enumerate(mission.items, start=1)
    ]
    doc = {
        "fileType": "Plan",
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "groundStation": ground_station,
        "mission": {
            "cruiseSpeed": cruise_speed,
            "firmwareType": firmware_type,
            "hoverSpeed": hover_speed,
            "items": items,
            "plannedHomePosition": php,
            "vehicleType": vehicle_type,
            "version": 2,
        },
        "rallyPoints": {"points": [], "version": 2},
        "version": 1,
    }
    return json.dumps(doc, indent=4, sort_keys=True, allow_nan=False) + "\n"


# --------------------------------------------------------------------------
# Files
# --------------------------------------------------------------------------

_WPL_SUFFIXES = (".waypoints", ".txt")
_PLAN_SUFFIXES = (".plan",)


def read_mission(path: str | os.PathLike[str]) -> Mission:
    """Read a mission file in either format.

    Parameters
    ----------
    path : str or path-like
        The file.

    Returns
    -------
    Mission

    Raises
    ------
    MissionFileError
        If the file is malformed or holds something unsupported.
    OSError
        If the file cannot be read.

    Notes
    -----
    The format is chosen by content: a first line starting ``QGC WPL`` is a
    waypoint file, a first non-blank character ``{`` a plan.  Otherwise the
    suffix decides (``.plan`` → plan, anything else → waypoint file), so the
    error names what that format expected.
    """
    p = Path(path)
    text = p.read_text(encoding="utf-8-sig")
    head = text.lstrip()
    if head.startswith("QGC WPL"):
        return parse_wpl(text, str(p))
    if head.startswith("{") or p.suffix.lower() in _PLAN_SUFFIXES:
        return parse_plan(text, str(p))
    return parse_wpl(text, str(p))


def write_mission(
    mission: Mission,
    path: str | os.PathLike[str],
    format: str | None = None,
    *,
    home: Home | None = None,
) -> None:
    """Validate a mission and write it to a file.

    Parameters
    ----------
    mission : Mission
        The mission.
    path : str or path-like
        Destination; overwritten.
    format : {None, "wpl", "plan"}, optional
        File format.  None picks it by suffix: ``.waypoints`` or ``.txt``
        → ``QGC WPL 110``, ``.plan`` → QGroundControl plan.
    home : Home, optional
        Home to write instead of ``mission.home``.

    Raises
    ------
    ValueError
        If the format is unknown or cannot be inferred, or the mission (with
        ``home``, if given) fails :func:`validate`; nothing is written then.
    """
    p = Path(path)
    if format is None:
        suffix = p.suffix.lower()
        if suffix in _WPL_SUFFIXES:
            format = "wpl"
        elif suffix in _PLAN_SUFFIXES:
            format = "plan"
        else:
            raise ValueError(
                f"cannot infer mission format from suffix {p.suffix!r} of {str(p)!r}; "
                "use .waypoints/.txt or .plan, or pass format='wpl' or 'plan'"
            )
    if format not in ("wpl", "plan"):
        raise ValueError(f"unknown mission format {format!r}; expected 'wpl' or 'plan'")
    effective = Mission(mission.items, home if home is not None else mission.home)
    problems = validate(effective)
    if problems:
        listing = "; ".join(str(pr) for pr in problems[:10])
        more = f" (and {len(problems) - 10} more)" if len(problems) > 10 else ""
        raise ValueError(f"not writing invalid mission to {str(p)!r}: {listing}{more}")
    text = format_wpl(effective) if format == "wpl" else format_plan(effective)
    with open(p, "w", encoding="utf-8", newline="\n") as fh:
        fh.write(text)


# --------------------------------------------------------------------------
# Local <-> global
# --------------------------------------------------------------------------


def _resolve_home(mission: Mission, home: Home | None) -> Home:
    home = home if home is not None else mission.home
    if home is None:
        raise ValueError("a home position is needed: pass home= or set mission.home")
    if not (math.isfinite(home.latitude_deg) and math.isfinite(home.longitude_deg) and math.isfinite(home.altitude_m)):
        raise ValueError(f"home must be finite, got {home}")
    if abs(home.latitude_deg) >= 89.0:
        raise ValueError(f"flat-earth conversion is not usable near the poles (home latitude {home.latitude_deg})")
    return home


def local_to_global(mission: Mission, home: Home | None = None) -> Mission:
    """Convert ``MAV_FRAME_LOCAL_NED`` items to ``MAV_FRAME_GLOBAL_RELATIVE_ALT``.

    Parameters
    ----------
    mission : Mission
        The mission; only positional items in ``MAV_FRAME_LOCAL_NED`` are
        converted, the others are kept as they are.
    home : Home, optional
        Origin of the local frame (default ``mission.home``).

    Returns
    -------
    Mission
        With ``home`` as its home.

    Raises
    ------
    ValueError
        Without a home, or with one within 1 degree of a pole.

    Notes
    -----
    Flat-earth (equirectangular) approximation about home on a sphere of
    radius :data:`EARTH_RADIUS_M` (:func:`sim.ned_to_geodetic`)::

        lat = lat0 + degrees(north / R)
        lon = lon0 + degrees(east / (R cos(lat0)))
        alt_rel = -down

    The error grows with the square of the distance from home: it is below a
    metre within about 10 km at mid latitudes, which is what a quad-rotor
    mission spans.  Longitude is wrapped into [-180, 180].
    """
    home = _resolve_home(mission, home)
    out = []
    for it in mission.items:
        if it.frame == FRAME_LOCAL_NED and it.is_positional:
            lat, lon, _ = ned_to_geodetic(it.x, it.y, 0.0, home.latitude_deg, home.longitude_deg, 0.0)
            it = MissionItem(
                it.command, FRAME_GLOBAL_RELATIVE_ALT, it.param1, it.param2, it.param3, it.param4,
                lat, lon, -it.z, it.autocontinue,
            )  # fmt: skip
        out.append(it)
    return Mission(tuple(out), home)


def global_to_local(mission: Mission, home: Home | None = None) -> Mission:
    """Convert global-frame positional items to ``MAV_FRAME_LOCAL_NED``.

    Parameters
    ----------
    mission : Mission
        The mission; positional items in ``GLOBAL_RELATIVE_ALT`` (and its
        ``_INT`` variant) and ``GLOBAL`` are converted, the others are kept.
    home : Home, optional
        Origin of the local frame (default ``mission.home``).

    Returns
    -------
    Mission
        With ``home`` as its home.

    Raises
    ------
    ValueError
        Without a home, or with one within 1 degree of a pole.

    Notes
    -----
    The inverse of :func:`local_to_global` (:func:`sim.geodetic_to_ned`)::

        north = radians(lat - lat0) R
        east = radians(lon - lon0) R cos(lat0)
        down = -alt_rel      (or home altitude - alt for MAV_FRAME_GLOBAL, _INT)

    The longitude difference is wrapped into [-180, 180) first.
    """
    home = _resolve_home(mission, home)
    out = []
    for it in mission.items:
        if it.frame in GLOBAL_FRAMES and it.is_positional:
            origin_alt = home.altitude_m if it.frame in AMSL_FRAMES else 0.0  # AMSL, or above home
            north, east, down = geodetic_to_ned(it.x, it.y, it.z, home.latitude_deg, home.longitude_deg,
                                                       origin_alt)  # fmt: skip
            it = MissionItem(
                it.command, FRAME_LOCAL_NED, it.param1, it.param2, it.param3, it.param4,
                north, east, down, it.autocontinue,
            )  # fmt: skip
        out.append(it)
    return Mission(tuple(out), home)
