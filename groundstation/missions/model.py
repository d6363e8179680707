"""The ground station's mission model: items in natural units (degrees, metres), a home, a mission.

A `MissionItem` mirrors one MAVLink mission item as the files hold it: for
the global frames (``MAV_FRAME_GLOBAL``, ``MAV_FRAME_GLOBAL_RELATIVE_ALT`` and
their ``_INT`` variants) ``x``/``y`` are latitude/longitude in degrees and
``z`` the altitude in metres (AMSL for ``GLOBAL(_INT)``, above home for
``RELATIVE_ALT``); for ``MAV_FRAME_LOCAL_NED`` north/east/down in metres.
``MAV_FRAME_MISSION`` carries no position.  NaN means "use the default /
current value" as in MAVLink; equality treats NaN as equal to NaN so that
missions compare by content.

It is not the wire's ``autopilot.wire.mission_item.MissionItem``, which the
vehicle stores: that one is MISSION_ITEM_INT's representation (x/y as
scaled int32, with ``seq``, ``current`` and ``mission_type``), where a file
holds full-precision floats, NaN positions, no sequence number and no
mission type.  `MissionItem.to_wire` and `MissionItem.from_wire` convert,
and `as_transmitted` is what that round trip keeps.
"""

from __future__ import annotations

import math
import operator
import struct
from dataclasses import dataclass, fields, replace as _replace
from typing import Any

from autopilot.wire._dialect import mavlink
from autopilot.wire.mission_item import AMSL_FRAMES as _AMSL_FRAMES
from autopilot.wire.mission_item import (
    INT32_MAX,
    MISSION_COMMANDS,
    POSITIONAL_COMMANDS,
    scale_coordinate,
    unscale_coordinate,
    xy_scale,
)
from autopilot.wire.mission_item import MissionItem as WireItem

__all__ = [
    "AMSL_FRAMES",
    "COMMAND_NAMES",
    "FRAME_NAMES",
    "GLOBAL_FRAMES",
    "LOCAL_FRAMES",
    "POSITIONAL_COMMANDS",
    "Home",
    "Mission",
    "MissionItem",
    "as_transmitted",
    "from_mission_item_int",
    "home_or_none",
    "jump_from_file",
    "jump_to_file",
    "to_mission_item_int",
]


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

NAV_DELAY = mavlink.MAV_CMD_NAV_DELAY  # 93
DO_JUMP = mavlink.MAV_CMD_DO_JUMP  # 177

#: Supported commands (the vehicle's: autopilot.wire.mission_item) and their MAVLink names.
COMMAND_NAMES: dict[int, str] = {c: mavlink.enums["MAV_CMD"][c].name for c in sorted(MISSION_COMMANDS)}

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
#: Commands whose x/y/z are a position the vehicle flies to: POSITIONAL_COMMANDS (autopilot.wire.mission_item).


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


def frame_list() -> str:
    return ", ".join(f"{f} ({n.removeprefix('MAV_FRAME_')})" for f, n in sorted(FRAME_NAMES.items()))


def _check_frame(frame: int) -> None:
    if frame not in FRAME_NAMES:
        raise ValueError(f"unsupported frame {frame} for MISSION_ITEM_INT; supported: {frame_list()}")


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


def home_or_none(lat: float, lon: float, alt: float) -> Home | None:
    if lat == 0.0 and lon == 0.0:
        return None
    return Home(lat, lon, alt)


# DO_JUMP's target in a mission file counts the home position as item 0 (QGroundControl's plans and WPL files;
# QGroundControl subtracts 1 when it uploads to PX4, which counts from the first item, and MAVProxy uploads WPL
# rows as they are, home row included); a `Mission` keeps PX4's count, as it is uploaded.
def jump_from_file(item: MissionItem) -> MissionItem:
    """``item`` with a DO_JUMP's target moved from a file's count (home = 0) to the mission's (first item = 0)."""
    if item.command != DO_JUMP or not math.isfinite(item.param1):
        return item
    return _replace(item, param1=item.param1 - 1.0)


def jump_to_file(item: MissionItem) -> MissionItem:
    """The inverse of :func:`jump_from_file`: a DO_JUMP's target counted with the home position as item 0."""
    if item.command != DO_JUMP or not math.isfinite(item.param1):
        return item
    return _replace(item, param1=item.param1 + 1.0)
