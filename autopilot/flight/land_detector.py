"""The land detector: on the ground or in the air, judged from the estimate and the thrust, in every mode.

As PX4's land detector: near the ground, no vertical motion, low collective
thrust and no setpoint asking to climb, for 0.5 s, is landed.  In LAND an
estimate that stays low and still for 2 s is landed whatever the thrust (a
controller fighting a failed attitude estimate on the ground does not command
low thrust).  On the ground, what is flown asking to climb (or, in MANUAL, a
rise off the ground) is a take-off.  Disarmed, the rotors are off: on the
ground once the estimate rests there, in the air while it is high or falls.

:class:`LandDetector` holds the state (MAV_LANDED_STATE) and its timers; the
mode machine feeds it once per control sample and also sets the state itself
where a mode knows better (take-off started or complete, landing started).
:func:`wants_climb` and :func:`commanded_thrust` say what is being flown.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from autopilot.flight.mode_types import LandedState, Mode, OffboardTarget, Sticks
from autopilot.flight.pilot_inputs import PilotInputs
from autopilot.flight.setpoints import manual_thrust

__all__ = ["AIRBORNE_M", "LAND_VZ_M_S", "LandDetector", "commanded_thrust", "wants_climb"]

LAND_NEAR_M = 0.08  # landed: CG within this of its resting height...
LAND_VZ_M_S = 0.25  # ...moving vertically slower than this...
LAND_THRUST = 0.9  # ...with the collective below this fraction of hover...
LAND_TIME_S = 0.5  # ...for this long
LAND_STILL_S = 2.0  # in LAND, low and still this long is landed even without low thrust
AIRBORNE_M = 0.15  # lifted off: CG this far above its resting height
_STICK_MODES = (Mode.MANUAL, Mode.ALTCTL, Mode.POSCTL)  # the modes whose sticks can ask to climb (a tuple: no hashing)
CLIMB_WANTED_M = 0.1  # a setpoint this far above the resting height asks to climb
STICK_TAKEOFF = 0.6  # throttle stick above this lifts off (ALTCTL, POSCTL, MANUAL)

# members read every sample, bound once (an Enum class's attribute lookup runs EnumType's __getattr__ hook)
_IN_AIR, _LAND, _LANDED_TAKEOFF, _MANUAL, _MISSION, _OFFBOARD, _ON_GROUND, _TAKEOFF = (
    LandedState.IN_AIR, Mode.LAND, LandedState.TAKEOFF, Mode.MANUAL, Mode.MISSION, Mode.OFFBOARD,
    LandedState.ON_GROUND, Mode.TAKEOFF)  # fmt: skip


class LandDetector:
    """Landed state (MAV_LANDED_STATE) from the estimate, the commanded thrust and what is being flown.

    Parameters
    ----------
    ground_z_m : float
        Height of the CG above the ground when resting, m.
    hover_thrust_n : float
        Collective thrust that holds hover, N ("low thrust" is below 90 % of it).

    Attributes
    ----------
    state : LandedState
    landed_at : float or None
        When landing was last detected (None: not since it was cleared on arming).
    """

    def __init__(self, ground_z_m: float, hover_thrust_n: float):
        self.ground_z_m = ground_z_m
        self.hover_thrust_n = hover_thrust_n
        self.state = LandedState.ON_GROUND
        self.landed_at: float | None = None
        self._ground_since: float | None = None  # low, still, weak and not asked to climb since
        self._low_since: float | None = None  # low and still (LAND mode's thrust-free criterion) since

    def restart(self) -> None:
        """Forget the running low-thrust timer (armed, disarmed, or not armed this sample)."""
        self._ground_since = None

    def update(self, now_s: float, z_m: float, vz_m_s: float, thrust_n: float | None, wants_climb: bool,
               manual: bool = False, landing_mode: bool = False, own_takeoff: bool = False) -> str | None:  # fmt: skip
        """One sample while armed; returns ``"takeoff"`` on leaving the ground, ``"landed"`` on touchdown, else None.

        ``thrust_n`` is the collective commanded (None: unknown, taken as low);
        ``manual``: MANUAL (a rise off the ground is flight); ``landing_mode``:
        LAND (low and still for long is landed); ``own_takeoff``: the mode
        (TAKEOFF, MISSION) finishes its take-off itself.
        """
        g = self.ground_z_m
        if self.state == _ON_GROUND:
            self._ground_since = None
            lifted = manual and z_m > g + AIRBORNE_M
            if wants_climb or lifted:
                self.state = _IN_AIR if lifted else _LANDED_TAKEOFF
                return "takeoff"
            return None
        if self.state == _LANDED_TAKEOFF and not own_takeoff and z_m > g + AIRBORNE_M:
            self.state = _IN_AIR
        low = self._low(z_m, vz_m_s)
        weak = thrust_n is None or thrust_n < LAND_THRUST * self.hover_thrust_n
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
        landed_still = landing_mode and self._low_since is not None and now_s - self._low_since >= LAND_STILL_S
        if (self._ground_since is not None and now_s - self._ground_since >= LAND_TIME_S) or landed_still:
            self.state = _ON_GROUND
            self._ground_since = self._low_since = None
            self.landed_at = now_s
            return "landed"
        return None

    def _low(self, z_m: float, vz_m_s: float) -> bool:
        """Near the resting height and still (vertically): the first thing a touchdown needs."""
        return z_m < self.ground_z_m + LAND_NEAR_M and abs(vz_m_s) < LAND_VZ_M_S

    def steady_in_air(self, z_m: float, vz_m_s: float) -> bool:
        """In the air and not low and still: `update` would only restart its timers, whatever else it is given.

        Then the timers are restarted here and True returned (the caller
        need not gather the rest of `judge`'s inputs: most samples in flight).
        """
        if self.state != _IN_AIR or self._low(z_m, vz_m_s):
            return False
        self._low_since = self._ground_since = None
        return True

    def judge(self, now_s: float, z_m: float, vz_m_s: float, thrust_cmd_n: float | None, mode: Mode,
              pilot: PilotInputs, *, sticks_live: Callable[[], bool], offboard_live: Callable[[], bool],
              carrot_z_m: float | None) -> str | None:  # fmt: skip
        """`update` from what is being flown: ``mode``, the pilot's inputs (live or not), the carrot's height.

        ``sticks_live()`` and ``offboard_live()`` are asked only in the modes that read those inputs.
        """
        sticks = pilot.sticks if mode in _STICK_MODES and sticks_live() else None  # the live inputs wants_climb reads
        offboard = pilot.offboard if mode == _OFFBOARD and offboard_live() else None
        climb = wants_climb(mode, sticks, offboard, carrot_z_m, self.ground_z_m, self.hover_thrust_n)
        thrust = commanded_thrust(thrust_cmd_n, mode, pilot.sticks, pilot.offboard, self.hover_thrust_n)
        own_takeoff = mode in (_TAKEOFF, _MISSION)
        return self.update(now_s, z_m, vz_m_s, thrust, climb, manual=mode == _MANUAL,
                           landing_mode=mode == _LAND, own_takeoff=own_takeoff)  # fmt: skip

    def update_disarmed(self, z_m: float, vz_m_s: float) -> None:
        """One sample disarmed (rotors off): on the ground once resting there, in the air while high or falling."""
        self._ground_since = None
        if z_m > self.ground_z_m + 0.5 or abs(vz_m_s) > 0.5:
            self.state = _IN_AIR
        elif z_m < self.ground_z_m + 0.3 and abs(vz_m_s) < LAND_VZ_M_S:
            self.state = _ON_GROUND


def commanded_thrust(thrust_cmd_n: float | None, mode: Mode, sticks: Sticks | None, offboard: OffboardTarget | None,
                     hover_thrust_n: float) -> float | None:  # fmt: skip
    """The collective the detector judges: the controller's, else MANUAL's stick or an attitude target's (N)."""
    if thrust_cmd_n is not None and math.isfinite(thrust_cmd_n):
        return thrust_cmd_n
    if mode == Mode.MANUAL and sticks is not None:
        return manual_thrust(sticks, hover_thrust_n)
    if mode == Mode.OFFBOARD and offboard is not None and offboard.attitude is not None:
        return offboard.thrust_n if offboard.thrust_n is not None else hover_thrust_n
    return None


def wants_climb(mode: Mode, sticks: Sticks | None, offboard: OffboardTarget | None, carrot_z_m: float | None,
                ground_z_m: float, hover_thrust_n: float) -> bool:  # fmt: skip
    """Whether what is being flown asks to go up (or, on the ground, to lift off).

    ``sticks`` and ``offboard`` are the live inputs (None: not live);
    ``carrot_z_m`` the carrot's height while it is flown in the air (else None).
    """
    if mode == Mode.MANUAL:
        return sticks is not None and sticks.throttle > STICK_TAKEOFF
    if mode in (Mode.ALTCTL, Mode.POSCTL) and sticks is not None and sticks.throttle > STICK_TAKEOFF:
        return True
    if mode == Mode.OFFBOARD and offboard is not None:
        t = offboard
        if t.attitude is not None:
            return (t.thrust_n if t.thrust_n is not None else hover_thrust_n) > hover_thrust_n
        if t.position_m is not None:
            return t.position_m[2] > ground_z_m + CLIMB_WANTED_M
        if t.velocity_m_s is not None and t.velocity_m_s[2] > 0.1:
            return True
    return carrot_z_m is not None and carrot_z_m > ground_z_m + CLIMB_WANTED_M
