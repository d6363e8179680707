"""Flight modes: what the vehicle should do, as a controller :class:`Setpoint`.

A pure state machine, ticked once per control sample with the state estimate;
commands (arm, takeoff, mode changes...) come in as method calls and are
answered with a :class:`Outcome` (a MAVLink result and a reason), so the
MAVLink layer maps them one to one onto COMMAND_ACK and STATUSTEXT.

Mode numbers follow PX4's ``custom_mode`` layout (main mode in bits 16-23,
sub mode in bits 24-31) so that QGroundControl, MAVProxy and MAVSDK all name
the modes alike (see :data:`PX4_MODES`).

Positions are in the paper's inertial frame (K0: x north, y west, z up, m),
relative to the point where the simulation started; the ground is z = 0.
Setpoints move toward their goal at bounded speed (a "carrot"): the linear
controllers see small errors even for a far goal.  The carrot moves at most
the cruise speed horizontally and the climb (or, landing, the land) speed
vertically per second, and does not jump when the mode changes while flying
(hold, land, RTL, reposition and mission steps start from where the carrot
is); it is placed on the estimate only when it was not being flown (after
MANUAL, attitude offboard setpoints, on the ground).  Offboard position
setpoints are flown as given (the client's trajectory).

Landing is detected in every mode, as PX4 does: near the ground, no vertical
motion, low collective thrust and no setpoint asking to climb, for 0.5 s.
Armed on the ground, the rotors idle (``update`` returns None) except in
MANUAL, until a takeoff command, a mission, the throttle stick (ALTCTL,
POSCTL, above 60 %) or an offboard setpoint above the ground lifts off.
In LAND, an estimate that stays low and still for 2 s is landed whatever
the thrust (a controller fighting a failed attitude estimate on the ground
does not command low thrust).

Two failsafes live here because they need the machine's internals: the
offboard stream lost for COM_OF_LOSS_T (COM_OBL_RC_ACT: hold by default)
and the RC override silent for COM_RC_LOSS_T (the sticks are released:
centred sticks hold the altitude; MANUAL falls back to ALTCTL).  The others
are :mod:`autopilot.flight.failsafes`, acting through the same commands.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np

from autopilot.flight import sticks as stick_map
from autopilot.control.interface import Setpoint
from autopilot.flight.fence import Geofence, Zone
from autopilot.flight.follow import FollowConfig, TargetTracker, follow_goal
from autopilot.flight.orbit import Orbit, OrbitSpec
from autopilot.flight.rally import rtl_destination


class Mode(enum.Enum):
    MANUAL = "MANUAL"  # sticks -> attitude and collective thrust (PX4: MANUAL/STABILIZED)
    ALTCTL = "ALTCTL"  # altitude hold, sticks tilt and climb (horizontal position free, as PX4)
    POSCTL = "POSCTL"  # position hold, sticks move it (needs a position sensor)
    OFFBOARD = "OFFBOARD"  # setpoint stream from a ground station
    TAKEOFF = "TAKEOFF"
    LOITER = "LOITER"  # hold here ("hold" in MAVSDK)
    MISSION = "MISSION"
    RTL = "RTL"
    LAND = "LAND"
    ORBIT = "ORBIT"  # MAV_CMD_DO_ORBIT (autopilot.flight.orbit)
    FOLLOW = "FOLLOW"  # follow target (autopilot.flight.follow)


#: (main mode, sub mode) of PX4's custom_mode for each mode.
PX4_MODES: dict[Mode, tuple[int, int]] = {
    Mode.MANUAL: (1, 0),
    Mode.ALTCTL: (2, 0),
    Mode.POSCTL: (3, 0),
    Mode.OFFBOARD: (6, 0),
    Mode.TAKEOFF: (4, 2),
    Mode.LOITER: (4, 3),
    Mode.MISSION: (4, 4),
    Mode.RTL: (4, 5),
    Mode.LAND: (4, 6),
    Mode.ORBIT: (3, 1),  # PX4: POSCTL main mode, sub mode ORBIT
    Mode.FOLLOW: (4, 8),  # PX4: AUTO main mode, sub mode FOLLOW_TARGET
}
_PX4_STABILIZED = (7, 0)  # PX4's STABILIZED: treated as MANUAL (attitude + thrust)
_PX4_AUTO_READY = (4, 1)  # AUTO/READY: treated as LOITER

#: Modes that need a horizontal position estimate.
NEEDS_POSITION = frozenset({Mode.POSCTL, Mode.OFFBOARD, Mode.MISSION, Mode.RTL, Mode.ORBIT, Mode.FOLLOW})
#: Modes that need RC (sticks) input to fly.
NEEDS_STICKS = frozenset({Mode.MANUAL})


def px4_custom_mode(mode: Mode) -> int:
    """PX4's 32-bit ``custom_mode`` for ``mode``."""
    main, sub = PX4_MODES[mode]
    return (main << 16) | (sub << 24)


def mode_from_px4(custom_mode: int) -> Mode | None:
    """The mode for a PX4 ``custom_mode``, or None if we have no such mode."""
    main = (int(custom_mode) >> 16) & 0xFF
    sub = (int(custom_mode) >> 24) & 0xFF
    return mode_from_px4_main_sub(main, sub)


def mode_from_px4_main_sub(main: int, sub: int) -> Mode | None:
    """The mode for PX4 main/sub mode numbers (as DO_SET_MODE param2/param3 carry them)."""
    if main == _PX4_STABILIZED[0]:  # PX4 ignores the sub mode outside AUTO
        return Mode.MANUAL
    if (main, sub) == _PX4_AUTO_READY:
        return Mode.LOITER
    for mode, pair in PX4_MODES.items():
        if pair == (main, sub):
            return mode
    for mode, pair in PX4_MODES.items():
        if pair[1] == 0 and pair[0] == main and main != 4:
            return mode
    return None


class Result(enum.IntEnum):
    """MAV_RESULT values, so the MAVLink layer passes them straight through."""

    ACCEPTED = 0
    TEMPORARILY_REJECTED = 1
    DENIED = 2
    UNSUPPORTED = 3
    FAILED = 4


@dataclass(frozen=True)
class Outcome:
    result: Result
    reason: str | None = None

    @property
    def ok(self) -> bool:
        return self.result == Result.ACCEPTED


ACCEPTED = Outcome(Result.ACCEPTED)


class LandedState(enum.IntEnum):
    """MAV_LANDED_STATE values."""

    UNDEFINED = 0
    ON_GROUND = 1
    IN_AIR = 2
    TAKEOFF = 3
    LANDING = 4


@dataclass(frozen=True)
class ModeConfig:
    """Parameters of the mode machine (PX4 names in comments)."""

    takeoff_altitude_m: float = 2.5  # MIS_TAKEOFF_ALT
    cruise_speed_m_s: float = 2.0  # MPC_XY_CRUISE
    climb_speed_m_s: float = 3.0  # MPC_Z_VEL_MAX_UP (PX4's default)
    takeoff_speed_m_s: float = 1.5  # MPC_TKO_SPEED (PX4's default): the take-off's climb
    descent_speed_m_s: float = 1.5  # MPC_Z_VEL_MAX_DN (PX4's default)
    land_speed_m_s: float = 0.5  # MPC_LAND_SPEED
    rtl_altitude_m: float = 5.0  # RTL_RETURN_ALT
    manual_tilt_max_rad: float = math.radians(30.0)  # MPC_MAN_TILT_MAX
    altitude_tilt_max_rad: float = math.inf  # ALTCTL: tilt that keeps the height sensor's echo (sticks.range_tilt_max_rad)
    manual_yaw_rate_max_rad_s: float = math.radians(90.0)  # MPC_MAN_Y_MAX
    manual_speed_max_m_s: float = 3.0  # MPC_VEL_MANUAL
    acceptance_radius_m: float = 0.3  # NAV_ACC_RAD
    altitude_acceptance_m: float = 0.15
    disarm_after_land_s: float = 2.0  # COM_DISARM_LAND
    disarm_preflight_s: float = 10.0  # COM_DISARM_PRFLT
    offboard_timeout_s: float = 0.5  # COM_OF_LOSS_T
    offboard_loss_action: int = 5  # COM_OBL_RC_ACT: 0 position, 1 altitude, 3 return, 4 land, 5 hold (PX4 numbers)
    rc_timeout_s: float = 0.5  # COM_RC_LOSS_T
    arm_max_tilt_rad: float = math.radians(10.0)
    geofence_radius_m: float = 0.0  # GF_MAX_HOR_DIST (0 = off, PX4's default)
    geofence_altitude_m: float = 0.0  # GF_MAX_VER_DIST (0 = off, PX4's default)
    follow: FollowConfig = FollowConfig()  # FLW_TGT_*


@dataclass(frozen=True)
class Sticks:
    """RC sticks, normalised: roll, pitch, yaw in [-1, 1], throttle in [0, 1] (0.5 = hover)."""

    roll: float = 0.0
    pitch: float = 0.0
    yaw: float = 0.0
    throttle: float = 0.5


@dataclass(frozen=True)
class OffboardTarget:
    """A setpoint from the offboard stream, K0 (None fields: not given)."""

    position_m: tuple[float, float, float] | None = None
    velocity_m_s: tuple[float, float, float] | None = None
    yaw_rad: float | None = None
    attitude: tuple[float, float, float] | None = None  # roll, pitch, yaw (rad) for attitude targets
    thrust_n: float | None = None
    yaw_rate_rad_s: float | None = None  # K0 (counter-clockwise from above), when no yaw is given


@dataclass(frozen=True)
class MissionStep:
    """One navigation step of a mission, in K0 metres (None: keep the current)."""

    seq: int
    kind: str  # "takeoff", "waypoint", "loiter_time", "land", "rtl", "speed"; "home", "land_start": markers
    target_m: tuple[float | None, float | None, float | None] = (None, None, None)
    hold_s: float = 0.0
    acceptance_radius_m: float | None = None
    speed_m_s: float | None = None
    yaw_rad: float | None = None


@dataclass
class Estimate:
    """What the mode machine needs of the state estimate (K0, SI)."""

    position_m: np.ndarray
    velocity_m_s: np.ndarray
    euler_rad: np.ndarray
    position_valid: bool  # horizontal position estimate valid (a position sensor with recent fixes, small error)
    altitude_valid: bool = True


@dataclass
class _Carrot:
    position: np.ndarray
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))


_LAND_NEAR_M = 0.08  # landed: CG within this of its resting height...
_LAND_VZ_M_S = 0.25  # ...moving vertically slower than this...
_LAND_THRUST = 0.9  # ...with the collective below this fraction of hover...
_LAND_TIME_S = 0.5  # ...for this long
_LAND_STILL_S = 2.0  # in LAND, low and still this long is landed even without low thrust
_AIRBORNE_M = 0.15  # lifted off: CG this far above its resting height
_CLIMB_WANTED_M = 0.1  # a setpoint this far above the resting height asks to climb
_STICK_TAKEOFF = 0.6  # throttle stick above this lifts off (ALTCTL, POSCTL, MANUAL)
_BELOW_GROUND_M = 0.5  # landing aims this far below the resting height: touch down for sure
_OFFBOARD_SPEED_MAX_M_S = 20.0  # velocity-only offboard setpoints are clipped to this
_FENCE_MARGIN_M = 0.5  # RTL returns at least this far below the geofence's ceiling
#: COM_OBL_RC_ACT values this mode machine flies (PX4's 2 manual, 6 terminate, 7 disarm are not offered).
OFFBOARD_LOSS_ACTIONS = {0: "position", 1: "altitude", 3: "return", 4: "land", 5: "hold"}


def _finite(v) -> bool:
    """A finite number, or a sequence of finite numbers (cheap: called every sample)."""
    if v is None:
        return False
    if isinstance(v, np.ndarray):
        v = v.tolist()  # Python floats: several times cheaper to test than numpy scalars
    try:
        for x in v:
            if not math.isfinite(x):
                return False
        return True
    except TypeError:
        return math.isfinite(v)


def _coord(v: float | None, default: float) -> float:
    """``v`` unless it is None or not finite (mission coordinates: keep the current)."""
    return default if v is None or not math.isfinite(v) else float(v)


class ModeMachine:
    """Arming, flight modes and their setpoints.

    Parameters
    ----------
    config : ModeConfig
    position_sensor : bool
        Whether the vehicle has a horizontal position estimate (POSCTL,
        OFFBOARD, MISSION and RTL need one).
    ground_z_m : float
        Height of the CG above the ground when resting, m.
    hover_thrust_n : float
        Collective thrust that holds hover (manual mode's mid-stick).
    """

    def __init__(self, config: ModeConfig, position_sensor: bool, ground_z_m: float, hover_thrust_n: float):
        self.config = config
        self.position_sensor = position_sensor
        self.ground_z_m = ground_z_m
        self.hover_thrust_n = hover_thrust_n
        self.armed = False
        self.mode = Mode.POSCTL if position_sensor else Mode.ALTCTL
        self.landed_state = LandedState.ON_GROUND
        self.home_m = np.array([0.0, 0.0, ground_z_m])
        self.events: list[tuple[str, str]] = []  # (severity, text) for STATUSTEXT
        self.mission: tuple[MissionStep, ...] = ()
        self.mission_index = 0
        self.reached: list[int] = []  # mission seqs reached since last drained
        self._mission_running = False
        self._implicit_takeoff = False  # mission started on the ground: climbing before the current step
        self._hold_until: float | None = None
        self._carrot: _Carrot | None = None
        self._carrot_valid = False  # the carrot is what was flown last sample (continuous)
        self._goal: np.ndarray | None = None
        self._descending = False  # landing: vertical carrot speed is the land speed
        self._cruise_override: float | None = None  # DO_CHANGE_SPEED (until disarm or a new mission)
        self._yaw_sp = 0.0
        self._setpoint_key: tuple | None = None  # what _setpoint was built from
        self._setpoint: Setpoint | None = None
        self._rtl_phase = ""
        self._sticks: Sticks | None = None
        self._sticks_time = -math.inf
        self._offboard: OffboardTarget | None = None
        self._offboard_time = -math.inf
        self.offboard_lost = False  # the offboard stream stopped while flying OFFBOARD (until re-entered/disarmed)
        self.rc_lost = False  # RC override timed out while armed (until sticks come back or disarm)
        self._ground_since: float | None = None
        self._low_since: float | None = None  # low and still (LAND mode's thrust-free landing criterion)
        self._landed_at: float | None = None  # landing detected (since arming), for COM_DISARM_LAND
        self._armed_at: float | None = None
        self._now = 0.0
        self._last_update: float | None = None
        self._last_estimate: Estimate | None = None
        self.needs_controller_reset = False
        self.fence_zones: tuple[Zone, ...] = ()  # the uploaded fence plan (autopilot.flight.fence)
        self.rally_points_m: tuple[tuple[float, float, float], ...] = ()  # the uploaded rally points, K0
        self.orbit: Orbit | None = None  # the orbit being flown (Mode.ORBIT)
        self.target = TargetTracker()  # the follow target (FOLLOW_TARGET reports)
        self._rtl_target = self.home_m.copy()

    # ------------------------------------------------------------ helpers
    def _say(self, text: str, severity: str = "INFO") -> None:
        self.events.append((severity, text))

    def drain_events(self) -> list[tuple[str, str]]:
        out, self.events = self.events, []
        return out

    def drain_reached(self) -> list[int]:
        out, self.reached = self.reached, []
        return out

    @property
    def flying(self) -> bool:
        return self.armed and self.landed_state != LandedState.ON_GROUND

    @property
    def sticks_active(self) -> bool:
        return self._sticks is not None and self._now - self._sticks_time <= self.config.rc_timeout_s

    @property
    def offboard_active(self) -> bool:
        return self._offboard is not None and self._now - self._offboard_time <= self.config.offboard_timeout_s

    @property
    def cruise_speed_m_s(self) -> float:
        """Horizontal speed of automatic moves: DO_CHANGE_SPEED's, else MPC_XY_CRUISE."""
        return self._cruise_override if self._cruise_override is not None else self.config.cruise_speed_m_s

    def estimated_position(self) -> np.ndarray:
        """The last estimated position (K0, m); home before the first tick."""
        if self._last_estimate is None:
            return self.home_m.copy()
        return np.asarray(self._last_estimate.position_m, dtype=float).copy()

    def estimated_yaw(self) -> float:
        """The last estimated yaw (K0, rad)."""
        return 0.0 if self._last_estimate is None else float(self._last_estimate.euler_rad[2])

    def _ref(self) -> np.ndarray:
        """Where the vehicle is meant to be: the carrot when it is being flown, else the estimate."""
        if self._carrot_valid and self._carrot is not None:
            return self._carrot.position.copy()
        return self.estimated_position()

    def _reset_carrot(self, p) -> None:
        """Put the carrot (and the goal) at ``p``, heading where the vehicle heads."""
        self._carrot = _Carrot(np.array(p, dtype=float))
        self._carrot_valid = True
        self._set_goal(self._carrot.position.copy())
        if self._last_estimate is not None:
            self._yaw_sp = float(self._last_estimate.euler_rad[2])

    def _ensure_carrot(self) -> None:
        if not self._carrot_valid or self._carrot is None:
            self._reset_carrot(self.estimated_position())

    def _set_goal(self, goal, descending: bool = False) -> None:
        self._goal = np.array(goal, dtype=float)
        self._descending = descending

    def _hold_here(self) -> None:
        """Hold: stop the carrot where it is (or, not flying, put it on the ground)."""
        if not self.flying:
            p = self.estimated_position()
            self._reset_carrot([p[0], p[1], self.ground_z_m])
            return
        self._ensure_carrot()
        self._set_goal(self._carrot.position.copy())
        self._carrot.velocity = np.zeros(3)

    @property
    def position_estimate_valid(self) -> bool:
        """A position sensor is fitted and the last estimate's horizontal position is valid (PX4's ``xy_valid``)."""
        return self.position_sensor and (self._last_estimate is None or bool(self._last_estimate.position_valid))

    def _check_position(self, what: str) -> Outcome | None:
        if not self.position_sensor:
            return Outcome(Result.DENIED, f"{what} needs a position sensor (start with --position-sensor)")
        return None

    @property
    def fence(self) -> Geofence:
        """The geofence: GF_MAX_HOR_DIST / GF_MAX_VER_DIST and the uploaded fence plan."""
        c = self.config
        return Geofence(c.geofence_radius_m, c.geofence_altitude_m, self.fence_zones)

    def inside_fence(self, goal) -> bool:
        """Whether ``goal`` (K0, m) lies inside the geofence."""
        return self.fence.contains(goal, self.home_m, self.ground_z_m)

    def fence_violation(self, position_m) -> str | None:
        """Why the vehicle at ``position_m`` is outside the fence (horizontally only with a position sensor)."""
        return self.fence.violation(position_m, self.home_m, self.ground_z_m, horizontal=self.position_sensor)

    # ------------------------------------------------------------ commands
    def arm(self, preflight_problems: list[str], force: bool = False) -> Outcome:
        """Arm. ``preflight_problems`` are the failed pre-arm checks (ignored when forced)."""
        if self.armed:
            return ACCEPTED
        if preflight_problems and not force:
            return Outcome(Result.DENIED, "Arming denied: " + "; ".join(preflight_problems))
        if self.landed_state != LandedState.ON_GROUND and not force:
            return Outcome(Result.DENIED, "Arming denied: not landed")
        if self.mode in NEEDS_STICKS and not self.sticks_active and not force:
            return Outcome(Result.DENIED, "Arming denied: manual mode needs RC input")
        if self.mode in NEEDS_POSITION and not self.position_estimate_valid and not force:
            return Outcome(Result.DENIED, f"Arming denied: {self.mode.value} needs a valid position estimate")
        if self._last_estimate is not None and not force:
            roll, pitch = float(self._last_estimate.euler_rad[0]), float(self._last_estimate.euler_rad[1])
            tilt = math.acos(max(-1.0, min(1.0, math.cos(roll) * math.cos(pitch))))
            if tilt > self.config.arm_max_tilt_rad:
                return Outcome(Result.DENIED, f"Arming denied: tilted {math.degrees(tilt):.0f} deg "
                                              f"(max {math.degrees(self.config.arm_max_tilt_rad):.0f})")  # fmt: skip
        self.armed = True
        self._armed_at = self._now if self._last_update is not None else None
        self._landed_at = None
        self._ground_since = None
        self._cruise_override = None
        p = self.estimated_position()
        self.home_m = np.array([p[0], p[1], self.ground_z_m])
        self._carrot_valid = False
        self._hold_here()
        self.needs_controller_reset = True
        self._say("Armed")
        return ACCEPTED

    def disarm(self, force: bool = False) -> Outcome:
        if not self.armed:
            return ACCEPTED
        in_air = self.flying
        if in_air and not force:
            return Outcome(Result.DENIED, "Disarming denied: flying (land first, or force)")
        self.armed = False
        self.offboard_lost = self.rc_lost = False
        self._ground_since = None
        self._carrot_valid = False
        if in_air:
            # falling: ON_GROUND once the estimate rests on the ground (see update)
            self.landed_state = LandedState.IN_AIR
            self._say("Disarmed in flight", "WARNING")
        else:
            self._say("Disarmed")
        return ACCEPTED

    def takeoff(self, altitude_m: float | None = None) -> Outcome:
        """Take off to ``altitude_m`` above home (None/NaN: MIS_TAKEOFF_ALT)."""
        c = self.config
        alt = c.takeoff_altitude_m if altitude_m is None or not math.isfinite(altitude_m) else altitude_m
        if not (0.3 <= alt <= (c.geofence_altitude_m or math.inf)):
            return Outcome(Result.DENIED, f"Takeoff denied: altitude {alt:.2f} m outside [0.3, fence]")
        if not self.armed:
            return Outcome(Result.DENIED, "Takeoff denied: not armed")
        if self.mode == Mode.TAKEOFF and self.landed_state == LandedState.TAKEOFF:
            return ACCEPTED  # a client re-sending the command while climbing
        if self.flying:
            return Outcome(Result.TEMPORARILY_REJECTED, "Takeoff rejected: already flying")
        p = self.estimated_position()
        self._reset_carrot([p[0], p[1], self.ground_z_m])
        self._set_goal([p[0], p[1], self.home_m[2] + alt])
        self.needs_controller_reset = True
        self._enter(Mode.TAKEOFF)
        self.landed_state = LandedState.TAKEOFF
        return ACCEPTED

    def land(self) -> Outcome:
        if not self.armed:
            return Outcome(Result.DENIED, "Land denied: not armed")
        if self.mode == Mode.LAND:
            return ACCEPTED
        self._enter(Mode.LAND)
        self._start_land()
        return ACCEPTED

    def _start_land(self) -> None:
        """Descend from where the carrot is (the mode is the caller's: LAND, RTL or MISSION)."""
        self._ensure_carrot()
        p = self._carrot.position
        self._set_goal([p[0], p[1], self.ground_z_m - _BELOW_GROUND_M], descending=True)
        if self.flying:
            self.landed_state = LandedState.LANDING

    def return_to_launch(self) -> Outcome:
        if (refusal := self._check_position("Return to launch")) is not None:
            return refusal
        if not self.flying:
            return Outcome(Result.DENIED, "RTL denied: not flying")
        if self.mode == Mode.RTL:
            return ACCEPTED
        self._enter(Mode.RTL)
        self._start_rtl()
        return ACCEPTED

    def _start_rtl(self) -> None:
        """Climb (never above the geofence's ceiling: descend below it first), return, land."""
        self._ensure_carrot()
        p = self._carrot.position
        c = self.config
        self._rtl_phase = "climb"
        self._rtl_target = np.array(rtl_destination(p, self.home_m, self.rally_points_m), dtype=float)
        if not np.array_equal(self._rtl_target, self.home_m):
            self._say("RTL: landing at the nearest rally point")
        alt = max(p[2], self.home_m[2] + c.rtl_altitude_m)
        if c.geofence_altitude_m > 0:
            alt = max(min(alt, self.ground_z_m + c.geofence_altitude_m - _FENCE_MARGIN_M), self.home_m[2] + 0.3)
        self._set_goal([p[0], p[1], alt])

    def hold(self) -> Outcome:
        if not self.flying:
            return Outcome(Result.DENIED, "Hold denied: not flying")
        self._enter(Mode.LOITER)
        self._hold_here()
        return ACCEPTED

    def set_mode(self, mode: Mode) -> Outcome:
        """Switch to ``mode`` (DO_SET_MODE / SET_MODE)."""
        if mode == self.mode and mode != Mode.MISSION:  # MISSION again: (re)start a finished mission
            return ACCEPTED
        if mode in NEEDS_POSITION and (refusal := self._check_position(f"{mode.value} mode")) is not None:
            return refusal
        if mode == Mode.TAKEOFF:
            return self.takeoff()
        if mode == Mode.LAND:
            return self.land() if self.armed else self._set_simple(mode)
        if mode == Mode.RTL:
            return self.return_to_launch()
        if mode == Mode.LOITER:
            return self.hold() if self.flying else self._set_simple(mode)
        if mode == Mode.MISSION:
            return self.start_mission()
        if mode == Mode.ORBIT:
            return Outcome(Result.DENIED, "Orbit mode: start it with MAV_CMD_DO_ORBIT")
        if mode == Mode.FOLLOW:
            if not self.flying:
                return Outcome(Result.DENIED, "Follow target denied: not flying")
            self._enter(Mode.FOLLOW)
            self._hold_here()  # until the target is heard
            return ACCEPTED
        if mode == Mode.OFFBOARD:
            if not self.offboard_active:
                return Outcome(Result.DENIED, "Offboard denied: no setpoint stream (send setpoints first)")
            if self.flying:
                self._ensure_carrot()
            self._enter(Mode.OFFBOARD)
            self.offboard_lost = False
            return ACCEPTED
        if mode == Mode.MANUAL and self.armed and not self.sticks_active:
            return Outcome(Result.DENIED, "Manual mode denied: no RC input")
        # ALTCTL, POSCTL, MANUAL: hold where we are
        self._enter(mode)
        self._hold_here()
        return ACCEPTED

    def _set_simple(self, mode: Mode) -> Outcome:
        self._enter(mode)
        return ACCEPTED

    def _enter(self, mode: Mode) -> None:
        if mode != self.mode:
            self._say(f"Mode {self.mode.value} -> {mode.value}")
            if self.landed_state == LandedState.LANDING:
                self.landed_state = LandedState.IN_AIR  # a landing given up (a new landing says LANDING again)
            self._rtl_phase = ""
            self._implicit_takeoff = False
        self.mode = mode

    def reposition(self, x_m: float | None, y_m: float | None, z_m: float | None, yaw_rad: float | None) -> Outcome:
        """Fly to a point (K0; None keeps the current coordinate), then hold there."""
        if (x_m is not None or y_m is not None) and (refusal := self._check_position("Reposition")) is not None:
            return refusal
        if not self.flying:
            return Outcome(Result.DENIED, "Reposition denied: not flying")
        here = self._ref()
        goal = np.array([here[i] if v is None else v for i, v in enumerate((x_m, y_m, z_m))], dtype=float)
        if not np.all(np.isfinite(goal)) or (yaw_rad is not None and not math.isfinite(yaw_rad)):
            return Outcome(Result.DENIED, "Reposition denied: non-finite target")
        if goal[2] < self.ground_z_m + 0.2:
            return Outcome(Result.DENIED, "Reposition denied: target below 0.2 m (use land)")
        if not self.inside_fence(goal):
            return Outcome(Result.DENIED, "Reposition denied: target outside the geofence")
        self._enter(Mode.LOITER)
        self._ensure_carrot()
        self._set_goal(goal)
        if yaw_rad is not None:
            self._yaw_sp = float(yaw_rad)
        return ACCEPTED

    def start_orbit(self, spec: OrbitSpec) -> Outcome:
        """DO_ORBIT: fly to the circle, then round it (autopilot.flight.orbit)."""
        if (refusal := self._check_position("Orbit")) is not None:
            return refusal
        if not self.flying:
            return Outcome(Result.DENIED, "Orbit denied: not flying")
        if (why := spec.check()) is not None:
            return Outcome(Result.DENIED, f"Orbit denied: {why}")
        if spec.z_m < self.ground_z_m + 0.5:
            return Outcome(Result.DENIED, "Orbit denied: altitude below 0.5 m")
        for k in range(8):  # the circle's compass points inside the fence
            a = k * math.pi / 4
            p = (spec.centre_m[0] + spec.radius_m * math.cos(a), spec.centre_m[1] + spec.radius_m * math.sin(a), spec.z_m)
            if not self.inside_fence(p):
                return Outcome(Result.DENIED, "Orbit denied: the circle leaves the geofence")
        self._ensure_carrot()
        self.orbit = Orbit(spec, self._carrot.position, self._yaw_sp)
        self._enter(Mode.ORBIT)
        self._set_goal(self.orbit.point())
        return ACCEPTED

    def _orbit_tick(self, pos: np.ndarray, dt: float) -> None:
        """Approach (the carrot flies to the circle), then the carrot runs round it."""
        o = self.orbit
        if not o.circling:
            if self._arrived(pos, max(0.1 * o.spec.radius_m, self.config.acceptance_radius_m)):
                o.circling = True
                self._say("Orbit: on the circle")
            return
        p, v = o.advance(dt)
        self._carrot.position, self._carrot.velocity = p, v
        self._set_goal(p)
        self._yaw_sp = o.yaw(p, v, self._yaw_sp)

    def change_speed(self, speed_m_s: float) -> Outcome:
        """DO_CHANGE_SPEED: the horizontal speed of automatic moves until disarm or a new mission."""
        if not (math.isfinite(speed_m_s) and 0.05 <= speed_m_s <= 15.0):
            return Outcome(Result.DENIED, f"Speed {speed_m_s} m/s outside [0.05, 15]")
        self._cruise_override = float(speed_m_s)
        return ACCEPTED

    def set_mission(self, steps: tuple[MissionStep, ...]) -> None:
        """A new mission (already validated and converted to K0)."""
        self.mission = tuple(steps)
        self.mission_index = 0
        self._mission_running = False
        self._cruise_override = None
        if self.mode == Mode.MISSION:
            if self.flying:
                self.hold()
            else:
                self._enter(Mode.LOITER)

    def set_mission_current(self, index: int) -> None:
        """Make step ``index`` (an index into :attr:`mission`) the current one."""
        self.mission_index = max(0, min(int(index), len(self.mission)))
        if self.mode == Mode.MISSION:
            self._begin_step()

    def start_mission(self) -> Outcome:
        if (refusal := self._mission_refusal()) is not None:
            return refusal
        if self.mode == Mode.MISSION and self._mission_running:
            return ACCEPTED
        if self.mission_index >= len(self.mission):
            self.mission_index = 0
        self._enter(Mode.MISSION)
        self._mission_running = True
        self._begin_step()
        return ACCEPTED

    def start_mission_at(self, index: int) -> Outcome:
        """Fly the mission from step ``index`` now, running or not (DO_LAND_START's jump, as PX4's navigator)."""
        if (refusal := self._mission_refusal()) is not None:
            return refusal
        self.mission_index = max(0, min(int(index), len(self.mission)))
        if self.mode != Mode.MISSION:
            self._enter(Mode.MISSION)
        self._mission_running = True
        self._begin_step()
        return ACCEPTED

    def _mission_refusal(self) -> Outcome | None:
        if (refusal := self._check_position("Mission")) is not None:
            return refusal
        if not self.mission:
            return Outcome(Result.DENIED, "Mission denied: no mission uploaded")
        if not self.armed:
            return Outcome(Result.DENIED, "Mission denied: not armed")
        return None

    def sticks(self, sticks: Sticks | None, now_s: float) -> None:
        """RC input (None releases the sticks). Out-of-range values are clipped, non-finite ones centred."""
        if sticks is not None:

            def clip(v: float, lo: float, hi: float, centre: float) -> float:
                return min(max(float(v), lo), hi) if math.isfinite(v) else centre

            sticks = Sticks(roll=clip(sticks.roll, -1.0, 1.0, 0.0), pitch=clip(sticks.pitch, -1.0, 1.0, 0.0),
                            yaw=clip(sticks.yaw, -1.0, 1.0, 0.0), throttle=clip(sticks.throttle, 0.0, 1.0, 0.5))  # fmt: skip
        self._sticks = sticks
        self._sticks_time = now_s if sticks is not None else -math.inf
        if sticks is not None:
            self.rc_lost = False

    def offboard_setpoint(self, target: OffboardTarget, now_s: float) -> None:
        """A setpoint of the offboard stream (fields with a non-finite value are taken as not given)."""

        def ok(v):
            return v if _finite(v) else None

        thrust = ok(target.thrust_n)
        self._offboard = OffboardTarget(
            position_m=ok(target.position_m),
            velocity_m_s=ok(target.velocity_m_s),
            yaw_rad=ok(target.yaw_rad),
            attitude=ok(target.attitude),
            thrust_n=None if thrust is None else max(float(thrust), 0.0),
            yaw_rate_rad_s=ok(target.yaw_rate_rad_s),
        )
        self._offboard_time = now_s

    # ------------------------------------------------------------ mission steps
    def _begin_step(self) -> None:
        self._hold_until = None
        self._rtl_phase = ""
        self._implicit_takeoff = False
        if self.landed_state == LandedState.LANDING:
            self.landed_state = LandedState.IN_AIR  # a land step left (set_mission_current)
        if self.flying:
            self._ensure_carrot()
        while self.mission_index < len(self.mission) and self._skip_step(self.mission[self.mission_index]):
            self.reached.append(self.mission[self.mission_index].seq)
            self.mission_index += 1
        if self.mission_index >= len(self.mission):
            self._mission_running = False
            self._say("Mission finished")
            if self.flying:
                self.hold()
            return
        step = self.mission[self.mission_index]
        c = self.config
        if step.kind == "takeoff" or not self.flying:
            # a takeoff step, or a mission started on the ground: climb first (as PX4 does)
            if step.kind == "takeoff":
                alt = _coord(step.target_m[2], self.home_m[2] + c.takeoff_altitude_m)
            else:
                alt = max(self.home_m[2] + c.takeoff_altitude_m, _coord(step.target_m[2], -math.inf))
                self._implicit_takeoff = True
            if not self.flying:
                p = self.estimated_position()
                self._reset_carrot([p[0], p[1], self.ground_z_m])
                self.needs_controller_reset = True
                self.landed_state = LandedState.TAKEOFF
            here = self._ref()
            self._set_goal([here[0], here[1], alt])
        else:
            here = self._ref()
            if step.kind in ("waypoint", "loiter_time"):
                self._set_goal([_coord(v, here[i]) for i, v in enumerate(step.target_m)])
            elif step.kind == "land":
                self._set_goal([_coord(step.target_m[0], here[0]), _coord(step.target_m[1], here[1]), here[2]])
            elif step.kind == "rtl":
                self._start_rtl()
        if step.yaw_rad is not None and math.isfinite(step.yaw_rad):
            self._yaw_sp = float(step.yaw_rad)

    def _skip_step(self, step: MissionStep) -> bool:
        """Steps done as soon as they begin: speed changes, markers (home row, land start), land/RTL on the ground."""
        if step.kind == "speed":
            if step.speed_m_s is not None:
                self.change_speed(step.speed_m_s)  # out of range (e.g. -1, "no change"): ignored
            return True
        if step.kind in ("land", "rtl"):
            return not self.flying
        return step.kind not in ("takeoff", "waypoint", "loiter_time")

    def _mission_tick(self, est: Estimate) -> None:
        if not self._mission_running or self.mission_index >= len(self.mission):
            return
        step = self.mission[self.mission_index]
        pos = np.asarray(est.position_m, dtype=float)
        # a takeoff (or RTL's climb) is judged by altitude alone, as PX4 does
        climbing = (
            step.kind == "takeoff" or self._implicit_takeoff or (step.kind == "rtl" and self._rtl_phase == "climb")
        )
        arrived = self._arrived(pos, step.acceptance_radius_m, horizontal=not climbing)
        if self._implicit_takeoff:
            if arrived:
                self._implicit_takeoff = False
                if self.landed_state == LandedState.TAKEOFF:
                    self.landed_state = LandedState.IN_AIR
                self._begin_step()  # now the step itself
            return
        if step.kind == "land":
            if arrived and self._rtl_phase != "descend":
                self._rtl_phase = "descend"
                self._start_land()
            elif self.landed_state == LandedState.ON_GROUND and self._rtl_phase == "descend":
                self._advance(step)
            return
        if step.kind == "rtl":
            self._rtl_step(arrived)
            if self._rtl_phase == "done":
                self._advance(step)
            return
        if not arrived:
            return
        if step.kind == "takeoff":
            if self.landed_state == LandedState.TAKEOFF:
                self.landed_state = LandedState.IN_AIR
            self._advance(step)
        elif step.kind in ("waypoint", "loiter_time"):
            if self._hold_until is None:
                hold = step.hold_s if math.isfinite(step.hold_s) else 0.0
                self._hold_until = self._now + max(hold, 0.0)
            if self._now >= self._hold_until:
                self._advance(step)

    def _advance(self, step: MissionStep) -> None:
        self.reached.append(step.seq)
        self.mission_index += 1
        self._begin_step()

    def _arrived(self, pos: np.ndarray, radius: float | None, horizontal: bool = True) -> bool:
        """Carrot at the goal and the vehicle near it (``horizontal`` False: by altitude only, as takeoffs)."""
        if self._goal is None:
            return True
        r = radius if radius is not None and math.isfinite(radius) and radius > 0 else self.config.acceptance_radius_m
        d = self._goal - pos
        carrot_there = self._carrot is not None and bool(np.array_equal(self._carrot.position, self._goal))
        horizontal_ok = not horizontal or not self.position_sensor or math.hypot(d[0], d[1]) <= r
        return carrot_there and horizontal_ok and abs(d[2]) <= self.config.altitude_acceptance_m

    def _rtl_step(self, arrived: bool) -> None:
        """RTL's phases: climb, return (at altitude), descend, done (landed)."""
        if self._rtl_phase == "climb" and arrived:
            self._rtl_phase = "return"
            self._set_goal([self._rtl_target[0], self._rtl_target[1], self._goal[2]])
        elif self._rtl_phase == "return" and arrived:
            self._rtl_phase = "descend"
            self._start_land()
        elif self._rtl_phase == "descend" and self.landed_state == LandedState.ON_GROUND:
            self._rtl_phase = "done"

    # ------------------------------------------------------------ the tick
    def update(self, now_s: float, est: Estimate, thrust_cmd_n: float | None = None) -> Setpoint | None:
        """One control sample: the setpoint to fly, or None when the rotors should idle/stop.

        ``thrust_cmd_n`` is the collective thrust last commanded (landed detection;
        None: unknown, taken as low).  An estimate with non-finite numbers is
        ignored (the last finite one stands in).
        """
        dt = now_s - self._last_update if self._last_update is not None else 0.0
        self._last_update = now_s
        self._now = now_s
        if _finite(est.position_m) and _finite(est.velocity_m_s) and _finite(est.euler_rad):
            self._last_estimate = est
        elif self._last_estimate is not None:
            est = self._last_estimate
        else:
            est = Estimate(self.home_m.copy(), np.zeros(3), np.zeros(3), position_valid=False)
            self._last_estimate = est
        c = self.config
        if self._carrot is None:
            self._reset_carrot(self.estimated_position())
            self._carrot_valid = False
        if self._sticks is not None and now_s - self._sticks_time > c.rc_timeout_s:
            self._rc_timed_out()
        if not self.armed:
            self._ground_since = None
            self._carrot_valid = False
            self._landed_while_disarmed(est)
            return None
        if self._armed_at is None:
            self._armed_at = now_s
        # failsafes of the mode machine's own (the rest: autopilot.flight.failsafes)
        if self.mode == Mode.OFFBOARD and not self.offboard_active:
            self._offboard_lost()
        if self.mode == Mode.MANUAL and not self.sticks_active:
            self._say("RC lost in manual: holding altitude", "WARNING")
            self._enter(Mode.ALTCTL)
            self._hold_here()
        self._detect_landing(now_s, est, thrust_cmd_n)
        if self.landed_state == LandedState.ON_GROUND and self.mode == Mode.MISSION and self._mission_running:
            if self.mission_index < len(self.mission) and self.mission[self.mission_index].kind in ("land", "rtl"):
                self._mission_tick(est)  # a land (or RTL) step is reached on touchdown (the next may take off)
        if self.landed_state == LandedState.ON_GROUND:
            if self._landed_at is None:
                if c.disarm_preflight_s > 0 and now_s - self._armed_at > c.disarm_preflight_s:
                    self._auto_disarm("Disarmed: no takeoff within the pre-flight timeout")
            elif c.disarm_after_land_s > 0 and now_s - self._landed_at >= c.disarm_after_land_s:
                self._auto_disarm("Disarmed after landing")
            if not self.armed or self.mode != Mode.MANUAL:
                self._carrot_valid = False
                return None
        if self.mode == Mode.MANUAL:
            self._yaw_sp = float(est.euler_rad[2])  # leaving MANUAL holds the heading flown
            self._carrot_valid = False
            return self._manual_setpoint()
        if self.mode == Mode.OFFBOARD and self._offboard.attitude is not None:
            self._carrot_valid = False
            return self._offboard_attitude_setpoint()
        self._ensure_carrot()  # after MANUAL, attitude setpoints, lift-off from the ground
        pos = np.asarray(est.position_m, dtype=float)
        if self.mode in (Mode.ALTCTL, Mode.POSCTL) and self.sticks_active and dt > 0:
            self._stick_goal(dt)
        if self.mode == Mode.OFFBOARD:
            self._offboard_carrot(dt)
        if self.mode == Mode.ORBIT:
            self._orbit_tick(pos, dt)
        if self.mode == Mode.FOLLOW and not self.target.lost(now_s):
            goal, self._yaw_sp = follow_goal(self.target, c.follow, pos, self.home_m[2])
            if self.inside_fence(goal):
                self._set_goal(goal)
        if self.mode == Mode.TAKEOFF and self._arrived(pos, None, horizontal=False):
            self.landed_state = LandedState.IN_AIR
            self._say("Takeoff complete")
            self._enter(Mode.LOITER)  # holding the takeoff goal the carrot is at
        if self.mode == Mode.RTL:
            self._rtl_step(self._arrived(pos, None, horizontal=self._rtl_phase != "climb"))
        if self.mode == Mode.MISSION:
            self._mission_tick(est)
        if self.mode != Mode.OFFBOARD and not (self.mode == Mode.ORBIT and self.orbit.circling):
            self._move_carrot(dt)
        self._carrot_valid = True
        if self.mode == Mode.ALTCTL:
            return self._altctl_setpoint(est)
        return self._carrot_setpoint()

    def _rc_timed_out(self) -> None:
        """COM_RC_LOSS_T without RC override: the sticks are released (centred: altitude held)."""
        self._sticks = None
        self._sticks_time = -math.inf
        if not self.armed:
            return
        self.rc_lost = True
        if self.mode == Mode.MANUAL:
            self._say("RC lost in manual: holding altitude", "WARNING")
            self._enter(Mode.ALTCTL)
            self._hold_here()
        else:
            self._say(f"RC override lost for {self.config.rc_timeout_s:g} s: sticks released, altitude held",
                      "WARNING")  # fmt: skip

    def _offboard_lost(self) -> None:
        """COM_OF_LOSS_T without a setpoint in OFFBOARD: COM_OBL_RC_ACT (hold by default)."""
        action = OFFBOARD_LOSS_ACTIONS.get(self.config.offboard_loss_action, "hold")
        self.offboard_lost = True
        if action == "return" and not (self.position_sensor and self.flying):
            action = "land" if self.flying else "hold"
        if action == "position" and not self.position_sensor:
            action = "altitude"
        verb = {"land": "landing", "return": "returning", "hold": "holding"}.get(action, f"{action} hold")
        self._say(f"Offboard setpoints lost: {verb}", "WARNING")
        if action == "land":
            self.land()
        elif action == "return":
            self.return_to_launch()
        elif action in ("position", "altitude"):
            self._enter(Mode.POSCTL if action == "position" else Mode.ALTCTL)
            self._hold_here()
        else:
            self._enter(Mode.LOITER)
            self._hold_here()

    def _auto_disarm(self, text: str) -> None:
        self.armed = False
        self.offboard_lost = self.rc_lost = False
        self._ground_since = None
        self._carrot_valid = False
        self._mission_running = False
        self._say(text)

    def _landed_while_disarmed(self, est: Estimate) -> None:
        """Disarmed, the rotors are off: on the ground once the estimate rests there, in the air while it is high or falls."""
        z, vz = float(est.position_m[2]), float(est.velocity_m_s[2])
        if z > self.ground_z_m + 0.5 or abs(vz) > 0.5:
            self.landed_state = LandedState.IN_AIR
        elif z < self.ground_z_m + 0.3 and abs(vz) < _LAND_VZ_M_S:
            self.landed_state = LandedState.ON_GROUND

    def _commanded_thrust(self, thrust_cmd_n: float | None) -> float | None:
        if thrust_cmd_n is not None and math.isfinite(thrust_cmd_n):
            return thrust_cmd_n
        if self.mode == Mode.MANUAL and self._sticks is not None:
            return self._manual_thrust()
        if self.mode == Mode.OFFBOARD and self._offboard is not None and self._offboard.attitude is not None:
            return self._offboard.thrust_n if self._offboard.thrust_n is not None else self.hover_thrust_n
        return None

    def _wants_climb(self) -> bool:
        """Whether what is being flown asks to go up (or, on the ground, to lift off)."""
        g = self.ground_z_m
        s = self._sticks if self.sticks_active else None
        if self.mode == Mode.MANUAL:
            return s is not None and s.throttle > _STICK_TAKEOFF
        if self.mode in (Mode.ALTCTL, Mode.POSCTL) and s is not None and s.throttle > _STICK_TAKEOFF:
            return True
        if self.mode == Mode.OFFBOARD and self.offboard_active:
            t = self._offboard
            if t.attitude is not None:
                return (t.thrust_n if t.thrust_n is not None else self.hover_thrust_n) > self.hover_thrust_n
            if t.position_m is not None:
                return t.position_m[2] > g + _CLIMB_WANTED_M
            if t.velocity_m_s is not None and t.velocity_m_s[2] > 0.1:
                return True
        return (
            self.landed_state != LandedState.ON_GROUND
            and self._carrot_valid
            and self._carrot.position[2] > g + _CLIMB_WANTED_M
        )

    def _detect_landing(self, now_s: float, est: Estimate, thrust_cmd_n: float | None) -> None:
        """PX4's land detector, in every mode: low, still, low thrust, not asked to climb, for 0.5 s."""
        g = self.ground_z_m
        wants_climb = self._wants_climb()
        if self.landed_state == LandedState.ON_GROUND:
            self._ground_since = None
            lifted = self.mode == Mode.MANUAL and est.position_m[2] > g + _AIRBORNE_M
            if wants_climb or lifted:
                self.landed_state = LandedState.IN_AIR if lifted else LandedState.TAKEOFF
                self.needs_controller_reset = True
            return
        if (
            self.landed_state == LandedState.TAKEOFF
            and self.mode not in (Mode.TAKEOFF, Mode.MISSION)  # those finish their takeoff themselves
            and est.position_m[2] > g + _AIRBORNE_M
        ):
            self.landed_state = LandedState.IN_AIR
        low = est.position_m[2] < g + _LAND_NEAR_M and abs(est.velocity_m_s[2]) < _LAND_VZ_M_S
        thrust = self._commanded_thrust(thrust_cmd_n)
        weak = thrust is None or thrust < _LAND_THRUST * self.hover_thrust_n
        if low and not wants_climb:
            if self._low_since is None:
                self._low_since = now_s
        else:
            self._low_since = None
        if low and weak and not wants_climb:
            if self._ground_since is None:
                self._ground_since = now_s
        else:
            self._ground_since = None
        # landing, low and still for long: down, whatever the thrust (a controller fighting a failed attitude
        # estimate on the ground does not command low thrust)
        landed_still = (
            self.mode == Mode.LAND and self._low_since is not None and now_s - self._low_since >= _LAND_STILL_S
        )
        if (self._ground_since is not None and now_s - self._ground_since >= _LAND_TIME_S) or landed_still:
            self.landed_state = LandedState.ON_GROUND
            self._ground_since = self._low_since = None
            self._landed_at = now_s
            self._say("Landing detected")

    def _move_carrot(self, dt: float) -> None:
        """Toward the goal on a straight line, at most the cruise speed horizontally, climb (land) speed vertically."""
        carrot, goal = self._carrot, self._goal
        if goal is None or dt <= 0:
            return
        c = self.config
        d = goal - carrot.position
        dh, dv = math.hypot(d[0], d[1]), abs(d[2])
        vh = max(c.follow.max_speed_m_s if self.mode == Mode.FOLLOW else self.cruise_speed_m_s, 1e-3)
        climb = min(c.takeoff_speed_m_s, c.climb_speed_m_s) if self.mode == Mode.TAKEOFF else c.climb_speed_m_s
        vv = c.land_speed_m_s if self._descending else (climb if d[2] >= 0 else c.descent_speed_m_s)
        vv = max(vv, 1e-3)
        t_need = max(dh / vh, dv / vv)
        if t_need <= dt:
            carrot.position = goal.copy()
            carrot.velocity = np.zeros(3)
        else:
            carrot.velocity = d / t_need
            carrot.position = carrot.position + carrot.velocity * dt

    def _carrot_setpoint(self) -> Setpoint:
        mode = "position" if self.position_estimate_valid else "altitude"  # no valid position: level, altitude held
        key = (mode, tuple(self._carrot.position.tolist()), tuple(self._carrot.velocity.tolist()), self._yaw_sp)
        if key != self._setpoint_key:  # holding still, the same Setpoint serves (the controller caches its vector)
            self._setpoint_key = key
            self._setpoint = Setpoint(mode=mode, position_m=key[1], velocity_m_s=key[2], yaw_rad=float(self._yaw_sp))
        return self._setpoint

    def _stick_goal(self, dt: float) -> None:
        """ALTCTL/POSCTL: the sticks move the carrot (and goal): climb rate, POSCTL's velocity, yaw rate."""
        s, c = self._sticks, self.config
        old = self._carrot.position
        goal = old.copy()
        goal[2] = max(goal[2] + stick_map.climb_rate_m_s(s, c) * dt, min(old[2], self.ground_z_m - _BELOW_GROUND_M))
        if c.geofence_altitude_m > 0 and goal[2] > max(old[2], self.ground_z_m + c.geofence_altitude_m):
            goal[2] = old[2]  # not up through the fence
        if self.mode == Mode.POSCTL:
            vx, vy = stick_map.horizontal_velocity_m_s(s, self._yaw_sp, c)
            goal[0] += vx * dt
            goal[1] += vy * dt
            if c.geofence_radius_m > 0:
                r_new = math.hypot(goal[0] - self.home_m[0], goal[1] - self.home_m[1])
                r_old = math.hypot(old[0] - self.home_m[0], old[1] - self.home_m[1])
                if r_new > max(r_old, c.geofence_radius_m):
                    goal[0:2] = old[0:2]  # not out through the fence
        self._yaw_sp = _wrap(self._yaw_sp + stick_map.yaw_rate_rad_s(s, c) * dt)
        self._set_goal(goal)
        self._carrot.velocity = (goal - old) / dt
        self._carrot.position = goal.copy()

    def _altctl_setpoint(self, est: Estimate) -> Setpoint:
        """ALTCTL (PX4): the carrot's altitude and heading; roll and pitch from the sticks, horizontal position free."""
        self._carrot.position[0:2] = np.asarray(est.position_m[0:2], dtype=float)  # a later hold starts from here
        self._carrot.velocity[0:2] = 0.0
        roll, pitch = stick_map.tilt_rad(self._sticks, self.config, altitude_hold=True) if self.sticks_active else (0.0, 0.0)
        p, v = self._carrot.position, self._carrot.velocity
        return Setpoint(mode="altitude", position_m=(float(p[0]), float(p[1]), float(p[2])),
                        velocity_m_s=(0.0, 0.0, float(v[2])), yaw_rad=float(self._yaw_sp),
                        roll_rad=float(roll), pitch_rad=float(pitch))  # fmt: skip

    def _manual_thrust(self) -> float:
        return self.hover_thrust_n * 2.0 * min(max(self._sticks.throttle, 0.0), 1.0)

    def _manual_setpoint(self) -> Setpoint:
        s, c = self._sticks, self.config
        roll, pitch = stick_map.tilt_rad(s, c)  # stick forward = nose down = +theta (paper)
        return Setpoint(mode="attitude", roll_rad=roll, pitch_rad=pitch, yaw_rad=self._yaw_sp,
                        yaw_rate_rad_s=stick_map.yaw_rate_rad_s(s, c), thrust_n=self._manual_thrust())  # fmt: skip

    def _offboard_attitude_setpoint(self) -> Setpoint:
        t = self._offboard
        return Setpoint(mode="attitude", roll_rad=t.attitude[0], pitch_rad=t.attitude[1], yaw_rad=t.attitude[2],
                        thrust_n=t.thrust_n)  # fmt: skip

    def _offboard_carrot(self, dt: float) -> None:
        """Offboard position (and velocity) setpoints as given; velocity-only ones integrated into the carrot."""
        t, carrot = self._offboard, self._carrot
        if t.yaw_rad is not None:
            self._yaw_sp = float(t.yaw_rad)
        elif t.yaw_rate_rad_s is not None:
            self._yaw_sp = _wrap(self._yaw_sp + t.yaw_rate_rad_s * max(dt, 0.0))
        if t.position_m is not None:
            carrot.position = np.asarray(t.position_m, dtype=float).copy()
            carrot.velocity = np.asarray(t.velocity_m_s if t.velocity_m_s is not None else (0.0, 0.0, 0.0), dtype=float)
        elif t.velocity_m_s is not None:
            vel = np.asarray(t.velocity_m_s, dtype=float)
            speed = float(np.linalg.norm(vel))
            if speed > _OFFBOARD_SPEED_MAX_M_S:
                vel = vel * (_OFFBOARD_SPEED_MAX_M_S / speed)
            p = carrot.position + vel * max(dt, 0.0)
            floor = self.ground_z_m - _BELOW_GROUND_M
            if p[2] < floor:  # do not bury the carrot: climbing again starts at once
                p[2], vel = floor, np.array([vel[0], vel[1], 0.0])
            carrot.position, carrot.velocity = p, vel
        else:
            carrot.velocity = np.zeros(3)  # yaw only: hold where the carrot is
        self._set_goal(carrot.position.copy())


def _wrap(a: float) -> float:
    return math.remainder(a, 2 * math.pi)
