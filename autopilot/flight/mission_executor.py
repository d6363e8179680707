"""The mission executor: flies an uploaded mission step by step (PX4's mission navigator mode).

Steps are :class:`~autopilot.flight.mode_types.MissionStep` s, already
validated and in K0.  A mission started on the ground climbs first (to
MIS_TAKEOFF_ALT, or the first step's altitude if higher), as PX4 does; a
take-off (and an RTL step's climb) is judged by altitude alone; waypoints
and loiters hold for their time once reached, a delay where the last step
left it; a DO_JUMP goes back to its target while it has repeats left (the
counts kept until disarm or a new mission, as PX4); a land step flies over its
point, then lands, and is reached on touchdown; speed changes and markers are
done as soon as they begin.  Each step reached is reported (MISSION_ITEM_REACHED).
"""

from __future__ import annotations

import math

import numpy as np

from autopilot.flight.land_detector import LandDetector
from autopilot.flight.mode_host import FlightState, ModeRequests
from autopilot.flight.mode_types import ACCEPTED, Estimate, LandedState, MissionStep, Mode, Outcome, Result
from autopilot.flight.navigator import Navigator
from autopilot.flight.rtl import ReturnToLaunch

_MAX_SKIPS = 20  # steps begun without one flown, per mission step, before a jump loop is given up

__all__ = ["MissionExecutor"]


def _coord(v: float | None, default: float) -> float:
    """``v`` unless it is None or not finite (mission coordinates: keep the current)."""
    return default if v is None or not math.isfinite(v) else float(v)


class MissionExecutor:
    """The mission, the current step and its progress.

    Parameters
    ----------
    state : FlightState
        The mode machine's state (mode, flying, home, the time; read).
    requests : ModeRequests
        The MISSION mode, announcements and controller resets, asked of the mode machine.
    navigator : Navigator
        Whose carrot a step moves, and whose commands (hold, speed, landing) it uses.
    rtl : ReturnToLaunch
        What an RTL step flies.
    land_detector : LandDetector
        Told of the take-off a mission begins with.

    Attributes
    ----------
    steps : tuple of MissionStep
    index : int
        The current step (an index into ``steps``).
    reached : list of int
        Mission seqs reached since last drained.
    running : bool
    infeasible : str or None
        Why the loaded mission may not be flown (PX4's ``mission_result.valid`` false: the
        geofence check of `autopilot.flight.mission_feasibility`), or None.
    """

    def __init__(self, state: FlightState, requests: ModeRequests, navigator: Navigator, rtl: ReturnToLaunch,
                 land_detector: LandDetector) -> None:  # fmt: skip
        self.state = state
        self.requests = requests
        self.navigator = navigator
        self.nav = navigator.nav
        self.rtl = rtl
        self.land_detector = land_detector
        self.steps: tuple[MissionStep, ...] = ()
        self.index = 0
        self.reached: list[int] = []
        self.running = False
        self.infeasible: str | None = None
        self.implicit_takeoff = False  # started on the ground: climbing before the current step
        self._hold_until: float | None = None
        self._land_descending = False  # a land step: over its point, now landing
        self.jumps: dict[int, int] = {}  # a DO_JUMP's seq: the jumps it has made (PX4: kept until disarm or upload)

    # ------------------------------------------------------------ commands
    def load(self, steps: tuple[MissionStep, ...]) -> None:
        """A new mission (already validated and converted to K0); a mission being flown is left for a hold."""
        m = self.state
        self.steps, self.index, self.running = tuple(steps), 0, False
        self.jumps = {}
        self.navigator.cruise_override_m_s = None
        if m.mode == Mode.MISSION:
            if m.flying:
                self.navigator.hold()
            else:
                self.requests.request_mode(Mode.LOITER)

    def set_current(self, index: int) -> None:
        """Make step ``index`` the current one (begun at once while flying the mission)."""
        self.index = max(0, min(int(index), len(self.steps)))
        if self.state.mode == Mode.MISSION:
            self.begin_step()

    def start(self) -> Outcome:
        """Fly the mission from the current step (from the first when it was finished)."""
        if (refusal := self.refusal()) is not None:
            return refusal
        if self.state.mode == Mode.MISSION and self.running:
            return ACCEPTED
        return self.start_at(self.index if self.index < len(self.steps) else 0)

    def start_at(self, index: int) -> Outcome:
        """Fly the mission from step ``index`` now, running or not (DO_LAND_START's jump, as PX4's navigator)."""
        if (refusal := self.refusal()) is not None:
            return refusal
        self.index = max(0, min(int(index), len(self.steps)))
        self.requests.request_mode(Mode.MISSION)
        self.running = True
        self.begin_step()
        return ACCEPTED

    def refusal(self) -> Outcome | None:
        """Why a mission cannot start now (no position sensor, none uploaded, not armed), or None."""
        if (refusal := self.requests.position_refusal("Mission")) is not None:
            return refusal
        if not self.steps:
            return Outcome(Result.DENIED, "Mission denied: no mission uploaded")
        if self.infeasible is not None:  # PX4's commander: the mode's requirement (a valid mission) fails
            return Outcome(Result.DENIED, "Switching to Mission is currently not available")
        if not self.state.armed:
            return Outcome(Result.DENIED, "Mission denied: not armed")
        return None

    # ------------------------------------------------------------ flying it
    def mode_left(self) -> None:
        """The mode changed: a climb or landing of the step in hand is given up."""
        self.implicit_takeoff = False
        self._land_descending = False

    @property
    def current(self) -> MissionStep | None:
        return self.steps[self.index] if self.index < len(self.steps) else None

    def begin_step(self) -> None:
        """Start the current step (skipping those done as they begin); past the last, the mission is finished."""
        m = self.state
        self._hold_until = None
        self.rtl.reset()
        self._land_descending = False
        self.implicit_takeoff = False
        if m.landed_state == LandedState.LANDING:
            self.land_detector.state = LandedState.IN_AIR  # a land step left (set_mission_current)
        if m.flying:
            self.navigator.ensure_carrot()
        for _ in range(_MAX_SKIPS * max(len(self.steps), 1)):  # (feasible jumps always reach a waypoint)
            if self.index >= len(self.steps):
                break
            step = self.steps[self.index]
            if step.kind == "jump" and self._jump(step):
                continue
            if not self._skip_step(step):
                break
            self.reached.append(step.seq)
            self.index += 1
        else:
            self.index = len(self.steps)  # a loop of jumps without a waypoint (the feasibility check refuses it)
        if self.index >= len(self.steps):
            self.running = False
            self.requests.say("Mission finished")
            if m.flying:
                self.navigator.hold()
            return
        step = self.steps[self.index]
        c, nav = m.config, self.nav
        if step.kind == "takeoff" or not m.flying:
            # a takeoff step, or a mission started on the ground: climb first (as PX4 does)
            if step.kind == "takeoff":
                alt = _coord(step.target_m[2], m.home_m[2] + c.takeoff_altitude_m)
            else:
                alt = max(m.home_m[2] + c.takeoff_altitude_m, _coord(step.target_m[2], -math.inf))
                self.implicit_takeoff = True
            if not m.flying:
                p = m.estimated_position()
                self.navigator.reset_carrot([p[0], p[1], m.ground_z_m])
                self.requests.request_controller_reset()
                self.land_detector.state = LandedState.TAKEOFF
            here = self.navigator.ref()
            nav.set_goal([here[0], here[1], alt])
        else:
            here = self.navigator.ref()
            if step.kind in ("waypoint", "loiter_time"):
                nav.set_goal([_coord(v, here[i]) for i, v in enumerate(step.target_m)])
            elif step.kind == "land":
                nav.set_goal([_coord(step.target_m[0], here[0]), _coord(step.target_m[1], here[1]), here[2]])
            elif step.kind == "rtl":
                self.rtl.start()
        if step.yaw_rad is not None and math.isfinite(step.yaw_rad):
            nav.yaw_rad = float(step.yaw_rad)

    def _jump(self, step: MissionStep) -> bool:
        """A DO_JUMP with repeats left: count one, go back to its target (the step at or after its seq)."""
        done = self.jumps.get(step.seq, 0)
        if 0 <= step.repeat <= done:
            return False  # used up: passed over as a marker
        self.jumps[step.seq] = done + 1
        self.index = next((k for k, s in enumerate(self.steps) if s.seq >= step.jump_to_seq), len(self.steps))
        return True

    def _skip_step(self, step: MissionStep) -> bool:
        """Done as soon as they begin: speed changes, markers (home row, land start, camera, gimbal), land/RTL grounded."""
        if step.kind == "speed":
            if step.speed_m_s is not None:
                self.navigator.change_speed(step.speed_m_s)  # out of range (e.g. -1, "no change"): ignored
            return True
        if step.kind in ("land", "rtl"):
            return not self.state.flying
        return step.kind not in ("takeoff", "waypoint", "loiter_time", "delay")

    def tick(self, est: Estimate) -> None:
        """One sample: judge the current step, and go on to the next when it is done."""
        if not self.running or self.index >= len(self.steps):
            return
        m = self.state
        step = self.steps[self.index]
        pos = np.asarray(est.position_m, dtype=float)
        # a takeoff (or RTL's climb) is judged by altitude alone, as PX4 does
        climbing = step.kind == "takeoff" or self.implicit_takeoff or (step.kind == "rtl" and self.rtl.climbing)
        arrived = self.navigator.arrived(pos, step.acceptance_radius_m, horizontal=not climbing)
        if self.implicit_takeoff:
            if arrived:
                self.implicit_takeoff = False
                if m.landed_state == LandedState.TAKEOFF:
                    self.land_detector.state = LandedState.IN_AIR
                self.begin_step()  # now the step itself
            return
        if step.kind == "land":
            if arrived and not self._land_descending:
                self._land_descending = True
                self.navigator.start_land()
            elif m.landed_state == LandedState.ON_GROUND and self._land_descending:
                self._advance(step)
            return
        if step.kind == "rtl":
            self.rtl.step(arrived)
            if self.rtl.phase == "done":
                self._advance(step)
            return
        if not arrived and step.kind != "delay":  # a delay counts from when it became current (PX4's navigator)
            return
        if step.kind == "takeoff":
            if m.landed_state == LandedState.TAKEOFF:
                self.land_detector.state = LandedState.IN_AIR
            self._advance(step)
        elif step.kind in ("waypoint", "loiter_time", "delay"):  # a delay holds where the last step left it
            if self._hold_until is None:
                hold = 0.0 if math.isnan(step.hold_s) else step.hold_s  # inf: a loiter for ever
                self._hold_until = m.now_s + max(hold, 0.0)
            if m.now_s >= self._hold_until:
                self._advance(step)

    def _advance(self, step: MissionStep) -> None:
        self.reached.append(step.seq)
        self.index += 1
        self.begin_step()
