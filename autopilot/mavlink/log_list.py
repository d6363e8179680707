"""The MAVLink log protocol for a vehicle that stores no onboard logs: LOG_REQUEST_LIST gets "no logs" at once.

PX4 serves the ULog files its logger writes (https://mavlink.io/en/services/log.html).
quadpilot's onboard software keeps none: the .tlog and flight log are
written by the SITL process around it (``--log-dir``), not stored on the
vehicle.  So, as PX4 answers when its log directory is empty, a
LOG_REQUEST_LIST gets one LOG_ENTRY with ``num_logs`` 0 (id 0, size 0),
which MAVSDK reads as "no log files" and QGroundControl as an empty list,
instead of waiting out its retries.  LOG_REQUEST_DATA, LOG_ERASE and
LOG_REQUEST_END name nothing that exists and get no answer (PX4 sends none
for an unknown log id either).  Sans IO.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from autopilot.mavlink.util import addressed_to
from autopilot.wire._dialect import mavlink as M

__all__ = ["LogCounters", "LogServer"]


@dataclass
class LogCounters:
    """Requests seen."""

    lists: int = 0
    other: int = 0  # LOG_REQUEST_DATA / LOG_ERASE / LOG_REQUEST_END: nothing to act on
    ignored: int = 0  # addressed to another system or component


@dataclass
class LogServer:
    """Answers the log protocol's requests (see the module docstring)."""

    system_id: int
    component_id: int
    counters: LogCounters = field(default_factory=LogCounters)

    MESSAGE_TYPES = frozenset({"LOG_REQUEST_LIST", "LOG_REQUEST_DATA", "LOG_ERASE", "LOG_REQUEST_END"})

    def handle(self, msg, now_s: float = 0.0) -> list:
        """The replies to one request."""
        if msg.get_type() not in self.MESSAGE_TYPES:
            return []
        if not addressed_to(msg, self.system_id, self.component_id):
            self.counters.ignored += 1
            return []
        if msg.get_type() != "LOG_REQUEST_LIST":
            self.counters.other += 1
            return []
        self.counters.lists += 1
        return [M.MAVLink_log_entry_message(0, 0, 0, 0, 0)]  # id, num_logs, last_log_num, time_utc, size
