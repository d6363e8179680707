"""Return to launch: climb, return at altitude, descend, landed (PX4's RTL navigator mode).

The climb goes to RTL_RETURN_ALT above home (or stays higher), never above
the geofence's ceiling (less a margin: descend below it first); the return
goes to home, or to the nearest rally point when one is nearer
(:func:`autopilot.flight.rally.rtl_destination`); the descent is the mode
machine's landing.  Used by the RTL mode and by a mission's RTL step.
"""

from __future__ import annotations

import numpy as np

from autopilot.flight.mode_types import LandedState
from autopilot.flight.rally import rtl_destination

__all__ = ["FENCE_MARGIN_M", "ReturnToLaunch"]

FENCE_MARGIN_M = 0.5  # RTL returns at least this far below the geofence's ceiling


class ReturnToLaunch:
    """RTL's phases (``phase``: "climb", "return", "descend", "done"; "" when not returning).

    Parameters
    ----------
    machine : ModeMachine
        Whose carrot it moves and whose landing it starts.
    """

    def __init__(self, machine):
        self.m = machine
        self.phase = ""
        self.target_m = np.array(machine.home_m, dtype=float)  # where it lands: home or a rally point (K0, m)

    def reset(self) -> None:
        """Not returning (a mode change, a new mission step)."""
        self.phase = ""

    def start(self) -> None:
        """Climb from where the carrot is toward the return altitude."""
        m = self.m
        m.navigator.ensure_carrot()
        p = m.nav.carrot.position
        c = m.config
        self.phase = "climb"
        self.target_m = np.array(rtl_destination(p, m.home_m, m.rally_points_m), dtype=float)
        if not np.array_equal(self.target_m, m.home_m):
            m._say("RTL: landing at the nearest rally point")
        alt = max(p[2], m.home_m[2] + c.rtl_altitude_m)
        if c.geofence_altitude_m > 0:
            alt = max(min(alt, m.ground_z_m + c.geofence_altitude_m - FENCE_MARGIN_M), m.home_m[2] + 0.3)
        m.nav.set_goal([p[0], p[1], alt])

    @property
    def climbing(self) -> bool:
        """In the climb (judged by altitude alone, as PX4 judges it)."""
        return self.phase == "climb"

    def step(self, arrived: bool) -> None:
        """One sample: on to the next phase when the current one's goal is reached (or the vehicle landed)."""
        m = self.m
        if self.phase == "climb" and arrived:
            self.phase = "return"
            m.nav.set_goal([self.target_m[0], self.target_m[1], m.nav.goal[2]])
        elif self.phase == "return" and arrived:
            self.phase = "descend"
            m.navigator.start_land()
        elif self.phase == "descend" and m.landed_state == LandedState.ON_GROUND:
            self.phase = "done"
