"""The vehicle's stored plans (mission, geofence, rally points) and the mission's current item.

PX4 keeps its mission, geofence and rally point plans apart: a fence upload
leaves the mission alone.  MAV_MISSION_TYPE_MISSION is always stored;
FENCE and RALLY when the autopilot gives a validator for them.  A new plan
is handed to the autopilot's callback (``on_new_mission(items)``,
``on_new_plan(type, items)``); their exceptions are logged, not propagated.

Current item: MISSION_SET_CURRENT (and MAV_CMD_DO_SET_MISSION_CURRENT, via
`PlanStore.handle_set_mission_current`) sets it and broadcasts
MISSION_CURRENT; an invalid ``seq`` gets a STATUSTEXT (spec).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Iterable

from autopilot.mavlink.commands import Command, CommandResult
from autopilot.mavlink.missions.common import MISSION, UINT16_MAX
from autopilot.wire._dialect import mavlink
from autopilot.wire.mission_item import MissionItem

_log = logging.getLogger(__name__)


class PlanStore:
    """The stored plans by type, the current mission item and MISSION_CURRENT's state.

    Attributes
    ----------
    mission_state : int
        MISSION_STATE reported in MISSION_CURRENT, set by the autopilot
        (reset to NOT_STARTED when a new mission arrives, NO_MISSION is
        reported whenever the mission is empty).
    mission_mode : int
        MISSION_CURRENT.mission_mode (0 unknown, 1 in mission mode,
        2 suspended), set by the autopilot.
    """

    def __init__(
        self,
        plan_types: Iterable[int],
        statustext: Callable[[str, int], list],
        on_new_mission: Callable[[tuple[MissionItem, ...]], None] | None = None,
        on_new_plan: Callable[[int, tuple[MissionItem, ...]], None] | None = None,
    ) -> None:
        self._plans: dict[int, tuple[MissionItem, ...]] = {t: () for t in plan_types}
        self._statustext = statustext
        self._on_new_mission = on_new_mission
        self._on_new_plan = on_new_plan
        self._mission: tuple[MissionItem, ...] = ()
        self._current_seq = 0
        self.mission_state = mavlink.MISSION_STATE_NO_MISSION
        self.mission_mode = 0

    # ------------------------------------------------------------ plans
    @property
    def mission(self) -> tuple[MissionItem, ...]:
        """The active mission (seq = index)."""
        return self._mission

    @property
    def plan_types(self) -> tuple[int, ...]:
        """The plan types stored besides the mission."""
        return tuple(self._plans)

    def stores(self, mission_type: int) -> bool:
        """Whether plans of ``mission_type`` are stored (the mission always is)."""
        return mission_type == MISSION or mission_type in self._plans

    def plan(self, mission_type: int) -> tuple[MissionItem, ...]:
        """The stored plan of ``mission_type`` (the mission, the fence or the rally points)."""
        if mission_type == MISSION:
            return self._mission
        return self._plans.get(mission_type, ())

    def commit(self, mission_type: int, items: tuple[MissionItem, ...]) -> None:
        """Replace the stored plan of ``mission_type`` with ``items`` and tell the autopilot."""
        if mission_type == MISSION:
            self._commit_mission(items)
        else:
            self._commit_plan(mission_type, items)

    def _commit_plan(self, mission_type: int, items: tuple[MissionItem, ...]) -> None:
        self._plans[mission_type] = items
        if self._on_new_plan is not None:
            try:
                self._on_new_plan(mission_type, items)
            except Exception:  # noqa: BLE001
                _log.exception("on_new_plan callback raised")

    def _commit_mission(self, items: tuple[MissionItem, ...]) -> None:
        self._mission = items
        self._current_seq = next((i.seq for i in items if i.current), 0)
        self.mission_state = mavlink.MISSION_STATE_NOT_STARTED if items else mavlink.MISSION_STATE_NO_MISSION
        if self._on_new_mission is not None:
            try:
                self._on_new_mission(items)
            except Exception:  # noqa: BLE001
                _log.exception("on_new_mission callback raised")

    def clear(self, mission_type: int) -> None:
        """Clear the plans MISSION_CLEAR_ALL of ``mission_type`` names (ALL: every one); a plan already empty stays quiet."""
        if mission_type in (MISSION, mavlink.MAV_MISSION_TYPE_ALL):
            self._commit_mission(())
        for t in self._plans:
            if mission_type in (t, mavlink.MAV_MISSION_TYPE_ALL) and self._plans[t]:
                self._commit_plan(t, ())

    # ------------------------------------------------------------ current item
    @property
    def current_seq(self) -> int:
        """The current item's seq (0 when the mission is empty)."""
        return self._current_seq

    def set_current(self, seq: int) -> list:
        """Make ``seq`` the current item; returns the MISSION_CURRENT to broadcast.

        Raises
        ------
        ValueError
            If ``seq`` is not an item of the mission.
        """
        self._check_seq(seq)
        self._current_seq = seq
        return [self.mission_current_msg()]

    def _check_seq(self, seq: int) -> None:
        if not 0 <= seq < len(self._mission):
            raise ValueError(f"mission item {seq} does not exist ({len(self._mission)} items)")

    def item_reached(self, seq: int) -> list:
        """The MISSION_ITEM_REACHED to broadcast when item ``seq`` is reached.

        Raises
        ------
        ValueError
            If ``seq`` is not an item of the mission.
        """
        self._check_seq(seq)
        return [mavlink.MAVLink_mission_item_reached_message(seq)]

    def mission_current_msg(self):
        """MISSION_CURRENT for the current state (also meant for periodic streaming)."""
        if self._mission:
            total, state = len(self._mission), self.mission_state
        else:
            total, state = UINT16_MAX, mavlink.MISSION_STATE_NO_MISSION
        return mavlink.MAVLink_mission_current_message(self._current_seq, total, state, self.mission_mode)

    def handle_set_mission_current(self, cmd: Command, now_s: float) -> CommandResult:
        """Handler for MAV_CMD_DO_SET_MISSION_CURRENT (param1 = seq, -1 = keep).

        Accepted: ACK then MISSION_CURRENT.  An invalid seq is DENIED.
        param2 (reset mission) is left to the autopilot.
        """
        value = cmd.param1
        if not (math.isfinite(value) and float(value).is_integer()):
            return CommandResult.denied(f"bad mission seq {value!r}")
        seq = int(value)
        if seq == -1:
            return CommandResult.accepted(followups=(self.mission_current_msg(),))
        if not 0 <= seq < len(self._mission):
            return CommandResult.denied(f"mission item {seq} does not exist ({len(self._mission)} items)")
        return CommandResult.accepted(followups=tuple(self.set_current(seq)))

    def on_set_current(self, msg) -> list:
        """MISSION_SET_CURRENT: MISSION_CURRENT, or a STATUSTEXT for an item that does not exist."""
        seq = msg.seq
        if not 0 <= seq < len(self._mission):
            return self._statustext(
                f"Mission item {seq} does not exist ({len(self._mission)} items)", mavlink.MAV_SEVERITY_WARNING
            )
        return self.set_current(seq)
