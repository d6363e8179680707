"""The mission protocol joined to the flight modes: uploaded plans into the paper's frame, progress back out.

An uploaded mission becomes mission steps in K0 (global frames about the
local origin: AMSL altitudes against the origin's altitude, relative ones
against home); fence and rally plans become the geofence's zones and RTL's
rally points.  Reached items, the current item and MISSION_CURRENT's
mission_state follow what the modes do.  MISSION_START, DO_LAND_START and
DO_SET_MISSION_CURRENT act on the mission here.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from autopilot.wire._dialect import mavlink as M
from autopilot.wire.mission_item import RELATIVE_ALT_FRAMES, is_home_row
from autopilot.flight import fence, rally
from autopilot.flight.mission_feasibility import geofence_violation, jump_problem
from autopilot.flight.mode_interfaces import MissionHost
from autopilot.flight.modes import MissionStep, Mode
from autopilot.mavlink.announcements import Announcements
from autopilot.mavlink.camera_link import CameraLink
from autopilot.mavlink.commands import Command, CommandDispatcher, CommandResult
from autopilot.mavlink.missions import (
    CAMERA_COMMANDS,
    FENCE,
    GIMBAL_COMMANDS,
    RALLY,
    MissionItem,
    MissionServer,
    basic_item_validator,
    land_start_seq,
)
from autopilot.mavlink.vehicle_commands import command_result
from sim import frames

# members read every sample, bound once (an Enum class's attribute lookup runs EnumType's __getattr__ hook)
_MISSION = Mode.MISSION

#: MAV_RESULT_CANCELLED (common.xml; PX4's answer to DO_LAND_START without a landing), absent from pymavlink 2.4.50.
MAV_RESULT_CANCELLED = getattr(M, "MAV_RESULT_CANCELLED", 6)
_KIND_OF_COMMAND = {
    M.MAV_CMD_NAV_TAKEOFF: "takeoff",
    M.MAV_CMD_NAV_WAYPOINT: "waypoint",
    M.MAV_CMD_NAV_LOITER_TIME: "loiter_time",
    M.MAV_CMD_NAV_LOITER_UNLIM: "loiter_time",  # for ever: never reached (PX4), held until another mode
    M.MAV_CMD_NAV_LAND: "land",
    M.MAV_CMD_NAV_RETURN_TO_LAUNCH: "rtl",
    M.MAV_CMD_DO_CHANGE_SPEED: "speed",
    M.MAV_CMD_DO_LAND_START: "land_start",  # a marker: done as soon as it begins
    M.MAV_CMD_NAV_DELAY: "delay",  # MAVSDK's loiter time: hold where it is
    M.MAV_CMD_DO_JUMP: "jump",  # back to an earlier item, so many times
    **{command: "camera" for command in CAMERA_COMMANDS},  # done at once, forwarded to the camera
    **{command: "gimbal" for command in GIMBAL_COMMANDS},  # done at once: no gimbal is fitted
}
#: kinds whose item's coordinates are not a place to fly to
_NO_POSITION = ("rtl", "land_start", "delay", "camera", "gimbal", "jump")


class MissionBridge:
    """Owns the `MissionServer` and keeps the modes' mission, fence and rally points in step with it.

    ``origin_geodetic`` (lat deg, lon deg, alt m AMSL) and ``origin_m`` (K0) are the LOCAL_NED origin;
    messages produced between replies (a new current item) go to ``outbox``.
    """

    def __init__(self, modes: MissionHost, system_id: int, component_id: int, origin_geodetic, origin_m,
                 outbox: Announcements, geofence_action: Callable[[], int] = lambda: 0):  # fmt: skip
        self.modes = modes
        self.geofence_action = geofence_action  # GF_ACTION now (a new fence plan is checked against the vehicle)
        self.origin_geodetic = origin_geodetic
        self.origin_m = origin_m
        self.outbox = outbox
        self.steps: tuple[MissionStep, ...] = ()
        self._started = False  # MISSION mode entered since the mission was uploaded
        #: the mission's camera items, for a MAVLink camera (autopilot.mavlink.camera_link)
        self.camera = CameraLink(system_id, modes.estimated_position, lambda: modes.now_s)
        self.server = MissionServer(system_id, component_id, item_validator=basic_item_validator,
                                    on_new_mission=self._on_new_mission,
                                    plan_validators={FENCE: fence.check_fence_plan, RALLY: rally.check_rally_plan},
                                    on_new_plan=self._on_new_plan)  # fmt: skip

    def register(self, commands: CommandDispatcher) -> None:
        commands.register(M.MAV_CMD_MISSION_START, self._cmd_mission_start)
        commands.register(M.MAV_CMD_DO_LAND_START, self._cmd_land_start)
        commands.register(M.MAV_CMD_DO_SET_MISSION_CURRENT, self._cmd_set_mission_current)

    def handle(self, msg, link_now_s: float) -> list:
        """A mission-protocol message (``link_now_s``: the clock of the protocol's timers)."""
        out = self.server.handle(msg, link_now_s)
        if msg.get_type() == "MISSION_SET_CURRENT":
            self.modes.set_mission_current(self._step_index(self.server.current_seq))
        return out

    def tick(self, link_now_s: float) -> list:
        """Reached items and the next current one, the protocol's timers; MISSION_CURRENT's state brought up to date."""
        msgs = []
        if self.modes.missions_reached:
            reached = self.modes.drain_reached()
            for i, seq in enumerate(reached):
                msgs.extend(self.server.item_reached(seq))
                msgs.extend(self.camera.reached(self._item(seq)))
                # after the last one, the step the mission flies now (a jump went back: not the next item)
                nxt = self._next_seq(seq) if i < len(reached) - 1 else self._flown_seq()
                if nxt is not None:
                    msgs.extend(self.server.set_current(nxt))
        if self.camera.trigger.distance_m > 0:
            msgs.extend(self.camera.tick())
        if self.server.timing:
            msgs.extend(self.server.tick(link_now_s))
        self._update_mission_state()
        return msgs

    # ------------------------------------------------------------ commands
    def _cmd_mission_start(self, cmd: Command, now_s: float) -> CommandResult:
        if self.steps and self.modes.mission_infeasible is not None:
            return CommandResult.denied("Mission start denied! No valid mission")  # PX4's commander
        first = cmd.param1
        if math.isfinite(first) and first > 0:
            self._set_current(int(first))
        return command_result(self.modes.start_mission())

    def _cmd_land_start(self, cmd: Command, now_s: float) -> CommandResult:
        """MAV_CMD_DO_LAND_START (MAVProxy's ``land``): the mission from its landing sequence, as PX4.

        PX4's navigator turns it into MISSION_START at the DO_LAND_START
        marker (else the NAV_LAND item); without either it answers CANCELLED,
        "planned mission landing not available".
        """
        seq = land_start_seq(self.server.mission)
        if seq is None:
            return CommandResult(MAV_RESULT_CANCELLED, "planned mission landing not available")
        outcome = self.modes.start_mission_at(self._step_index(seq))
        if outcome.ok:
            self.outbox.queue(self.server.set_current(seq))
        return command_result(outcome)

    def _cmd_set_mission_current(self, cmd: Command, now_s: float) -> CommandResult:
        result = self.server.handle_set_mission_current(cmd, now_s)
        if result.result == M.MAV_RESULT_ACCEPTED:
            self.modes.set_mission_current(self._step_index(self.server.current_seq))
        return result

    # ------------------------------------------------------------ plans into K0
    def to_k0(self, item: MissionItem) -> tuple[float | None, float | None, float | None]:
        """A mission item's position in K0 (None where the item leaves it free).

        Global frames go through `sim.frames.geodetic_to_ned` about the local
        origin: AMSL altitudes (MAV_FRAME_GLOBAL, _INT) against the origin's
        altitude (the home altitude HOME_POSITION reports is on the same
        scale), relative ones against home.
        """
        if item.frame == M.MAV_FRAME_LOCAL_NED:
            n, e, d = item.coordinates()
            o = self.origin_m
            return o[0] + n, o[1] - e, o[2] - d
        if item.frame in (M.MAV_FRAME_MISSION,):
            return None, None, None
        lat, lon, alt = item.coordinates()
        lat0, lon0, alt0 = self.origin_geodetic
        n, e, d = frames.geodetic_to_ned(lat, lon, alt, lat0, lon0, alt0)
        x = y = None
        if item.x != 0 or item.y != 0:
            x, y = self.origin_m[0] + n, self.origin_m[1] - e
        z = self.modes.home_m[2] + alt if item.frame in RELATIVE_ALT_FRAMES else self.origin_m[2] - d
        return x, y, z

    def mission_steps(self, items: tuple[MissionItem, ...]) -> tuple[MissionStep, ...]:
        steps = []
        for item in items:
            kind = _KIND_OF_COMMAND.get(item.command)
            if kind is None:
                continue
            if is_home_row(item):
                # MAVProxy's / Mission Planner's home row: ArduPilot's home slot, not a place to fly
                steps.append(MissionStep(item.seq, "home"))
                continue
            if kind == "speed":
                steps.append(MissionStep(item.seq, "speed", speed_m_s=item.param2 if item.param2 > 0 else None))
                continue
            if kind == "jump":
                steps.append(MissionStep(item.seq, "jump", jump_to_seq=int(item.param1), repeat=int(item.param2)))
                continue
            target = self.to_k0(item) if kind not in _NO_POSITION else (None, None, None)
            if kind == "takeoff" and target[2] is not None and item.frame in RELATIVE_ALT_FRAMES and item.z <= 0:
                target = (target[0], target[1], None)  # 0 altitude in a takeoff item: the default
            hold = item.param1 if kind in ("waypoint", "loiter_time", "delay") and math.isfinite(item.param1) else 0.0
            if item.command == M.MAV_CMD_NAV_LOITER_UNLIM:
                hold = math.inf
            radius = item.param2 if kind == "waypoint" and math.isfinite(item.param2) and item.param2 > 0 else None
            yaw = -math.radians(item.param4) if math.isfinite(item.param4) and kind == "waypoint" else None
            steps.append(MissionStep(item.seq, kind, target, hold, radius, None, yaw))
        return tuple(steps)

    def _on_new_plan(self, mission_type: int, items) -> None:
        """A new fence or rally plan: into K0 for the geofence and RTL."""
        def place(item):
            x, y, z = self.to_k0(item)
            o = self.origin_m
            return (o[0] if x is None else x, o[1] if y is None else y, self.modes.home_m[2] if z is None else z)

        if mission_type == FENCE:
            m = self.modes
            zones, _ = fence.zones_from_plan(items, place)
            home = m.home_m[:2] if m.position_sensor else None  # PX4: home's global position known
            here = m.estimated_position()[:2] if m.flying and self.geofence_action() != 0 else None
            m.fence_zones, refusals = fence.usable_zones(zones, home, here)
            for text in refusals:
                self.outbox.announce(text, M.MAV_SEVERITY_CRITICAL)
            self._check_feasibility()  # PX4: a new fence, the mission checked again
        elif mission_type == RALLY:
            self.modes.rally_points_m = tuple(place(i) for i in items)

    def _on_new_mission(self, items) -> None:
        self.camera.stop()
        self.steps = self.mission_steps(tuple(items))
        self._started = False
        self.modes.set_mission(self.steps)
        self._check_feasibility()

    def home_changed(self) -> None:
        """A new home (DO_SET_HOME): the mission is judged again against the fence around it, as PX4's navigator."""
        self._check_feasibility()

    def _check_feasibility(self) -> None:
        """The mission against the geofence (`autopilot.flight.mission_feasibility`); a violation makes it invalid."""
        m = self.modes
        reason = geofence_violation(self.steps, m.fence, m.home_m, m.ground_z_m) or jump_problem(self.steps)
        m.set_mission_infeasible(reason)
        if reason is not None:
            self.outbox.announce(reason, M.MAV_SEVERITY_CRITICAL)

    # ------------------------------------------------------------ progress
    def _update_mission_state(self) -> None:
        """MISSION_CURRENT's mission_state and mission_mode from what the modes do with the mission."""
        ms, modes = self.server.store, self.modes  # (the plan store's fields: set every sample)
        in_mission = modes.mode == _MISSION
        if not ms.mission:
            ms.mission_state, ms.mission_mode = M.MISSION_STATE_NO_MISSION, 0
            return
        if modes.mission_infeasible is not None:  # PX4: an invalid mission's state is UNKNOWN
            ms.mission_state, ms.mission_mode = M.MISSION_STATE_UNKNOWN, 0
            return
        self._started = self._started or in_mission
        ms.mission_mode = 1 if in_mission else 2  # 2: suspended (not in mission mode)
        if not self._started:
            ms.mission_state = M.MISSION_STATE_NOT_STARTED
        elif modes.mission_index >= len(modes.mission):
            ms.mission_state = M.MISSION_STATE_COMPLETE
        else:
            ms.mission_state = M.MISSION_STATE_ACTIVE if in_mission else M.MISSION_STATE_PAUSED

    def _item(self, seq: int) -> MissionItem | None:
        return next((i for i in self.server.mission if i.seq == seq), None)

    def _flown_seq(self) -> int | None:
        index = self.modes.mission_index
        return self.steps[index].seq if index < len(self.steps) else None

    def _next_seq(self, seq: int) -> int | None:
        for s in self.steps:
            if s.seq > seq:
                return s.seq
        return None

    def _step_index(self, seq: int) -> int:
        for i, s in enumerate(self.steps):
            if s.seq >= seq:
                return i
        return len(self.steps)

    def _set_current(self, seq: int) -> None:
        self.outbox.queue(self.server.set_current(seq))
        self.modes.set_mission_current(self._step_index(seq))
