"""Rally points: the safe landing places of the MAV_MISSION_TYPE_RALLY plan, and RTL's choice among them.

PX4's RTL (``RTL::findRtlDestination``, RTL_TYPE 0) starts from home and
takes a rally point instead when it is closer to the vehicle (horizontal
distance); the vehicle climbs to the return altitude, flies there and lands.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from autopilot.flight.fence import PLACE_FRAMES
from autopilot.wire._dialect import mavlink
from autopilot.wire.mission_item import MissionItem

RALLY_POINT = mavlink.MAV_CMD_NAV_RALLY_POINT


def check_rally_plan(items: Sequence[MissionItem]) -> tuple[int, str]:
    """The rally plan's MAV_MISSION_RESULT and reason: NAV_RALLY_POINT items with a finite position."""
    for item in items:
        if item.command != RALLY_POINT:
            return mavlink.MAV_MISSION_UNSUPPORTED, f"rally item {item.seq}: {item.name} is not NAV_RALLY_POINT"
        if item.frame not in PLACE_FRAMES:
            return mavlink.MAV_MISSION_UNSUPPORTED_FRAME, f"rally item {item.seq}: frame {item.frame} not supported"
        if not math.isfinite(item.z):
            return mavlink.MAV_MISSION_INVALID_PARAM7, f"rally item {item.seq}: altitude must be finite"
    return mavlink.MAV_MISSION_ACCEPTED, ""


def rtl_destination(position_m, home_m, rally_points_m: Sequence) -> tuple[float, float, float]:
    """Where RTL goes (K0, m): home, or the rally point nearest ``position_m`` if it is nearer than home."""
    x, y = float(position_m[0]), float(position_m[1])
    best = tuple(float(v) for v in home_m)
    best_d = math.hypot(x - best[0], y - best[1])
    for r in rally_points_m:
        d = math.hypot(x - r[0], y - r[1])
        if d < best_d:
            best, best_d = tuple(float(v) for v in r), d
    return best
