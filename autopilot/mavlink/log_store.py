"""What the log protocol serves, as the onboard software sees it: a list of logs and their bytes.

The files themselves belong to the process around the onboard software
(``autopilot.sitl.flight_log_store``); the protocol reaches them only
through this interface, passed in, so it never touches a disk (or the
simulator) itself.  `NO_LOGS` is the store of a run that writes no logs.
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence
from dataclasses import dataclass
from typing import Protocol

__all__ = ["NO_LOGS", "LogEntry", "LogStore"]


@dataclass(frozen=True)
class LogEntry:
    """One log as LOG_ENTRY lists it.

    Attributes
    ----------
    key : hashable
        What the store knows the log by (handed back to `LogStore.read`).
    time_utc_s : int
        UTC seconds since 1970 (PX4: the file's modification time).
    size_bytes : int
        The log's size when listed; a download reads at most this much.
    """

    key: Hashable
    time_utc_s: int
    size_bytes: int


class LogStore(Protocol):
    """The logs a vehicle keeps."""

    def entries(self) -> Sequence[LogEntry] | None:
        """The logs now, oldest first (LOG_REQUEST_LIST takes a fresh list); None: not ready, ask again later."""

    def read(self, entry: LogEntry, offset: int, count: int) -> bytes:
        """Up to ``count`` bytes of ``entry`` from ``offset`` (fewer at its end; b"" past it or when it is gone)."""

    def erase(self) -> None:
        """Delete the logs (LOG_ERASE); a log still being written stays."""


class _NoLogs:
    def entries(self) -> Sequence[LogEntry]:
        return ()

    def read(self, entry: LogEntry, offset: int, count: int) -> bytes:
        return b""

    def erase(self) -> None:
        return None


#: The store of a run without logs.
NO_LOGS: LogStore = _NoLogs()
