"""What the mode machine's parts may read of it and ask of it: a read-only view and named requests.

The navigator, mission executor, RTL, arming and the stream-loss failsafes
are handed the mode machine as these two protocols, not as the class (and the
sibling parts they use, e.g. the carrot or the land detector, by name): they
read the flight state and ask for a mode, an announcement or a controller
reset, as PX4's navigator and commander exchange topics rather than reach
into each other.  ``tests/test_project.py`` forbids a part to touch another
object's private attributes.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from autopilot.flight.mode_types import Estimate, LandedState, Mode, ModeConfig, Outcome
from autopilot.flight.takeoff_ramp import TakeoffRamp

__all__ = ["FlightState", "ModeRequests"]


class FlightState(Protocol):
    """The mode machine's state as its parts read it (never written through this view)."""

    @property
    def mode(self) -> Mode: ...

    @property
    def armed(self) -> bool: ...

    @property
    def flying(self) -> bool: ...

    @property
    def landed_state(self) -> LandedState: ...

    @property
    def takeoff_ramp(self) -> TakeoffRamp: ...

    @property
    def config(self) -> ModeConfig: ...

    @property
    def home_m(self) -> np.ndarray: ...

    @property
    def ground_z_m(self) -> float: ...

    @property
    def position_sensor(self) -> bool: ...

    @property
    def now_s(self) -> float: ...

    @property
    def ticked(self) -> bool: ...

    @property
    def last_estimate(self) -> Estimate | None: ...

    @property
    def sticks_active(self) -> bool: ...

    @property
    def offboard_active(self) -> bool: ...

    @property
    def position_estimate_valid(self) -> bool: ...

    @property
    def rally_points_m(self) -> tuple[tuple[float, float, float], ...]: ...

    def estimated_position(self) -> np.ndarray: ...

    def estimated_yaw(self) -> float: ...

    def inside_fence(self, goal) -> bool: ...


class ModeRequests(Protocol):
    """What a part may ask of the mode machine, by name."""

    def request_mode(self, mode: Mode) -> None:
        """Fly ``mode`` from now on (announced; a landing, RTL or mission step in hand is given up)."""

    def say(self, text: str, severity: str = "INFO") -> None:
        """Announce ``text`` (STATUSTEXT), in order with the mode changes."""

    def position_refusal(self, what: str) -> Outcome | None:
        """Why ``what`` is refused for want of a position sensor, or None."""

    def request_controller_reset(self) -> None:
        """Reset the controller's integrators before the next sample (a lift-off, an arming)."""
