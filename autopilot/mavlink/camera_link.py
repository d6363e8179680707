"""A mission's camera items, for a MAVLink camera (component 100), as PX4's navigator and camera_trigger send them.

A reached IMAGE_START_CAPTURE, IMAGE_STOP_CAPTURE, VIDEO_START_CAPTURE or
VIDEO_STOP_CAPTURE goes on to the camera as COMMAND_LONG (PX4's navigator
sets its target component to MAV_COMP_ID_CAMERA and its MAVLink module
forwards it).  DO_SET_CAM_TRIGG_DIST is not the camera's: it starts distance
triggering (:mod:`autopilot.flight.camera_trigger`), and each photo it calls
for is a CAMERA_TRIGGER and a one-shot IMAGE_START_CAPTURE to the camera, as
PX4's camera_trigger with its MAVLink interface sends them.  Sent once each
(PX4 retries a forwarded command until the camera acks it).
"""

from __future__ import annotations

from collections.abc import Callable

from autopilot.flight.camera_trigger import DistanceTrigger
from autopilot.wire._dialect import mavlink as M
from autopilot.wire.mission_item import CAMERA_COMMANDS, MissionItem

__all__ = ["CAMERA_COMPONENT", "CameraLink"]

#: MAV_COMP_ID_CAMERA: where PX4 sends a mission's camera commands
CAMERA_COMPONENT = M.MAV_COMP_ID_CAMERA


class CameraLink:
    """Turns reached camera items and the distance trigger into messages for the camera.

    Parameters
    ----------
    system_id : int
        The vehicle's (the camera's system too).
    position_m : callable
        The estimated position now (K0, m), for distance triggering.
    now_s : callable
        The time now (s since boot), CAMERA_TRIGGER's time_usec.
    """

    def __init__(self, system_id: int, position_m: Callable[[], object], now_s: Callable[[], float]) -> None:
        self.system_id = system_id
        self.position_m = position_m
        self.now_s = now_s
        self.trigger = DistanceTrigger()

    def reached(self, item: MissionItem | None) -> list:
        """The messages a reached mission item sends the camera (none for others)."""
        if item is None or item.command not in CAMERA_COMMANDS:
            return []
        if item.command == M.MAV_CMD_DO_SET_CAM_TRIGG_DIST:
            return self._photo() if self.trigger.configure(item.param1, item.param3 == 1, self.position_m()) else []
        p = (item.param1, item.param2, item.param3, item.param4, float(item.x), float(item.y), float(item.z))
        return [M.MAVLink_command_long_message(self.system_id, CAMERA_COMPONENT, item.command, 0, *p)]

    def stop(self) -> None:
        """A new mission: no distance triggering until it asks again."""
        self.trigger.configure(0.0, False, (0.0, 0.0))

    def tick(self) -> list:
        """A sample: a photo when the distance trigger calls for one."""
        if self.trigger.distance_m <= 0 or not self.trigger.update(self.position_m()):
            return []
        return self._photo()

    def _photo(self) -> list:
        nan = float("nan")
        return [M.MAVLink_camera_trigger_message(int(self.now_s() * 1e6), self.trigger.shots - 1),
                M.MAVLink_command_long_message(self.system_id, CAMERA_COMPONENT, M.MAV_CMD_IMAGE_START_CAPTURE, 0,
                                               0, 0, 1, nan, nan, nan, nan)]  # fmt: skip
