"""Targets from outside the vehicle: offboard setpoints and the follow target.

SET_POSITION_TARGET_LOCAL_NED (LOCAL_NED about the origin, the offset and
body frames as PX4 takes them) and SET_ATTITUDE_TARGET become offboard
targets in the paper's frame; FOLLOW_TARGET feeds the follow-me tracker.
A setpoint that is not finite, out of range, outside the geofence or below
the ground is refused with a STATUSTEXT and counted.
"""

from __future__ import annotations

import math

import numpy as np

from autopilot.wire._dialect import mavlink as M
from autopilot.flight.mode_interfaces import SetpointHost
from autopilot.flight.modes import OffboardTarget
from autopilot.mavlink.input_counters import InputCounters
from autopilot.mavlink.util import statustext
from sim import frames
from sim.rotations import quat_to_euler

SETPOINT_POSITION_MAX_M = 1e5  # |x|, |y|, |z| of a position setpoint beyond this is not a place to fly to
SETPOINT_SPEED_MAX_M_S = 100.0  # nor a velocity setpoint beyond this a speed to fly at
SETPOINT_BELOW_GROUND_M = 1.0  # a position setpoint deeper than this below the ground is refused
#: SET_POSITION_TARGET_LOCAL_NED frames, as PX4 takes them: body frames turn with the heading; offset
#: frames (and BODY_FRD's position) are relative to the vehicle's position.
BODY_FRAMES = {M.MAV_FRAME_BODY_NED, M.MAV_FRAME_BODY_OFFSET_NED, M.MAV_FRAME_BODY_FRD}
OFFSET_FRAMES = {M.MAV_FRAME_LOCAL_OFFSET_NED, M.MAV_FRAME_BODY_OFFSET_NED, M.MAV_FRAME_BODY_FRD}
SETPOINT_FRAMES = BODY_FRAMES | OFFSET_FRAMES | {M.MAV_FRAME_LOCAL_NED}


def _rotate_heading(v, heading_ned_rad: float) -> tuple[float, float, float]:
    """A forward/right/down vector to north/east/down, turned by the NED heading."""
    c, s = math.cos(heading_ned_rad), math.sin(heading_ned_rad)
    return (v[0] * c - v[1] * s, v[0] * s + v[1] * c, v[2])


class SetpointInput:
    """Offboard position/velocity/attitude setpoints and FOLLOW_TARGET reports, checked and handed to the modes.

    ``origin_geodetic`` (lat deg, lon deg, alt m AMSL) and ``origin_m`` (K0) are the LOCAL_NED origin.
    """

    MESSAGE_TYPES = frozenset({"SET_POSITION_TARGET_LOCAL_NED", "SET_ATTITUDE_TARGET", "FOLLOW_TARGET"})

    def __init__(self, modes: SetpointHost, counters: InputCounters, origin_geodetic, origin_m):
        self.modes = modes
        self.counters = counters
        self.origin_geodetic = origin_geodetic
        self.origin_m = origin_m

    def handle(self, msg, now_s: float) -> list:
        kind = msg.get_type()
        if kind == "SET_POSITION_TARGET_LOCAL_NED":
            return self._position_target(msg, now_s)
        if kind == "SET_ATTITUDE_TARGET":
            return self._attitude_target(msg, now_s)
        return self._follow_target(msg, now_s)

    def _refuse(self, reason: str, bad_value: bool = False) -> list:
        self.counters.setpoints_refused += 1
        if bad_value:
            self.counters.bad_values += 1
        return statustext(f"Setpoint refused: {reason}", M.MAV_SEVERITY_WARNING)

    def _position_target(self, msg, now_s: float) -> list:
        frame = msg.coordinate_frame
        if frame not in SETPOINT_FRAMES:
            return self._refuse(f"frame {frame} not supported (LOCAL_NED, LOCAL_OFFSET_NED, BODY_NED, "
                                "BODY_OFFSET_NED, BODY_FRD)")  # fmt: skip
        mask = msg.type_mask
        pos = None if mask & 0b111 == 0b111 else (msg.x, msg.y, msg.z)
        vel = None if mask & 0b111000 == 0b111000 else (msg.vx, msg.vy, msg.vz)
        yaw = None if mask & 0x400 else msg.yaw
        yaw_rate = None if mask & 0x800 or yaw is not None else msg.yaw_rate
        used = [v for v in (pos or ()) + (vel or ()) + tuple(a for a in (yaw, yaw_rate) if a is not None)]
        if not all(math.isfinite(v) for v in used):
            return self._refuse("non-finite value", bad_value=True)
        if pos is None and vel is None:
            return self._refuse("neither position nor velocity given")
        if frame in BODY_FRAMES:  # PX4: rotated by the heading (yaw only), not the full attitude
            heading_ned = -float(self.modes.estimated_yaw())
            vel = None if vel is None else _rotate_heading(vel, heading_ned)
            if frame != M.MAV_FRAME_BODY_NED and pos is not None:
                pos = _rotate_heading(pos, heading_ned)
        if pos is not None and max(abs(v) for v in pos) > SETPOINT_POSITION_MAX_M:
            return self._refuse("position out of range", bad_value=True)
        if vel is not None and max(abs(v) for v in vel) > SETPOINT_SPEED_MAX_M_S:
            return self._refuse("velocity out of range", bad_value=True)
        self.counters.setpoints += 1
        base = self.origin_m
        if frame in OFFSET_FRAMES:
            base = np.asarray(self.modes.estimated_position(), dtype=float)
        target = OffboardTarget(
            position_m=None if pos is None else tuple(base + frames.ned_to_zup(pos)),
            velocity_m_s=None if vel is None else tuple(frames.ned_to_zup(vel)),
            yaw_rad=None if yaw is None else -yaw,
            yaw_rate_rad_s=None if yaw_rate is None else -yaw_rate,
        )
        if target.position_m is not None and not self.modes.inside_fence(target.position_m):
            return self._refuse("outside the geofence")
        if target.position_m is not None and target.position_m[2] < self.modes.ground_z_m - SETPOINT_BELOW_GROUND_M:
            return self._refuse("below the ground")
        self.modes.offboard_setpoint(target, now_s)
        return []

    def _attitude_target(self, msg, now_s: float) -> list:
        q = tuple(msg.q)
        if msg.type_mask & 0x80 or not all(math.isfinite(v) for v in q + (msg.thrust,)):
            return self._refuse("attitude target needs a finite quaternion and thrust", bad_value=True)
        norm = math.sqrt(sum(v * v for v in q))
        if not 0.5 < norm < 1.5:
            return self._refuse("quaternion is not of unit length", bad_value=True)
        euler = quat_to_euler(frames.quaternion_ned_to_zup(np.asarray(q) / norm))
        thrust = max(0.0, min(1.0, msg.thrust)) * 2.0 * self.modes.hover_thrust_n
        self.counters.setpoints += 1
        self.modes.offboard_setpoint(OffboardTarget(attitude=tuple(map(float, euler)), thrust_n=thrust), now_s)
        return []

    def _follow_target(self, msg, now_s: float) -> list:
        """FOLLOW_TARGET: the target's position (est_capabilities bit 0) and velocity (bit 1), to the tracker."""
        if not msg.est_capabilities & 1:
            return []
        lat, lon, alt = msg.lat / 1e7, msg.lon / 1e7, float(msg.alt)
        if not (-90 <= lat <= 90 and -180 <= lon <= 180 and math.isfinite(alt)):
            self.counters.bad_values += 1
            return []
        n, e, _ = frames.geodetic_to_ned(lat, lon, 0.0, *self.origin_geodetic[:2], 0.0)
        o = self.origin_m
        position = (o[0] + n, o[1] - e, o[2] + alt - self.origin_geodetic[2])
        vel = tuple(msg.vel) if msg.est_capabilities & 2 and all(math.isfinite(v) for v in msg.vel) else None
        self.modes.target.report(position, None if vel is None else frames.ned_to_zup(vel), now_s,
                                 self.modes.config.follow.responsiveness)  # fmt: skip
        return []
