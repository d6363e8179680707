"""The take-off's spool-up and ramp, as PX4's TakeoffHandling: rotors idle after arming, then a gentle climb.

PX4 holds a vehicle it just armed at idle for ``COM_SPOOLUP_TIME`` (1 s), and
then ramps the climb it may fly from nothing to the take-off speed over
``MPC_TKO_RAMP_T`` (3 s).  Without it a take-off commanded at arming asks the
stopped rotors for full thrust at once: the motors need ~0.2 s to spin up
while the estimator, which predicts with the commanded thrust (the paper's
LQE), already sees the vehicle climbing; its height runs up to 1 m ahead of the
truth, the ultrasonic is gated out, and the vehicle overshoots a 1.5 m
take-off by ~0.7 m (tests/autopilot/test_takeoff_ramp.py flies both).
Here the ramp limits how fast the carrot may climb (every mode that moves the
carrot) and, in OFFBOARD, the climb the setpoint's cascade may ask for
(`autopilot.autopilot`, through PX4's limits): PX4's position controller ramps
every setpoint it flies; MANUAL and offboard attitude setpoints are not.
"""

from __future__ import annotations

import enum
import math

from autopilot.flight.mode_types import LandedState

__all__ = ["TakeoffRamp", "TakeoffState"]


class TakeoffState(enum.IntEnum):
    """PX4's ``takeoff_status`` states, in their order."""

    DISARMED = 1
    SPOOLUP = 2
    READY_FOR_TAKEOFF = 3
    RAMPUP = 4
    FLIGHT = 5


# members read every sample, bound once (an Enum class's attribute lookup runs EnumType's __getattr__ hook)
_DISARMED, _SPOOLUP, _READY_FOR_TAKEOFF, _RAMPUP, _FLIGHT = (
    TakeoffState.DISARMED, TakeoffState.SPOOLUP, TakeoffState.READY_FOR_TAKEOFF, TakeoffState.RAMPUP,
    TakeoffState.FLIGHT)  # fmt: skip
_ON_GROUND, _IN_AIR, _LANDING = LandedState.ON_GROUND, LandedState.IN_AIR, LandedState.LANDING


class TakeoffRamp:
    """Spool-up after arming, then the climb ramp of a take-off (PX4's TakeoffHandling).

    Parameters
    ----------
    spoolup_s : float
        ``COM_SPOOLUP_TIME``: armed this long before the vehicle may move, s (>= 0).
    ramp_s : float
        ``MPC_TKO_RAMP_T``: from no climb to the take-off speed over this long, s (0: no ramp).
    takeoff_speed_m_s : float
        ``MPC_TKO_SPEED``: the climb the ramp ends at, m/s.
    """

    def __init__(self, spoolup_s: float = 1.0, ramp_s: float = 3.0, takeoff_speed_m_s: float = 1.5):
        self.spoolup_s = spoolup_s
        self.ramp_s = ramp_s
        self.takeoff_speed_m_s = takeoff_speed_m_s
        self.state = TakeoffState.DISARMED
        self.progress = 0.0  # of the ramp, 0..1
        self._armed_at_s: float | None = None

    def update(self, now_s: float, dt_s: float, armed: bool, landed_state: LandedState) -> None:
        """One sample, with the land detector's state (TAKEOFF: a take-off is wanted; in the air at arming: flying)."""
        if not armed:
            self.state, self._armed_at_s = _DISARMED, None
            return
        landed = landed_state == _ON_GROUND
        if self.state == _DISARMED:
            self._armed_at_s = now_s
            in_air = landed_state in (_IN_AIR, _LANDING)
            self.state = _FLIGHT if in_air else _SPOOLUP  # PX4's skip_takeoff in the air
        if self.state == _SPOOLUP and now_s - self._armed_at_s >= self.spoolup_s - 1e-9:
            self.state = _READY_FOR_TAKEOFF
        if self.state == _READY_FOR_TAKEOFF and not landed:
            self.state, self.progress = _RAMPUP, 0.0
        if self.state == _RAMPUP:
            self.progress = 1.0 if self.ramp_s <= dt_s else min(1.0, self.progress + dt_s / self.ramp_s)
            if self.progress >= 1.0:
                self.state = _FLIGHT
        if self.state == _FLIGHT and landed:
            self.state = _READY_FOR_TAKEOFF

    @property
    def spooling_up(self) -> bool:
        """Armed less than ``spoolup_s`` ago: the rotors idle whatever is asked."""
        return self.state == _SPOOLUP

    def climb_limit_m_s(self) -> float:
        """How fast the vehicle may climb now, m/s: the ramp's share of :attr:`takeoff_speed_m_s` (inf once flying)."""
        if self.state == _RAMPUP:
            return self.progress * self.takeoff_speed_m_s
        if self.state == _FLIGHT:
            return math.inf
        return 0.0
