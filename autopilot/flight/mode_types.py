"""The flight modes' vocabulary: modes and their PX4 numbers, command outcomes, inputs, parameters.

What the mode machine and its parts (:mod:`~autopilot.flight.setpoints`,
:mod:`~autopilot.flight.land_detector`, :mod:`~autopilot.flight.arming`,
:mod:`~autopilot.flight.mission_executor`, :mod:`~autopilot.flight.rtl`...)
exchange, and what the MAVLink layer maps onto COMMAND_ACK, HEARTBEAT and
STATUSTEXT.  Mode numbers follow PX4's ``custom_mode`` layout, from the one
table in :mod:`autopilot.wire.modes`.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from autopilot.flight.follow import FollowConfig
from autopilot.wire import modes as wire_modes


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


#: The PX4 mode (autopilot.wire.modes) each mode is reported as.
_PX4_NAMES: dict[Mode, str] = {
    Mode.MANUAL: "MANUAL",
    Mode.ALTCTL: "ALTCTL",
    Mode.POSCTL: "POSCTL",
    Mode.OFFBOARD: "OFFBOARD",
    Mode.TAKEOFF: "AUTO.TAKEOFF",
    Mode.LOITER: "AUTO.LOITER",
    Mode.MISSION: "AUTO.MISSION",
    Mode.RTL: "AUTO.RTL",
    Mode.LAND: "AUTO.LAND",
    Mode.FOLLOW: "AUTO.FOLLOW_TARGET",
}
#: (main mode, sub mode) of PX4's custom_mode for each mode.
PX4_MODES: dict[Mode, tuple[int, int]] = {
    **{mode: wire_modes.PX4_MODES[name] for mode, name in _PX4_NAMES.items()},
    Mode.ORBIT: wire_modes.PX4_POSCTL_ORBIT,  # PX4: POSCTL main mode, sub mode ORBIT
}
_PX4_STABILIZED = wire_modes.PX4_MODES["STABILIZED"]  # PX4's STABILIZED: treated as MANUAL (attitude + thrust)
_PX4_AUTO_READY = wire_modes.PX4_MODES["AUTO.READY"]  # AUTO/READY: treated as LOITER

#: Modes that need a horizontal position estimate.
NEEDS_POSITION = frozenset({Mode.POSCTL, Mode.OFFBOARD, Mode.MISSION, Mode.RTL, Mode.ORBIT, Mode.FOLLOW})
#: Modes that need RC (sticks) input to fly.
NEEDS_STICKS = frozenset({Mode.MANUAL})


_PX4_CUSTOM_MODES: dict[Mode, int] = {mode: wire_modes.px4_custom_mode(*pair) for mode, pair in PX4_MODES.items()}


def px4_custom_mode(mode: Mode) -> int:
    """PX4's 32-bit ``custom_mode`` for ``mode`` (every telemetry snapshot asks: a table, not arithmetic)."""
    return _PX4_CUSTOM_MODES[mode]


def mode_from_px4(custom_mode: int) -> Mode | None:
    """The mode for a PX4 ``custom_mode``, or None if we have no such mode."""
    return mode_from_px4_main_sub(*wire_modes.px4_main_sub(custom_mode))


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
        if pair[1] == 0 and pair[0] == main and main != wire_modes.PX4_AUTO:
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
    cruise_speed_m_s: float = 5.0  # MPC_XY_CRUISE (PX4's default)
    horizontal_accel_m_s2: float = 3.0  # MPC_ACC_HOR (PX4's default): automatic moves speed up and brake at this
    climb_speed_m_s: float = 3.0  # MPC_Z_VEL_MAX_UP (PX4's default)
    takeoff_speed_m_s: float = 1.5  # MPC_TKO_SPEED (PX4's default): the take-off's climb
    takeoff_ramp_s: float = 3.0  # MPC_TKO_RAMP_T (PX4's default): the climb ramps up to it over this long
    spoolup_s: float = 1.0  # COM_SPOOLUP_TIME (PX4's default): idle this long after arming
    descent_speed_m_s: float = 1.5  # MPC_Z_VEL_MAX_DN (PX4's default)
    land_speed_m_s: float = 0.5  # MPC_LAND_SPEED
    rtl_altitude_m: float = 5.0  # RTL_RETURN_ALT
    manual_tilt_max_rad: float = math.radians(30.0)  # MPC_MAN_TILT_MAX
    # ALTCTL: the tilt that keeps the height sensor's echo (sticks.range_tilt_max_rad)
    altitude_tilt_max_rad: float = math.inf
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
    kind: str  # "takeoff", "waypoint", "loiter_time", "delay", "land", "rtl", "speed", "jump"; markers: "home",
    # "land_start", "camera" (its item forwarded to the camera when reached), "gimbal" (no gimbal fitted)
    target_m: tuple[float | None, float | None, float | None] = (None, None, None)
    hold_s: float = 0.0
    acceptance_radius_m: float | None = None
    speed_m_s: float | None = None
    yaw_rad: float | None = None
    jump_to_seq: int | None = None  # a jump: the item it goes back to, and how often (-1: for ever)
    repeat: int = 0


@dataclass
class Estimate:
    """What the mode machine needs of the state estimate (K0, SI)."""

    position_m: np.ndarray
    velocity_m_s: np.ndarray
    euler_rad: np.ndarray
    position_valid: bool  # horizontal position estimate valid (a position sensor with recent fixes, small error)
    altitude_valid: bool = True
    finite: bool = False  # the caller found every number finite (False: not known, the mode machine tests them)


#: COM_OBL_RC_ACT values this mode machine flies (PX4's 2 manual, 6 terminate, 7 disarm are not offered).
OFFBOARD_LOSS_ACTIONS = {0: "position", 1: "altitude", 3: "return", 4: "land", 5: "hold"}
