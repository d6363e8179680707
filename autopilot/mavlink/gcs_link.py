"""Which system is the ground station, and when it was last heard (the GCS-link failsafe's input).

A HEARTBEAT of type MAV_TYPE_GCS names the ground station's system; RC
override and MANUAL_CONTROL count as link activity, and once a GCS has been
heard any message from its system id does too (as ArduPilot counts traffic
from SYSID_MYGCS), so a command regains a link that counted as lost.
``MAV_GCS_SYSID`` N > 0 narrows both the ground station and RC input to
system N (ArduPilot's habit; PX4 checks only the target).
"""

from __future__ import annotations

from autopilot.wire._dialect import mavlink as M
from autopilot.mavlink.params import ParamStore


class GcsLink:
    """The ground station's identity and liveness, on the vehicle's clock and on the link's."""

    def __init__(self, params: ParamStore):
        self.params = params
        self.last_heartbeat_s: float | None = None
        self.last_link_s: float | None = None  # the same, on the link's clock (the GCS-loss failsafe)
        self.system_id: int | None = None

    def ground_station_sysid(self) -> int | None:
        """``MAV_GCS_SYSID`` when set (> 0), else the system of the last GCS HEARTBEAT (None before one)."""
        only = int(self.params.get("MAV_GCS_SYSID"))
        return only if only > 0 else self.system_id

    def allowed(self, msg) -> bool:
        """PX4 takes RC input from any sender that targets it; ``MAV_GCS_SYSID`` > 0 admits that system only."""
        only = int(self.params.get("MAV_GCS_SYSID"))
        return only == 0 or msg.get_srcSystem() == only

    def heard(self, now_s: float, link_now_s: float | None) -> None:
        """The ground station is alive (a GCS HEARTBEAT, RC, any message from MAV_GCS_SYSID), on both clocks."""
        self.last_heartbeat_s = now_s
        self.last_link_s = now_s if link_now_s is None else link_now_s

    def traffic(self, msg, now_s: float, link_now_s: float | None) -> None:
        """Any message: link activity when it comes from the ground station's system, once a GCS has been heard."""
        if self.last_link_s is not None and msg.get_srcSystem() == self.ground_station_sysid():
            # a script that never sent a HEARTBEAT is not made subject to the failsafe by its commands
            self.heard(now_s, link_now_s)

    def heartbeat(self, msg, now_s: float, link_now_s: float | None) -> bool:
        """A HEARTBEAT addressed to us: True when it is a ground station's (then heard, and its system noted)."""
        if msg.type != M.MAV_TYPE_GCS:
            return False
        self.heard(now_s, link_now_s)
        self.system_id = msg.get_srcSystem()
        return True
