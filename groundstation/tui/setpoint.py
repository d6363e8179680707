"""The setpoint form's rules, without a screen: text in, a local-frame target or errors out.

The pilot types x (north), y (east), altitude (up) in metres and yaw in
degrees, in the vehicle's local frame (LOCAL_NED, origin where it rested at
start; NED ``z`` is minus the altitude).  A target is only built when every
field parses and the point lies inside the autopilot's geofence:
``GF_MAX_HOR_DIST`` (horizontal radius around home, 0 = off) and
``GF_MAX_VER_DIST`` (height above home, 0 = off), the same rule the autopilot
applies.  Nothing is sent otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["FIELDS", "Fence", "LocalTarget", "parse_setpoint"]

#: The form's fields, in order, with their labels.
FIELDS: dict[str, str] = {
    "x": "x north (m)",
    "y": "y east (m)",
    "alt": "altitude up (m)",
    "yaw": "yaw (deg, 0 = north)",
}


@dataclass(frozen=True)
class Fence:
    """The geofence as the autopilot's parameters describe it, around home (LOCAL_NED, m).

    Attributes
    ----------
    radius_m : float
        ``GF_MAX_HOR_DIST``; 0 means no horizontal limit.
    height_m : float
        ``GF_MAX_VER_DIST``; 0 means no height limit.
    home_ned_m : tuple of float
        Home (north, east, down) in the local frame, m.
    """

    radius_m: float
    height_m: float
    home_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def violation(self, north_m: float, east_m: float, down_m: float) -> tuple[str, str] | None:
        """``(field, reason)`` when the point is outside, else None."""
        hn, he, hd = self.home_ned_m
        if self.radius_m > 0:
            dist = math.hypot(north_m - hn, east_m - he)
            if dist > self.radius_m:
                field = "x" if abs(north_m - hn) >= abs(east_m - he) else "y"
                return field, f"{dist:.1f} m from home: outside the fence (GF_MAX_HOR_DIST {self.radius_m:g} m)"
        height = hd - down_m
        if self.height_m > 0 and height > self.height_m:
            return "alt", f"{height:.1f} m above home: above the fence (GF_MAX_VER_DIST {self.height_m:g} m)"
        return None


@dataclass(frozen=True)
class LocalTarget:
    """A position and heading target in LOCAL_NED (m, rad)."""

    north_m: float
    east_m: float
    down_m: float
    yaw_rad: float


def _number(text: str, label: str) -> tuple[float | None, str | None]:
    text = text.strip()
    if not text:
        return None, f"{label}: required"
    try:
        value = float(text)
    except ValueError:
        return None, f"{label}: not a number: {text!r}"
    if not math.isfinite(value):
        return None, f"{label}: must be finite, got {text!r}"
    return value, None


def parse_setpoint(values: dict[str, str], fence: Fence | None) -> tuple[LocalTarget | None, dict[str, str]]:
    """Check the form's text fields.

    Parameters
    ----------
    values : dict
        Text per field name of :data:`FIELDS` (a missing field counts as empty).
    fence : Fence or None
        The autopilot's fence; None while its GF_MAX_* parameters are unknown,
        in which case no target is accepted (we cannot tell it is inside).

    Returns
    -------
    target : LocalTarget or None
        The target, only when there is no error.
    errors : dict
        Field name to message (``"form"`` for what concerns no single field).
    """
    errors: dict[str, str] = {}
    parsed: dict[str, float] = {}
    for name, label in FIELDS.items():
        value, err = _number(values.get(name, ""), label)
        if err:
            errors[name] = err
        else:
            parsed[name] = value
    if "alt" in parsed and parsed["alt"] < 0:
        errors["alt"] = f"altitude up (m): {parsed['alt']:g} m is below the ground (z = 0 where the vehicle started)"
    if "yaw" in parsed and not -360 <= parsed["yaw"] <= 360:
        errors["yaw"] = f"yaw (deg): {parsed['yaw']:g} is outside -360..360"
    if all(name in parsed and name not in errors for name in ("x", "y", "alt")):
        # the fence is judged as soon as the point is known, whatever the yaw field says
        if fence is None:
            errors["form"] = "fence unknown: GF_MAX_HOR_DIST / GF_MAX_VER_DIST not read from the vehicle yet"
        else:
            bad = fence.violation(parsed["x"], parsed["y"], -parsed["alt"])
            if bad is not None:
                errors[bad[0]] = bad[1]
    if errors:
        return None, errors
    north, east, down = parsed["x"], parsed["y"], -parsed["alt"]
    yaw = math.remainder(math.radians(parsed["yaw"]), 2 * math.pi)
    return LocalTarget(north, east, down, yaw), {}
