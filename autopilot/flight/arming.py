"""Arming: whether the vehicle may arm or disarm now, and when it disarms on its own.

PX4's commander keeps these apart from flying: the pre-arm checks (here the
failed pre-flight checks handed in, landed, RC for MANUAL, a valid position
for the modes that need one, level within ``arm_max_tilt_rad``), the refusal
to disarm in flight unless forced, and the automatic disarm after landing
(COM_DISARM_LAND) or without a take-off (COM_DISARM_PRFLT).  The checks are
pure functions; :class:`Arming` applies them: it holds the armed flag and
home (set where the vehicle rests when it arms, as PX4's commander sets it),
and on an arming or disarming resets the carrot, the land detector, the
stream-loss flags and a running mission.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from autopilot.flight.land_detector import LandDetector
from autopilot.flight.mission_executor import MissionExecutor
from autopilot.flight.mode_host import FlightState, ModeRequests
from autopilot.flight.mode_types import (
    ACCEPTED,
    NEEDS_POSITION,
    NEEDS_STICKS,
    LandedState,
    Mode,
    ModeConfig,
    Outcome,  # fmt: skip
    Result,
)
from autopilot.flight.navigator import Navigator
from autopilot.flight.stream_loss import StreamLoss

__all__ = ["Arming", "arm_refusal", "auto_disarm_reason", "disarm_refusal"]


def arm_refusal(preflight_problems: Sequence[str], *, landed: bool, mode: Mode, sticks_active: bool,
                position_valid: bool, euler_rad: Sequence[float] | None, max_tilt_rad: float,
                force: bool = False) -> Outcome | None:  # fmt: skip
    """Why arming is denied (an Outcome), or None to arm; ``force`` skips every check.

    ``euler_rad`` is the last estimate's roll, pitch, yaw (None: no estimate yet, tilt not judged).
    """
    if force:
        return None
    if preflight_problems:
        return Outcome(Result.DENIED, "Arming denied: " + "; ".join(preflight_problems))
    if not landed:
        return Outcome(Result.DENIED, "Arming denied: not landed")
    if mode in NEEDS_STICKS and not sticks_active:
        return Outcome(Result.DENIED, "Arming denied: manual mode needs RC input")
    if mode in NEEDS_POSITION and not position_valid:
        return Outcome(Result.DENIED, f"Arming denied: {mode.value} needs a valid position estimate")
    if euler_rad is not None:
        roll, pitch = float(euler_rad[0]), float(euler_rad[1])
        tilt = math.acos(max(-1.0, min(1.0, math.cos(roll) * math.cos(pitch))))
        if tilt > max_tilt_rad:
            return Outcome(Result.DENIED, f"Arming denied: tilted {math.degrees(tilt):.0f} deg "
                                          f"(max {math.degrees(max_tilt_rad):.0f})")  # fmt: skip
    return None


def disarm_refusal(flying: bool, force: bool = False) -> Outcome | None:
    """Why disarming is denied (flying, not forced), or None to disarm."""
    if flying and not force:
        return Outcome(Result.DENIED, "Disarming denied: flying (land first, or force)")
    return None


def auto_disarm_reason(now_s: float, armed_at_s: float, landed_at_s: float | None, config: ModeConfig) -> str | None:
    """On the ground and armed: the announcement of an automatic disarm due now, or None.

    ``landed_at_s`` is when landing was detected since arming (None: not yet
    flown, COM_DISARM_PRFLT counts from arming); a timeout of 0 is off.
    """
    if landed_at_s is None:
        if config.disarm_preflight_s > 0 and now_s - armed_at_s > config.disarm_preflight_s:
            return "Disarmed: no takeoff within the pre-flight timeout"
    elif config.disarm_after_land_s > 0 and now_s - landed_at_s >= config.disarm_after_land_s:
        return "Disarmed after landing"
    return None


class Arming:
    """The armed flag and home: arms and disarms, and disarms on the ground when a timeout runs out.

    Parameters
    ----------
    state : FlightState
        The mode machine's state (mode, landed state, the last estimate; read).
    requests : ModeRequests
        Announcements and the controller reset of an arming, asked of the mode machine.
    navigator : Navigator
        Whose carrot arming puts on the ground (and whose speed override it clears).
    land_detector : LandDetector
        Restarted on arming and disarming.
    stream_loss : StreamLoss
        Whose failsafe flags a disarm clears.
    missions : MissionExecutor
        Stopped by an automatic disarm.
    home_m : (3,) array
        Home before the first arming (K0, m).
    """

    def __init__(self, state: FlightState, requests: ModeRequests, navigator: Navigator, land_detector: LandDetector,
                 stream_loss: StreamLoss, missions: MissionExecutor, home_m) -> None:  # fmt: skip
        self.state = state
        self.requests = requests
        self.navigator = navigator
        self.nav = navigator.nav
        self.land_detector = land_detector
        self.stream_loss = stream_loss
        self.missions = missions
        self.armed = False
        self.home_m = np.array(home_m, dtype=float)  # where the vehicle rested when it armed (K0, m)
        self.home_set = False  # set by DO_SET_HOME: arming keeps it (PX4's manual home)
        self.armed_at_s: float | None = None  # when armed (the first tick after, when armed before any)

    def arm(self, preflight_problems: Sequence[str], force: bool = False) -> Outcome:
        """Arm, unless a check refuses (``force`` skips them); home is where the vehicle rests."""
        m = self.state
        if self.armed:
            return ACCEPTED
        est = m.last_estimate
        refusal = arm_refusal(preflight_problems, landed=m.landed_state == LandedState.ON_GROUND, mode=m.mode,
                              sticks_active=m.sticks_active, position_valid=m.position_estimate_valid,
                              euler_rad=None if est is None else est.euler_rad,
                              max_tilt_rad=m.config.arm_max_tilt_rad, force=force)  # fmt: skip
        if refusal is not None:
            return refusal
        self.armed = True
        self.armed_at_s = m.now_s if m.ticked else None
        self.land_detector.landed_at = None
        self.land_detector.restart()
        self.navigator.cruise_override_m_s = None
        if not self.home_set:
            p = m.estimated_position()
            self.home_m = np.array([p[0], p[1], m.ground_z_m])
        self.nav.valid = False
        self.navigator.hold_here()
        self.requests.request_controller_reset()
        self.requests.say("Armed")
        return ACCEPTED

    def disarm(self, force: bool = False) -> Outcome:
        """Disarm, on the ground (or forced, in flight: the vehicle falls)."""
        if not self.armed:
            return ACCEPTED
        in_air = self.state.flying
        if (refusal := disarm_refusal(in_air, force)) is not None:
            return refusal
        self._disarmed()
        if in_air:
            self.land_detector.state = LandedState.IN_AIR  # falling: ON_GROUND once the estimate rests on the ground
            self.requests.say("Disarmed in flight", "WARNING")
        else:
            self.requests.say("Disarmed")
        return ACCEPTED

    def tick_on_ground(self, now_s: float) -> None:
        """Armed on the ground this sample: disarm when COM_DISARM_LAND or COM_DISARM_PRFLT has run out."""
        why = auto_disarm_reason(now_s, self.armed_at_s, self.land_detector.landed_at, self.state.config)
        if why is not None:
            self._disarmed()
            self.missions.running = False
            self.requests.say(why)

    def set_home(self, home_m) -> None:
        """DO_SET_HOME: home is ``home_m`` (K0, m) from now on, kept when the vehicle arms (PX4's manual home)."""
        self.home_m = np.array(home_m, dtype=float)
        self.home_set = True

    def _disarmed(self) -> None:
        self.armed = False
        self.missions.jumps = {}  # PX4: a mission's DO_JUMP counts start again after a disarm
        self.stream_loss.clear()
        self.land_detector.restart()
        self.nav.valid = False
