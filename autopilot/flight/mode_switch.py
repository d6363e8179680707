"""Which mode a ground station may switch to now, and how that mode starts.

DO_SET_MODE and SET_MODE come here, as a mode request goes to PX4's
commander (its user mode intention): a mode that cannot fly now is refused
with the reason (no position sensor, no setpoint stream, no RC, not flying),
one that has a start of its own begins it (take-off, RTL, mission, landing,
hold), and the rest fly from where the vehicle is.
"""

from __future__ import annotations

from autopilot.flight.mission_executor import MissionExecutor
from autopilot.flight.mode_host import FlightState, ModeRequests
from autopilot.flight.mode_types import ACCEPTED, NEEDS_POSITION, Mode, Outcome, Result
from autopilot.flight.navigator import Navigator
from autopilot.flight.rtl import ReturnToLaunch
from autopilot.flight.stream_loss import StreamLoss

__all__ = ["ModeSwitch"]


class ModeSwitch:
    """Answers a mode change asked by a ground station (an :class:`Outcome` each).

    Parameters
    ----------
    state : FlightState
        The mode machine's state (mode, armed, flying, the live input streams; read).
    requests : ModeRequests
        The mode to fly and the position-sensor refusal, asked of the mode machine.
    navigator, rtl, missions : Navigator, ReturnToLaunch, MissionExecutor
        The parts whose modes have a start of their own.
    stream_loss : StreamLoss
        Whose offboard-loss failsafe a new OFFBOARD request clears.
    """

    def __init__(self, state: FlightState, requests: ModeRequests, navigator: Navigator, rtl: ReturnToLaunch,
                 missions: MissionExecutor, stream_loss: StreamLoss) -> None:  # fmt: skip
        self.state = state
        self.requests = requests
        self.navigator = navigator
        self.rtl = rtl
        self.missions = missions
        self.stream_loss = stream_loss

    def set_mode(self, mode: Mode) -> Outcome:
        """Switch to ``mode`` (DO_SET_MODE / SET_MODE)."""
        m, navigator = self.state, self.navigator
        if mode == m.mode and mode != Mode.MISSION:  # MISSION again: (re)start a finished mission
            return ACCEPTED
        if mode in NEEDS_POSITION and (refusal := self.requests.position_refusal(f"{mode.value} mode")) is not None:
            return refusal
        if mode == Mode.TAKEOFF:
            return navigator.takeoff(None)
        if mode == Mode.RTL:
            return self.rtl.command()
        if mode == Mode.MISSION:
            return self.missions.start()
        if mode == Mode.ORBIT:
            return Outcome(Result.DENIED, "Orbit mode: start it with MAV_CMD_DO_ORBIT")
        if mode == Mode.LAND and m.armed:
            return navigator.land()
        if mode == Mode.LOITER and m.flying:
            return navigator.hold()
        if mode in (Mode.LAND, Mode.LOITER):
            self.requests.request_mode(mode)
            return ACCEPTED
        if mode == Mode.FOLLOW and not m.flying:
            return Outcome(Result.DENIED, "Follow target denied: not flying")
        if mode == Mode.OFFBOARD:
            if not m.offboard_active:
                return Outcome(Result.DENIED, "Offboard denied: no setpoint stream (send setpoints first)")
            if m.flying:
                navigator.ensure_carrot()
            self.requests.request_mode(Mode.OFFBOARD)
            self.stream_loss.offboard_lost = False
            return ACCEPTED
        if mode == Mode.MANUAL and m.armed and not m.sticks_active:
            return Outcome(Result.DENIED, "Manual mode denied: no RC input")
        # ALTCTL, POSCTL, MANUAL: hold where we are; FOLLOW: until the target is heard
        self.requests.request_mode(mode)
        navigator.hold_here()
        return ACCEPTED
