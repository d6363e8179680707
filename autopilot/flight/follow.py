"""Follow target (PX4's AUTO.FOLLOW_TARGET): hold a place relative to a target reported by FOLLOW_TARGET.

PX4's follow-target parameters set the place: FLW_TGT_DST metres from the
target, at FLW_TGT_FA degrees from the target's course (0 in front, 90 to
its right, 180 behind, clockwise), FLW_TGT_HT metres above home
(FLW_TGT_ALT_M 0, "2D") or above the target (2, "3D", never lower than
`MIN_HEIGHT_M` above home, PX4's minimum safety altitude); the vehicle faces
the target.  FLW_TGT_RS smooths the target: each report moves the estimate
(1 - FLW_TGT_RS) of the way to it.  The course is the target's reported
velocity when it moves faster than `MOVING_M_S`, else its displacement
between reports, else the last one; with none yet, the vehicle stays on
the side of the target it is on.  A target silent for `TARGET_TIMEOUT_S`
is lost: the vehicle holds where it is meant to be until reports resume.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

MIN_HEIGHT_M = 1.0
MOVING_M_S = 0.5
TARGET_TIMEOUT_S = 2.5
ALT_2D, ALT_TERRAIN, ALT_3D = 0, 1, 2


@dataclass(frozen=True)
class FollowConfig:
    """PX4's FLW_TGT_* parameters (SI: metres, radians)."""

    height_m: float = 8.0  # FLW_TGT_HT
    distance_m: float = 8.0  # FLW_TGT_DST
    angle_rad: float = math.pi  # FLW_TGT_FA (180 deg: behind)
    responsiveness: float = 0.1  # FLW_TGT_RS
    altitude_mode: int = ALT_2D  # FLW_TGT_ALT_M
    max_speed_m_s: float = 5.0  # FLW_TGT_MAX_VEL


class TargetTracker:
    """The target's smoothed position and course (K0: x north, y west, z up, m)."""

    def __init__(self) -> None:
        self.position_m: np.ndarray | None = None
        self.course_rad: float | None = None  # K0 angle of the target's motion (counter-clockwise from north)
        self.last_report_s = -math.inf

    def report(self, position_m, velocity_m_s, now_s: float, responsiveness: float) -> None:
        """A FOLLOW_TARGET report (velocity None when not given)."""
        p = np.asarray(position_m, dtype=float)
        if velocity_m_s is not None and math.hypot(velocity_m_s[0], velocity_m_s[1]) > MOVING_M_S:
            self.course_rad = math.atan2(velocity_m_s[1], velocity_m_s[0])
        elif self.position_m is not None and math.hypot(*(p - self.position_m)[0:2]) > MOVING_M_S:
            d = p - self.position_m
            self.course_rad = math.atan2(d[1], d[0])
        if self.position_m is None:
            self.position_m = p
        else:
            self.position_m = self.position_m + (1.0 - min(max(responsiveness, 0.0), 1.0)) * (p - self.position_m)
        self.last_report_s = now_s

    def lost(self, now_s: float) -> bool:
        return self.position_m is None or now_s - self.last_report_s > TARGET_TIMEOUT_S


def follow_goal(target: TargetTracker, cfg: FollowConfig, vehicle_m, home_z_m: float) -> tuple[np.ndarray, float]:
    """Where to be (K0) and the yaw facing the target, for a target that is not lost."""
    t = target.position_m
    if target.course_rad is not None:
        side = target.course_rad - cfg.angle_rad  # clockwise from the course: the K0 angle falls
    else:
        side = math.atan2(vehicle_m[1] - t[1], vehicle_m[0] - t[0])
    goal = np.array([t[0] + cfg.distance_m * math.cos(side), t[1] + cfg.distance_m * math.sin(side), 0.0])
    if cfg.altitude_mode == ALT_3D:
        goal[2] = max(t[2] + cfg.height_m, home_z_m + MIN_HEIGHT_M)
    else:
        goal[2] = home_z_m + cfg.height_m
    yaw = math.atan2(t[1] - goal[1], t[0] - goal[0])
    return goal, yaw
