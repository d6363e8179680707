"""The commands that fly the vehicle: arming, takeoff, landing, modes, reposition, orbit, speed, message requests.

NAV_TAKEOFF param7: COMMAND_LONG and relative-altitude frames read it as
metres above home; COMMAND_INT in an AMSL frame (GLOBAL, GLOBAL_INT) as AMSL;
NaN means MIS_TAKEOFF_ALT.  DO_REPOSITION: latitude/longitude NaN mean
"here"; altitude AMSL unless the COMMAND_INT frame is relative; NaN keeps
the altitude.  DO_ORBIT's altitude is AMSL whatever the frame (the spec, and
PX4), and ORBIT_EXECUTION_STATUS is sent while orbiting.  SET_MODE (the
message) is answered here too: PX4 custom modes only.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from autopilot.wire._dialect import mavlink as M
from autopilot.wire.mission_item import AMSL_FRAMES, RELATIVE_ALT_FRAMES
from autopilot.flight import orbit
from autopilot.flight.mode_interfaces import CommandHost
from autopilot.flight.modes import Mode, Outcome, mode_from_px4, mode_from_px4_main_sub
from autopilot.mavlink.commands import Command, CommandDispatcher, CommandResult
from autopilot.mavlink.component_metadata import ComponentMetadata
from autopilot.mavlink.failure_injection import handle_inject_failure
from autopilot.mavlink.params import ParamStore
from autopilot.mavlink.streams import StreamScheduler
from autopilot.mavlink.telemetry import BUILDERS, build
from autopilot.mavlink.util import statustext
from sim import frames

FORCE_MAGIC = 21196
ORBIT_STATUS_HZ = 2.0  # ORBIT_EXECUTION_STATUS while orbiting


def command_result(outcome: Outcome) -> CommandResult:
    """A mode machine's outcome as a command's result (the reason becomes the refusal text)."""
    if outcome.ok:
        return CommandResult.accepted()
    return CommandResult(int(outcome.result), outcome.reason)


class VehicleCommands:
    """Command handlers that act on the modes (registered on a `CommandDispatcher`), and ORBIT_EXECUTION_STATUS.

    ``preflight() -> list[str]`` gives the failed pre-arm checks; ``last_snapshot()`` the telemetry snapshot
    last sent (None before one), so REQUEST_MESSAGE refuses a message that would never come;
    ``component_metadata`` answers REQUEST_MESSAGE for COMPONENT_METADATA and COMPONENT_INFORMATION.
    """

    def __init__(self, modes: CommandHost, params: ParamStore, streams: StreamScheduler, *,
                 preflight: Callable[[], list[str]], origin_geodetic, origin_m, last_snapshot: Callable,
                 component_metadata: ComponentMetadata | None = None,
                 home_changed: Callable[[], None] = lambda: None):  # fmt: skip
        self.modes = modes
        self.params = params
        self.streams = streams
        self.preflight = preflight
        self.origin_geodetic = origin_geodetic
        self.origin_m = origin_m
        self.last_snapshot = last_snapshot
        self.component_metadata = component_metadata
        self.home_changed = home_changed  # what depends on home hears of a new one (the mission's feasibility)
        self._orbit_status_due_s = -math.inf

    def register(self, commands: CommandDispatcher) -> None:
        r = commands.register
        r(M.MAV_CMD_COMPONENT_ARM_DISARM, self._cmd_arm)
        r(M.MAV_CMD_NAV_TAKEOFF, self._cmd_takeoff)
        r(M.MAV_CMD_NAV_LAND, lambda c, t: command_result(self.modes.land()))
        r(M.MAV_CMD_NAV_RETURN_TO_LAUNCH, lambda c, t: command_result(self.modes.return_to_launch()))
        r(M.MAV_CMD_NAV_LOITER_UNLIM, lambda c, t: command_result(self.modes.hold()))
        r(M.MAV_CMD_DO_SET_MODE, self._cmd_set_mode)
        r(M.MAV_CMD_DO_REPOSITION, self._cmd_reposition)
        r(M.MAV_CMD_DO_ORBIT, self._cmd_orbit)
        r(M.MAV_CMD_INJECT_FAILURE, lambda c, t: handle_inject_failure(self.params, c))
        r(M.MAV_CMD_DO_CHANGE_SPEED, self._cmd_change_speed)
        r(M.MAV_CMD_DO_SET_HOME, self._cmd_set_home)
        r(M.MAV_CMD_SET_MESSAGE_INTERVAL, self.streams.handle_set_message_interval)
        r(M.MAV_CMD_GET_MESSAGE_INTERVAL, self.streams.handle_get_message_interval)
        r(M.MAV_CMD_REQUEST_MESSAGE, self._cmd_request_message)
        r(M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, self._cmd_request_capabilities)

    def set_mode_message(self, msg) -> list:
        """SET_MODE (the message, not the command): a refusal is a STATUSTEXT, there is no ACK."""
        mode = mode_from_px4(msg.custom_mode)
        if mode is None:
            return statustext(f"SET_MODE: unknown custom mode {msg.custom_mode}", M.MAV_SEVERITY_WARNING)
        outcome = self.modes.set_mode(mode)
        return [] if outcome.ok else statustext(outcome.reason or "mode refused", M.MAV_SEVERITY_WARNING)

    def _cmd_arm(self, cmd: Command, now_s: float) -> CommandResult:
        force = int(round(cmd.param2)) == FORCE_MAGIC if math.isfinite(cmd.param2) else False
        if cmd.param1 == 1.0:
            return command_result(self.modes.arm(self.preflight(), force=force))
        if cmd.param1 == 0.0:
            return command_result(self.modes.disarm(force=force))
        return CommandResult.denied(f"arm/disarm: param1 must be 0 or 1, got {cmd.param1!r}")

    def _relative_altitude(self, cmd: Command, value: float) -> float | None:
        """param7 as metres above home (None: NaN = use the default)."""
        if not math.isfinite(value):
            return None
        if cmd.frame in AMSL_FRAMES:
            home_amsl = self.origin_geodetic[2] + (self.modes.home_m[2] - self.origin_m[2])
            return value - home_amsl
        return value

    def _cmd_takeoff(self, cmd: Command, now_s: float) -> CommandResult:
        return command_result(self.modes.takeoff(self._relative_altitude(cmd, cmd.param7)))

    def _cmd_set_mode(self, cmd: Command, now_s: float) -> CommandResult:
        if not all(math.isfinite(p) for p in (cmd.param1, cmd.param2, cmd.param3)):
            return CommandResult.denied("set mode: non-finite parameters")
        base = int(cmd.param1)
        if not base & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return CommandResult.unsupported("set mode: only custom (PX4) modes are supported")
        mode = mode_from_px4_main_sub(int(cmd.param2), int(cmd.param3))
        if mode is None:
            return CommandResult.denied(f"set mode: unknown PX4 mode {int(cmd.param2)}/{int(cmd.param3)}")
        return command_result(self.modes.set_mode(mode))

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
            if cmd.frame in RELATIVE_ALT_FRAMES and not amsl:
                z = self.modes.home_m[2] + cmd.param7
            else:
                z = self.origin_m[2] + (cmd.param7 - self.origin_geodetic[2])
        return x, y, z

    def _cmd_set_home(self, cmd: Command, now_s: float) -> CommandResult:
        """DO_SET_HOME as PX4's commander: param1 1 the current position, else param5-7 (AMSL altitude)."""
        if math.isfinite(cmd.param1) and cmd.param1 >= 0.5:
            if not self.modes.position_estimate_valid:
                return CommandResult.temporarily_rejected("Set home: no valid position estimate")
            home = self.modes.estimated_position()
        else:
            place = self._command_place(cmd, "set home", amsl=True)
            if isinstance(place, CommandResult):
                return place
            if any(v is None for v in place):
                return CommandResult.denied("Set home: latitude, longitude and altitude needed (or param1 1: here)")
            home = np.array(place, dtype=float)
        self.modes.set_home(home)
        self.home_changed()
        return CommandResult.accepted()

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
        return command_result(self.modes.start_orbit(spec))

    def orbit_status(self, now_s: float) -> list:
        """ORBIT_EXECUTION_STATUS (as PX4 sends it while orbiting: centre degE7, AMSL altitude, signed radius)."""
        if self.modes.mode != Mode.ORBIT:  # most samples (the orbit asked for only in ORBIT)
            return []
        o = self.modes.orbit
        if o is None or now_s < self._orbit_status_due_s:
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
        return command_result(self.modes.reposition(x, y, z, yaw))

    def _cmd_change_speed(self, cmd: Command, now_s: float) -> CommandResult:
        if not math.isfinite(cmd.param2) or cmd.param2 == -1:
            return CommandResult.accepted()  # -1: no change
        return command_result(self.modes.change_speed(cmd.param2))

    def _cmd_request_message(self, cmd: Command, now_s: float) -> CommandResult:
        msg_id = int(cmd.param1) if math.isfinite(cmd.param1) and float(cmd.param1).is_integer() else None
        if msg_id in ComponentMetadata.MESSAGE_IDS and self.component_metadata is not None:
            return CommandResult.accepted(followups=(self.component_metadata.message(msg_id, now_s),))
        snapshot = self.last_snapshot()
        if msg_id in BUILDERS and snapshot is not None and not build(msg_id, snapshot):
            # e.g. RADIO_STATUS without a radio: accepting would promise a message that never comes
            return CommandResult(M.MAV_RESULT_DENIED, f"message {msg_id} not available", announce=False)
        return self.streams.handle_request_message(cmd, now_s)

    def _cmd_request_capabilities(self, cmd: Command, now_s: float) -> CommandResult:
        self.streams.request_once(M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        return CommandResult.accepted()
