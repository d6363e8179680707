"""Mission progress as a pilot reads it: the item being flown, the items reached, of how many.

From MISSION_CURRENT and MISSION_ITEM_REACHED (`groundstation.telemetry.MissionProgress`).
Items are numbered from 1 as the mission list and QGroundControl number them:
a PX4-style vehicle's ``seq`` 0 is item 1; an ArduPilot vehicle's ``seq`` 0 is
home, so its ``seq`` n is item n.
"""

from __future__ import annotations

from dataclasses import dataclass

from rich.text import Text

from autopilot.wire._dialect import mavlink as M
from groundstation.telemetry import VehicleState

__all__ = ["MissionView", "format_mission", "mission_view"]

#: MISSION_STATE names as the panel shows them.
_STATES = {
    M.MISSION_STATE_NO_MISSION: "no mission",
    M.MISSION_STATE_NOT_STARTED: "not started",
    M.MISSION_STATE_ACTIVE: "active",
    M.MISSION_STATE_PAUSED: "paused",
    M.MISSION_STATE_COMPLETE: "complete",
}


@dataclass(frozen=True)
class MissionView:
    """Mission progress, items numbered from 1 (0: home, on ArduPilot).

    Attributes
    ----------
    known : bool
        A MISSION_CURRENT arrived.
    current : int or None
        The item being flown (None: none).
    total : int or None
        Items in the mission, home not counted (None: the vehicle does not say).
    reached : tuple of int
        Items reached since the last start, in order.
    state : str
        "active", "paused", "complete", "not started", "no mission" or "" (not reported).
    """

    known: bool = False
    current: int | None = None
    total: int | None = None
    reached: tuple[int, ...] = ()
    state: str = ""


def mission_view(state: VehicleState | None, ardupilot: bool = False) -> MissionView:
    """The mission progress of a client `VehicleState` (``ardupilot``: its seq 0 is home)."""
    m = None if state is None else state.mission
    if m is None:
        return MissionView()
    offset = 0 if ardupilot else 1
    total = m.total
    if total is not None and ardupilot:
        total = max(0, total - 1)  # home is not an item to fly
    name = _STATES.get(m.mission_state, "")
    if total == 0 and not name:
        name = "no mission"
    current = m.current_seq + offset if total and name != "no mission" else None
    reached = tuple(sorted(seq + offset for seq in m.reached if seq + offset >= 1))
    return MissionView(True, current, total, reached, name)


def format_mission(v: MissionView) -> Text:
    """``mission item 3/6, 2 reached, active`` (or ``mission none``)."""
    t = Text("mission ", no_wrap=True, overflow="ellipsis")
    if not v.known:
        t.append("—")
        return t
    if v.current is None:
        t.append("none" if v.state in ("", "no mission") else v.state, style="dim")
        return t
    t.append(f"item {v.current}/{v.total}", style="bold")
    t.append(f", {len(v.reached)} reached" if v.reached else ", none reached")
    if v.state:
        t.append(f", {v.state}", style="bold yellow" if v.state == "paused" else "")
    return t
