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
controllers see small errors even for a far goal.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np

from autopilot.control.interface import Setpoint


class Mode(enum.Enum):
    MANUAL = "MANUAL"  # sticks -> attitude and collective thrust (PX4: MANUAL/STABILIZED)
    ALTCTL = "ALTCTL"  # altitude hold, sticks tilt and climb
    POSCTL = "POSCTL"  # position hold, sticks move it (needs a position sensor)
    OFFBOARD = "OFFBOARD"  # setpoint stream from a ground station
    TAKEOFF = "TAKEOFF"
    LOITER = "LOITER"  # hold here ("hold" in MAVSDK)
    MISSION = "MISSION"
    RTL = "RTL"
    LAND = "LAND"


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
}
_PX4_STABILIZED = (7, 0)  # PX4's STABILIZED: treated as MANUAL (attitude + thrust)
_PX4_AUTO_READY = (4, 1)  # AUTO/READY: treated as LOITER

#: Modes that need a horizontal position estimate.
NEEDS_POSITION = frozenset({Mode.POSCTL, Mode.OFFBOARD, Mode.MISSION, Mode.RTL})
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
    if (main, sub) == _PX4_STABILIZED:
        return Mode.MANUAL
    if (main, sub) == _PX4_AUTO_READY:
        return Mode.LOITER
    for mode, pair in PX4_MODES.items():
        if pair == (main, sub) or (pair[1] == 0 and pair[0] == main and main != 4):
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
    climb_speed_m_s: float = 1.0  # MPC_Z_VEL_MAX_UP
    land_speed_m_s: float = 0.5  # MPC_LAND_SPEED
    rtl_altitude_m: float = 5.0  # RTL_RETURN_ALT
    manual_tilt_max_rad: float = math.radians(30.0)  # MPC_MAN_TILT_MAX
    manual_yaw_rate_max_rad_s: float = math.radians(90.0)  # MPC_MAN_Y_MAX
    manual_speed_max_m_s: float = 3.0  # MPC_VEL_MANUAL
    acceptance_radius_m: float = 0.3  # NAV_ACC_RAD
    altitude_acceptance_m: float = 0.15
    disarm_after_land_s: float = 2.0  # COM_DISARM_LAND
    disarm_preflight_s: float = 10.0  # COM_DISARM_PRFLT
    offboard_timeout_s: float = 0.5  # COM_OF_LOSS_T
    rc_timeout_s: float = 0.5  # COM_RC_LOSS_T
    arm_max_tilt_rad: float = math.radians(10.0)
    geofence_radius_m: float = 50.0  # GF_MAX_HOR_DIST (0 = off)
    geofence_altitude_m: float = 30.0  # GF_MAX_VER_DIST (0 = off)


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


@dataclass(frozen=True)
class MissionStep:
    """One navigation step of a mission, in K0 metres (None: keep the current)."""

    seq: int
    kind: str  # "takeoff", "waypoint", "loiter_time", "land", "rtl", "speed"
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
    position_valid: bool  # horizontal position observable (a position sensor)
    altitude_valid: bool = True


@dataclass
class _Carrot:
    position: np.ndarray
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))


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
        self._mission_started_at: float | None = None
        self._hold_until: float | None = None
        self._carrot: _Carrot | None = None
        self._goal: np.ndarray | None = None
        self._speed = config.cruise_speed_m_s
        self._yaw_sp = 0.0
        self._rtl_phase = ""
        self._sticks: Sticks | None = None
        self._sticks_time = -math.inf
        self._offboard: OffboardTarget | None = None
        self._offboard_time = -math.inf
        self._ground_since: float | None = None
        self._armed_at = 0.0
        self._now = 0.0
        self._last_estimate: Estimate | None = None
        self.needs_controller_reset = False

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

    def _est_position(self) -> np.ndarray:
        if self._last_estimate is None:
            return self.home_m.copy()
        return np.asarray(self._last_estimate.position_m, dtype=float).copy()

    def _hold_here(self) -> None:
        """Set the goal to where the vehicle is (or, not flying, to the ground)."""
        p = self._est_position()
        if self._carrot is None:
            self._carrot = _Carrot(p.copy())
        self._goal = p.copy() if self.flying else np.array([p[0], p[1], self.ground_z_m])
        self._carrot.position = self._goal.copy()
        self._carrot.velocity = np.zeros(3)

    def _check_position(self, what: str) -> Outcome | None:
        if not self.position_sensor:
            return Outcome(Result.DENIED, f"{what} needs a position sensor (start with --position-sensor)")
        return None

    def _inside_fence(self, goal) -> bool:
        c = self.config
        rel = np.asarray(goal, dtype=float) - self.home_m
        if c.geofence_radius_m > 0 and math.hypot(rel[0], rel[1]) > c.geofence_radius_m:
            return False
        return not (c.geofence_altitude_m > 0 and goal[2] - self.ground_z_m > c.geofence_altitude_m)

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
        self.armed = True
        self._armed_at = self._now
        p = self._est_position()
        self.home_m = np.array([p[0], p[1], self.ground_z_m])
        self._hold_here()
        self.needs_controller_reset = True
        self._say("Armed")
        return ACCEPTED

    def disarm(self, force: bool = False) -> Outcome:
        if not self.armed:
            return ACCEPTED
        if self.flying and not force:
            return Outcome(Result.DENIED, "Disarming denied: flying (land first, or force)")
        self.armed = False
        self.landed_state = LandedState.ON_GROUND if not self.flying else self.landed_state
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
        if self.mode == Mode.TAKEOFF:
            return ACCEPTED  # a client re-sending the command while climbing
        if self.flying:
            return Outcome(Result.TEMPORARILY_REJECTED, "Takeoff rejected: already flying")
        p = self._est_position()
        self._goal = np.array([p[0], p[1], self.home_m[2] + alt])
        self._carrot = _Carrot(np.array([p[0], p[1], self.ground_z_m]))
        self._speed = c.climb_speed_m_s
        self.needs_controller_reset = True
        self._enter(Mode.TAKEOFF)
        self.landed_state = LandedState.TAKEOFF
        return ACCEPTED

    def land(self) -> Outcome:
        if not self.armed:
            return Outcome(Result.DENIED, "Land denied: not armed")
        if self.mode == Mode.LAND:
            return ACCEPTED
        self._start_land()
        return ACCEPTED

    def _start_land(self) -> None:
        p = self._est_position()
        if self._carrot is None:
            self._carrot = _Carrot(p.copy())
        self._goal = np.array([p[0], p[1], self.ground_z_m - 0.5])  # aim below the ground: touch down for sure
        self._carrot.position = p.copy()
        self._speed = self.config.land_speed_m_s
        self._enter(Mode.LAND)
        if self.flying:
            self.landed_state = LandedState.LANDING

    def return_to_launch(self) -> Outcome:
        if (refusal := self._check_position("Return to launch")) is not None:
            return refusal
        if not self.flying:
            return Outcome(Result.DENIED, "RTL denied: not flying")
        if self.mode == Mode.RTL:
            return ACCEPTED
        p = self._est_position()
        self._rtl_phase = "climb"
        self._goal = np.array([p[0], p[1], max(p[2], self.home_m[2] + self.config.rtl_altitude_m)])
        self._speed = self.config.climb_speed_m_s
        self._enter(Mode.RTL)
        return ACCEPTED

    def hold(self) -> Outcome:
        if not self.flying:
            return Outcome(Result.DENIED, "Hold denied: not flying")
        self._hold_here()
        self._enter(Mode.LOITER)
        return ACCEPTED

    def set_mode(self, mode: Mode) -> Outcome:
        """Switch to ``mode`` (DO_SET_MODE / SET_MODE)."""
        if mode == self.mode:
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
        if mode == Mode.OFFBOARD:
            if not self.offboard_active:
                return Outcome(Result.DENIED, "Offboard denied: no setpoint stream (send setpoints first)")
            self._enter(Mode.OFFBOARD)
            return ACCEPTED
        if mode == Mode.MANUAL and self.armed and not self.sticks_active:
            return Outcome(Result.DENIED, "Manual mode denied: no RC input")
        # ALTCTL, POSCTL, MANUAL: hold where we are
        self._hold_here()
        return self._set_simple(mode)

    def _set_simple(self, mode: Mode) -> Outcome:
        self._enter(mode)
        return ACCEPTED

    def _enter(self, mode: Mode) -> None:
        if mode != self.mode:
            self._say(f"Mode {self.mode.value} -> {mode.value}")
        self.mode = mode

    def reposition(self, x_m: float | None, y_m: float | None, z_m: float | None, yaw_rad: float | None) -> Outcome:
        """Fly to a point (K0; None keeps the current coordinate), then hold there."""
        if (x_m is not None or y_m is not None) and (refusal := self._check_position("Reposition")) is not None:
            return refusal
        if not self.flying:
            return Outcome(Result.DENIED, "Reposition denied: not flying")
        here = self._est_position()
        goal = np.array([here[i] if v is None else v for i, v in enumerate((x_m, y_m, z_m))])
        if not np.all(np.isfinite(goal)) or (yaw_rad is not None and not math.isfinite(yaw_rad)):
            return Outcome(Result.DENIED, "Reposition denied: non-finite target")
        if goal[2] < self.ground_z_m + 0.2:
            return Outcome(Result.DENIED, "Reposition denied: target below 0.2 m (use land)")
        if not self._inside_fence(goal):
            return Outcome(Result.DENIED, "Reposition denied: target outside the geofence")
        if self._carrot is None:
            self._hold_here()
        self._goal = goal
        self._speed = self.config.cruise_speed_m_s
        if yaw_rad is not None:
            self._yaw_sp = yaw_rad
        self._enter(Mode.LOITER)
        return ACCEPTED

    def change_speed(self, speed_m_s: float) -> Outcome:
        if not (math.isfinite(speed_m_s) and 0.05 <= speed_m_s <= 15.0):
            return Outcome(Result.DENIED, f"Speed {speed_m_s} m/s outside [0.05, 15]")
        self._speed = speed_m_s
        self.config = _replace(self.config, cruise_speed_m_s=speed_m_s)
        return ACCEPTED

    def set_mission(self, steps: tuple[MissionStep, ...]) -> None:
        """A new mission (already validated and converted to K0)."""
        self.mission = tuple(steps)
        self.mission_index = 0
        if self.mode == Mode.MISSION:
            self.hold()

    def set_mission_current(self, index: int) -> None:
        self.mission_index = max(0, min(index, len(self.mission)))
        if self.mode == Mode.MISSION:
            self._begin_step()

    def start_mission(self) -> Outcome:
        if (refusal := self._check_position("Mission")) is not None:
            return refusal
        if not self.mission:
            return Outcome(Result.DENIED, "Mission denied: no mission uploaded")
        if not self.armed:
            return Outcome(Result.DENIED, "Mission denied: not armed")
        if self.mission_index >= len(self.mission):
            self.mission_index = 0
        if self.mode == Mode.MISSION:
            return ACCEPTED
        self._enter(Mode.MISSION)
        self._begin_step()
        return ACCEPTED

    def sticks(self, sticks: Sticks | None, now_s: float) -> None:
        """RC input (None releases the sticks)."""
        self._sticks = sticks
        self._sticks_time = now_s if sticks is not None else -math.inf

    def offboard_setpoint(self, target: OffboardTarget, now_s: float) -> None:
        self._offboard = target
        self._offboard_time = now_s

    # ------------------------------------------------------------ mission steps
    def _begin_step(self) -> None:
        self._hold_until = None
        if self.mission_index >= len(self.mission):
            self._say("Mission finished")
            self.hold() if self.flying else None
            return
        step = self.mission[self.mission_index]
        here = self._est_position()
        if step.kind == "speed":
            if step.speed_m_s:
                self.change_speed(step.speed_m_s)
            self.reached.append(step.seq)
            self.mission_index += 1
            self._begin_step()
            return
        if step.kind == "takeoff":
            alt = step.target_m[2] if step.target_m[2] is not None else self.home_m[2] + self.config.takeoff_altitude_m
            if not self.flying:
                self._carrot = _Carrot(np.array([here[0], here[1], self.ground_z_m]))
                self.needs_controller_reset = True
                self.landed_state = LandedState.TAKEOFF
            self._goal = np.array([here[0], here[1], alt])
            self._speed = self.config.climb_speed_m_s
        elif step.kind in ("waypoint", "loiter_time"):
            goal = np.array([here[i] if v is None else v for i, v in enumerate(step.target_m)])
            self._goal = goal
            self._speed = self.config.cruise_speed_m_s
        elif step.kind == "land":
            x, y = (step.target_m[0], step.target_m[1])
            self._goal = np.array([here[0] if x is None else x, here[1] if y is None else y, here[2]])
            self._speed = self.config.cruise_speed_m_s
        elif step.kind == "rtl":
            self._goal = np.array([here[0], here[1], max(here[2], self.home_m[2] + self.config.rtl_altitude_m)])
            self._rtl_phase = "climb"
            self._speed = self.config.climb_speed_m_s
        if step.yaw_rad is not None and math.isfinite(step.yaw_rad):
            self._yaw_sp = step.yaw_rad
        if self._carrot is None:
            self._carrot = _Carrot(here.copy())

    def _mission_tick(self, est: Estimate) -> None:
        if self.mission_index >= len(self.mission):
            return
        step = self.mission[self.mission_index]
        c = self.config
        pos = np.asarray(est.position_m, dtype=float)
        arrived = self._arrived(pos, step.acceptance_radius_m)
        if step.kind == "land":
            if self.mode == Mode.MISSION and arrived and self._rtl_phase != "descend":
                self._rtl_phase = "descend"
                self._start_land()
                self.mode = Mode.MISSION  # stay in mission while it lands
            if self.landed_state == LandedState.ON_GROUND and self._rtl_phase == "descend":
                self._rtl_phase = ""
                self._advance(step)
            return
        if step.kind == "rtl":
            self._rtl_step(pos, arrived, mission=True)
            if self.landed_state == LandedState.ON_GROUND and self._rtl_phase == "done":
                self._rtl_phase = ""
                self._advance(step)
            return
        if not arrived:
            return
        if step.kind == "takeoff":
            self.landed_state = LandedState.IN_AIR
            self._advance(step)
        elif step.kind in ("waypoint", "loiter_time"):
            if self._hold_until is None:
                hold = step.hold_s if math.isfinite(step.hold_s) else 0.0
                self._hold_until = self._now + max(hold, 0.0)
            if self._now >= self._hold_until:
                self._advance(step)
        _ = c

    def _advance(self, step: MissionStep) -> None:
        self.reached.append(step.seq)
        self.mission_index += 1
        self._begin_step()

    def _arrived(self, pos: np.ndarray, radius: float | None) -> bool:
        if self._goal is None:
            return True
        r = radius if radius is not None and math.isfinite(radius) and radius > 0 else self.config.acceptance_radius_m
        d = self._goal - pos
        carrot_there = self._carrot is not None and np.allclose(self._carrot.position, self._goal)
        horizontal_ok = math.hypot(d[0], d[1]) <= r or not self.position_sensor
        return carrot_there and horizontal_ok and abs(d[2]) <= self.config.altitude_acceptance_m

    def _rtl_step(self, pos, arrived, mission: bool = False) -> None:
        if self._rtl_phase == "climb" and arrived:
            self._rtl_phase = "return"
            self._goal = np.array([self.home_m[0], self.home_m[1], self._goal[2]])
            self._speed = self.config.cruise_speed_m_s
        elif self._rtl_phase == "return" and arrived:
            self._rtl_phase = "descend"
            self._start_land()
            self.mode = Mode.MISSION if mission else Mode.RTL
        elif self._rtl_phase == "descend" and self.landed_state == LandedState.ON_GROUND:
            self._rtl_phase = "done"

    # ------------------------------------------------------------ the tick
    def update(self, now_s: float, est: Estimate, thrust_cmd_n: float | None = None) -> Setpoint | None:
        """One control sample: the setpoint to fly, or None when the rotors should idle/stop.

        ``thrust_cmd_n`` is the collective thrust last commanded (landed detection).
        """
        dt = now_s - self._now if self._now else 0.0
        self._now = now_s
        self._last_estimate = est
        c = self.config
        if self._carrot is None:
            self._hold_here()
        if not self.armed:
            self._ground_since = None
            return None
        self._detect_landing(now_s, est, thrust_cmd_n)
        if not self.armed:
            return None
        if self.landed_state == LandedState.ON_GROUND and self.mode not in (Mode.MANUAL,):
            if now_s - self._armed_at > c.disarm_preflight_s and self.mode != Mode.TAKEOFF:
                self.armed = False
                self._say("Disarmed: no takeoff within the pre-flight timeout")
            return None
        # offboard stream lost: hold
        if self.mode == Mode.OFFBOARD and not self.offboard_active:
            self._say("Offboard setpoints lost: holding", "WARNING")
            self._hold_here()
            self._enter(Mode.LOITER)
        # RC lost in manual: altitude hold
        if self.mode == Mode.MANUAL and not self.sticks_active:
            self._say("RC lost in manual: holding altitude", "WARNING")
            self._hold_here()
            self._enter(Mode.ALTCTL)
        if self.mode == Mode.MANUAL:
            return self._manual_setpoint()
        if self.mode in (Mode.ALTCTL, Mode.POSCTL) and self.sticks_active:
            self._stick_goal(dt)
        if self.mode == Mode.OFFBOARD:
            return self._offboard_setpoint()
        if self.mode == Mode.TAKEOFF and self._arrived(np.asarray(est.position_m), None):
            self.landed_state = LandedState.IN_AIR
            self._say("Takeoff complete")
            self._hold_here()
            self._enter(Mode.LOITER)
        if self.mode == Mode.RTL:
            self._rtl_step(np.asarray(est.position_m), self._arrived(np.asarray(est.position_m), None))
        if self.mode == Mode.MISSION:
            self._mission_tick(est)
        if self.mode in (Mode.LOITER, Mode.ALTCTL, Mode.POSCTL) and self.landed_state == LandedState.TAKEOFF:
            self.landed_state = LandedState.IN_AIR
        self._move_carrot(dt)
        return self._carrot_setpoint()

    def _detect_landing(self, now_s: float, est: Estimate, thrust_cmd_n: float | None) -> None:
        c = self.config
        low = est.position_m[2] < self.ground_z_m + 0.08 and abs(est.velocity_m_s[2]) < 0.25
        descending = self.mode in (Mode.LAND, Mode.RTL, Mode.MISSION) and self.landed_state == LandedState.LANDING
        weak = thrust_cmd_n is None or thrust_cmd_n < 0.9 * self.hover_thrust_n
        if descending and low and weak:
            if self._ground_since is None:
                self._ground_since = now_s
            if now_s - self._ground_since >= 0.5 and self.landed_state != LandedState.ON_GROUND:
                self.landed_state = LandedState.ON_GROUND
                self._say("Landing detected")
                self._landed_at = now_s
        else:
            self._ground_since = None
        if (
            self.landed_state == LandedState.ON_GROUND
            and self.mode in (Mode.LAND, Mode.RTL, Mode.MISSION)
            and now_s - getattr(self, "_landed_at", now_s) >= c.disarm_after_land_s
        ):
            self.armed = False
            self._say("Disarmed after landing")
            self._hold_here()

    def _move_carrot(self, dt: float) -> None:
        carrot, goal = self._carrot, self._goal
        if goal is None or dt <= 0:
            return
        d = goal - carrot.position
        dist = float(np.linalg.norm(d))
        step = self._speed * dt
        if dist <= step or dist == 0.0:
            carrot.position = goal.copy()
            carrot.velocity = np.zeros(3)
        else:
            carrot.velocity = d / dist * self._speed
            carrot.position = carrot.position + carrot.velocity * dt

    def _carrot_setpoint(self) -> Setpoint:
        p, v = self._carrot.position, self._carrot.velocity
        mode = "position" if self.position_sensor else "altitude"
        return Setpoint(mode=mode, position_m=tuple(map(float, p)), velocity_m_s=tuple(map(float, v)),
                        yaw_rad=self._yaw_sp)  # fmt: skip

    def _stick_goal(self, dt: float) -> None:
        s, c = self._sticks, self.config
        climb = (s.throttle - 0.5) * 2.0 * c.climb_speed_m_s
        if abs(s.throttle - 0.5) < 0.05:
            climb = 0.0
        goal = self._carrot.position.copy()
        goal[2] = max(goal[2] + climb * dt, self.ground_z_m + 0.3)
        if self.mode == Mode.POSCTL:
            # sticks command velocity in the heading frame: pitch forward (+x), roll right (-y in K0)
            fwd, right = s.pitch * c.manual_speed_max_m_s, s.roll * c.manual_speed_max_m_s
            cy, sy = math.cos(self._yaw_sp), math.sin(self._yaw_sp)
            goal[0] += (fwd * cy + right * sy) * dt
            goal[1] += (fwd * sy - right * cy) * dt
        self._yaw_sp = _wrap(self._yaw_sp - s.yaw * c.manual_yaw_rate_max_rad_s * dt)  # yaw stick right: clockwise
        self._goal = goal
        self._carrot.position = goal.copy()
        self._carrot.velocity = np.zeros(3)

    def _manual_setpoint(self) -> Setpoint:
        s, c = self._sticks, self.config
        thrust = self.hover_thrust_n * 2.0 * min(max(s.throttle, 0.0), 1.0)
        return Setpoint(
            mode="attitude",
            roll_rad=s.roll * c.manual_tilt_max_rad,
            pitch_rad=s.pitch * c.manual_tilt_max_rad,  # stick forward = nose down = +theta (paper)
            yaw_rad=self._yaw_sp,
            yaw_rate_rad_s=-s.yaw * c.manual_yaw_rate_max_rad_s,
            thrust_n=thrust,
        )

    def _offboard_setpoint(self) -> Setpoint:
        t = self._offboard
        if t.attitude is not None:
            return Setpoint(mode="attitude", roll_rad=t.attitude[0], pitch_rad=t.attitude[1], yaw_rad=t.attitude[2],
                            thrust_n=t.thrust_n)  # fmt: skip
        here = self._est_position()
        pos = t.position_m if t.position_m is not None else tuple(here)
        vel = t.velocity_m_s if t.velocity_m_s is not None else (0.0, 0.0, 0.0)
        if t.yaw_rad is not None:
            self._yaw_sp = t.yaw_rad
        if t.position_m is None and t.velocity_m_s is not None:
            # velocity-only: integrate the carrot along the commanded velocity
            self._carrot.position = self._carrot.position + np.asarray(vel) * 0.0
        self._carrot.position = np.asarray(pos, dtype=float)
        self._carrot.velocity = np.asarray(vel, dtype=float)
        self._goal = self._carrot.position.copy()
        return Setpoint(mode="position", position_m=tuple(map(float, pos)), velocity_m_s=tuple(map(float, vel)),
                        yaw_rad=self._yaw_sp)  # fmt: skip


def _wrap(a: float) -> float:
    return math.remainder(a, 2 * math.pi)


def _replace(cfg: ModeConfig, **changes) -> ModeConfig:
    import dataclasses

    return dataclasses.replace(cfg, **changes)
