"""The two failsafes on the pilot's streams: offboard setpoints lost, RC override silent.

The offboard stream lost for COM_OF_LOSS_T in OFFBOARD flies COM_OBL_RC_ACT
(hold by default; "return" needs a position sensor and flight, else it lands
or holds).  The RC override silent for COM_RC_LOSS_T releases the sticks
(centred sticks hold the altitude); MANUAL, which cannot fly without sticks,
falls back to ALTCTL.  :class:`StreamLoss` flies them through the navigator's
and RTL's commands and keeps the ``offboard_lost`` and ``rc_lost`` flags,
which :class:`autopilot.flight.failsafes.FailsafeMonitor` reports with the others.
"""

from __future__ import annotations

from autopilot.flight.mode_host import FlightState, ModeRequests
from autopilot.flight.mode_types import OFFBOARD_LOSS_ACTIONS, Mode
from autopilot.flight.navigator import Navigator
from autopilot.flight.pilot_inputs import PilotInputs
from autopilot.flight.rtl import ReturnToLaunch

__all__ = ["StreamLoss"]


class StreamLoss:
    """The offboard-loss and RC-loss failsafes, and their flags (set until the stream is back or disarm).

    Parameters
    ----------
    state : FlightState
        The mode machine's state (mode, armed, flying; read).
    requests : ModeRequests
        The fallback modes and the announcements, asked of the mode machine.
    navigator : Navigator
        Holds and lands.
    rtl : ReturnToLaunch
        Returns.
    pilot : PilotInputs
        Whose sticks an RC loss releases.
    """

    def __init__(self, state: FlightState, requests: ModeRequests, navigator: Navigator, rtl: ReturnToLaunch,
                 pilot: PilotInputs) -> None:  # fmt: skip
        self.state = state
        self.requests = requests
        self.navigator = navigator
        self.rtl = rtl
        self.pilot = pilot
        self.offboard_lost = False  # the offboard stream stopped while flying OFFBOARD (until re-entered/disarmed)
        self.rc_lost = False  # RC override timed out while armed (until sticks come back or disarm)

    def clear(self) -> None:
        """Disarmed: neither failsafe holds."""
        self.offboard_lost = self.rc_lost = False

    def manual_without_sticks(self) -> None:
        """MANUAL with no live sticks: hold the altitude in ALTCTL."""
        self.requests.say("RC lost in manual: holding altitude", "WARNING")
        self.requests.request_mode(Mode.ALTCTL)
        self.navigator.hold_here()

    def rc_timed_out(self) -> None:
        """COM_RC_LOSS_T without RC override: the sticks are released (centred: altitude held)."""
        m = self.state
        self.pilot.set_sticks(None, m.now_s)
        if not m.armed:
            return
        self.rc_lost = True
        if m.mode == Mode.MANUAL:
            self.manual_without_sticks()
        else:
            self.requests.say(f"RC override lost for {m.config.rc_timeout_s:g} s: sticks released, altitude held",
                              "WARNING")  # fmt: skip

    def offboard_timed_out(self) -> None:
        """COM_OF_LOSS_T without a setpoint in OFFBOARD: COM_OBL_RC_ACT (hold by default)."""
        m = self.state
        action = OFFBOARD_LOSS_ACTIONS.get(m.config.offboard_loss_action, "hold")
        self.offboard_lost = True
        if action == "return" and not (m.position_sensor and m.flying):
            action = "land" if m.flying else "hold"
        if action == "position" and not m.position_sensor:
            action = "altitude"
        verb = {"land": "landing", "return": "returning", "hold": "holding"}.get(action, f"{action} hold")
        self.requests.say(f"Offboard setpoints lost: {verb}", "WARNING")
        if action == "land":
            self.navigator.land()
        elif action == "return":
            self.rtl.command()
        elif action in ("position", "altitude"):
            self.requests.request_mode(Mode.POSCTL if action == "position" else Mode.ALTCTL)
            self.navigator.hold_here()
        else:
            self.requests.request_mode(Mode.LOITER)
            self.navigator.hold_here()
