"""The navigator: the automatic and guided modes' goals (take-off, hold, land, RTL, reposition, orbit, follow).

As PX4's navigator: given the mode the commander picked, it decides where
the carrot (:class:`~autopilot.flight.setpoints.SetpointGenerator`) is
heading and moves it each sample, and starts the modes it is asked to (a
take-off command enters TAKEOFF, a landing LAND...), refusing what cannot be
flown with a reason.  Missions are the
:class:`~autopilot.flight.mission_executor.MissionExecutor`'s, the return
:class:`~autopilot.flight.rtl.ReturnToLaunch`'s (the mode machine ticks them).
It reads the mode machine through :class:`~autopilot.flight.mode_host.FlightState`
and asks it for modes through :class:`~autopilot.flight.mode_host.ModeRequests`.
"""

from __future__ import annotations

import math

import numpy as np

from autopilot.flight.follow import TargetTracker, follow_goal
from autopilot.flight.land_detector import LandDetector
from autopilot.flight.mode_host import FlightState, ModeRequests
from autopilot.flight.mode_types import ACCEPTED, Estimate, LandedState, Mode, Outcome, Result
from autopilot.flight.orbit import Orbit, OrbitSpec
from autopilot.flight.pilot_inputs import PilotInputs
from autopilot.flight.setpoints import BELOW_GROUND_M, SetpointGenerator

# members read every sample, bound once (an Enum class's attribute lookup runs EnumType's __getattr__ hook)
_ALTCTL, _FOLLOW, _IN_AIR, _LOITER, _OFFBOARD, _ORBIT, _POSCTL, _TAKEOFF = (
    Mode.ALTCTL, Mode.FOLLOW, LandedState.IN_AIR, Mode.LOITER, Mode.OFFBOARD, Mode.ORBIT, Mode.POSCTL,
    Mode.TAKEOFF)  # fmt: skip

__all__ = ["Navigator"]


class Navigator:
    """Goals of the automatic modes, on the mode machine's carrot.

    Parameters
    ----------
    state : FlightState
        The mode machine's mode, landed state and estimate (read).
    requests : ModeRequests
        Mode changes, announcements and controller resets, asked of the mode machine.
    nav : SetpointGenerator
        The carrot it moves.
    pilot : PilotInputs
        The sticks and the offboard stream (read).
    target : TargetTracker
        The follow target (read).
    land_detector : LandDetector
        Told of a take-off or a landing begun.
    """

    def __init__(self, state: FlightState, requests: ModeRequests, nav: SetpointGenerator, pilot: PilotInputs,
                 target: TargetTracker, land_detector: LandDetector) -> None:  # fmt: skip
        self.state = state
        self.requests = requests
        self.nav = nav
        self.pilot = pilot
        self.target = target
        self.land_detector = land_detector
        self.cruise_override_m_s: float | None = None  # DO_CHANGE_SPEED (until disarm or a new mission)
        self.orbit: Orbit | None = None  # the orbit being flown (Mode.ORBIT)

    # ------------------------------------------------------------ the carrot, placed from the estimate
    def _yaw_now(self) -> float | None:
        return None if self.state.last_estimate is None else self.state.estimated_yaw()

    def ref(self) -> np.ndarray:
        """Where the vehicle is meant to be: the carrot when it is being flown, else the estimate."""
        return self.nav.ref(self.state.estimated_position())

    def reset_carrot(self, p) -> None:
        """Put the carrot (and the goal) at ``p``, heading where the vehicle heads."""
        self.nav.reset(p, self._yaw_now())

    def ensure_carrot(self) -> None:
        """Put the carrot on the estimate unless it is being flown."""
        nav = self.nav
        if not nav.valid or nav.carrot is None:  # (the estimate is read only then: this runs every sample)
            nav.reset(self.state.estimated_position(), self._yaw_now())

    def hold_here(self) -> None:
        """Hold: stop the carrot where it is (or, not flying, put it on the ground)."""
        self.nav.hold(self.state.flying, self.state.estimated_position(), self._yaw_now())

    def arrived(self, pos: np.ndarray, radius: float | None, horizontal: bool = True) -> bool:
        """Carrot at the goal and the vehicle near it (``horizontal`` False: by altitude only, as takeoffs)."""
        return self.nav.arrived(pos, radius, horizontal, self.state.position_sensor)

    @property
    def cruise_speed_m_s(self) -> float:
        """Horizontal speed of automatic moves: DO_CHANGE_SPEED's, else MPC_XY_CRUISE."""
        return self.cruise_override_m_s if self.cruise_override_m_s is not None else self.state.config.cruise_speed_m_s

    # ------------------------------------------------------------ commands
    def takeoff(self, altitude_m: float | None = None) -> Outcome:
        """Take off to ``altitude_m`` above home (None/NaN: MIS_TAKEOFF_ALT).

        In the air (PX4 accepts it too, e.g. a take-off re-sent over a lossy
        link after the climb ended): climb over the current position to that
        altitude, or stay at the current one if higher, then hold (LOITER).
        """
        m = self.state
        c = m.config
        alt = c.takeoff_altitude_m if altitude_m is None or not math.isfinite(altitude_m) else altitude_m
        if not (0.3 <= alt <= (c.geofence_altitude_m or math.inf)):
            return Outcome(Result.DENIED, f"Takeoff denied: altitude {alt:.2f} m outside [0.3, fence]")
        if not m.armed:
            return Outcome(Result.DENIED, "Takeoff denied: not armed")
        if m.mode == Mode.TAKEOFF and m.flying:
            return ACCEPTED  # a client re-sending the command while climbing
        p = m.estimated_position()
        if m.flying:  # as PX4's Takeoff mode in the air: climb where it is (never down), then hold
            goal_z = m.home_m[2] + alt
            if goal_z < p[2]:
                goal_z = p[2]
                self.requests.say("Already higher than takeoff altitude (not descending)", "CRITICAL")
            self.ensure_carrot()
            self.nav.set_goal([p[0], p[1], goal_z])
            self.requests.request_mode(Mode.TAKEOFF)
            return ACCEPTED
        self.reset_carrot([p[0], p[1], m.ground_z_m])
        self.nav.set_goal([p[0], p[1], m.home_m[2] + alt])
        self.requests.request_controller_reset()
        self.requests.request_mode(Mode.TAKEOFF)
        self.land_detector.state = LandedState.TAKEOFF
        return ACCEPTED

    def land(self) -> Outcome:
        m = self.state
        if not m.armed:
            return Outcome(Result.DENIED, "Land denied: not armed")
        if m.mode != Mode.LAND:
            self.requests.request_mode(Mode.LAND)
            self.start_land()
        return ACCEPTED

    def start_land(self) -> None:
        """Descend from where the carrot is (the mode is the caller's: LAND, RTL or MISSION)."""
        m = self.state
        self.ensure_carrot()
        p = self.nav.carrot.position
        self.nav.set_goal([p[0], p[1], m.ground_z_m - BELOW_GROUND_M], descending=True)
        if m.flying:
            self.land_detector.state = LandedState.LANDING

    def hold(self) -> Outcome:
        if not self.state.flying:
            return Outcome(Result.DENIED, "Hold denied: not flying")
        self.requests.request_mode(Mode.LOITER)
        self.hold_here()
        return ACCEPTED

    def reposition(self, x_m: float | None, y_m: float | None, z_m: float | None, yaw_rad: float | None) -> Outcome:
        """Fly to a point (K0; None keeps the current coordinate), then hold there."""
        m = self.state
        refusal = self.requests.position_refusal("Reposition") if x_m is not None or y_m is not None else None
        if refusal is not None:
            return refusal
        if not m.flying:
            return Outcome(Result.DENIED, "Reposition denied: not flying")
        here = self.ref()
        goal = np.array([here[i] if v is None else v for i, v in enumerate((x_m, y_m, z_m))], dtype=float)
        if not np.all(np.isfinite(goal)) or (yaw_rad is not None and not math.isfinite(yaw_rad)):
            return Outcome(Result.DENIED, "Reposition denied: non-finite target")
        if goal[2] < m.ground_z_m + 0.2:
            return Outcome(Result.DENIED, "Reposition denied: target below 0.2 m (use land)")
        if not m.inside_fence(goal):
            return Outcome(Result.DENIED, "Reposition denied: target outside the geofence")
        self.requests.request_mode(Mode.LOITER)
        self.ensure_carrot()
        self.nav.set_goal(goal)
        if yaw_rad is not None:
            self.nav.yaw_rad = float(yaw_rad)
        return ACCEPTED

    def start_orbit(self, spec: OrbitSpec) -> Outcome:
        """DO_ORBIT: fly to the circle, then round it (autopilot.flight.orbit)."""
        m = self.state
        if (refusal := self.requests.position_refusal("Orbit")) is not None:
            return refusal
        if not m.flying:
            return Outcome(Result.DENIED, "Orbit denied: not flying")
        if (why := spec.check()) is not None:
            return Outcome(Result.DENIED, f"Orbit denied: {why}")
        if spec.z_m < m.ground_z_m + 0.5:
            return Outcome(Result.DENIED, "Orbit denied: altitude below 0.5 m")
        if not all(m.inside_fence(p) for p in spec.compass_points()):
            return Outcome(Result.DENIED, "Orbit denied: the circle leaves the geofence")
        self.ensure_carrot()
        self.orbit = Orbit(spec, self.nav.carrot.position, self.nav.yaw_rad)
        self.requests.request_mode(Mode.ORBIT)
        self.nav.set_goal(self.orbit.point())
        return ACCEPTED

    def change_speed(self, speed_m_s: float) -> Outcome:
        """DO_CHANGE_SPEED: the horizontal speed of automatic moves until disarm or a new mission."""
        if not (math.isfinite(speed_m_s) and 0.05 <= speed_m_s <= 15.0):
            return Outcome(Result.DENIED, f"Speed {speed_m_s} m/s outside [0.05, 15]")
        self.cruise_override_m_s = float(speed_m_s)
        return ACCEPTED

    # ------------------------------------------------------------ the tick
    def fly(self, est: Estimate, dt: float) -> None:
        """Move the carrot as the mode flies (and complete a take-off); RTL's and missions' steps are ticked before."""
        m = self.state
        mode, nav = m.mode, self.nav
        if mode is _LOITER and nav.still(dt):
            return  # a hold at rest (most samples in LOITER): no branch below is LOITER's, and the move is still
        c = m.config
        pos = est.position_m  # as an array only in the modes that read it (most samples hold a carrot)
        if mode in (_ALTCTL, _POSCTL) and m.sticks_active and dt > 0:
            nav.stick_move(self.pilot.sticks, dt, horizontal=mode == _POSCTL, home_m=m.home_m,
                           climb_limit_m_s=m.takeoff_ramp.climb_limit_m_s())
        elif mode == _OFFBOARD:
            nav.offboard_move(self.pilot.offboard, dt)
            return  # flown as given
        elif mode == _ORBIT:
            if nav.orbit_move(self.orbit, np.asarray(pos, dtype=float), dt, m.position_sensor):
                self.requests.say("Orbit: on the circle")
        elif mode == _FOLLOW and not self.target.lost(m.now_s):
            goal, nav.yaw_rad = follow_goal(self.target, c.follow, np.asarray(pos, dtype=float), m.home_m[2])
            if m.inside_fence(goal):
                nav.set_goal(goal)
        elif mode == _TAKEOFF and self.arrived(np.asarray(pos, dtype=float), None, horizontal=False):
            self.land_detector.state = _IN_AIR
            self.requests.say("Takeoff complete")
            self.requests.request_mode(_LOITER)  # holding the takeoff goal the carrot is at
        if m.mode == _ORBIT and self.orbit.circling:
            return  # the carrot runs round the circle itself
        horizontal = c.follow.max_speed_m_s if m.mode == _FOLLOW else self.cruise_speed_m_s
        climb = min(c.takeoff_speed_m_s, c.climb_speed_m_s) if m.mode == _TAKEOFF else c.climb_speed_m_s
        nav.move(dt, horizontal, min(climb, m.takeoff_ramp.climb_limit_m_s()))
