"""Orbit (MAV_CMD_DO_ORBIT) as PX4's orbit flight task flies it: approach the circle, then circle.

The vehicle first flies (at the mode machine's cruise and climb speeds) to
the point of the circle nearest to it at the orbit's altitude, then its
setpoint runs round the circle at the commanded tangential speed, clockwise
seen from above for a positive radius (PX4: the radius' sign picks the
direction), with the yaw behaviour of ORBIT_YAW_BEHAVIOUR.  Positions are K0
(x north, y west, z up, m); a K0 yaw is counter-clockwise from north.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autopilot.wire._dialect import mavlink

M = mavlink
FRONT_TO_CENTRE = M.ORBIT_YAW_BEHAVIOUR_HOLD_FRONT_TO_CIRCLE_CENTER
INITIAL_HEADING = M.ORBIT_YAW_BEHAVIOUR_HOLD_INITIAL_HEADING
UNCONTROLLED = M.ORBIT_YAW_BEHAVIOUR_UNCONTROLLED
FRONT_TANGENT = M.ORBIT_YAW_BEHAVIOUR_HOLD_FRONT_TANGENT_TO_CIRCLE
RC_CONTROLLED = M.ORBIT_YAW_BEHAVIOUR_RC_CONTROLLED
RADIUS_MIN_M, RADIUS_MAX_M = 1.0, 1000.0  # PX4: FlightTaskOrbit's _radius_min, MC_ORBIT_RAD_MAX
SPEED_MAX_M_S = 10.0  # PX4: FlightTaskOrbit's _velocity_max
DEFAULT_SPEED_M_S = 1.0  # PX4's default tangential speed
DEFAULT_YAW_BEHAVIOUR = FRONT_TO_CENTRE  # PX4's MC_ORBIT_YAW_MOD default


@dataclass(frozen=True)
class OrbitSpec:
    """What DO_ORBIT asks: centre (K0 x, y), altitude (K0 z), radius > 0, speed > 0, direction, yaw behaviour."""

    centre_m: tuple[float, float]
    z_m: float
    radius_m: float
    speed_m_s: float
    clockwise: bool = True
    yaw_behaviour: int = DEFAULT_YAW_BEHAVIOUR

    def check(self) -> str | None:
        """Why the spec cannot be flown, or None."""
        if not all(math.isfinite(v) for v in (*self.centre_m, self.z_m, self.radius_m, self.speed_m_s)):
            return "non-finite orbit parameter"
        if not RADIUS_MIN_M <= self.radius_m <= RADIUS_MAX_M:
            return f"radius {self.radius_m:g} m outside [{RADIUS_MIN_M:g}, {RADIUS_MAX_M:g}]"
        if not 0 < self.speed_m_s <= SPEED_MAX_M_S:
            return f"velocity {self.speed_m_s:g} m/s outside (0, {SPEED_MAX_M_S:g}]"
        if self.yaw_behaviour not in (FRONT_TO_CENTRE, INITIAL_HEADING, UNCONTROLLED, FRONT_TANGENT, RC_CONTROLLED):
            return f"yaw behaviour {self.yaw_behaviour} unknown"
        return None

    def compass_points(self):
        """The circle's eight compass points (K0, m): what the geofence check looks at."""
        for k in range(8):
            a = k * math.pi / 4
            yield (self.centre_m[0] + self.radius_m * math.cos(a), self.centre_m[1] + self.radius_m * math.sin(a),
                   self.z_m)  # fmt: skip


class Orbit:
    """One orbit in flight: the angle on the circle, and whether the approach is over."""

    def __init__(self, spec: OrbitSpec, start_m, start_yaw_rad: float):
        self.spec = spec
        dx, dy = float(start_m[0]) - spec.centre_m[0], float(start_m[1]) - spec.centre_m[1]
        self.angle_rad = math.atan2(dy, dx) if math.hypot(dx, dy) > 1e-6 else 0.0
        self.circling = False
        self.initial_yaw_rad = float(start_yaw_rad)

    def point(self) -> np.ndarray:
        """The point of the circle at the current angle (K0, m)."""
        s = self.spec
        return np.array([s.centre_m[0] + s.radius_m * math.cos(self.angle_rad),
                         s.centre_m[1] + s.radius_m * math.sin(self.angle_rad), s.z_m])  # fmt: skip

    def advance(self, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Move ``dt_s`` along the circle; the new point and the tangential velocity (K0)."""
        s = self.spec
        omega = (-1.0 if s.clockwise else 1.0) * s.speed_m_s / s.radius_m  # clockwise from above: angle falls
        self.angle_rad = math.remainder(self.angle_rad + omega * dt_s, 2 * math.pi)
        a = self.angle_rad
        vel = np.array([-math.sin(a), math.cos(a), 0.0]) * omega * s.radius_m
        return self.point(), vel

    def yaw(self, position_m, velocity_m_s, current_yaw_rad: float) -> float:
        """The yaw setpoint for the yaw behaviour (K0 yaw, rad)."""
        b = self.spec.yaw_behaviour
        if b == FRONT_TO_CENTRE:
            c = self.spec.centre_m
            return math.atan2(c[1] - position_m[1], c[0] - position_m[0])
        if b == FRONT_TANGENT and math.hypot(velocity_m_s[0], velocity_m_s[1]) > 1e-3:
            return math.atan2(velocity_m_s[1], velocity_m_s[0])
        if b == INITIAL_HEADING:
            return self.initial_yaw_rad
        return current_yaw_rad  # uncontrolled, RC controlled (no yaw stick in orbit here)

    @property
    def signed_radius_m(self) -> float:
        """ORBIT_EXECUTION_STATUS.radius: positive clockwise."""
        return self.spec.radius_m if self.spec.clockwise else -self.spec.radius_m
