"""Which sensors the vehicle has fitted, whether they work, and whether its horizontal position can be trusted.

From SYS_STATUS's sensor bits (present, enabled, healthy), as MAVSDK's
health flags read them.  quadpilot's vehicle has an IMU and an ultrasonic
rangefinder (reported as the laser-position bit: MAVLink has no sonar bit)
and, optionally, a position sensor (GPS bit, or vision/motion capture).
Without a working position sensor the paper's estimator cannot observe x/y:
they drift, and the screen says so.
"""

from __future__ import annotations

from dataclasses import dataclass

from rich.text import Text

from autopilot.wire._dialect import mavlink as M
from groundstation.telemetry import VehicleState

__all__ = ["SENSORS", "SensorsView", "format_sensors", "sensors_view"]

#: What the panel lists: (label, the SYS_STATUS bits that make it, all needed).
SENSORS = (
    ("IMU", M.MAV_SYS_STATUS_SENSOR_3D_GYRO | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL),
    ("sonar", M.MAV_SYS_STATUS_SENSOR_LASER_POSITION),
)
#: Sensors that give the horizontal position, by label (any one of them is enough).
POSITION_SENSORS = (
    ("GPS", M.MAV_SYS_STATUS_SENSOR_GPS),
    ("vision", M.MAV_SYS_STATUS_SENSOR_VISION_POSITION),
    ("mocap", M.MAV_SYS_STATUS_SENSOR_EXTERNAL_GROUND_TRUTH),
)

OK, FAILED, ABSENT = "ok", "FAIL", "none"


@dataclass(frozen=True)
class SensorsView:
    """Each sensor's state: ``(label, "ok" | "FAIL" | "none")``; empty before the first SYS_STATUS.

    Attributes
    ----------
    sensors : tuple of (str, str)
        IMU, sonar and the position sensor (labelled by kind: "GPS", "vision"... or "position" when none).
    position_observed : bool or None
        A position sensor is fitted, enabled and healthy (None: no SYS_STATUS yet).
    """

    sensors: tuple[tuple[str, str], ...] = ()
    position_observed: bool | None = None


def _state(present: int, enabled: int, health: int, bits: int) -> str:
    if present & bits != bits or enabled & bits != bits:
        return ABSENT
    return OK if health & bits == bits else FAILED


def sensors_view(state: VehicleState | None) -> SensorsView:
    """The sensors panel's view of a client `VehicleState`."""
    status = None if state is None else state.sys_status
    if status is None:
        return SensorsView()
    p, e, h = status.sensors_present, status.sensors_enabled, status.sensors_health
    rows = [(label, _state(p, e, h, bits)) for label, bits in SENSORS]
    position = [(label, _state(p, e, h, bits)) for label, bits in POSITION_SENSORS]
    fitted = [row for row in position if row[1] != ABSENT]
    rows += fitted or [("position", ABSENT)]
    return SensorsView(tuple(rows), any(s == OK for _, s in fitted))


_STYLES = {OK: "green", FAILED: "bold white on red", ABSENT: "dim"}


def format_sensors(v: SensorsView) -> Text:
    """``sensors IMU ok  sonar ok  position none``, failures highlighted."""
    t = Text("sensors", no_wrap=True, overflow="ellipsis")
    if not v.sensors:
        t.append(" —")
    for label, status in v.sensors:
        t.append(f"  {label} ")
        t.append(status, style=_STYLES[status])
    return t
