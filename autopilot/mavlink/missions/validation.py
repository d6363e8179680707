"""Which mission items and plans the vehicle takes: the item check for what it flies, and running a validator safely."""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

from autopilot.mavlink.missions.common import ACCEPTED, MISSION, PLAN_TYPES, type_name
from autopilot.wire._dialect import mavlink
from autopilot.wire.mission_item import (  # noqa: F401  (CAMERA_COMMANDS, GIMBAL_COMMANDS: importable from here)
    AMSL_FRAMES,
    CAMERA_COMMANDS,
    GIMBAL_COMMANDS,
    GLOBAL_FRAMES,
    GLOBAL_SCALE,
    MISSION_COMMANDS,
    POSITIONAL_COMMANDS,
    MissionItem,
)

_log = logging.getLogger(__name__)
_GLOBAL_SCALE = GLOBAL_SCALE
ItemValidator = Callable[[MissionItem], "int | tuple[int, str] | None"]
MissionValidator = Callable[[tuple[MissionItem, ...]], "int | tuple[int, str] | None"]

#: Commands `basic_item_validator` accepts.
SUPPORTED_COMMANDS = MISSION_COMMANDS
#: Frames accepted for commands with a position.
POSITION_FRAMES = frozenset(
    {mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT}
) | AMSL_FRAMES


def basic_item_validator(item: MissionItem) -> tuple[int, str]:
    """The item check for the commands and frames the autopilot flies.

    * Commands: NAV_TAKEOFF, NAV_WAYPOINT, NAV_LOITER_TIME, NAV_LOITER_UNLIM, NAV_LAND,
      NAV_RETURN_TO_LAUNCH, NAV_DELAY, DO_JUMP, DO_CHANGE_SPEED, DO_LAND_START (a
      marker: its position is not flown), and what MAVSDK's mission plugin
      adds for a camera action or a gimbal angle (`CAMERA_COMMANDS`,
      `GIMBAL_COMMANDS`); others MAV_MISSION_UNSUPPORTED.
    * Frames: LOCAL_NED, GLOBAL_RELATIVE_ALT(_INT) and the AMSL frames
      GLOBAL(_INT) (what MAVProxy and Mission Planner files use for their
      home row) for commands with a position; the others also accept
      MAV_FRAME_MISSION (what QGC and MAVSDK send for them).  Others
      MAV_MISSION_UNSUPPORTED_FRAME.
    * Positions: latitude within +-90 deg, longitude within +-180 deg
      (INVALID_PARAM5_X / PARAM6_Y); z finite (INVALID_PARAM7).
    * DO_JUMP: param1 an item number (INVALID_PARAM1), param2 the repeat
      count, 0-65535, or -1 for ever as ArduPilot and MAVProxy's ``wp loop``
      take it (INVALID_PARAM2); where it may jump is the mission's
      feasibility (`autopilot.flight.mission_feasibility.jump_problem`).
    * NAV_LOITER_TIME, NAV_DELAY: param1 (seconds) finite and >= 0
      (INVALID_PARAM1; a delay until a time of day, param1 -1, is not flown).
    * DO_CHANGE_SPEED: param2 (speed, m/s) > 0, or -1 / -2 (no change /
      default) (INVALID_PARAM2).

    Parameters
    ----------
    item : MissionItem

    Returns
    -------
    (int, str)
        MAV_MISSION_ACCEPTED and "" when fine, else the error and a reason.
    """
    name = item.name
    if item.command not in SUPPORTED_COMMANDS:
        return mavlink.MAV_MISSION_UNSUPPORTED, f"item {item.seq}: {name} not supported"
    allowed = POSITION_FRAMES if item.command in POSITIONAL_COMMANDS else POSITION_FRAMES | {mavlink.MAV_FRAME_MISSION}
    if item.frame not in allowed:
        return mavlink.MAV_MISSION_UNSUPPORTED_FRAME, f"item {item.seq}: frame {item.frame} not supported for {name}"
    if item.command in POSITIONAL_COMMANDS:
        if item.frame in GLOBAL_FRAMES:
            if abs(item.x) > 90 * _GLOBAL_SCALE:
                return mavlink.MAV_MISSION_INVALID_PARAM5_X, f"item {item.seq}: latitude out of range"
            if abs(item.y) > 180 * _GLOBAL_SCALE:
                return mavlink.MAV_MISSION_INVALID_PARAM6_Y, f"item {item.seq}: longitude out of range"
        if not math.isfinite(item.z):
            return mavlink.MAV_MISSION_INVALID_PARAM7, f"item {item.seq}: altitude must be finite"
    if item.command == mavlink.MAV_CMD_NAV_LOITER_TIME and not (math.isfinite(item.param1) and item.param1 >= 0):
        return mavlink.MAV_MISSION_INVALID_PARAM1, f"item {item.seq}: loiter time must be >= 0 s"
    if item.command == mavlink.MAV_CMD_DO_JUMP:
        if not (math.isfinite(item.param1) and item.param1 >= 0 and item.param1 == int(item.param1)):
            return mavlink.MAV_MISSION_INVALID_PARAM1, f"item {item.seq}: DO_JUMP's target must be an item number"
        if not (math.isfinite(item.param2) and item.param2 == int(item.param2) and -1 <= item.param2 <= 65535):
            return mavlink.MAV_MISSION_INVALID_PARAM2, f"item {item.seq}: DO_JUMP's repeat count must be 0-65535 or -1"
    if item.command == mavlink.MAV_CMD_NAV_DELAY and not (math.isfinite(item.param1) and item.param1 >= 0):
        return mavlink.MAV_MISSION_INVALID_PARAM1, f"item {item.seq}: delay must be >= 0 s (no time-of-day delays)"
    if item.command == mavlink.MAV_CMD_DO_CHANGE_SPEED:
        speed = item.param2
        if not (math.isfinite(speed) and (speed > 0 or speed in (-1.0, -2.0))):
            return mavlink.MAV_MISSION_INVALID_PARAM2, f"item {item.seq}: speed must be > 0 m/s"
    return ACCEPTED, ""


def land_start_seq(items: Iterable[MissionItem]) -> int | None:
    """Where MAV_CMD_DO_LAND_START jumps to: the first DO_LAND_START marker, else the first NAV_LAND.

    PX4's ``Mission::find_mission_land_start`` (its fallback to the landing
    item itself when there is no marker); None when the mission has neither,
    which PX4 answers with "planned mission landing not available".
    """
    items = tuple(items)
    for command in (mavlink.MAV_CMD_DO_LAND_START, mavlink.MAV_CMD_NAV_LAND):
        seq = next((i.seq for i in items if i.command == command), None)
        if seq is not None:
            return seq
    return None


def run_validator(validator, arg, what: str) -> tuple[int, str]:
    try:
        outcome = validator(arg)
    except Exception as exc:  # noqa: BLE001 - a validator bug refuses the mission, never crashes
        _log.exception("mission validator raised on %s", what)
        return mavlink.MAV_MISSION_ERROR, f"{what}: check failed ({type(exc).__name__})"
    if outcome is None:
        return ACCEPTED, ""
    if isinstance(outcome, tuple):
        result, reason = outcome
        return int(result), str(reason or "")
    return int(outcome), ""


@dataclass(frozen=True)
class Validators:
    """The checks an upload passes: each mission item as it arrives, the whole mission, each stored plan type whole.

    ``plans`` maps FENCE / RALLY to a validator of the complete plan; a type
    without one is not stored.  Missing item or mission validators accept.
    """

    item: ItemValidator | None = None
    mission: MissionValidator | None = None
    plans: dict[int, MissionValidator] = field(default_factory=dict)

    def __post_init__(self) -> None:
        unknown = set(self.plans) - set(PLAN_TYPES)
        if unknown:
            raise ValueError(
                f"plan_validators: only FENCE ({PLAN_TYPES[0]}) and RALLY ({PLAN_TYPES[1]}) plans, got {sorted(unknown)}"
            )

    def check_item(self, item: MissionItem) -> tuple[int, str]:
        """A mission item's check (plan items are checked whole)."""
        if self.item is None:
            return ACCEPTED, ""
        return run_validator(self.item, item, f"item {item.seq}")

    def check_plan(self, items: tuple[MissionItem, ...], mission_type: int = MISSION) -> tuple[int, str]:
        """The complete plan's check, before it replaces the stored one."""
        if mission_type != MISSION:
            return run_validator(self.plans[mission_type], items, type_name(mission_type).lower())
        if self.mission is None:
            return ACCEPTED, ""
        return run_validator(self.mission, items, "mission")
