"""Missions on the ground: the data model, the two file formats, validation and the local/global conversions.

``model`` (items, home, mission; to and from MISSION_ITEM_INT), ``wpl``
(``QGC WPL 110``), ``plan`` (QGroundControl ``.plan``), ``files`` (either
format on disk), ``validation`` and ``geodesy``; everything a caller needs is
importable from here.
"""

from autopilot.wire._dialect import mavlink
from autopilot.wire.mission_item import INT32_MAX
from groundstation.missions.errors import MissionFileError
from groundstation.missions.files import read_mission, write_mission
from groundstation.missions.geodesy import EARTH_RADIUS_M, global_to_local, local_to_global
from groundstation.missions.model import (
    AMSL_FRAMES,
    COMMAND_NAMES,
    DO_CHANGE_SPEED,
    DO_LAND_START,
    FRAME_GLOBAL,
    FRAME_GLOBAL_INT,
    FRAME_GLOBAL_RELATIVE_ALT,
    FRAME_GLOBAL_RELATIVE_ALT_INT,
    FRAME_LOCAL_NED,
    FRAME_MISSION,
    FRAME_NAMES,
    GLOBAL_FRAMES,
    LOCAL_FRAMES,
    NAV_LAND,
    NAV_LOITER_TIME,
    NAV_RETURN_TO_LAUNCH,
    NAV_TAKEOFF,
    NAV_WAYPOINT,
    POSITIONAL_COMMANDS,
    Home,
    Mission,
    MissionItem,
    as_transmitted,
    from_mission_item_int,
    to_mission_item_int,
)
from groundstation.missions.plan import format_plan, parse_plan
from groundstation.missions.validation import MissionProblem, jump_problems, validate
from groundstation.missions.wpl import WPL_HEADER, format_wpl, parse_wpl

__all__ = [
    "AMSL_FRAMES",
    "COMMAND_NAMES",
    "DO_CHANGE_SPEED",
    "DO_LAND_START",
    "EARTH_RADIUS_M",
    "FRAME_GLOBAL",
    "FRAME_GLOBAL_INT",
    "FRAME_GLOBAL_RELATIVE_ALT",
    "FRAME_GLOBAL_RELATIVE_ALT_INT",
    "FRAME_LOCAL_NED",
    "FRAME_MISSION",
    "FRAME_NAMES",
    "GLOBAL_FRAMES",
    "INT32_MAX",
    "LOCAL_FRAMES",
    "NAV_LAND",
    "NAV_LOITER_TIME",
    "NAV_RETURN_TO_LAUNCH",
    "NAV_TAKEOFF",
    "NAV_WAYPOINT",
    "POSITIONAL_COMMANDS",
    "WPL_HEADER",
    "as_transmitted",
    "format_plan",
    "format_wpl",
    "from_mission_item_int",
    "global_to_local",
    "Home",
    "jump_problems",
    "local_to_global",
    "mavlink",
    "Mission",
    "MissionFileError",
    "MissionItem",
    "MissionProblem",
    "parse_plan",
    "parse_wpl",
    "read_mission",
    "to_mission_item_int",
    "validate",
    "write_mission",
]
