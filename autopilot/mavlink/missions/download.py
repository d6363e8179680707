"""The download transaction (vehicle -> GCS) of the mission protocol, without IO.

MISSION_REQUEST_LIST -> MISSION_COUNT; then any MISSION_REQUEST_INT or
deprecated MISSION_REQUEST for an existing ``seq`` is answered with
MISSION_ITEM_INT (the spec says to answer MISSION_REQUEST with
MISSION_ITEM_INT too).  Requests are served in any order (MAVProxy asks for
several at once).  The list snapshot taken at MISSION_REQUEST_LIST is served
until the client's MISSION_ACK, a new request list, or
``protocol_timeout_s`` (5 s, PX4's value) without a request.  The vehicle
does not retry: the client drives a download.  A fence or rally plan the
vehicle does not store reports 0 items.
"""

from __future__ import annotations

from dataclasses import dataclass

from autopilot.mavlink.missions.common import MISSION, PLAN_TYPES, MissionCounters, Partner, ack
from autopilot.mavlink.missions.store import PlanStore
from autopilot.wire._dialect import mavlink
from autopilot.wire.mission_item import MissionItem

_SERVED = (MISSION, *PLAN_TYPES)


@dataclass
class _Download:
    items: tuple[MissionItem, ...]
    current_seq: int
    last_rx_s: float
    mission_type: int = MISSION


class DownloadSessions:
    """One download snapshot per client, served from ``store``."""

    def __init__(self, store: PlanStore, counters: MissionCounters, *, protocol_timeout_s: float) -> None:
        self._store = store
        self.counters = counters
        self.protocol_timeout_s = protocol_timeout_s
        self._downloads: dict[Partner, _Download] = {}

    @property
    def active(self) -> bool:
        """Some client's download is kept (its timeout running)."""
        return bool(self._downloads)

    def end(self, partner: Partner) -> None:
        """The client's MISSION_ACK ends its download (whatever the result)."""
        self._downloads.pop(partner, None)

    def tick(self, now_s: float) -> None:
        """Forget the downloads idle for ``protocol_timeout_s``."""
        if not self._downloads:
            return
        for partner, session in list(self._downloads.items()):
            if now_s - session.last_rx_s >= self.protocol_timeout_s:
                del self._downloads[partner]

    def on_request_list(self, msg, partner: Partner, now_s: float) -> list:
        mission_type = getattr(msg, "mission_type", MISSION)
        if mission_type in PLAN_TYPES and not self._store.stores(mission_type):
            return [mavlink.MAVLink_mission_count_message(partner[0], partner[1], 0, mission_type)]
        if mission_type not in _SERVED:
            return [ack(partner, mavlink.MAV_MISSION_UNSUPPORTED, mission_type)]
        self.counters.downloads += 1
        items = self._store.plan(mission_type)
        if items:
            current = self._store.current_seq if mission_type == MISSION else -1
            self._downloads[partner] = _Download(items, current, now_s, mission_type)
        else:
            self._downloads.pop(partner, None)
        return [mavlink.MAVLink_mission_count_message(partner[0], partner[1], len(items), mission_type)]

    def on_request(self, msg, partner: Partner, now_s: float) -> list:
        mission_type = getattr(msg, "mission_type", MISSION)
        if mission_type in PLAN_TYPES and not self._store.stores(mission_type):
            return [ack(partner, mavlink.MAV_MISSION_INVALID_SEQUENCE, mission_type)]
        if mission_type not in _SERVED:
            return [ack(partner, mavlink.MAV_MISSION_UNSUPPORTED, mission_type)]
        session = self._downloads.get(partner)
        if session is not None and session.mission_type == mission_type:
            session.last_rx_s = now_s
            items, current = session.items, session.current_seq
        else:
            items = self._store.plan(mission_type)
            current = self._store.current_seq if mission_type == MISSION else -1
        seq = msg.seq
        if not 0 <= seq < len(items):
            self._downloads.pop(partner, None)
            return [ack(partner, mavlink.MAV_MISSION_INVALID_SEQUENCE, mission_type)]
        self.counters.items_sent += 1
        return [items[seq].to_message(partner[0], partner[1], current=int(seq == current))]
