"""The mission's feasibility checks, as PX4's navigator runs them on every new mission (and fence): geofence, jumps.

PX4 (``MissionFeasibilityChecker::checkGeofence``) accepts the upload
(MISSION_ACK ACCEPTED: the plan is stored), then checks each item with a
position against the geofence (``Geofence::checkPointAgainstAllGeofences``:
GF_MAX_HOR_DIST around home, GF_MAX_VER_DIST above home, the uploaded
zones).  The first item outside gets "Geofence violation for waypoint N"
(N = seq + 1) and the mission is marked invalid: MISSION_START is denied
("Mission start denied! No valid mission") and Mission mode is not
available.  A new fence makes the navigator check the stored mission again
(``MissionBase::updateMavlinkMission``).  Positions a step leaves free (a
takeoff or landing "here") are taken at home, where the fence is judged for
a vehicle on the ground.
"""

from __future__ import annotations

from collections.abc import Iterable

from autopilot.flight.fence import Geofence
from autopilot.flight.mode_types import MissionStep
from autopilot.wire.mission_item import jump_problem as wire_jump_problem

__all__ = ["POSITION_KINDS", "geofence_violation", "jump_problem"]

#: Step kinds with a position to fly to (PX4's ``MissionBlock::item_contains_position``).
POSITION_KINDS = frozenset({"takeoff", "waypoint", "loiter_time", "land"})


def geofence_violation(steps: Iterable[MissionStep], fence: Geofence, home_m, ground_z_m: float) -> str | None:
    """The STATUSTEXT for the first step outside ``fence`` ("Geofence violation for waypoint N"), or None.

    Parameters
    ----------
    steps : iterable of MissionStep
        The mission in K0 (m).
    fence : Geofence
        The fence the failsafes enforce.
    home_m : sequence of 3 floats
        Home in K0 (m): the centre of GF_MAX_HOR_DIST and where free coordinates are taken.
    ground_z_m : float
        The ground's height in K0 (m), for GF_MAX_VER_DIST.
    """
    if not fence.enabled:
        return None
    for step in steps:
        if step.kind not in POSITION_KINDS:
            continue
        x, y, z = step.target_m
        point = (home_m[0] if x is None else x, home_m[1] if y is None else y, home_m[2] if z is None else z)
        if fence.violation(point, home_m, ground_z_m) is not None:
            return f"Geofence violation for waypoint {step.seq + 1}"
    return None


def jump_problem(steps: Iterable[MissionStep]) -> str | None:
    """Why the mission's DO_JUMPs cannot be flown (the STATUSTEXT), or None: PX4's rules
    (:func:`autopilot.wire.mission_item.jump_problem`, which the ground station's files are judged by too)."""
    found = wire_jump_problem((s.seq, s.kind in POSITION_KINDS, s.kind == "jump", s.jump_to_seq) for s in steps)
    return None if found is None else f"Mission rejected: DO_JUMP at item {found[0] + 1} {found[1]}"
