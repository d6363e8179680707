"""Flight modes: which mode flies, and what it asks of the parts that fly it.

:class:`ModeMachine` is a pure state machine, ticked once per control sample
with the state estimate; commands (arm, takeoff, mode changes...) come in as
method calls and are answered with an :class:`Outcome` (a MAVLink result and
a reason), so the MAVLink layer maps them one to one onto COMMAND_ACK and
STATUSTEXT.  Mode numbers follow PX4's ``custom_mode`` layout (main mode in
bits 16-23, sub mode in bits 24-31; :mod:`autopilot.wire.modes`).

The machine only dispatches; each concern has a module, as PX4 keeps its
commander, land detector, navigator and failsafes apart:
:mod:`~autopilot.flight.arming` (pre-arm checks, automatic disarm),
:mod:`~autopilot.flight.land_detector` (landed in every mode),
:mod:`~autopilot.flight.navigator` (the modes' goals: take-off, hold, land,
reposition, orbit, follow), :mod:`~autopilot.flight.setpoints` (the carrot
and the controller setpoints), :mod:`~autopilot.flight.mission_executor`,
:mod:`~autopilot.flight.rtl`, :mod:`~autopilot.flight.mode_switch` (which mode a ground station may switch to),
:mod:`~autopilot.flight.pilot_inputs` (sticks and offboard stream),
:mod:`~autopilot.flight.stream_loss` (their two failsafes), and
:mod:`~autopilot.flight.failsafes` for the others.  The parts read the
machine as a :class:`~autopilot.flight.mode_host.FlightState` and ask of it
through :class:`~autopilot.flight.mode_host.ModeRequests`, and are handed
the sibling parts they use.  Armed on the ground, the
rotors idle (``update`` returns None) except in MANUAL, until a takeoff
command, a mission, the throttle stick (ALTCTL, POSCTL, above 60 %) or an
offboard setpoint above the ground lifts off.
"""

from __future__ import annotations

import numpy as np

from autopilot.control.interface import Setpoint
from autopilot.flight.arming import Arming
from autopilot.flight.fence import Geofence, Zone
from autopilot.flight.follow import TargetTracker
from autopilot.flight.land_detector import LandDetector
from autopilot.flight.mission_executor import MissionExecutor
from autopilot.flight.mode_switch import ModeSwitch
from autopilot.flight.mode_types import (  # noqa: F401  (the modes' vocabulary, importable from here as before)
    ACCEPTED,
    NEEDS_POSITION,
    NEEDS_STICKS,
    OFFBOARD_LOSS_ACTIONS,
    PX4_MODES,
    Estimate,
    LandedState,
    MissionStep,
    Mode,
    ModeConfig,
    OffboardTarget,
    Outcome,
    Result,
    Sticks,
    mode_from_px4,
    mode_from_px4_main_sub,
    px4_custom_mode,
)  # fmt: skip
from autopilot.flight.navigator import Navigator
from autopilot.flight.orbit import OrbitSpec
from autopilot.flight.pilot_inputs import PilotInputs, all_finite
from autopilot.flight.rtl import ReturnToLaunch
from autopilot.flight.setpoints import SetpointGenerator, manual_setpoint, offboard_attitude_setpoint
from autopilot.flight.stream_loss import StreamLoss
from autopilot.flight.takeoff_ramp import TakeoffRamp, TakeoffState

# members read every sample, bound once (an Enum class's attribute lookup runs EnumType's __getattr__ hook)
_ALTCTL, _MANUAL, _MISSION, _OFFBOARD, _ON_GROUND, _RTL = (
    Mode.ALTCTL, Mode.MANUAL, Mode.MISSION, Mode.OFFBOARD, LandedState.ON_GROUND, Mode.RTL)  # fmt: skip
_SPOOLUP = TakeoffState.SPOOLUP


class ModeMachine:
    """Arming, flight modes and their setpoints.

    Parameters
    ----------
    config : ModeConfig
    position_sensor : bool
        Whether the vehicle has a horizontal position estimate (POSCTL,
        OFFBOARD, MISSION and RTL need one).
    ground_z_m : float
        Height of the CG above the ground when resting, m.
    hover_thrust_n : float
        Collective thrust that holds hover (manual mode's mid-stick).
    """

    def __init__(self, config: ModeConfig, position_sensor: bool, ground_z_m: float, hover_thrust_n: float):
        self.position_sensor = position_sensor
        self.ground_z_m = ground_z_m
        self.hover_thrust_n = hover_thrust_n
        self.nav = SetpointGenerator(config, ground_z_m)
        self.takeoff_ramp = TakeoffRamp()  # its parameters from the config (below)
        self.config = config
        self.mode = Mode.POSCTL if position_sensor else Mode.ALTCTL
        self.land_detector = LandDetector(ground_z_m, hover_thrust_n)
        self.events: list[tuple[str, str]] = []  # (severity, text) for STATUSTEXT
        self.pilot = PilotInputs()
        self.target = TargetTracker()  # the follow target (FOLLOW_TARGET reports)
        # the parts read this machine as a FlightState and ask of it as ModeRequests (autopilot.flight.mode_host)
        self.navigator = Navigator(self, self, self.nav, self.pilot, self.target, self.land_detector)
        self.rtl = ReturnToLaunch(self, self, self.navigator)
        self.missions = MissionExecutor(self, self, self.navigator, self.rtl, self.land_detector)
        self.stream_loss = StreamLoss(self, self, self.navigator, self.rtl, self.pilot)
        self.arming = Arming(self, self, self.navigator, self.land_detector, self.stream_loss, self.missions,
                             home_m=(0.0, 0.0, ground_z_m))  # fmt: skip
        self.switch = ModeSwitch(self, self, self.navigator, self.rtl, self.missions, self.stream_loss)
        self._now = 0.0
        self._last_update: float | None = None
        self._last_estimate: Estimate | None = None
        self.needs_controller_reset = False
        self.fence_zones: tuple[Zone, ...] = ()  # the uploaded fence plan (autopilot.flight.fence)
        self._fence: tuple[tuple, Geofence] | None = None  # (its inputs, the fence built of them)
        self.rally_points_m: tuple[tuple[float, float, float], ...] = ()  # the uploaded rally points, K0

    # ------------------------------------------------------------ state
    @property
    def config(self) -> ModeConfig:
        return self._config

    @config.setter
    def config(self, config: ModeConfig) -> None:  # parameters change it in flight
        self._config = self.nav.config = config
        ramp = self.takeoff_ramp  # COM_SPOOLUP_TIME, MPC_TKO_RAMP_T, MPC_TKO_SPEED
        ramp.spoolup_s, ramp.ramp_s, ramp.takeoff_speed_m_s = (config.spoolup_s, config.takeoff_ramp_s,
                                                              config.takeoff_speed_m_s)  # fmt: skip

    @property
    def landed_state(self) -> LandedState:
        return self.land_detector.state

    @landed_state.setter
    def landed_state(self, state: LandedState) -> None:
        self.land_detector.state = state

    armed = property(lambda self: self.arming.armed, doc="Armed (the arming part's flag).")
    home_m = property(lambda self: self.arming.home_m, doc="Home: where the vehicle rested when it armed (K0, m).")
    orbit = property(lambda self: self.navigator.orbit, doc="The orbit being flown (Mode.ORBIT), or None.")
    offboard_lost = property(lambda self: self.stream_loss.offboard_lost, doc="The offboard-loss failsafe holds.")
    rc_lost = property(lambda self: self.stream_loss.rc_lost, doc="The RC-loss failsafe holds.")
    now_s = property(lambda self: self._now, doc="The time of the last tick, s.")
    ticked = property(lambda self: self._last_update is not None, doc="Ticked at least once.")
    last_estimate = property(lambda self: self._last_estimate, doc="The last finite estimate (None before any).")
    mission = property(lambda self: self.missions.steps, doc="The uploaded mission (MissionStep s, K0).")
    cruise_speed_m_s = property(lambda self: self.navigator.cruise_speed_m_s, doc="Automatic moves' speed, m/s.")
    mission_index = property(lambda self: self.missions.index, doc="The current mission step (index).")
    mission_infeasible = property(lambda self: self.missions.infeasible,
                                  doc="Why the uploaded mission cannot be flown (a fence violation), or None.")
    _carrot = property(lambda self: self.nav.carrot)  # for tests and benchmarks that look at the setpoint
    _goal = property(lambda self: self.nav.goal)
    _sticks = property(lambda self: self.pilot.sticks)

    def say(self, text: str, severity: str = "INFO") -> None:
        """Announce ``text`` (STATUSTEXT), in order with the mode changes."""
        self.events.append((severity, text))

    def request_controller_reset(self) -> None:
        """Reset the controller's integrators before the next sample (the autopilot reads the flag)."""
        self.needs_controller_reset = True

    def drain_events(self) -> list[tuple[str, str]]:
        out, self.events = self.events, []
        return out

    missions_reached = property(lambda self: bool(self.missions.reached), doc="Mission steps reached, not drained.")

    def drain_reached(self) -> list[int]:
        out, self.missions.reached = self.missions.reached, []
        return out

    # (the parts' fields read directly: asked several times a sample)
    flying = property(lambda self: self.arming.armed and self.land_detector.state != _ON_GROUND
                      and self.takeoff_ramp.state != _SPOOLUP, doc="Armed, in the air (or taking off, spooled up).")
    sticks_active = property(lambda self: self.pilot.sticks_live(self._now, self.config.rc_timeout_s))
    offboard_active = property(lambda self: self.pilot.offboard_live(self._now, self.config.offboard_timeout_s))

    def estimated_position(self) -> np.ndarray:
        """The last estimated position (K0, m); home before the first tick."""
        if self._last_estimate is None:
            return self.home_m.copy()
        return np.asarray(self._last_estimate.position_m, dtype=float).copy()

    def estimated_yaw(self) -> float:
        """The last estimated yaw (K0, rad)."""
        return 0.0 if self._last_estimate is None else float(self._last_estimate.euler_rad[2])

    @property
    def position_estimate_valid(self) -> bool:
        """A position sensor is fitted and the last estimate's horizontal position is valid (PX4's ``xy_valid``)."""
        return self.position_sensor and (self._last_estimate is None or bool(self._last_estimate.position_valid))

    @property
    def fence(self) -> Geofence:
        """The geofence: GF_MAX_HOR_DIST / GF_MAX_VER_DIST and the uploaded fence plan.

        Built again only when one of the three changed (the failsafes ask every sample).
        """
        key = (self._config.geofence_radius_m, self._config.geofence_altitude_m, self.fence_zones)
        cached = self._fence
        if cached is None or cached[0] != key:
            cached = self._fence = (key, Geofence(*key))
        return cached[1]

    def inside_fence(self, goal) -> bool:
        """Whether ``goal`` (K0, m) lies inside the geofence."""
        return self.fence.contains(goal, self.home_m, self.ground_z_m)

    def fence_violation(self, position_m) -> str | None:
        """Why the vehicle at ``position_m`` is outside the fence (horizontally only with a position sensor)."""
        fence = self.fence
        if not fence.enabled:
            return None  # no fence (the failsafe asks every sample)
        return fence.violation(position_m, self.home_m, self.ground_z_m, horizontal=self.position_sensor)

    def position_refusal(self, what: str) -> Outcome | None:
        """Why ``what`` is refused for want of a position sensor, or None."""
        if not self.position_sensor:
            return Outcome(Result.DENIED, f"{what} needs a position sensor (start with --position-sensor)")
        return None

    # ------------------------------------------------------------ commands
    def arm(self, preflight_problems: list[str], force: bool = False) -> Outcome:
        """Arm. ``preflight_problems`` are the failed pre-arm checks (ignored when forced)."""
        return self.arming.arm(preflight_problems, force)

    def disarm(self, force: bool = False) -> Outcome:
        return self.arming.disarm(force)

    def set_home(self, home_m) -> None:
        """DO_SET_HOME (K0, m): kept when the vehicle arms."""
        self.arming.set_home(home_m)

    def takeoff(self, altitude_m: float | None = None) -> Outcome:
        """Take off to ``altitude_m`` above home (None/NaN: MIS_TAKEOFF_ALT)."""
        return self.navigator.takeoff(altitude_m)

    def land(self) -> Outcome:
        return self.navigator.land()

    def return_to_launch(self) -> Outcome:
        return self.rtl.command()

    def hold(self) -> Outcome:
        return self.navigator.hold()

    def set_mode(self, mode: Mode) -> Outcome:
        """Switch to ``mode`` (DO_SET_MODE / SET_MODE: :mod:`autopilot.flight.mode_switch`)."""
        return self.switch.set_mode(mode)

    def request_mode(self, mode: Mode) -> None:
        """Fly ``mode`` from now on (announced; a landing, RTL or mission step in hand is given up)."""
        if mode != self.mode:
            self.say(f"Mode {self.mode.value} -> {mode.value}")
            if self.landed_state == LandedState.LANDING:
                self.landed_state = LandedState.IN_AIR  # a landing given up (a new landing says LANDING again)
            self.rtl.reset()
            self.missions.mode_left()
        self.mode = mode

    def reposition(self, x_m: float | None, y_m: float | None, z_m: float | None, yaw_rad: float | None) -> Outcome:
        """Fly to a point (K0; None keeps the current coordinate), then hold there."""
        return self.navigator.reposition(x_m, y_m, z_m, yaw_rad)

    def start_orbit(self, spec: OrbitSpec) -> Outcome:
        """DO_ORBIT: fly to the circle, then round it (autopilot.flight.orbit)."""
        return self.navigator.start_orbit(spec)

    def change_speed(self, speed_m_s: float) -> Outcome:
        """DO_CHANGE_SPEED: the horizontal speed of automatic moves until disarm or a new mission."""
        return self.navigator.change_speed(speed_m_s)

    # ------------------------------------------------------------ missions (autopilot.flight.mission_executor)
    def set_mission(self, steps: tuple[MissionStep, ...]) -> None:
        """A new mission (already validated and converted to K0)."""
        self.missions.load(steps)

    def set_mission_infeasible(self, reason: str | None) -> None:
        """Mark the uploaded mission unflyable for ``reason`` (None: flyable), as PX4's feasibility check does."""
        self.missions.infeasible = reason

    def set_mission_current(self, index: int) -> None:
        """Make step ``index`` (an index into :attr:`mission`) the current one."""
        self.missions.set_current(index)

    def start_mission(self) -> Outcome:
        return self.missions.start()

    def start_mission_at(self, index: int) -> Outcome:
        """Fly the mission from step ``index`` now, running or not (DO_LAND_START's jump, as PX4's navigator)."""
        return self.missions.start_at(index)

    # ------------------------------------------------------------ pilot inputs (autopilot.flight.pilot_inputs)
    def sticks(self, sticks: Sticks | None, now_s: float) -> None:
        """RC input (None releases the sticks). Out-of-range values are clipped, non-finite ones centred."""
        self.pilot.set_sticks(sticks, now_s)
        if sticks is not None:
            self.stream_loss.rc_lost = False

    def offboard_setpoint(self, target: OffboardTarget, now_s: float) -> None:
        """A setpoint of the offboard stream (fields with a non-finite value are taken as not given)."""
        self.pilot.set_offboard(target, now_s)

    # ------------------------------------------------------------ the tick
    def update(self, now_s: float, est: Estimate, thrust_cmd_n: float | None = None) -> Setpoint | None:
        """One control sample: the setpoint to fly, or None when the rotors should idle/stop.

        ``thrust_cmd_n`` is the collective thrust last commanded (landed detection;
        None: unknown, taken as low).  An estimate with non-finite numbers is
        ignored (the last finite one stands in).
        """
        last = self._last_update
        dt = now_s - last if last is not None else 0.0
        self._last_update = now_s
        self._now = now_s
        if est.finite or all_finite(est.position_m, est.velocity_m_s, est.euler_rad):
            self._last_estimate = est
        elif self._last_estimate is not None:
            est = self._last_estimate
        else:
            est = Estimate(self.home_m.copy(), np.zeros(3), np.zeros(3), position_valid=False)
            self._last_estimate = est
        c, nav = self._config, self.nav
        if nav.carrot is None:
            self.navigator.reset_carrot(self.estimated_position())
            nav.valid = False
        pilot = self.pilot
        if pilot.sticks is not None and now_s - pilot.sticks_time > c.rc_timeout_s:
            self.stream_loss.rc_timed_out()
        ramp, arming, detector = self.takeoff_ramp, self.arming, self.land_detector
        ramp.update(now_s, dt, arming.armed, detector.state)
        if not arming.armed:
            nav.valid = False
            detector.update_disarmed(float(est.position_m[2]), float(est.velocity_m_s[2]))
            return None
        if arming.armed_at_s is None:
            arming.armed_at_s = now_s
        mode = self.mode
        if ramp.state == _SPOOLUP and mode != _MANUAL:  # (ramp.spooling_up)
            return None  # armed less than COM_SPOOLUP_TIME ago: idle, whatever is asked (PX4)
        if mode == _OFFBOARD and not self.offboard_active:
            self.stream_loss.offboard_timed_out()
        if self.mode == _MANUAL and not self.sticks_active:
            self.stream_loss.manual_without_sticks()
        self._detect_landing(now_s, est, thrust_cmd_n)
        if detector.state == _ON_GROUND:
            if self.mode == _MISSION and self.missions.running:
                if (step := self.missions.current) is not None and step.kind in ("land", "rtl"):
                    self.missions.tick(est)  # a land (or RTL) step is reached on touchdown (the next may take off)
            if detector.state == _ON_GROUND:
                arming.tick_on_ground(now_s)
                if not arming.armed or self.mode != _MANUAL:
                    nav.valid = False
                    return None
        if self.mode == _MANUAL:
            nav.yaw_rad = float(est.euler_rad[2])  # leaving MANUAL holds the heading flown
            nav.valid = False
            return manual_setpoint(self.pilot.sticks, nav.yaw_rad, c, self.hover_thrust_n)
        if self.mode == _OFFBOARD and self.pilot.offboard.attitude is not None:
            nav.valid = False
            return offboard_attitude_setpoint(self.pilot.offboard)
        self.navigator.ensure_carrot()  # after MANUAL, attitude setpoints, lift-off from the ground
        if self.mode == _RTL:
            self.rtl.tick(est.position_m)
        elif self.mode == _MISSION:
            self.missions.tick(est)
        self.navigator.fly(est, dt)
        nav.valid = True
        if self.mode == _ALTCTL:
            return nav.altitude_setpoint(est.position_m, self.pilot.sticks if self.sticks_active else None)
        return nav.position_setpoint(self.position_estimate_valid)

    def _detect_landing(self, now_s: float, est: Estimate, thrust_cmd_n: float | None) -> None:
        """Feed the land detector (autopilot.flight.land_detector) with what is being flown."""
        z_m, vz_m_s = float(est.position_m[2]), float(est.velocity_m_s[2])
        if self.land_detector.steady_in_air(z_m, vz_m_s):
            return  # high or moving: neither a touchdown nor a take-off this sample
        nav = self.nav
        carrot_z = nav.carrot.position[2] if self.land_detector.state != _ON_GROUND and nav.valid else None
        event = self.land_detector.judge(now_s, z_m, vz_m_s, thrust_cmd_n,
                                         self.mode, self.pilot, sticks_live=lambda: self.sticks_active,
                                         offboard_live=lambda: self.offboard_active, carrot_z_m=carrot_z)  # fmt: skip
        if event == "takeoff":
            self.needs_controller_reset = True
        elif event == "landed":
            self.say("Landing detected")
