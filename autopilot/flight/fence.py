"""The geofence: PX4's simple fence (GF_MAX_HOR_DIST, GF_MAX_VER_DIST) and the uploaded fence plan.

The fence plan is what the mission protocol's MAV_MISSION_TYPE_FENCE
carries: polygons (a run of NAV_FENCE_POLYGON_VERTEX_INCLUSION or _EXCLUSION
items, each naming the vertex count in param1) and circles
(NAV_FENCE_CIRCLE_INCLUSION / _EXCLUSION, radius in param1).  A position is
inside the fence as PX4's ``Geofence::isInsidePolygonOrCircle`` (v1.14 on)
judges it: inside every inclusion zone and inside no exclusion zone; and
within the simple fence's radius around home and height above the ground.
As PX4's ``_updateFence`` does, a new plan's zone that home (when a position
sensor makes it known) or, while flying with a GF_ACTION, the vehicle itself
would violate is left out with a critical message (:func:`usable_zones`).
Zones are horizontal (in K0: x north, y west, metres), as PX4's are; the
ceiling is GF_MAX_VER_DIST's.  A circle of radius 0 holds no point and is
left out (MAVSDK's geofence plugin sends one at 0, 0 when a plan has no
circle; kept as an inclusion zone it would forbid all flight).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from autopilot.wire._dialect import mavlink
from autopilot.wire.mission_item import GLOBAL_FRAMES, MissionItem

M = mavlink
POLYGON_INCLUSION = M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
POLYGON_EXCLUSION = M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
CIRCLE_INCLUSION = M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION
CIRCLE_EXCLUSION = M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
RETURN_POINT = M.MAV_CMD_NAV_FENCE_RETURN_POINT
FENCE_COMMANDS = frozenset({POLYGON_INCLUSION, POLYGON_EXCLUSION, CIRCLE_INCLUSION, CIRCLE_EXCLUSION, RETURN_POINT})
#: Frames a fence or rally item may place its point in.
PLACE_FRAMES = GLOBAL_FRAMES | {M.MAV_FRAME_LOCAL_NED}


@dataclass(frozen=True)
class Zone:
    """One fence zone in K0 (m): a polygon (``vertices_m``) or a circle (``centre_m``, ``radius_m``)."""

    inclusion: bool
    vertices_m: tuple[tuple[float, float], ...] = ()
    centre_m: tuple[float, float] | None = None
    radius_m: float = 0.0

    def contains(self, x_m: float, y_m: float) -> bool:
        """Whether the horizontal point lies inside the zone (a polygon's edge counts as either)."""
        if self.centre_m is not None:
            return math.hypot(x_m - self.centre_m[0], y_m - self.centre_m[1]) <= self.radius_m
        return point_in_polygon(x_m, y_m, self.vertices_m)


def point_in_polygon(x: float, y: float, vertices: Sequence[tuple[float, float]]) -> bool:
    """Even-odd ray casting (PX4's ``insidePolygon``): whether (x, y) is inside the closed polygon."""
    inside = False
    n = len(vertices)
    j = n - 1
    for i in range(n):
        xi, yi = vertices[i]
        xj, yj = vertices[j]
        if (yi > y) != (yj > y) and x < (xj - xi) * (y - yi) / (yj - yi) + xi:
            inside = not inside
        j = i
    return inside


@dataclass(frozen=True)
class Geofence:
    """Everything the vehicle must stay inside.

    Parameters
    ----------
    max_radius_m, max_height_m : float
        GF_MAX_HOR_DIST around home, GF_MAX_VER_DIST above the ground (0: off).
    zones : tuple of Zone
        The uploaded fence plan.
    return_point_m : (x, y) or None
        NAV_FENCE_RETURN_POINT of the plan (kept for clients; RTL uses home and rally points).
    """

    max_radius_m: float = 0.0
    max_height_m: float = 0.0
    zones: tuple[Zone, ...] = ()
    return_point_m: tuple[float, float] | None = None

    @functools.cached_property
    def enabled(self) -> bool:
        """Any limit set (a frozen fence: judged once, the failsafe asks every sample)."""
        return self.max_radius_m > 0 or self.max_height_m > 0 or bool(self.zones)

    def violation(self, p_m, home_m, ground_z_m: float, horizontal: bool = True) -> str | None:
        """Why ``p_m`` (K0) is outside the fence, or None (``horizontal`` False: the ceiling only)."""
        if self.max_height_m > 0 and p_m[2] - ground_z_m > self.max_height_m:
            return "above its ceiling"
        if not horizontal:
            return None
        x, y = float(p_m[0]), float(p_m[1])
        if self.max_radius_m > 0 and math.hypot(x - home_m[0], y - home_m[1]) > self.max_radius_m:
            return "beyond its radius"
        if not self.zones:
            return None  # no fence plan (the failsafe asks every sample)
        if any(z.inclusion and not z.contains(x, y) for z in self.zones):
            return "outside an inclusion zone"
        if any(z.contains(x, y) for z in self.zones if not z.inclusion):
            return "inside an exclusion zone"
        return None

    def contains(self, p_m, home_m, ground_z_m: float, horizontal: bool = True) -> bool:
        return self.violation(p_m, home_m, ground_z_m, horizontal) is None


ToK0 = Callable[[MissionItem], tuple]


def check_fence_plan(items: Sequence[MissionItem]) -> tuple[int, str]:
    """The fence plan's MAV_MISSION_RESULT and reason: known commands, whole polygons, positive radii."""
    i = 0
    while i < len(items):
        item = items[i]
        if item.command not in FENCE_COMMANDS:
            return M.MAV_MISSION_UNSUPPORTED, f"fence item {item.seq}: {item.name} is not a fence command"
        if item.frame not in PLACE_FRAMES:
            return M.MAV_MISSION_UNSUPPORTED_FRAME, f"fence item {item.seq}: frame {item.frame} not supported"
        if not (math.isfinite(item.param1) and math.isfinite(item.z)):
            return M.MAV_MISSION_INVALID_PARAM1, f"fence item {item.seq}: non-finite parameter"
        if item.command in (POLYGON_INCLUSION, POLYGON_EXCLUSION):
            n = int(item.param1)
            if n < 3 or item.param1 != n:
                return M.MAV_MISSION_INVALID_PARAM1, f"fence item {item.seq}: a polygon needs >= 3 vertices"
            run = items[i : i + n]
            if len(run) < n or any(v.command != item.command or int(v.param1) != n for v in run):
                return M.MAV_MISSION_INVALID, f"fence item {item.seq}: polygon of {n} vertices is incomplete"
            i += n
            continue
        if item.command in (CIRCLE_INCLUSION, CIRCLE_EXCLUSION) and not item.param1 >= 0:
            return M.MAV_MISSION_INVALID_PARAM1, f"fence item {item.seq}: circle radius must be >= 0 m"
        i += 1
    return M.MAV_MISSION_ACCEPTED, ""


HOME_OUTSIDE = "Geofence invalid, doesn't contain Home position"
POSITION_OUTSIDE = "Geofence invalid, doesn't contain current vehicle position"


def usable_zones(zones: Sequence[Zone], home_xy_m=None, position_xy_m=None) -> tuple[tuple[Zone, ...], list[str]]:
    """The zones a new plan keeps, and PX4's critical message for each left out.

    A zone is left out when ``home_xy_m`` (None: home not known) or
    ``position_xy_m`` (None: not flying with a fence action) would violate
    it: an inclusion zone must contain the point, an exclusion zone must not.
    """
    kept, messages = [], []
    for zone in zones:
        for point, message in ((home_xy_m, HOME_OUTSIDE), (position_xy_m, POSITION_OUTSIDE)):
            if point is not None and zone.contains(float(point[0]), float(point[1])) != zone.inclusion:
                messages.append(message)
                break
        else:
            kept.append(zone)
    return tuple(kept), messages


def zones_from_plan(items: Sequence[MissionItem], to_k0: ToK0) -> tuple[tuple[Zone, ...], tuple | None]:
    """The zones (and the return point) of a checked fence plan; ``to_k0(item)`` places an item in K0."""
    zones: list[Zone] = []
    ret = None
    i = 0
    while i < len(items):
        item = items[i]
        if item.command in (POLYGON_INCLUSION, POLYGON_EXCLUSION):
            n = int(item.param1)
            vertices = tuple((float(p[0]), float(p[1])) for p in (to_k0(v) for v in items[i : i + n]))
            zones.append(Zone(item.command == POLYGON_INCLUSION, vertices_m=vertices))
            i += n
            continue
        p = to_k0(item)
        if item.command in (CIRCLE_INCLUSION, CIRCLE_EXCLUSION) and item.param1 > 0:
            zones.append(Zone(item.command == CIRCLE_INCLUSION, centre_m=(float(p[0]), float(p[1])),
                              radius_m=float(item.param1)))  # fmt: skip
        elif item.command == RETURN_POINT:
            ret = (float(p[0]), float(p[1]))
        i += 1
    return tuple(zones), ret
