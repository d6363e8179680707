"""Return to launch: climb, return at altitude, descend, landed (PX4's RTL navigator mode).

The climb goes to RTL_RETURN_ALT above home (or stays higher), never above
the geofence's ceiling (less a margin: descend below it first); the return
goes to home, or to the nearest rally point when one is nearer
(:func:`autopilot.flight.rally.rtl_destination`); the descent is the mode
navigator's landing.  Used by the RTL mode and by a mission's RTL step.
"""

from __future__ import annotations

import numpy as np

from autopilot.flight.mode_host import FlightState, ModeRequests
from autopilot.flight.mode_types import ACCEPTED, LandedState, Mode, Outcome, Result
from autopilot.flight.navigator import Navigator
from autopilot.flight.rally import rtl_destination

__all__ = ["FENCE_MARGIN_M", "ReturnToLaunch"]

FENCE_MARGIN_M = 0.5  # RTL returns at least this far below the geofence's ceiling


class ReturnToLaunch:
    """RTL's phases (``phase``: "climb", "return", "descend", "done"; "" when not returning).

    Parameters
    ----------
    state : FlightState
        The mode machine's state (home, rally points, landed state; read).
    requests : ModeRequests
        The RTL mode and the announcements, asked of the mode machine.
    navigator : Navigator
        Whose carrot it moves and whose landing it starts.
    """

    def __init__(self, state: FlightState, requests: ModeRequests, navigator: Navigator) -> None:
        self.state = state
        self.requests = requests
        self.navigator = navigator
        self.nav = navigator.nav
        self.phase = ""
        self.target_m = np.array([0.0, 0.0, state.ground_z_m])  # where it lands: home or a rally point (K0, m)

    def command(self) -> Outcome:
        """NAV_RETURN_TO_LAUNCH (or RTL mode): return, unless no position sensor or not flying."""
        m = self.state
        if (refusal := self.requests.position_refusal("Return to launch")) is not None:
            return refusal
        if not m.flying:
            return Outcome(Result.DENIED, "RTL denied: not flying")
        if m.mode != Mode.RTL:
            self.requests.request_mode(Mode.RTL)
            self.start()
        return ACCEPTED

    def reset(self) -> None:
        """Not returning (a mode change, a new mission step)."""
        self.phase = ""

    def start(self) -> None:
        """Climb from where the carrot is toward the return altitude."""
        m = self.state
        self.navigator.ensure_carrot()
        p = self.nav.carrot.position
        c = m.config
        self.phase = "climb"
        self.target_m = np.array(rtl_destination(p, m.home_m, m.rally_points_m), dtype=float)
        if not np.array_equal(self.target_m, m.home_m):
            self.requests.say("RTL: landing at the nearest rally point")
        alt = max(p[2], m.home_m[2] + c.rtl_altitude_m)
        if c.geofence_altitude_m > 0:
            alt = max(min(alt, m.ground_z_m + c.geofence_altitude_m - FENCE_MARGIN_M), m.home_m[2] + 0.3)
        self.nav.set_goal([p[0], p[1], alt])

    @property
    def climbing(self) -> bool:
        """In the climb (judged by altitude alone, as PX4 judges it)."""
        return self.phase == "climb"

    def tick(self, position_m) -> None:
        """One sample of the RTL mode: judge the phase's goal reached at ``position_m`` (the climb by altitude)."""
        self.step(self.navigator.arrived(np.asarray(position_m, dtype=float), None, horizontal=not self.climbing))

    def step(self, arrived: bool) -> None:
        """One sample: on to the next phase when the current one's goal is reached (or the vehicle landed)."""
        m = self.state
        if self.phase == "climb" and arrived:
            self.phase = "return"
            self.nav.set_goal([self.target_m[0], self.target_m[1], self.nav.goal[2]])
        elif self.phase == "return" and arrived:
            self.phase = "descend"
            self.navigator.start_land()
        elif self.phase == "descend" and m.landed_state == LandedState.ON_GROUND:
            self.phase = "done"
