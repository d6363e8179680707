"""The MAVLink log protocol (https://mavlink.io/en/services/log.html), vehicle side, sans IO: as PX4's MavlinkLogHandler.

LOG_REQUEST_LIST takes a fresh list from the `LogStore` (a request with
``start`` > 0 re-uses the list: a client asking again for entries it lost)
and answers one LOG_ENTRY per log in ``start..end`` (clamped to the last
log): ``id`` 0..n-1 oldest first, ``num_logs`` n, ``last_log_num`` the last
id of the range, ``time_utc`` and ``size`` as listed.  With no logs: one
LOG_ENTRY of zeros (``num_logs`` 0), what MAVSDK reads as "no log files".

LOG_REQUEST_DATA (id, ofs, count) streams LOG_DATA of up to 90 bytes each
from ``ofs``, at most ``count`` bytes and never past the size listed, so a
log still being written reads as it was when listed.  The stream ends with
a chunk shorter than 90 bytes, or when ``count`` is served; an offset at or
past the end gets one LOG_DATA with ``count`` 0.  A request before any list,
or for an id not listed, gets nothing (PX4).  A new request replaces the
one being served.  LOG_REQUEST_END stops a stream and forgets the list;
LOG_ERASE does that and erases the logs.  Neither is answered.

A store may need time to list (a snapshot of a log being written): it says
so (None), and the LOG_ENTRYs follow from `tick` once it is ready.

LOG_DATA is paced by `LogServer.tick` (``rate_msgs_per_s`` on the link's
clock, as PX4 sends as much as its link's buffer takes), so a whole log never
leaves in one burst.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from autopilot.mavlink.log_store import NO_LOGS, LogEntry, LogStore
from autopilot.mavlink.util import addressed_to
from autopilot.wire._dialect import mavlink as M

__all__ = ["CHUNK_BYTES", "LogCounters", "LogServer"]

#: LOG_DATA.data's length.
CHUNK_BYTES = 90


@dataclass
class LogCounters:
    """Requests seen and data sent."""

    lists: int = 0
    data_requests: int = 0
    chunks_sent: int = 0
    bytes_sent: int = 0
    erases: int = 0
    ends: int = 0
    refused: int = 0  # LOG_REQUEST_DATA before a list or for an id not listed
    ignored: int = 0  # addressed to another system or component


@dataclass
class _Stream:
    log_id: int
    entry: LogEntry
    offset: int
    remaining: int
    partner: tuple[int, int]


@dataclass
class LogServer:
    """Answers the log protocol's requests from ``store`` (see the module docstring).

    Parameters
    ----------
    system_id, component_id : int
    store : LogStore
        The logs (default: none).
    rate_msgs_per_s : float
        LOG_DATA sent per second of the link's clock at most.
    burst : int
        LOG_DATA one tick may send after a pause.
    """

    system_id: int
    component_id: int
    store: LogStore = NO_LOGS
    rate_msgs_per_s: float = 5000.0
    burst: int = 50
    counters: LogCounters = field(default_factory=LogCounters)

    MESSAGE_TYPES = frozenset({"LOG_REQUEST_LIST", "LOG_REQUEST_DATA", "LOG_ERASE", "LOG_REQUEST_END"})

    def __post_init__(self) -> None:
        if not self.rate_msgs_per_s > 0:
            raise ValueError(f"rate_msgs_per_s: must be > 0, got {self.rate_msgs_per_s!r}")
        if self.burst < 1:
            raise ValueError(f"burst: must be >= 1, got {self.burst!r}")
        self._listed: tuple[LogEntry, ...] | None = None  # None: no list taken (or it was ended)
        self._pending_list: tuple[int, int] | None = None  # (start, end) of a list the store was not ready for
        self._next_poll_s = -float("inf")
        self._stream: _Stream | None = None
        self._tokens = float(self.burst)
        self._last_tick_s: float | None = None

    @property
    def idle(self) -> bool:
        """Nothing to send and the rate bucket full: a `tick` now would change nothing (it may be skipped).

        (With the bucket full, the refill of the next tick leaves it full
        however long ago the last one was: the link's clock does not go back.)
        """
        return self._stream is None and self._pending_list is None and self._tokens == self.burst

    @property
    def streaming(self) -> bool:
        """Whether LOG_DATA is being sent."""
        return self._stream is not None

    def handle(self, msg, now_s: float = 0.0) -> list:
        """The replies to one request (LOG_DATA follows from `tick`)."""
        kind = msg.get_type()
        if kind not in self.MESSAGE_TYPES:
            return []
        if not addressed_to(msg, self.system_id, self.component_id):
            self.counters.ignored += 1
            return []
        if kind == "LOG_REQUEST_LIST":
            return self._on_list(msg)
        if kind == "LOG_REQUEST_DATA":
            self._on_data(msg)
            return []
        self._stream, self._listed, self._pending_list = None, None, None
        if kind == "LOG_ERASE":
            self.counters.erases += 1
            self.store.erase()
        else:
            self.counters.ends += 1
        return []

    def tick(self, now_s: float) -> list:
        """The LOG_DATA due now (``now_s``: the link's clock, non-decreasing)."""
        if self._last_tick_s is not None:
            self._tokens = min(float(self.burst), self._tokens + (now_s - self._last_tick_s) * self.rate_msgs_per_s)
        self._last_tick_s = now_s
        out = []
        if self._pending_list is not None and now_s >= self._next_poll_s:
            self._next_poll_s = now_s + 0.05  # ask the store again 20 times a second, not every sample
            entries = self.store.entries()
            if entries is not None:
                self._listed = tuple(entries)
                out += self._entries(*self._pending_list)
                self._pending_list = None
        while self._stream is not None and self._tokens >= 1.0:
            self._tokens -= 1.0
            out.append(self._next_chunk(self._stream))
        return out

    # ------------------------------------------------------------ requests
    def _on_list(self, msg) -> list:
        self.counters.lists += 1
        self._stream = None
        if self._listed is None or msg.start == 0:
            entries = self.store.entries()
            if entries is None:  # not ready: answered from tick
                self._listed, self._pending_list = None, (msg.start, msg.end)
                return []
            self._listed = tuple(entries)
        return self._entries(msg.start, msg.end)

    def _entries(self, start: int, end: int) -> list:
        logs = self._listed or ()
        if not logs:
            return [M.MAVLink_log_entry_message(0, 0, 0, 0, 0)]
        last = min(end, len(logs) - 1)
        first = min(start, len(logs) - 1)
        return [M.MAVLink_log_entry_message(i, len(logs), last, logs[i].time_utc_s, logs[i].size_bytes)
                for i in range(first, last + 1)]  # fmt: skip

    def _on_data(self, msg) -> None:
        self.counters.data_requests += 1
        logs = self._listed
        if logs is None or msg.id >= len(logs):
            self.counters.refused += 1
            return
        entry = logs[msg.id]
        remaining = max(0, min(entry.size_bytes - msg.ofs, msg.count))
        self._stream = _Stream(msg.id, entry, msg.ofs, remaining, (msg.get_srcSystem(), msg.get_srcComponent()))

    def _next_chunk(self, s: _Stream):
        want = min(CHUNK_BYTES, s.remaining)
        data = self.store.read(s.entry, s.offset, want)[:want] if want else b""
        msg = M.MAVLink_log_data_message(s.log_id, s.offset, len(data), data.ljust(CHUNK_BYTES, b"\0"))
        self.counters.chunks_sent += 1
        self.counters.bytes_sent += len(data)
        s.offset += len(data)
        s.remaining -= len(data)
        if len(data) < CHUNK_BYTES or s.remaining == 0:
            self._stream = None
        return msg
