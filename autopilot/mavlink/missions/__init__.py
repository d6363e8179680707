"""The MAVLink mission protocol, vehicle side, without IO.

`MissionServer` (``server``) receives plans (``upload``), serves them back
(``download``), stores the mission, geofence and rally points and tracks the
current item (``store``); ``validation`` says which items the vehicle flies.
"""

from __future__ import annotations

from autopilot.mavlink.missions.common import ACCEPTED, ALL, FENCE, MISSION, RALLY, MissionCounters
from autopilot.mavlink.missions.server import MissionServer
from autopilot.mavlink.missions.validation import (
    CAMERA_COMMANDS,
    GIMBAL_COMMANDS,
    POSITION_FRAMES,
    SUPPORTED_COMMANDS,
    ItemValidator,
    MissionValidator,
    basic_item_validator,
    land_start_seq,
)
from autopilot.wire.mission_item import GLOBAL_FRAMES, LOCAL_FRAMES, MissionItem, MissionItemError

__all__ = [
    "ACCEPTED",
    "ALL",
    "CAMERA_COMMANDS",
    "FENCE",
    "GIMBAL_COMMANDS",
    "GLOBAL_FRAMES",
    "LOCAL_FRAMES",
    "MISSION",
    "POSITION_FRAMES",
    "RALLY",
    "SUPPORTED_COMMANDS",
    "ItemValidator",
    "MissionCounters",
    "MissionItem",
    "MissionItemError",
    "MissionServer",
    "MissionValidator",
    "basic_item_validator",
    "land_start_seq",
]
