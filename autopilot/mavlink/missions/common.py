"""What the mission protocol's parts share: the mission types, the counters, the names of types and results."""

from __future__ import annotations

from dataclasses import dataclass

from autopilot.wire._dialect import mavlink

MISSION = mavlink.MAV_MISSION_TYPE_MISSION
FENCE = mavlink.MAV_MISSION_TYPE_FENCE
RALLY = mavlink.MAV_MISSION_TYPE_RALLY
ALL = mavlink.MAV_MISSION_TYPE_ALL
ACCEPTED = mavlink.MAV_MISSION_ACCEPTED
#: The stored plan types besides the mission.
PLAN_TYPES = (FENCE, RALLY)
UINT16_MAX = 0xFFFF

Partner = tuple[int, int]


@dataclass
class MissionCounters:
    """What `MissionServer` has done.

    Attributes
    ----------
    uploads_started, uploads_completed, uploads_failed : int
        Upload outcomes (failed: refused, invalid, cancelled or timed out).
    downloads : int
        MISSION_REQUEST_LIST answered.
    items_received, items_sent : int
        Mission items taken during uploads / served during downloads.
    retries : int
        Requests sent again (after a timeout or an out-of-sequence item).
    out_of_sequence : int
        Items dropped because they were not the one expected.
    ignored : int
        Mission messages addressed to another system or component.
    """

    uploads_started: int = 0
    uploads_completed: int = 0
    uploads_failed: int = 0
    downloads: int = 0
    items_received: int = 0
    items_sent: int = 0
    retries: int = 0
    out_of_sequence: int = 0
    ignored: int = 0


def ack(partner: Partner, result: int, mission_type: int):
    """MISSION_ACK to ``partner``."""
    return mavlink.MAVLink_mission_ack_message(partner[0], partner[1], result, mission_type)


def type_name(mission_type: int) -> str:
    """"Mission", "Fence", "Rally" (or "Mission type N"), for STATUSTEXTs."""
    entry = mavlink.enums["MAV_MISSION_TYPE"].get(mission_type)
    name = getattr(entry, "name", "") if entry is not None else ""
    return name.removeprefix("MAV_MISSION_TYPE_").capitalize() if name else f"Mission type {mission_type}"


def result_name(result: int) -> str:
    """A MAV_MISSION_RESULT without its prefix (or "error N"), for STATUSTEXTs."""
    entry = mavlink.enums["MAV_MISSION_RESULT"].get(result)
    name = getattr(entry, "name", "") if entry is not None else ""
    return name.removeprefix("MAV_MISSION_") if name else f"error {result}"
