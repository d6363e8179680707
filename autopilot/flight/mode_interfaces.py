"""What the failsafes and each MAVLink handler may read of the mode machine and ask of it.

The mode machine's own parts see it through :mod:`autopilot.flight.mode_host`;
the parts beside it (the failsafe monitor, the command, mission, setpoint and
stick handlers) are handed it as one of these narrower protocols, each
listing what that part uses, as PX4's failsafe framework and MAVLink
receivers reach the commander through topics, not through its object.
``tests/test_project.py`` checks that each part imports none of the
ModeMachine and touches nothing of it outside its protocol, and that the
machine provides every member.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from autopilot.flight.fence import Geofence, Zone
from autopilot.flight.follow import TargetTracker
from autopilot.flight.mode_host import FlightState
from autopilot.flight.mode_types import Mode, ModeConfig, MissionStep, OffboardTarget, Outcome, Sticks
from autopilot.flight.orbit import Orbit, OrbitSpec

__all__ = ["FailsafeHost", "CommandHost", "MissionHost", "SetpointHost", "StickHost"]


class _Actions(Protocol):
    """The flight actions a command or a failsafe asks for."""

    def hold(self) -> Outcome: ...

    def land(self) -> Outcome: ...

    def return_to_launch(self) -> Outcome: ...

    def disarm(self, force: bool = False) -> Outcome: ...


class FailsafeHost(FlightState, _Actions, Protocol):
    """The failsafe monitor's view: the flight state, the stream-loss flags, announcements and actions."""

    @property
    def rc_lost(self) -> bool: ...

    @property
    def offboard_lost(self) -> bool: ...

    def say(self, text: str, severity: str = "INFO") -> None: ...


class CommandHost(_Actions, Protocol):
    """The command handlers' view (COMMAND_LONG/INT, SET_MODE): the commander's commands."""

    @property
    def mode(self) -> Mode: ...

    @property
    def home_m(self) -> np.ndarray: ...

    @property
    def orbit(self) -> Orbit | None: ...

    def estimated_position(self) -> np.ndarray: ...

    def arm(self, preflight_problems: list[str], force: bool = False) -> Outcome: ...

    def set_home(self, home_m) -> None: ...

    @property
    def position_estimate_valid(self) -> bool: ...

    def takeoff(self, altitude_m: float | None = None) -> Outcome: ...

    def set_mode(self, mode: Mode) -> Outcome: ...

    def reposition(self, x_m: float | None, y_m: float | None, z_m: float | None, yaw_rad: float | None) -> Outcome: ...

    def start_orbit(self, spec: OrbitSpec) -> Outcome: ...

    def change_speed(self, speed_m_s: float) -> Outcome: ...


class MissionHost(Protocol):
    """The mission bridge's view: the uploaded mission, fence and rally points, and the mission commands."""

    fence_zones: tuple[Zone, ...]
    rally_points_m: tuple[tuple[float, float, float], ...]

    @property
    def mode(self) -> Mode: ...

    @property
    def home_m(self) -> np.ndarray: ...

    @property
    def mission(self) -> tuple[MissionStep, ...]: ...

    @property
    def mission_index(self) -> int: ...

    @property
    def mission_infeasible(self) -> str | None: ...

    @property
    def fence(self) -> Geofence: ...

    @property
    def ground_z_m(self) -> float: ...

    @property
    def position_sensor(self) -> bool: ...

    @property
    def flying(self) -> bool: ...

    @property
    def now_s(self) -> float: ...

    def estimated_position(self) -> np.ndarray: ...

    def set_mission_infeasible(self, reason: str | None) -> None: ...

    @property
    def missions_reached(self) -> bool: ...  # mission steps reached and not yet drained

    def drain_reached(self) -> list[int]: ...

    def set_mission(self, steps: tuple[MissionStep, ...]) -> None: ...

    def set_mission_current(self, index: int) -> None: ...

    def start_mission(self) -> Outcome: ...

    def start_mission_at(self, index: int) -> Outcome: ...


class SetpointHost(Protocol):
    """The offboard and follow-target handlers' view."""

    hover_thrust_n: float
    target: TargetTracker

    @property
    def config(self) -> ModeConfig: ...

    @property
    def ground_z_m(self) -> float: ...

    def estimated_position(self) -> np.ndarray: ...

    def estimated_yaw(self) -> float: ...

    def inside_fence(self, goal) -> bool: ...

    def offboard_setpoint(self, target: OffboardTarget, now_s: float) -> None: ...


class StickHost(Protocol):
    """The RC and MANUAL_CONTROL handler's view: the sticks."""

    def sticks(self, sticks: Sticks | None, now_s: float) -> None: ...
