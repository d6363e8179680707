"""Setpoint generation: the "carrot" the controllers fly, and the setpoints built from it.

Positions are in the paper's inertial frame (K0: x north, y west, z up, m),
relative to the point where the simulation started; the ground is z = 0.
Setpoints move toward their goal at bounded speed: the linear controllers see
small errors even for a far goal.  The carrot moves at most the cruise speed
horizontally and the climb (or, landing, the land) speed vertically per
second, and does not jump when the mode changes while flying (hold, land,
RTL, reposition and mission steps start from where the carrot is); it is
placed on the estimate only when it was not being flown (after MANUAL,
attitude offboard setpoints, on the ground).  Offboard position setpoints are
flown as given (the client's trajectory).  PX4's navigator and flight tasks
play this part; which goal to fly is the modes' (:mod:`autopilot.flight.modes`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from autopilot.control.interface import Setpoint, position_setpoint as _position_setpoint
from autopilot.flight import sticks as stick_map
from autopilot.flight.mode_types import ModeConfig, OffboardTarget, Sticks
from autopilot.flight.orbit import Orbit

__all__ = ["BELOW_GROUND_M", "SetpointGenerator", "manual_setpoint", "manual_thrust", "offboard_attitude_setpoint"]

BELOW_GROUND_M = 0.5  # landing aims this far below the resting height: touch down for sure
OFFBOARD_SPEED_MAX_M_S = 20.0  # velocity-only offboard setpoints are clipped to this


@dataclass
class Carrot:
    """The moving setpoint: position and velocity (K0, m and m/s)."""

    position: np.ndarray
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))


_ZERO3 = np.zeros(3).tobytes()


def wrap(a: float) -> float:
    """An angle in [-pi, pi] (rad)."""
    return math.remainder(a, 2 * math.pi)


class SetpointGenerator:
    """The carrot, its goal and the heading setpoint; moves them and builds controller :class:`Setpoint` s.

    Parameters
    ----------
    config : ModeConfig
        Speeds, acceptance radii and the geofence's radius and ceiling.
    ground_z_m : float
        Height of the CG above the ground when resting, m.

    Attributes
    ----------
    carrot : Carrot or None
    valid : bool
        The carrot is what was flown last sample (it moves on from there).
    goal : numpy.ndarray or None
        Where the carrot is heading (K0, m).
    descending : bool
        Landing: the carrot's vertical speed is the land speed.
    yaw_rad : float
        The heading setpoint (K0, rad).
    """

    def __init__(self, config: ModeConfig, ground_z_m: float):
        self.config = config
        self.ground_z_m = ground_z_m
        self.carrot: Carrot | None = None
        self.valid = False
        self.goal: np.ndarray | None = None
        self.descending = False
        self.yaw_rad = 0.0
        self._key: tuple | None = None  # what _setpoint was built from
        self._setpoint: Setpoint | None = None

    # ------------------------------------------------------------ placing
    def reset(self, p, yaw_rad: float | None = None) -> None:
        """Put the carrot (and the goal) at ``p``; heading ``yaw_rad`` when given."""
        self.carrot = Carrot(np.array(p, dtype=float))
        self.valid = True
        self.set_goal(self.carrot.position.copy())
        if yaw_rad is not None:
            self.yaw_rad = float(yaw_rad)

    def ensure(self, here_m, yaw_rad: float | None = None) -> None:
        """Put the carrot at ``here_m`` unless it is being flown."""
        if not self.valid or self.carrot is None:
            self.reset(here_m, yaw_rad)

    def set_goal(self, goal, descending: bool = False) -> None:
        self.goal = np.array(goal, dtype=float)
        self.descending = descending

    def hold(self, flying: bool, here_m, yaw_rad: float | None = None) -> None:
        """Hold: stop the carrot where it is (or, not flying, put it on the ground below ``here_m``)."""
        if not flying:
            self.reset([here_m[0], here_m[1], self.ground_z_m], yaw_rad)
            return
        self.ensure(here_m, yaw_rad)
        self.set_goal(self.carrot.position.copy())
        self.carrot.velocity = np.zeros(3)

    def ref(self, here_m) -> np.ndarray:
        """Where the vehicle is meant to be: the carrot when it is being flown, else ``here_m``."""
        if self.valid and self.carrot is not None:
            return self.carrot.position.copy()
        return np.array(here_m, dtype=float)

    def arrived(self, pos: np.ndarray, radius: float | None, horizontal: bool, position_sensor: bool) -> bool:
        """Carrot at the goal and the vehicle near it (``horizontal`` False: by altitude only, as takeoffs)."""
        if self.goal is None:
            return True
        c = self.config
        r = radius if radius is not None and math.isfinite(radius) and radius > 0 else c.acceptance_radius_m
        d = self.goal - pos
        carrot_there = self.carrot is not None and bool(np.array_equal(self.carrot.position, self.goal))
        horizontal_ok = not horizontal or not position_sensor or math.hypot(d[0], d[1]) <= r
        return carrot_there and horizontal_ok and abs(d[2]) <= c.altitude_acceptance_m

    # ------------------------------------------------------------ moving
    def still(self, dt: float) -> bool:
        """`move` would change nothing: no goal, no time, or the carrot at rest on the goal (a hold, most samples)."""
        goal = self.goal
        if goal is None or dt <= 0:
            return True
        carrot = self.carrot
        pos = carrot.position
        at_rest = pos.tobytes() == goal.tobytes() and carrot.velocity.tobytes() == _ZERO3
        return at_rest and all(map(math.isfinite, pos.tolist()))  # (what the move would write is already there)

    def move(self, dt: float, horizontal_m_s: float, climb_m_s: float) -> None:
        """Toward the goal on a straight line, at most ``horizontal_m_s`` and ``climb_m_s`` (descent, land speeds).

        Horizontally the carrot speeds up and brakes at MPC_ACC_HOR (PX4's
        trapezoid): its speed is the least of the cap, the speed it had plus
        ``accel * dt`` and the speed it can still stop from on the goal,
        ``v`` with ``v**2 / (2 accel) + v dt / 2 = remaining`` (the discrete
        braking distance: on that profile each sample sheds exactly
        ``accel * dt``, and the last one, at most ``accel * dt``, lands on the goal).
        """
        if self.still(dt):
            return
        carrot, goal = self.carrot, self.goal
        c = self.config
        d = goal - carrot.position
        dh, dv = math.hypot(d[0], d[1]), abs(d[2])
        a = c.horizontal_accel_m_s2
        v = carrot.velocity
        brake = math.sqrt((0.5 * a * dt) ** 2 + 2.0 * a * dh) - 0.5 * a * dt
        vh = max(min(horizontal_m_s, math.hypot(v[0], v[1]) + a * dt, brake), 1e-3)
        vv = c.land_speed_m_s if self.descending else (climb_m_s if d[2] >= 0 else c.descent_speed_m_s)
        vv = max(vv, 1e-3)
        t_need = max(dh / vh, dv / vv)
        if t_need <= dt:
            carrot.position = goal.copy()
            carrot.velocity = np.zeros(3)
        else:
            carrot.velocity = d / t_need
            carrot.position = carrot.position + carrot.velocity * dt

    def stick_move(self, s: Sticks, dt: float, horizontal: bool, home_m, climb_limit_m_s: float = math.inf) -> None:
        """ALTCTL/POSCTL: the sticks move the carrot (and goal): climb rate, POSCTL's velocity, yaw rate.

        ``horizontal``: POSCTL (the sticks move it horizontally too); never out
        through the geofence's ceiling or radius round ``home_m``; never climbing faster than ``climb_limit_m_s``
        (the take-off's ramp).
        """
        c = self.config
        old = self.carrot.position
        goal = old.copy()
        climb = min(stick_map.climb_rate_m_s(s, c), climb_limit_m_s)
        goal[2] = max(goal[2] + climb * dt, min(old[2], self.ground_z_m - BELOW_GROUND_M))
        if c.geofence_altitude_m > 0 and goal[2] > max(old[2], self.ground_z_m + c.geofence_altitude_m):
            goal[2] = old[2]  # not up through the fence
        if horizontal:
            vx, vy = stick_map.horizontal_velocity_m_s(s, self.yaw_rad, c)
            goal[0] += vx * dt
            goal[1] += vy * dt
            if c.geofence_radius_m > 0:
                r_new = math.hypot(goal[0] - home_m[0], goal[1] - home_m[1])
                r_old = math.hypot(old[0] - home_m[0], old[1] - home_m[1])
                if r_new > max(r_old, c.geofence_radius_m):
                    goal[0:2] = old[0:2]  # not out through the fence
        self.yaw_rad = wrap(self.yaw_rad + stick_map.yaw_rate_rad_s(s, c) * dt)
        self.set_goal(goal)
        self.carrot.velocity = (goal - old) / dt
        self.carrot.position = goal.copy()

    def offboard_move(self, t: OffboardTarget, dt: float) -> None:
        """Offboard position (and velocity) setpoints as given; velocity-only ones integrated into the carrot."""
        carrot = self.carrot
        if t.yaw_rad is not None:
            self.yaw_rad = float(t.yaw_rad)
        elif t.yaw_rate_rad_s is not None:
            self.yaw_rad = wrap(self.yaw_rad + t.yaw_rate_rad_s * max(dt, 0.0))
        if t.position_m is not None:
            carrot.position = np.asarray(t.position_m, dtype=float).copy()
            carrot.velocity = np.asarray(t.velocity_m_s if t.velocity_m_s is not None else (0.0, 0.0, 0.0), dtype=float)
        elif t.velocity_m_s is not None:
            vel = np.asarray(t.velocity_m_s, dtype=float)
            speed = float(np.linalg.norm(vel))
            if speed > OFFBOARD_SPEED_MAX_M_S:
                vel = vel * (OFFBOARD_SPEED_MAX_M_S / speed)
            p = carrot.position + vel * max(dt, 0.0)
            floor = self.ground_z_m - BELOW_GROUND_M
            if p[2] < floor:  # do not bury the carrot: climbing again starts at once
                p[2], vel = floor, np.array([vel[0], vel[1], 0.0])
            carrot.position, carrot.velocity = p, vel
        else:
            carrot.velocity = np.zeros(3)  # yaw only: hold where the carrot is
        self.set_goal(carrot.position.copy())

    def orbit_move(self, orbit: Orbit, pos: np.ndarray, dt: float, position_sensor: bool) -> bool:
        """Approach (the carrot flies to the circle), then run round it; True on reaching the circle."""
        if not orbit.circling:
            radius = max(0.1 * orbit.spec.radius_m, self.config.acceptance_radius_m)
            if self.arrived(pos, radius, True, position_sensor):
                orbit.circling = True
                return True
            return False
        p, v = orbit.advance(dt)
        self.carrot.position, self.carrot.velocity = p, v
        self.set_goal(p)
        self.yaw_rad = orbit.yaw(p, v, self.yaw_rad)
        return False

    # ------------------------------------------------------------ setpoints
    def position_setpoint(self, position_valid: bool) -> Setpoint:
        """The carrot as a setpoint (no valid position: level, altitude held)."""
        mode = "position" if position_valid else "altitude"
        key = (mode, tuple(self.carrot.position.tolist()), tuple(self.carrot.velocity.tolist()), self.yaw_rad)
        if key != self._key:  # holding still, the same Setpoint serves (the controller caches its vector)
            self._key = key
            self._setpoint = _position_setpoint(mode, key[1], key[2], float(self.yaw_rad))
        return self._setpoint

    def altitude_setpoint(self, here_m, sticks: Sticks | None) -> Setpoint:
        """ALTCTL (PX4): the carrot's altitude and heading; roll and pitch from the sticks, horizontal position free."""
        self.carrot.position[0:2] = np.asarray(here_m[0:2], dtype=float)  # a later hold starts from here
        self.carrot.velocity[0:2] = 0.0
        roll, pitch = stick_map.tilt_rad(sticks, self.config, altitude_hold=True) if sticks is not None else (0.0, 0.0)
        p, v = self.carrot.position, self.carrot.velocity
        return Setpoint(mode="altitude", position_m=(float(p[0]), float(p[1]), float(p[2])),
                        velocity_m_s=(0.0, 0.0, float(v[2])), yaw_rad=float(self.yaw_rad),
                        roll_rad=float(roll), pitch_rad=float(pitch))  # fmt: skip


def manual_thrust(s: Sticks, hover_thrust_n: float) -> float:
    """MANUAL's collective: the throttle stick, mid-stick hover (N)."""
    return hover_thrust_n * 2.0 * min(max(s.throttle, 0.0), 1.0)


def manual_setpoint(s: Sticks, yaw_rad: float, config: ModeConfig, hover_thrust_n: float) -> Setpoint:
    """MANUAL: the sticks as attitude, yaw rate and collective thrust."""
    roll, pitch = stick_map.tilt_rad(s, config)  # stick forward = nose down = +theta (paper)
    return Setpoint(mode="attitude", roll_rad=roll, pitch_rad=pitch, yaw_rad=yaw_rad,
                    yaw_rate_rad_s=stick_map.yaw_rate_rad_s(s, config),
                    thrust_n=manual_thrust(s, hover_thrust_n))  # fmt: skip


def offboard_attitude_setpoint(t: OffboardTarget) -> Setpoint:
    """An offboard attitude target as given."""
    return Setpoint(mode="attitude", roll_rad=t.attitude[0], pitch_rad=t.attitude[1], yaw_rad=t.attitude[2],
                    thrust_n=t.thrust_n)  # fmt: skip
