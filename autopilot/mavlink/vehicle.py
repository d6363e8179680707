"""The vehicle's MAVLink protocol core: bytes in, bytes out, no sockets.

:class:`VehicleProtocol` composes the codec, the command dispatcher, the
parameter and mission protocols and the telemetry streams, and maps what
arrives onto the flight-mode machine:

* commands (COMMAND_LONG and COMMAND_INT) to arming, takeoff, modes...,
  each answered by exactly one COMMAND_ACK (and a STATUSTEXT on refusal);
* RC_CHANNELS_OVERRIDE and MANUAL_CONTROL to sticks, from any system
  addressing us (PX4 checks only the target; ``MAV_GCS_SYSID`` N > 0
  narrows it to system N, ArduPilot's habit);
* the GCS link's liveness (the GCS-link failsafe): a HEARTBEAT of type
  MAV_TYPE_GCS from any system, RC override and MANUAL_CONTROL, and, once
  a GCS has been heard, any message from the ground station (as ArduPilot
  counts traffic from SYSID_MYGCS): a command from the ground station
  regains a link that counted as lost;
* SET_POSITION_TARGET_LOCAL_NED and SET_ATTITUDE_TARGET to offboard targets;
* uploaded missions to mission steps in the paper's frame.

Conventions worth knowing (see the README):

* ``custom_mode`` uses PX4's layout and numbers, so QGroundControl, MAVProxy
  and MAVSDK name the modes alike; ``autopilot_type`` is MAV_AUTOPILOT_PX4.
* LOCAL_NED positions are relative to the *origin*: where the vehicle rested
  when the autopilot started (z = 0 on the ground); the origin's geodetic
  position is ``--home``.  HOME_POSITION is where the vehicle last armed.
* NAV_TAKEOFF param7: COMMAND_LONG and relative-altitude frames read it as
  metres above home; COMMAND_INT in an AMSL frame (GLOBAL, GLOBAL_INT) as
  AMSL.  NaN means MIS_TAKEOFF_ALT.
* DO_REPOSITION: latitude/longitude NaN mean "here"; altitude AMSL unless the
  COMMAND_INT frame is relative; NaN keeps the altitude.
* RC_CHANNELS_OVERRIDE: ch1 roll, ch2 pitch (1000 = stick forward, nose
  down, as ArduPilot and MAVProxy), ch3 throttle (1500 = hover), ch4 yaw;
  0 releases a channel, UINT16_MAX leaves it unchanged; a channel value
  outside 800...2200 us refuses the whole message (counted, not flown), as
  does a MANUAL_CONTROL axis outside -1000...1000 (INT16_MAX: axis unused).

Hostile input: every class of refused input is counted (`InputCounters`,
the codec's `ParseCounters`, the signing counters) and telemetered.
STATUSTEXTs that answer refused input (bad setpoints, refused commands) are
limited to `REFUSAL_TEXTS_PER_S` a second (bursts of `REFUSAL_TEXT_BURST`), so a flood of bad packets cannot
turn the vehicle into an amplifier; COMMAND_ACKs are never suppressed.
With signing on (`Codec.enable_signing`), unsigned, badly signed and
replayed frames never reach `handle`; the first refusal of each kind is
announced.  Read-only requests (PARAM_REQUEST_LIST, MISSION_REQUEST_LIST,
REQUEST_MESSAGE...) are refused unsigned too, as PX4 and ArduPilot do:
answering them would hand the configuration to anyone and let one small
forged request draw dozens of replies.  Telemetry keeps flowing, signed.
SETUP_SIGNING is ignored: the key comes only from ``--signing-key``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from autopilot.wire._dialect import mavlink
from autopilot.wire.codec import Codec
from autopilot.mavlink.commands import Command, CommandDispatcher, CommandResult
from autopilot.mavlink.failure_injection import handle_inject_failure
from autopilot.flight import fence, orbit, rally
from autopilot.mavlink.ftp import FtpServer
from autopilot.mavlink.log_list import LogServer
from autopilot.wire.mission_item import AMSL_FRAMES, RELATIVE_ALT_FRAMES, is_home_row
from autopilot.mavlink.missions import (
    FENCE,
    RALLY,
    MissionItem,
    MissionServer,
    basic_item_validator,
    land_start_seq,
)
from autopilot.mavlink.params import ParamProtocol, ParamStore
from autopilot.mavlink.streams import StreamScheduler
from autopilot.mavlink.telemetry import BUILDERS, DEFAULT_RATES_HZ, VehicleSnapshot, build
from autopilot.mavlink.util import addressed_to, statustext
from autopilot.flight.modes import (
    MissionStep,
    Mode,
    ModeMachine,
    OffboardTarget,
    Outcome,
    Result,
    Sticks,
    mode_from_px4,
    mode_from_px4_main_sub,
)
from sim import frames
from sim.rotations import quat_to_euler

M = mavlink
FORCE_MAGIC = 21196
UINT16_MAX = 65535
INT16_MAX = 32767
RC_MIN_US, RC_MAX_US = 800, 2200  # a plausible RC pulse; anything else is not a stick position
MANUAL_AXIS_MAX = 1000
SETPOINT_POSITION_MAX_M = 1e5  # |x|, |y|, |z| of a position setpoint beyond this is not a place to fly to
SETPOINT_SPEED_MAX_M_S = 100.0  # nor a velocity setpoint beyond this a speed to fly at
SETPOINT_BELOW_GROUND_M = 1.0  # a position setpoint deeper than this below the ground is refused
#: At most this many STATUSTEXTs a second answer refused input, in bursts of up to `REFUSAL_TEXT_BURST`.
REFUSAL_TEXTS_PER_S = 10.0
REFUSAL_TEXT_BURST = 20.0
CAPABILITIES = (
    M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | M.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
)
ORBIT_STATUS_HZ = 2.0  # ORBIT_EXECUTION_STATUS while orbiting
_SEVERITY = {"INFO": M.MAV_SEVERITY_INFO, "WARNING": M.MAV_SEVERITY_WARNING, "ERROR": M.MAV_SEVERITY_ERROR,
             "CRITICAL": M.MAV_SEVERITY_CRITICAL, "NOTICE": M.MAV_SEVERITY_NOTICE}  # fmt: skip
#: MAV_RESULT_CANCELLED (common.xml; PX4's answer to DO_LAND_START without a landing), absent from pymavlink 2.4.50.
MAV_RESULT_CANCELLED = getattr(M, "MAV_RESULT_CANCELLED", 6)
_AMSL_FRAMES = AMSL_FRAMES
_RELATIVE_FRAMES = RELATIVE_ALT_FRAMES
#: SET_POSITION_TARGET_LOCAL_NED frames, as PX4 takes them: body frames turn with the heading; offset
#: frames (and BODY_FRD's position) are relative to the vehicle's position.
_BODY_FRAMES = {M.MAV_FRAME_BODY_NED, M.MAV_FRAME_BODY_OFFSET_NED, M.MAV_FRAME_BODY_FRD}
_OFFSET_FRAMES = {M.MAV_FRAME_LOCAL_OFFSET_NED, M.MAV_FRAME_BODY_OFFSET_NED, M.MAV_FRAME_BODY_FRD}
_SETPOINT_FRAMES = _BODY_FRAMES | _OFFSET_FRAMES | {M.MAV_FRAME_LOCAL_NED}
_KIND_OF_COMMAND = {
    M.MAV_CMD_NAV_TAKEOFF: "takeoff",
    M.MAV_CMD_NAV_WAYPOINT: "waypoint",
    M.MAV_CMD_NAV_LOITER_TIME: "loiter_time",
    M.MAV_CMD_NAV_LAND: "land",
    M.MAV_CMD_NAV_RETURN_TO_LAUNCH: "rtl",
    M.MAV_CMD_DO_CHANGE_SPEED: "speed",
    M.MAV_CMD_DO_LAND_START: "land_start",  # a marker: done as soon as it begins
}


def _rotate_heading(v, heading_ned_rad: float) -> tuple[float, float, float]:
    """A forward/right/down vector to north/east/down, turned by the NED heading."""
    c, s = math.cos(heading_ned_rad), math.sin(heading_ned_rad)
    return (v[0] * c - v[1] * s, v[0] * s + v[1] * c, v[2])


@dataclass
class InputCounters:
    """What arrived, by class, including what was refused (telemetered and shown)."""

    messages: int = 0
    wrong_target: int = 0
    own_echo: int = 0
    rc_override: int = 0
    rc_refused_sysid: int = 0  # RC override / MANUAL_CONTROL refused: another target, or not MAV_GCS_SYSID (if set)
    manual_control: int = 0
    setpoints: int = 0
    setpoints_refused: int = 0
    gcs_heartbeats: int = 0
    bad_values: int = 0  # messages refused for NaN, infinite or out-of-range fields
    unhandled: int = 0
    handler_errors: int = 0
    texts_suppressed: int = 0  # refusal STATUSTEXTs not sent (rate limit)

    def as_dict(self) -> dict[str, int]:
        return dict(self.__dict__)


@dataclass
class _Stick:
    channels: list = field(default_factory=lambda: [0] * 18)  # µs, 0 = released


class VehicleProtocol:
    """The vehicle side of MAVLink, sans IO.

    Parameters
    ----------
    modes : ModeMachine
        The flight modes commands act on.
    params : ParamStore
    system_id : int
    preflight : callable
        ``preflight() -> list[str]``: the failed pre-arm checks (empty when ready).
    origin_geodetic : (lat deg, lon deg, alt m AMSL) of the local origin.
    local_origin_m : (3,) the K0 point LOCAL_NED calls zero: the CG resting at the start.
    """

    def __init__(self, modes: ModeMachine, params: ParamStore, system_id: int = 1, *,
                 preflight: Callable[[], list[str]] = list,
                 origin_geodetic: tuple[float, float, float] = (47.397742, 8.545594, 488.0),
                 local_origin_m=(0.0, 0.0, 0.0)):  # fmt: skip
        self.modes = modes
        self.params = params
        self.system_id = system_id
        self.component_id = M.MAV_COMP_ID_AUTOPILOT1
        self.preflight = preflight
        self.origin_geodetic = origin_geodetic
        self.origin_m = np.asarray(local_origin_m, dtype=float)
        self.codec = Codec(system_id, self.component_id)
        self.commands = CommandDispatcher(system_id, self.component_id, announce_unsupported=True)
        self.param_protocol = ParamProtocol(params, system_id, self.component_id)
        self.ftp = FtpServer(system_id, self.component_id)
        self.logs = LogServer(system_id, self.component_id)
        self.missions = MissionServer(system_id, self.component_id, item_validator=basic_item_validator,
                                      on_new_mission=self._on_new_mission,
                                      plan_validators={FENCE: fence.check_fence_plan, RALLY: rally.check_rally_plan},
                                      on_new_plan=self._on_new_plan)  # fmt: skip
        self._orbit_status_due_s = -math.inf
        self.streams = StreamScheduler(DEFAULT_RATES_HZ)
        self.counters = InputCounters()
        self.gcs_last_heartbeat_s: float | None = None
        self.gcs_last_link_s: float | None = None  # the same, on the link's clock (the GCS-loss failsafe)
        self.gcs_system_id: int | None = None
        self._text_tokens = REFUSAL_TEXT_BURST
        self._text_refill_s: float | None = None
        self._signing_announced: set[str] = set()
        self._link_now_s: float | None = None
        self._sticks = _Stick()
        self._pending: list = []  # messages produced outside handle() (events, reached items)
        self._snapshot: VehicleSnapshot | None = None
        self._mission_started = False  # MISSION mode entered since the mission was uploaded
        self.capabilities = CAPABILITIES | self.param_protocol.capability_flags
        self._register_commands()

    # ------------------------------------------------------------ commands
    def _register_commands(self) -> None:
        r = self.commands.register
        r(M.MAV_CMD_COMPONENT_ARM_DISARM, self._cmd_arm)
        r(M.MAV_CMD_NAV_TAKEOFF, self._cmd_takeoff)
        r(M.MAV_CMD_NAV_LAND, self._cmd_land)
        r(M.MAV_CMD_NAV_RETURN_TO_LAUNCH, lambda c, t: self._result(self.modes.return_to_launch()))
        r(M.MAV_CMD_NAV_LOITER_UNLIM, lambda c, t: self._result(self.modes.hold()))
        r(M.MAV_CMD_DO_SET_MODE, self._cmd_set_mode)
        r(M.MAV_CMD_MISSION_START, self._cmd_mission_start)
        r(M.MAV_CMD_DO_LAND_START, self._cmd_land_start)
        r(M.MAV_CMD_DO_REPOSITION, self._cmd_reposition)
        r(M.MAV_CMD_DO_ORBIT, self._cmd_orbit)
        r(M.MAV_CMD_INJECT_FAILURE, lambda c, t: handle_inject_failure(self.params, c))
        r(M.MAV_CMD_DO_CHANGE_SPEED, self._cmd_change_speed)
        r(M.MAV_CMD_DO_SET_MISSION_CURRENT, self._cmd_set_mission_current)
        r(M.MAV_CMD_SET_MESSAGE_INTERVAL, self.streams.handle_set_message_interval)
        r(M.MAV_CMD_GET_MESSAGE_INTERVAL, self.streams.handle_get_message_interval)
        r(M.MAV_CMD_REQUEST_MESSAGE, self._cmd_request_message)
        r(M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, self._cmd_request_capabilities)

    @staticmethod
    def _result(outcome: Outcome) -> CommandResult:
        if outcome.ok:
            return CommandResult.accepted()
        return CommandResult(int(outcome.result), outcome.reason)

    def _cmd_arm(self, cmd: Command, now_s: float) -> CommandResult:
        force = int(round(cmd.param2)) == FORCE_MAGIC if math.isfinite(cmd.param2) else False
        if cmd.param1 == 1.0:
            return self._result(self.modes.arm(self.preflight(), force=force))
        if cmd.param1 == 0.0:
            return self._result(self.modes.disarm(force=force))
        return CommandResult.denied(f"arm/disarm: param1 must be 0 or 1, got {cmd.param1!r}")

    def _relative_altitude(self, cmd: Command, value: float) -> float | None:
        """param7 as metres above home (None: NaN = use the default)."""
        if not math.isfinite(value):
            return None
        if cmd.frame in _AMSL_FRAMES:
            home_amsl = self.origin_geodetic[2] + (self.modes.home_m[2] - self.origin_m[2])
            return value - home_amsl
        return value

    def _cmd_takeoff(self, cmd: Command, now_s: float) -> CommandResult:
        return self._result(self.modes.takeoff(self._relative_altitude(cmd, cmd.param7)))

    def _cmd_land(self, cmd: Command, now_s: float) -> CommandResult:
        return self._result(self.modes.land())

    def _cmd_set_mode(self, cmd: Command, now_s: float) -> CommandResult:
        if not all(math.isfinite(p) for p in (cmd.param1, cmd.param2, cmd.param3)):
            return CommandResult.denied("set mode: non-finite parameters")
        base = int(cmd.param1)
        if not base & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return CommandResult.unsupported("set mode: only custom (PX4) modes are supported")
        mode = mode_from_px4_main_sub(int(cmd.param2), int(cmd.param3))
        if mode is None:
            return CommandResult.denied(f"set mode: unknown PX4 mode {int(cmd.param2)}/{int(cmd.param3)}")
        return self._result(self.modes.set_mode(mode))

    def _cmd_mission_start(self, cmd: Command, now_s: float) -> CommandResult:
        first = cmd.param1
        if math.isfinite(first) and first > 0:
            self._set_current(int(first))
        return self._result(self.modes.start_mission())

    def _cmd_land_start(self, cmd: Command, now_s: float) -> CommandResult:
        """MAV_CMD_DO_LAND_START (MAVProxy's ``land``): the mission from its landing sequence, as PX4.

        PX4's navigator turns it into MISSION_START at the DO_LAND_START
        marker (else the NAV_LAND item); without either it answers CANCELLED,
        "planned mission landing not available".
        """
        seq = land_start_seq(self.missions.mission)
        if seq is None:
            return CommandResult(MAV_RESULT_CANCELLED, "planned mission landing not available")
        outcome = self.modes.start_mission_at(self._step_index(seq))
        if outcome.ok:
            self._pending.extend(self.missions.set_current(seq))
        return self._result(outcome)

    def _command_place(self, cmd: Command, what: str, amsl: bool = False):
        """A command's latitude, longitude, altitude (param5-7) in K0: (x, y, z), None where not given, or a refusal.

        COMMAND_INT: x/y degE7 (INT32_MAX: not given), z in its frame (relative
        frames above home, else AMSL); COMMAND_LONG: degrees, AMSL.  ``amsl``: param7 is AMSL
        whatever the frame says.
        """
        if cmd.is_int:
            lat = None if cmd.x in (None, 0x7FFFFFFF) else cmd.x / 1e7
            lon = None if cmd.y in (None, 0x7FFFFFFF) else cmd.y / 1e7
        else:
            lat = cmd.param5 if math.isfinite(cmd.param5) else None
            lon = cmd.param6 if math.isfinite(cmd.param6) else None
        x = y = z = None
        if lat is not None and lon is not None:
            if not (-90 <= lat <= 90 and -180 <= lon <= 180):
                return CommandResult.denied(f"{what}: latitude/longitude out of range ({lat}, {lon})")
            n, e, _ = frames.geodetic_to_ned(lat, lon, 0.0, *self.origin_geodetic[:2], 0.0)
            x, y = self.origin_m[0] + n, self.origin_m[1] - e
        elif (lat is None) != (lon is None):
            return CommandResult.denied(f"{what}: give both latitude and longitude, or neither")
        if math.isfinite(cmd.param7):
            if cmd.frame in _RELATIVE_FRAMES and not amsl:
                z = self.modes.home_m[2] + cmd.param7
            else:
                z = self.origin_m[2] + (cmd.param7 - self.origin_geodetic[2])
        return x, y, z

    def _cmd_orbit(self, cmd: Command, now_s: float) -> CommandResult:
        """DO_ORBIT: param1 radius (m, > 0 clockwise), param2 speed, param3 yaw behaviour, centre and AMSL altitude."""
        # DO_ORBIT's param7 is AMSL (spec; PX4 reads it so): MAVSDK sends its AMSL altitude in a COMMAND_INT
        # framed GLOBAL_RELATIVE_ALT, which taken as relative sent the vehicle 498 m up
        place = self._command_place(cmd, "orbit", amsl=True)
        if isinstance(place, CommandResult):
            return place
        here = self.modes.estimated_position()
        current = self.modes.orbit if self.modes.mode == Mode.ORBIT else None
        if current is not None:
            here = np.array([*current.spec.centre_m, current.spec.z_m])
        x, y, z = (here[i] if v is None else v for i, v in enumerate(place))
        radius = cmd.param1 if math.isfinite(cmd.param1) else (current.signed_radius_m if current else orbit.RADIUS_MIN_M)
        speed = cmd.param2 if math.isfinite(cmd.param2) else (current.spec.speed_m_s if current else orbit.DEFAULT_SPEED_M_S)
        yaw_b = int(cmd.param3) if math.isfinite(cmd.param3) else orbit.DEFAULT_YAW_BEHAVIOUR
        spec = orbit.OrbitSpec((float(x), float(y)), float(z), abs(radius), abs(speed), radius > 0, yaw_b)
        return self._result(self.modes.start_orbit(spec))

    def _orbit_status(self, now_s: float) -> list:
        """ORBIT_EXECUTION_STATUS (as PX4 sends it while orbiting: centre degE7, AMSL altitude, signed radius)."""
        o = self.modes.orbit
        if self.modes.mode != Mode.ORBIT or o is None or now_s < self._orbit_status_due_s:
            return []
        self._orbit_status_due_s = now_s + 1.0 / ORBIT_STATUS_HZ
        n, e = o.spec.centre_m[0] - self.origin_m[0], -(o.spec.centre_m[1] - self.origin_m[1])
        lat, lon, _ = frames.ned_to_geodetic(n, e, 0.0, *self.origin_geodetic[:2], 0.0)
        alt = self.origin_geodetic[2] + (o.spec.z_m - self.origin_m[2])
        return [M.MAVLink_orbit_execution_status_message(int(now_s * 1e6), o.signed_radius_m, M.MAV_FRAME_GLOBAL,
                                                         int(round(lat * 1e7)), int(round(lon * 1e7)), alt)]  # fmt: skip

    def _cmd_reposition(self, cmd: Command, now_s: float) -> CommandResult:
        place = self._command_place(cmd, "reposition")
        if isinstance(place, CommandResult):
            return place
        x, y, z = place
        yaw = None if not math.isfinite(cmd.param4) else -math.radians(cmd.param4)  # NED heading -> K0 yaw
        if math.isfinite(cmd.param1) and cmd.param1 > 0:
            self.modes.change_speed(cmd.param1)
        return self._result(self.modes.reposition(x, y, z, yaw))

    def _cmd_change_speed(self, cmd: Command, now_s: float) -> CommandResult:
        if not math.isfinite(cmd.param2) or cmd.param2 == -1:
            return CommandResult.accepted()  # -1: no change
        return self._result(self.modes.change_speed(cmd.param2))

    def _cmd_set_mission_current(self, cmd: Command, now_s: float) -> CommandResult:
        result = self.missions.handle_set_mission_current(cmd, now_s)
        if result.result == M.MAV_RESULT_ACCEPTED:
            self.modes.set_mission_current(self._step_index(self.missions.current_seq))
        return result

    def _cmd_request_message(self, cmd: Command, now_s: float) -> CommandResult:
        msg_id = int(cmd.param1) if math.isfinite(cmd.param1) and float(cmd.param1).is_integer() else None
        if msg_id in BUILDERS and self._snapshot is not None and not build(msg_id, self._snapshot):
            # e.g. RADIO_STATUS without a radio: accepting would promise a message that never comes
            return CommandResult(M.MAV_RESULT_DENIED, f"message {msg_id} not available", announce=False)
        return self.streams.handle_request_message(cmd, now_s)

    def _cmd_request_capabilities(self, cmd: Command, now_s: float) -> CommandResult:
        self.streams.request_once(M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        return CommandResult.accepted()

    # ------------------------------------------------------------ missions
    def _to_k0(self, item: MissionItem) -> tuple[float | None, float | None, float | None]:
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
        z = self.modes.home_m[2] + alt if item.frame in _RELATIVE_FRAMES else self.origin_m[2] - d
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
            target = self._to_k0(item) if kind not in ("rtl", "land_start") else (None, None, None)
            if kind == "takeoff" and target[2] is not None and item.frame in _RELATIVE_FRAMES and item.z <= 0:
                target = (target[0], target[1], None)  # 0 altitude in a takeoff item: the default
            hold = item.param1 if kind in ("waypoint", "loiter_time") and math.isfinite(item.param1) else 0.0
            radius = item.param2 if kind == "waypoint" and math.isfinite(item.param2) and item.param2 > 0 else None
            yaw = -math.radians(item.param4) if math.isfinite(item.param4) and kind == "waypoint" else None
            steps.append(MissionStep(item.seq, kind, target, hold, radius, None, yaw))
        return tuple(steps)

    def _on_new_plan(self, mission_type: int, items) -> None:
        """A new fence or rally plan: into K0 for the geofence and RTL."""
        def place(item):
            x, y, z = self._to_k0(item)
            o = self.origin_m
            return (o[0] if x is None else x, o[1] if y is None else y, self.modes.home_m[2] if z is None else z)

        if mission_type == FENCE:
            self.modes.fence_zones, _ = fence.zones_from_plan(items, place)
        elif mission_type == RALLY:
            self.modes.rally_points_m = tuple(place(i) for i in items)

    def _on_new_mission(self, items) -> None:
        self._steps = self.mission_steps(tuple(items))
        self._mission_started = False
        self.modes.set_mission(self._steps)

    def _update_mission_state(self) -> None:
        """MISSION_CURRENT's mission_state and mission_mode from what the modes do with the mission."""
        ms, modes = self.missions, self.modes
        in_mission = modes.mode == Mode.MISSION
        if not ms.mission:
            ms.mission_state, ms.mission_mode = M.MISSION_STATE_NO_MISSION, 0
            return
        self._mission_started = self._mission_started or in_mission
        ms.mission_mode = 1 if in_mission else 2  # 2: suspended (not in mission mode)
        if not self._mission_started:
            ms.mission_state = M.MISSION_STATE_NOT_STARTED
        elif modes.mission_index >= len(modes.mission):
            ms.mission_state = M.MISSION_STATE_COMPLETE
        else:
            ms.mission_state = M.MISSION_STATE_ACTIVE if in_mission else M.MISSION_STATE_PAUSED

    def _step_index(self, seq: int) -> int:
        steps = getattr(self, "_steps", ())
        for i, s in enumerate(steps):
            if s.seq >= seq:
                return i
        return len(steps)

    def _set_current(self, seq: int) -> None:
        self._pending.extend(self.missions.set_current(seq))
        self.modes.set_mission_current(self._step_index(seq))

    # ------------------------------------------------------------ manual and offboard
    def _ground_station_sysid(self) -> int | None:
        """``MAV_GCS_SYSID`` when set (> 0), else the system of the last GCS HEARTBEAT (None before one)."""
        only = int(self.params.get("MAV_GCS_SYSID"))
        return only if only > 0 else self.gcs_system_id

    def _gcs_allowed(self, msg) -> bool:
        """PX4 takes RC input from any sender that targets it; ``MAV_GCS_SYSID`` > 0 admits that system only."""
        only = int(self.params.get("MAV_GCS_SYSID"))
        return only == 0 or msg.get_srcSystem() == only

    def _rc_override(self, msg, now_s: float) -> list:
        if not self._gcs_allowed(msg):
            self.counters.rc_refused_sysid += 1
            return []
        new = {}
        for i in range(18):
            v = getattr(msg, f"chan{i + 1}_raw", UINT16_MAX)
            if i < 8:
                if v == UINT16_MAX:
                    continue
                new[i] = 0 if v == 0 else int(v)
            else:
                if v in (0, UINT16_MAX):
                    continue
                new[i] = 0 if v == UINT16_MAX - 1 else int(v)
        if any(v and not RC_MIN_US <= v <= RC_MAX_US for v in new.values()):
            self.counters.bad_values += 1
            return []
        self.counters.rc_override += 1
        self._heard_gcs(now_s)
        ch = self._sticks.channels
        for i, v in new.items():
            ch[i] = v
        if not any(ch[:4]):
            self.modes.sticks(None, now_s)
            return []

        def norm(v, default=1500):
            v = v or default
            return max(-1.0, min(1.0, (v - 1500) / 500.0))

        throttle = (ch[2] - 1000) / 1000.0 if ch[2] else 0.5
        self.modes.sticks(Sticks(roll=norm(ch[0]), pitch=-norm(ch[1]), yaw=norm(ch[3]),
                                 throttle=max(0.0, min(1.0, throttle))), now_s)  # fmt: skip
        return []

    def _manual_control(self, msg, now_s: float) -> list:
        # MANUAL_CONTROL's target field is not named target_system, so addressed_to lets it through: PX4
        # drops it unless it names this system (mavlink_receiver.cpp)
        if msg.target != self.system_id or not self._gcs_allowed(msg):
            self.counters.rc_refused_sysid += 1
            return []
        axes = (msg.x, msg.y, msg.z, msg.r)
        if any(v != INT16_MAX and abs(v) > MANUAL_AXIS_MAX for v in axes):
            self.counters.bad_values += 1
            return []
        self.counters.manual_control += 1
        self._heard_gcs(now_s)

        def axis(v, scale=1000.0):
            return 0.0 if v == INT16_MAX else max(-1.0, min(1.0, v / scale))

        throttle = 0.5 if msg.z == INT16_MAX else max(0.0, min(1.0, msg.z / 1000.0))
        self.modes.sticks(Sticks(roll=axis(msg.y), pitch=axis(msg.x), yaw=axis(msg.r), throttle=throttle), now_s)
        return []

    def _refuse_setpoint(self, reason: str, bad_value: bool = False) -> list:
        self.counters.setpoints_refused += 1
        if bad_value:
            self.counters.bad_values += 1
        return statustext(f"Setpoint refused: {reason}", M.MAV_SEVERITY_WARNING)

    def _heard_gcs(self, now_s: float) -> None:
        """The ground station is alive (a GCS HEARTBEAT, RC, any message from MAV_GCS_SYSID), on both clocks."""
        self.gcs_last_heartbeat_s = now_s
        self.gcs_last_link_s = now_s if self._link_now_s is None else self._link_now_s

    def _position_target(self, msg, now_s: float) -> list:
        frame = msg.coordinate_frame
        if frame not in _SETPOINT_FRAMES:
            return self._refuse_setpoint(f"frame {frame} not supported (LOCAL_NED, LOCAL_OFFSET_NED, BODY_NED, "
                                         "BODY_OFFSET_NED, BODY_FRD)")  # fmt: skip
        mask = msg.type_mask
        pos = None if mask & 0b111 == 0b111 else (msg.x, msg.y, msg.z)
        vel = None if mask & 0b111000 == 0b111000 else (msg.vx, msg.vy, msg.vz)
        yaw = None if mask & 0x400 else msg.yaw
        yaw_rate = None if mask & 0x800 or yaw is not None else msg.yaw_rate
        used = [v for v in (pos or ()) + (vel or ()) + tuple(a for a in (yaw, yaw_rate) if a is not None)]
        if not all(math.isfinite(v) for v in used):
            return self._refuse_setpoint("non-finite value", bad_value=True)
        if pos is None and vel is None:
            return self._refuse_setpoint("neither position nor velocity given")
        if frame in _BODY_FRAMES:  # PX4: rotated by the heading (yaw only), not the full attitude
            heading_ned = -float(self.modes.estimated_yaw())
            vel = None if vel is None else _rotate_heading(vel, heading_ned)
            if frame != M.MAV_FRAME_BODY_NED and pos is not None:
                pos = _rotate_heading(pos, heading_ned)
        if pos is not None and max(abs(v) for v in pos) > SETPOINT_POSITION_MAX_M:
            return self._refuse_setpoint("position out of range", bad_value=True)
        if vel is not None and max(abs(v) for v in vel) > SETPOINT_SPEED_MAX_M_S:
            return self._refuse_setpoint("velocity out of range", bad_value=True)
        self.counters.setpoints += 1
        base = self.origin_m
        if frame in _OFFSET_FRAMES:
            base = np.asarray(self.modes.estimated_position(), dtype=float)
        target = OffboardTarget(
            position_m=None if pos is None else tuple(base + frames.ned_to_zup(pos)),
            velocity_m_s=None if vel is None else tuple(frames.ned_to_zup(vel)),
            yaw_rad=None if yaw is None else -yaw,
            yaw_rate_rad_s=None if yaw_rate is None else -yaw_rate,
        )
        if target.position_m is not None and not self.modes.inside_fence(target.position_m):
            return self._refuse_setpoint("outside the geofence")
        if target.position_m is not None and target.position_m[2] < self.modes.ground_z_m - SETPOINT_BELOW_GROUND_M:
            return self._refuse_setpoint("below the ground")
        self.modes.offboard_setpoint(target, now_s)
        return []

    def _attitude_target(self, msg, now_s: float) -> list:
        q = tuple(msg.q)
        if msg.type_mask & 0x80 or not all(math.isfinite(v) for v in q + (msg.thrust,)):
            return self._refuse_setpoint("attitude target needs a finite quaternion and thrust", bad_value=True)
        norm = math.sqrt(sum(v * v for v in q))
        if not 0.5 < norm < 1.5:
            return self._refuse_setpoint("quaternion is not of unit length", bad_value=True)
        euler = quat_to_euler(frames.quaternion_ned_to_zup(np.asarray(q) / norm))
        thrust = max(0.0, min(1.0, msg.thrust)) * 2.0 * self.modes.hover_thrust_n
        self.counters.setpoints += 1
        self.modes.offboard_setpoint(OffboardTarget(attitude=tuple(map(float, euler)), thrust_n=thrust), now_s)
        return []

    def _follow_target(self, msg, now_s: float) -> list:
        """FOLLOW_TARGET: the target's position (est_capabilities bit 0) and velocity (bit 1), to the tracker."""
        if not msg.est_capabilities & 1:
            return []
        lat, lon, alt = msg.lat / 1e7, msg.lon / 1e7, float(msg.alt)
        if not (-90 <= lat <= 90 and -180 <= lon <= 180 and math.isfinite(alt)):
            self.counters.bad_values += 1
            return []
        n, e, _ = frames.geodetic_to_ned(lat, lon, 0.0, *self.origin_geodetic[:2], 0.0)
        o = self.origin_m
        position = (o[0] + n, o[1] - e, o[2] + alt - self.origin_geodetic[2])
        vel = tuple(msg.vel) if msg.est_capabilities & 2 and all(math.isfinite(v) for v in msg.vel) else None
        self.modes.target.report(position, None if vel is None else frames.ned_to_zup(vel), now_s,
                                 self.modes.config.follow.responsiveness)  # fmt: skip
        return []

    # ------------------------------------------------------------ the core
    def handle(self, msg, now_s: float, link_now_s: float | None = None) -> list:
        """Act on one decoded message; returns the messages to send back.

        ``link_now_s`` is the clock of the mission protocol's timers, the same
        one :meth:`tick` is given (default ``now_s``).
        """
        self.counters.messages += 1
        self._link_now_s = link_now_s
        if msg.get_srcSystem() == self.system_id and msg.get_srcComponent() == self.component_id:
            self.counters.own_echo += 1
            return []
        kind = msg.get_type()
        if self.gcs_last_link_s is not None and msg.get_srcSystem() == self._ground_station_sysid():
            # once a GCS has been heard, any traffic from its system id is link activity: a command regains the
            # link (a script that never sent a HEARTBEAT is not made subject to the failsafe by its commands)
            self._heard_gcs(now_s)
        if not addressed_to(msg, self.system_id, self.component_id):
            self.counters.wrong_target += 1
            return []
        try:
            if kind == "HEARTBEAT":
                if msg.type == M.MAV_TYPE_GCS:
                    self.counters.gcs_heartbeats += 1
                    self._heard_gcs(now_s)
                    self.gcs_system_id = msg.get_srcSystem()
                return []
            if kind in CommandDispatcher.MESSAGE_TYPES:
                return self.commands.handle(msg, now_s)
            if kind in ParamProtocol.MESSAGE_TYPES:
                return self.param_protocol.handle(msg, now_s)
            if kind in MissionServer.MESSAGE_TYPES:
                out = self.missions.handle(msg, now_s if link_now_s is None else link_now_s)
                if kind == "MISSION_SET_CURRENT":
                    self.modes.set_mission_current(self._step_index(self.missions.current_seq))
                return out
            if kind in FtpServer.MESSAGE_TYPES:
                return self.ftp.handle(msg, now_s)
            if kind in LogServer.MESSAGE_TYPES:
                return self.logs.handle(msg, now_s)
            if kind == "RC_CHANNELS_OVERRIDE":
                return self._rc_override(msg, now_s)
            if kind == "MANUAL_CONTROL":
                return self._manual_control(msg, now_s)
            if kind == "SET_POSITION_TARGET_LOCAL_NED":
                return self._position_target(msg, now_s)
            if kind == "SET_ATTITUDE_TARGET":
                return self._attitude_target(msg, now_s)
            if kind == "FOLLOW_TARGET":
                return self._follow_target(msg, now_s)
            if kind == "SET_MODE":
                mode = mode_from_px4(msg.custom_mode)
                if mode is None:
                    return statustext(f"SET_MODE: unknown custom mode {msg.custom_mode}", M.MAV_SEVERITY_WARNING)
                outcome = self.modes.set_mode(mode)
                return [] if outcome.ok else statustext(outcome.reason or "mode refused", M.MAV_SEVERITY_WARNING)
        except Exception as err:  # a bad message must never take the vehicle down
            self.counters.handler_errors += 1
            return statustext(f"Error handling {kind}: {type(err).__name__}", M.MAV_SEVERITY_ERROR)
        self.counters.unhandled += 1
        return []

    def receive(self, data: bytes, now_s: float, link_now_s: float | None = None) -> list[bytes]:
        """Decode a datagram, act on it, and encode the answers (``link_now_s``: see :meth:`tick`)."""
        out: list[bytes] = []
        rejected = self.codec.counters.unsigned + self.codec.counters.bad_signature + self.codec.counters.replayed
        for msg in self.codec.decode(data):
            for reply in self.handle(msg, now_s, link_now_s):
                if reply.get_type() == "STATUSTEXT" and not self._refusal_text_allowed(now_s):
                    self.counters.texts_suppressed += 1
                    continue
                out.append(self.codec.encode(reply))
        c = self.codec.counters
        if c.unsigned + c.bad_signature + c.replayed != rejected:
            self._announce_signing_refusal()
        return out

    def _refusal_text_allowed(self, now_s: float) -> bool:
        """Token bucket: `REFUSAL_TEXTS_PER_S` a second, bursts of `REFUSAL_TEXT_BURST`."""
        if self._text_refill_s is not None:
            self._text_tokens = min(REFUSAL_TEXT_BURST,
                                    self._text_tokens + (now_s - self._text_refill_s) * REFUSAL_TEXTS_PER_S)  # fmt: skip
        self._text_refill_s = now_s
        if self._text_tokens < 1.0:
            return False
        self._text_tokens -= 1.0
        return True

    def _announce_signing_refusal(self) -> None:
        """The first refusal of each kind (unsigned, bad signature, replay) is announced; the rest are counted."""
        signing = self.codec.signing
        if signing is None or signing.last_rejection is None:
            return
        kind, msgid, sysid, compid = signing.last_rejection
        if kind in self._signing_announced:
            return
        self._signing_announced.add(kind)
        what = {"unsigned": "unsigned", "bad_signature": "badly signed", "replay": "replayed (old timestamp)"}[kind]
        name = M.mavlink_map[msgid].msgname if msgid in M.mavlink_map else f"message {msgid}"
        self.announce(f"Signing: ignored a {what} {name} from {sysid}/{compid} (more are only counted)",
                      M.MAV_SEVERITY_WARNING)  # fmt: skip

    @property
    def sticks_us(self) -> tuple[int, ...]:
        return tuple(self._sticks.channels)

    def tick(self, snapshot, now_s: float, link_now_s: float | None = None) -> list[bytes]:
        """Periodic output: events, mission progress, parameter changes and due telemetry.

        ``snapshot`` is a :class:`VehicleSnapshot`, or a callable returning
        one: then it is built only when some telemetry is due (most control
        samples send none).  ``link_now_s`` drives the mission protocol's
        timeouts (wall-clock seconds when the simulation runs faster than
        real time).
        """
        msgs = list(self._pending)
        self._pending.clear()
        for severity, text in self.modes.drain_events():
            msgs.extend(statustext(text, _SEVERITY.get(severity, M.MAV_SEVERITY_INFO)))
        for seq in self.modes.drain_reached():
            msgs.extend(self.missions.item_reached(seq))
            nxt = self._next_seq(seq)
            if nxt is not None:
                msgs.extend(self.missions.set_current(nxt))
        msgs.extend(self.missions.tick(now_s if link_now_s is None else link_now_s))
        msgs.extend(self._orbit_status(now_s))
        self._update_mission_state()
        msgs.extend(self.param_protocol.pending_messages())
        due = self.streams.due(now_s)
        if due and callable(snapshot):
            snapshot = snapshot()
        if due:
            self._snapshot = snapshot
        for msg_id in due:
            if msg_id == M.MAVLINK_MSG_ID_MISSION_CURRENT:
                msgs.append(self.missions.mission_current_msg())  # the mission server's own state
                continue
            msgs.extend(build(msg_id, snapshot))
        return [self.codec.encode(m) for m in msgs]

    def _next_seq(self, seq: int) -> int | None:
        steps = getattr(self, "_steps", ())
        for s in steps:
            if s.seq > seq:
                return s.seq
        return None

    def announce(self, text: str, severity: int = M.MAV_SEVERITY_INFO) -> None:
        """Queue a STATUSTEXT for the next tick."""
        self._pending.extend(statustext(text, severity))


__all__ = ["CAPABILITIES", "InputCounters", "Result", "VehicleProtocol", "Mode"]
