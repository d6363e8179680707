"""One mission item as MISSION_ITEM_INT carries it: the model both ends of the mission protocol share.

The vehicle stores missions as `MissionItem` (``autopilot.mavlink.missions``)
and the ground station converts its mission files to and from it
(``groundstation.missions``), so the wire representation and its scaling
live here, once:

* global frames (``MAV_FRAME_GLOBAL*``): x/y are latitude/longitude in
  degrees * 1e7;
* local frames (``MAV_FRAME_LOCAL_*``, ``BODY_*``): x/y are metres * 1e4;
* anything else (``MAV_FRAME_MISSION``): the raw integer;
* z is a float32 in every frame (metres, or param7).

(mavlink.io, "Mission Protocol", "Frames & Positional Information".)  This
module imports nothing of the project but the dialect: the ground station
may import it (see ``tests/test_project.py``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from autopilot.wire._dialect import mavlink

__all__ = [
    "AMSL_FRAMES",
    "CAMERA_COMMANDS",
    "GIMBAL_COMMANDS",
    "GLOBAL_FRAMES",
    "GLOBAL_SCALE",
    "INT32_MAX",
    "LOCAL_FRAMES",
    "LOCAL_SCALE",
    "MISSION_COMMANDS",
    "MissionItem",
    "MissionItemError",
    "POSITIONAL_COMMANDS",
    "RELATIVE_ALT_FRAMES",
    "is_home_row",
    "jump_problem",
    "scale_coordinate",
    "unscale_coordinate",
    "xy_scale",
]

MISSION = mavlink.MAV_MISSION_TYPE_MISSION
INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1


def _frames(*names: str) -> frozenset[int]:
    return frozenset(getattr(mavlink, n) for n in names if hasattr(mavlink, n))


#: Frames whose x/y are latitude/longitude (degrees * 1e7 in the int fields).
GLOBAL_FRAMES = _frames(
    "MAV_FRAME_GLOBAL",
    "MAV_FRAME_GLOBAL_RELATIVE_ALT",
    "MAV_FRAME_GLOBAL_INT",
    "MAV_FRAME_GLOBAL_RELATIVE_ALT_INT",
    "MAV_FRAME_GLOBAL_TERRAIN_ALT",
    "MAV_FRAME_GLOBAL_TERRAIN_ALT_INT",
)
#: Global frames whose z is altitude above mean sea level (m).
AMSL_FRAMES = _frames("MAV_FRAME_GLOBAL", "MAV_FRAME_GLOBAL_INT")
#: Global frames whose z is altitude above home (m).
RELATIVE_ALT_FRAMES = _frames("MAV_FRAME_GLOBAL_RELATIVE_ALT", "MAV_FRAME_GLOBAL_RELATIVE_ALT_INT")
#: Frames whose x/y are metres (metres * 1e4 in the int fields).
LOCAL_FRAMES = _frames(
    "MAV_FRAME_LOCAL_NED",
    "MAV_FRAME_LOCAL_ENU",
    "MAV_FRAME_LOCAL_OFFSET_NED",
    "MAV_FRAME_BODY_NED",
    "MAV_FRAME_BODY_OFFSET_NED",
    "MAV_FRAME_BODY_FRD",
    "MAV_FRAME_LOCAL_FRD",
    "MAV_FRAME_LOCAL_FLU",
)
#: The mission commands the vehicle flies and the ground station writes: with a position to fly to,
POSITIONAL_COMMANDS = frozenset(
    {
        mavlink.MAV_CMD_NAV_TAKEOFF,
        mavlink.MAV_CMD_NAV_WAYPOINT,
        mavlink.MAV_CMD_NAV_LOITER_UNLIM,
        mavlink.MAV_CMD_NAV_LOITER_TIME,
        mavlink.MAV_CMD_NAV_LAND,
    }
)
#: the camera's (what MAVSDK's mission plugin adds for a camera action: forwarded to the camera when reached),
CAMERA_COMMANDS = frozenset(
    {
        mavlink.MAV_CMD_IMAGE_START_CAPTURE,
        mavlink.MAV_CMD_IMAGE_STOP_CAPTURE,
        mavlink.MAV_CMD_VIDEO_START_CAPTURE,
        mavlink.MAV_CMD_VIDEO_STOP_CAPTURE,
        mavlink.MAV_CMD_DO_SET_CAM_TRIGG_DIST,
    }
)
#: a gimbal manager's (MAVSDK's for a gimbal angle: no gimbal is fitted, so passed over, as PX4 without one),
GIMBAL_COMMANDS = frozenset({mavlink.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE, mavlink.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW})
#: and every one of them.
MISSION_COMMANDS = (
    POSITIONAL_COMMANDS
    | {
        mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH,
        mavlink.MAV_CMD_NAV_DELAY,
        mavlink.MAV_CMD_DO_CHANGE_SPEED,
        mavlink.MAV_CMD_DO_LAND_START,
        mavlink.MAV_CMD_DO_JUMP,
    }
    | CAMERA_COMMANDS
    | GIMBAL_COMMANDS
)

#: MISSION_ITEM_INT x/y per degree (global frames) and per metre (local frames).
GLOBAL_SCALE = 1e7
LOCAL_SCALE = 1e4


def xy_scale(frame: int) -> float:
    """Integer units per natural unit of x/y in ``frame``: 1e7 (degrees), 1e4 (metres) or 1 (raw)."""
    if frame in GLOBAL_FRAMES:
        return GLOBAL_SCALE
    if frame in LOCAL_FRAMES:
        return LOCAL_SCALE
    return 1.0


def scale_coordinate(frame: int, value: float) -> int:
    """x or y in natural units (degrees, metres) as MISSION_ITEM_INT's integer, rounded.

    Raises
    ------
    ValueError
        If ``value`` is not finite or the result does not fit an int32.
    """
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{value!r} is not finite")
    scaled = round(value * xy_scale(frame))
    if not INT32_MIN <= scaled <= INT32_MAX:
        raise ValueError(f"{value!r} out of range for frame {frame} (scaled {scaled} does not fit an int32)")
    return scaled


def unscale_coordinate(frame: int, value: int) -> float:
    """MISSION_ITEM_INT's integer x or y in natural units (degrees, metres, or raw)."""
    return value / xy_scale(frame)


class MissionItemError(ValueError):
    """A mission item message cannot be turned into a `MissionItem`.

    Attributes
    ----------
    result : int
        The MAV_MISSION_RESULT to answer with.
    """

    def __init__(self, result: int, reason: str):
        self.result = result
        super().__init__(reason)


def _float_key(value: float):
    return "nan" if math.isnan(value) else value


@dataclass(frozen=True, eq=False)
class MissionItem:
    """One mission item, as MISSION_ITEM_INT carries it.

    Attributes
    ----------
    seq : int
        Position in the mission, from 0.
    frame : int
        MAV_FRAME of x/y/z.
    command : int
        MAV_CMD.
    current : int
        1 if the uploader marked it as the item to start at.
    autocontinue : int
        1 to continue to the next item when done.
    param1, param2, param3, param4 : float
        Command parameters; NaN is legitimate ("use the default / keep").
    x, y : int
        Latitude/longitude * 1e7 in global frames, metres * 1e4 in local
        frames, the raw integer otherwise (MAV_FRAME_MISSION).
    z : float
        Altitude or local z (metres), or param7.
    mission_type : int
        MAV_MISSION_TYPE.

    Notes
    -----
    Equality treats NaN as equal to NaN (items are data, and an item must
    equal itself after a round trip).
    """

    seq: int
    frame: int
    command: int
    current: int = 0
    autocontinue: int = 1
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    mission_type: int = MISSION

    def _key(self) -> tuple:
        return (
            self.seq,
            self.frame,
            self.command,
            self.current,
            self.autocontinue,
            _float_key(self.param1),
            _float_key(self.param2),
            _float_key(self.param3),
            _float_key(self.param4),
            self.x,
            self.y,
            _float_key(self.z),
            self.mission_type,
        )

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, MissionItem):
            return NotImplemented
        return self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())

    def replace(self, **changes) -> MissionItem:
        """A copy with some fields changed."""
        return dataclasses.replace(self, **changes)

    @property
    def name(self) -> str:
        """Short command name, e.g. ``"NAV_WAYPOINT"``."""
        entry = mavlink.enums["MAV_CMD"].get(self.command)
        name = getattr(entry, "name", "") if entry is not None else ""
        return name.removeprefix("MAV_CMD_") if name and not name.endswith("ENUM_END") else f"command {self.command}"

    def coordinates(self) -> tuple[float, float, float]:
        """``(x, y, z)`` in natural units.

        Degrees for global frames, metres for local frames, the raw values
        otherwise; z is always returned as stored.
        """
        return unscale_coordinate(self.frame, self.x), unscale_coordinate(self.frame, self.y), self.z

    @classmethod
    def from_message(cls, msg) -> MissionItem:
        """Build an item from MISSION_ITEM_INT or the deprecated MISSION_ITEM.

        MISSION_ITEM's float x/y are scaled into the integer representation
        (`scale_coordinate`).

        Raises
        ------
        MissionItemError
            If MISSION_ITEM's x or y is not finite or does not fit an int32
            (result MAV_MISSION_INVALID_PARAM5_X / _PARAM6_Y).
        TypeError
            For any other message type.
        """
        kind = msg.get_type()
        if kind == "MISSION_ITEM_INT":
            x, y = int(msg.x), int(msg.y)
        elif kind == "MISSION_ITEM":
            x = _scaled_or_error(msg.frame, msg.x, mavlink.MAV_MISSION_INVALID_PARAM5_X, "x")
            y = _scaled_or_error(msg.frame, msg.y, mavlink.MAV_MISSION_INVALID_PARAM6_Y, "y")
        else:
            raise TypeError(f"not a mission item message: {kind}")
        return cls(
            seq=msg.seq,
            frame=msg.frame,
            command=msg.command,
            current=msg.current,
            autocontinue=msg.autocontinue,
            param1=float(msg.param1),
            param2=float(msg.param2),
            param3=float(msg.param3),
            param4=float(msg.param4),
            x=x,
            y=y,
            z=float(msg.z),
            mission_type=getattr(msg, "mission_type", MISSION),
        )

    def to_message(self, target_system: int, target_component: int, *, current: int | None = None):
        """This item as a MISSION_ITEM_INT addressed to ``(target_system, target_component)``.

        Parameters
        ----------
        target_system, target_component : int
        current : int, optional
            Override the ``current`` flag (downloads report the vehicle's
            current item there).
        """
        return mavlink.MAVLink_mission_item_int_message(
            target_system,
            target_component,
            self.seq,
            self.frame,
            self.command,
            self.current if current is None else current,
            self.autocontinue,
            self.param1,
            self.param2,
            self.param3,
            self.param4,
            self.x,
            self.y,
            self.z,
            self.mission_type,
        )


def is_home_row(item: MissionItem) -> bool:
    """Whether ``item`` is the home row of an ArduPilot-convention waypoint file.

    MAVProxy's ``wp load`` and Mission Planner upload the ``QGC WPL 110``
    file's row 0 as item 0: a NAV_WAYPOINT at home in MAV_FRAME_GLOBAL
    (altitude above sea level).  ArduPilot keeps home in that slot and never
    flies it; QGroundControl reads the row as the planned home and does not
    upload it to PX4.  Only that exact shape counts: seq 0, NAV_WAYPOINT, an
    AMSL frame.
    """
    return item.seq == 0 and item.command == mavlink.MAV_CMD_NAV_WAYPOINT and item.frame in AMSL_FRAMES


def _scaled_or_error(frame: int, value: float, error: int, label: str) -> int:
    try:
        return scale_coordinate(frame, value)
    except ValueError as exc:
        raise MissionItemError(error, f"{label} = {value!r}: {exc}; MISSION_ITEM_INT needs a finite int32") from None


def jump_problem(entries) -> tuple[int, str] | None:
    """The first DO_JUMP that cannot be flown and why (``(seq, reason)``), or None: PX4's rules for them.

    A jump goes back to an earlier item, never to itself or a later one, and
    from its target a waypoint (an item with a position) comes before any
    jump, the jump itself included: a jump cannot target another jump, and a
    loop needs a waypoint (whatever the repeat count, 0 too).  The vehicle
    judges its mission steps with it, the ground station its files.

    Parameters
    ----------
    entries : iterable of (int, bool, bool, int or None)
        In mission order, each item's ``seq``, whether it has a position to fly
        to, whether it is a DO_JUMP, and (a jump) the ``seq`` it jumps to
        (None: not a whole number).
    """
    entries = tuple(entries)
    for i, (seq, _, is_jump, target) in enumerate(entries):
        if not is_jump:
            continue
        if target is None or target >= seq:
            return seq, "does not go back to an earlier item"
        start = next((k for k, e in enumerate(entries) if e[0] >= target), i)
        for _, has_position, other_jump, _ in entries[start : i + 1]:
            if has_position:
                break
            if other_jump:
                return seq, "loops without a waypoint"
    return None
