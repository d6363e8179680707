"""A mission against the vehicle's geofence, before it is uploaded (as PX4's mission feasibility check).

PX4 rejects a mission with a waypoint outside its geofence (``Geofence
violation for waypoint N``) unless ``GF_ACTION`` is 0 (none).  ``quad-mission``
does the same check on the ground, against the connected vehicle's own
``GF_MAX_HOR_DIST`` (horizontal distance from home, m) and ``GF_MAX_VER_DIST``
(height above home, m), 0 meaning that limit is off: it refuses such a mission
when the vehicle would act on a breach, and warns when it would not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from groundstation.errors import VehicleError
from groundstation.mission_run import item_targets_ned
from groundstation.missions import Mission


@dataclass(frozen=True)
class Fence:
    """The vehicle's fence: limits in m (0: off) and what it does on a breach (``GF_ACTION``, 0: nothing)."""

    max_horizontal_m: float
    max_vertical_m: float
    action: int


def violations(mission: Mission, origin, home_ned: tuple[float, float, float], fence: Fence) -> list[str]:
    """One line per item outside ``fence`` (``item n of N``, from 1), for a vehicle whose home is ``home_ned``."""
    out = []
    targets = item_targets_ned(mission, origin, home_ned[2])
    n = len(targets)
    for k, target in enumerate(targets):
        if target is None:
            continue
        north, east, down = target
        if fence.max_horizontal_m > 0 and not (math.isnan(north) or math.isnan(east)):
            dist = math.hypot(north - home_ned[0], east - home_ned[1])
            if dist > fence.max_horizontal_m:
                out.append(f"item {k + 1} of {n} is {dist:.1f} m from home, beyond GF_MAX_HOR_DIST "
                           f"{fence.max_horizontal_m:g} m")  # fmt: skip
        if fence.max_vertical_m > 0 and not math.isnan(down):
            height = home_ned[2] - down
            if height > fence.max_vertical_m:
                out.append(f"item {k + 1} of {n} is {height:.1f} m above home, beyond GF_MAX_VER_DIST "
                           f"{fence.max_vertical_m:g} m")  # fmt: skip
    return out


async def read_fence(client) -> Fence | None:
    """The connected vehicle's fence parameters, or None if it has none (not a PX4-like vehicle)."""
    try:
        return Fence(float(await client.get_param("GF_MAX_HOR_DIST", retries=2)),
                     float(await client.get_param("GF_MAX_VER_DIST", retries=2)),
                     int(await client.get_param("GF_ACTION", retries=2)))  # fmt: skip
    except VehicleError:
        return None


async def check_mission_fence(client, mission: Mission) -> tuple[list[str], Fence | None]:
    """The mission's fence violations on ``client``'s vehicle (none when it has no fence or no home yet)."""
    fence = await read_fence(client)
    if fence is None:
        return [], None
    try:
        await client.wait_home()
        home = client.state.home
        found = violations(mission, client.local_origin(), (home.north_m, home.east_m, home.down_m), fence)
    except (VehicleError, ValueError):
        return [], fence
    return found, fence
