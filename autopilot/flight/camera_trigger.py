"""Distance triggering: a photo every so many metres flown (PX4's camera_trigger in distance mode).

A mission's DO_SET_CAM_TRIGG_DIST starts it (param1 metres; 0 stops it;
param3 1 takes one at once), as PX4's camera_trigger module does; the
distance is horizontal, from where the last photo was taken.  Which camera
takes the photo, and how it is told, is the caller's (the MAVLink side).
"""

from __future__ import annotations

import math

__all__ = ["DistanceTrigger"]


class DistanceTrigger:
    """When a photo is due, from the positions flown (K0, m)."""

    def __init__(self) -> None:
        self.distance_m = 0.0  # 0: off
        self.shots = 0
        self._last_xy: tuple[float, float] | None = None

    def configure(self, distance_m: float, shoot_now: bool, position_m) -> bool:
        """Set the spacing (<= 0 or not finite: off); True when a photo is due now (``shoot_now``)."""
        self.distance_m = float(distance_m) if math.isfinite(distance_m) and distance_m > 0 else 0.0
        self._last_xy = (float(position_m[0]), float(position_m[1]))
        return self._shot() if self.distance_m > 0 and shoot_now else False

    def update(self, position_m) -> bool:
        """A sample's position; True when it is ``distance_m`` or more from the last photo's."""
        if self.distance_m <= 0 or self._last_xy is None:
            return False
        x, y = float(position_m[0]), float(position_m[1])
        if math.hypot(x - self._last_xy[0], y - self._last_xy[1]) < self.distance_m:
            return False
        self._last_xy = (x, y)
        return self._shot()

    def _shot(self) -> bool:
        self.shots += 1
        return True
