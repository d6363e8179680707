"""What this autopilot and the file formats accept: per-command parameter rules, frames, ranges."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from autopilot.wire.mission_item import INT32_MAX, jump_problem, xy_scale
from groundstation.missions.model import (
    COMMAND_NAMES,
    DO_CHANGE_SPEED,
    DO_JUMP,
    DO_LAND_START,
    FRAME_LOCAL_NED,
    FRAME_MISSION,
    FRAME_NAMES,
    GLOBAL_FRAMES,
    LOCAL_FRAMES,
    NAV_DELAY,
    NAV_LAND,
    NAV_LOITER_TIME,
    NAV_RETURN_TO_LAUNCH,
    NAV_TAKEOFF,
    NAV_WAYPOINT,
    POSITIONAL_COMMANDS,
    Home,
    Mission,
    MissionItem,
    frame_list,
)

__all__ = ["MissionProblem", "item_problems", "validate"]


_MAX_LOCAL_M = INT32_MAX / xy_scale(FRAME_LOCAL_NED)  # ~214.7 km: MISSION_ITEM_INT's reach


# Per command, per param (1..4): (name, NaN allowed, check) where check
# returns an error message for a non-NaN finite value, or None.


def _non_negative(v: float) -> str | None:
    return None if v >= 0 else f"must be >= 0, got {v!r}"


def _speed_type(v: float) -> str | None:
    return None if v in (0.0, 1.0, 2.0, 3.0) else f"speed type must be 0, 1, 2 or 3, got {v!r}"


def _speed(v: float) -> str | None:
    if v >= 0 or v in (-1.0, -2.0):
        return None
    return f"speed must be >= 0 m/s, or -1 (no change) or -2 (default), got {v!r}"


def _item_number(v: float) -> str | None:
    return None if v >= 0 and v == int(v) else f"must be an item number (0, 1, ...), got {v!r}"


def _repeat_count(v: float) -> str | None:
    return None if v == int(v) and -1 <= v <= 65535 else f"must be 0-65535, or -1 for ever, got {v!r}"


_ParamRule = tuple[str, bool, Any]
_PARAM_RULES: dict[int, tuple[_ParamRule, _ParamRule, _ParamRule, _ParamRule]] = {
    NAV_WAYPOINT: (
        ("hold time (s)", True, _non_negative),
        ("acceptance radius (m)", True, _non_negative),
        ("pass radius (m)", True, None),
        ("yaw (deg)", True, None),
    ),
    NAV_LOITER_TIME: (
        ("loiter time (s)", False, _non_negative),
        ("heading required", True, None),
        ("radius (m)", True, None),
        ("xtrack location", True, None),
    ),
    NAV_RETURN_TO_LAUNCH: (
        ("param1 (unused)", True, None),
        ("param2 (unused)", True, None),
        ("param3 (unused)", True, None),
        ("param4 (unused)", True, None),
    ),
    NAV_LAND: (
        ("abort altitude (m)", True, None),
        ("precision land mode", True, None),
        ("param3 (unused)", True, None),
        ("yaw (deg)", True, None),
    ),
    NAV_TAKEOFF: (
        ("pitch (deg)", True, None),
        ("param2 (unused)", True, None),
        ("param3", True, None),
        ("yaw (deg)", True, None),
    ),
    DO_CHANGE_SPEED: (
        ("speed type", False, _speed_type),
        ("speed (m/s)", False, _speed),
        ("throttle (%)", True, None),
        ("param4", True, None),
    ),
    DO_LAND_START: (
        ("param1 (unused)", True, None),
        ("param2 (unused)", True, None),
        ("param3 (unused)", True, None),
        ("param4 (unused)", True, None),
    ),
    DO_JUMP: (
        ("target item", False, _item_number),
        ("repeat count", False, _repeat_count),
        ("param3 (unused)", True, None),
        ("param4 (unused)", True, None),
    ),
    NAV_DELAY: (
        ("delay (s)", False, _non_negative),  # the vehicle flies no delay until a time of day (param1 -1)
        ("hour", True, None),
        ("minute", True, None),
        ("second", True, None),
    ),
}
#: The camera and gimbal commands: passed on as given (the camera reads them; no gimbal is fitted).
_ANY_PARAMS = tuple((f"param{i}", True, None) for i in range(1, 5))


@dataclass(frozen=True)
class MissionProblem:
    """One problem that :func:`validate` found.

    Attributes
    ----------
    index : int or None
        Index of the offending item in :attr:`Mission.items`, or ``None``
        for the home position or the mission as a whole.
    field : str
        Name of the offending field (a :class:`MissionItem` or
        :class:`Home` attribute, or ``"items"``).
    message : str
        What is wrong, in words.
    """

    index: int | None
    field: str
    message: str

    def __str__(self) -> str:
        where = "home" if self.index is None else f"item {self.index}"
        if self.field == "items":
            where = "mission"
        return f"{where}: {self.field}: {self.message}"


def _command_list() -> str:
    return ", ".join(f"{c} ({n.removeprefix('MAV_CMD_')})" for c, n in sorted(COMMAND_NAMES.items()))


def item_problems(item: MissionItem) -> list[tuple[str, str]]:
    """Return ``(field, message)`` pairs for everything wrong with ``item``."""
    problems: list[tuple[str, str]] = []
    if item.command not in COMMAND_NAMES:
        return [("command", f"unknown or unsupported command {item.command}; supported: {_command_list()}")]
    name = COMMAND_NAMES[item.command].removeprefix("MAV_CMD_")
    if item.frame not in FRAME_NAMES:
        return [("frame", f"unsupported frame {item.frame}; supported: {frame_list()}")]
    positional = item.command in POSITIONAL_COMMANDS
    if positional and item.frame == FRAME_MISSION:
        problems.append(("frame", f"{name} needs a position, so frame 2 (MISSION) is not allowed; use 0, 1, 3, 5 or 6"))

    for i, (label, nan_ok, check) in enumerate(_PARAM_RULES.get(item.command, _ANY_PARAMS), start=1):
        field = f"param{i}"
        v = getattr(item, field)
        if math.isnan(v):
            if not nan_ok:
                problems.append((field, f"{name} {label} must be finite, got NaN"))
        elif math.isinf(v):
            problems.append((field, f"{name} {label} must be finite, got {v!r}"))
        elif check is not None and (msg := check(v)) is not None:
            problems.append((field, f"{name} {label} {msg}"))

    is_global = item.frame in GLOBAL_FRAMES
    is_local = item.frame in LOCAL_FRAMES
    labels = {
        "x": "latitude" if is_global else "north" if is_local else "x",
        "y": "longitude" if is_global else "east" if is_local else "y",
        "z": "altitude" if is_global else "down" if is_local else "z",
    }
    for field in ("x", "y", "z"):
        v = getattr(item, field)
        label = labels[field]
        if math.isnan(v):
            if positional:
                problems.append((field, f"{name} {label} must be finite, got NaN"))
            continue
        if math.isinf(v):
            problems.append((field, f"{label} must be finite, got {v!r}"))
            continue
        if field == "z":
            continue
        if is_global:
            limit = 90.0 if field == "x" else 180.0
            if not -limit <= v <= limit:
                problems.append((field, f"{label} {v!r} out of range [-{limit:g}, {limit:g}] degrees"))
        elif is_local:
            if not abs(v) < _MAX_LOCAL_M:
                problems.append(
                    (field, f"{label} {v!r} m is too far for MISSION_ITEM_INT (|{label}| < {_MAX_LOCAL_M:g} m)")
                )
        elif not abs(v) < INT32_MAX:
            problems.append((field, f"{v!r} does not fit in int32"))
    return problems


def _home_problems(home: Home) -> list[tuple[str, str]]:
    problems: list[tuple[str, str]] = []
    for field, limit in (("latitude_deg", 90.0), ("longitude_deg", 180.0), ("altitude_m", None)):
        v = getattr(home, field)
        if not math.isfinite(v):
            problems.append((field, f"home {field} must be finite, got {v!r}"))
        elif limit is not None and not -limit <= v <= limit:
            problems.append((field, f"home {field} {v!r} out of range [-{limit:g}, {limit:g}]"))
    return problems


def validate(mission: Mission) -> list[MissionProblem]:
    """Check a mission against what this autopilot and the file formats support.

    Parameters
    ----------
    mission : Mission
        The mission to check.

    Returns
    -------
    list of MissionProblem
        Empty if the mission is valid.  Checked: supported command and
        frame (``MAV_FRAME_MISSION`` only for the non-positional
        ``RETURN_TO_LAUNCH`` and ``DO_CHANGE_SPEED``); finite parameters,
        with NaN allowed where the command gives it a meaning (yaw, hold
        time, radii; not the loiter time or the DO_CHANGE_SPEED speed type
        and speed); hold, loiter time and acceptance radius >= 0;
        latitude/longitude/altitude finite for positional items; latitude
        in [-90, 90], longitude in [-180, 180]; local x/y within the
        int32 range of ``MISSION_ITEM_INT`` (about 214 km); home finite
        and in range; at most 65535 items including home.
    """
    problems: list[MissionProblem] = []
    if mission.home is not None:
        problems.extend(MissionProblem(None, f, m) for f, m in _home_problems(mission.home))
    for i, item in enumerate(mission.items):
        problems.extend(MissionProblem(i, f, m) for f, m in item_problems(item))
    if len(mission.items) + 1 > 65535:
        problems.append(MissionProblem(None, "items", f"too many items ({len(mission.items)}); seq is uint16"))
    return problems


def jump_problems(mission: Mission) -> list[MissionProblem]:
    """Where the mission's DO_JUMPs break PX4's feasibility rules (the vehicle refuses to fly it), one problem or none.

    The rules are the vehicle's own (:func:`autopilot.wire.mission_item.jump_problem`): a jump goes back to an
    earlier item, and the loop it closes holds a waypoint.  Items count from 0, as uploaded (a file's DO_JUMP
    target counts the home position as item 0: :func:`groundstation.missions.model.jump_from_file`).
    """
    entries = []
    for i, it in enumerate(mission.items):
        jump = it.command == DO_JUMP
        target = int(it.param1) if jump and math.isfinite(it.param1) and it.param1 == int(it.param1) else None
        entries.append((i, it.command in POSITIONAL_COMMANDS, jump, target))
    found = jump_problem(entries)
    return [] if found is None else [MissionProblem(found[0], "param1", f"DO_JUMP {found[1]} (PX4 refuses to fly it)")]
