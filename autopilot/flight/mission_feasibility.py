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
    """Why the mission's DO_JUMPs cannot be flown (the STATUSTEXT), or None: PX4's rules for them.

    A jump goes back to an earlier item, never to itself or a later one, and
    from its target a waypoint (a step with a position) comes before any
    jump, the jump itself included: a jump cannot target another jump, and a
    loop needs a waypoint (whatever the repeat count, 0 too).
    """
    steps = tuple(steps)
    for i, step in enumerate(steps):
        if step.kind != "jump":
            continue
        item = step.seq + 1
        if step.jump_to_seq is None or step.jump_to_seq >= step.seq:
            return f"Mission rejected: DO_JUMP at item {item} does not go back to an earlier item"
        start = next((k for k, s in enumerate(steps) if s.seq >= step.jump_to_seq), i)
        for s in steps[start : i + 1]:
            if s.kind in POSITION_KINDS:
                break
            if s.kind == "jump":
                return f"Mission rejected: DO_JUMP at item {item} loops without a waypoint"
    return None
