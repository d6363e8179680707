"""Messages sent again and again on a grid (offboard setpoints, RC override): the vehicle times out without them."""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable

__all__ = ["Repeats"]

_log = logging.getLogger("groundstation.core")


class Repeats:
    """Named repeated messages, each ``build()`` every ``period_s`` (thread-safe under ``lock``)."""

    def __init__(self, lock: threading.RLock):
        self.lock = lock
        self._repeats: dict[str, list] = {}  # name -> [build, period_s, next_due_s]

    def set(self, name: str, build: Callable[[], object], period_s: float) -> None:
        """Send ``build()`` every ``period_s`` from the next call of :meth:`due` on (replacing ``name``)."""
        if not period_s > 0:
            raise ValueError(f"period_s must be > 0, got {period_s!r}")
        with self.lock:
            self._repeats[name] = [build, float(period_s), -float("inf")]

    def clear(self, name: str) -> bool:
        """Stop a repeat; whether there was one."""
        with self.lock:
            return self._repeats.pop(name, None) is not None

    def due(self, now_s: float) -> tuple[list, float]:
        """The messages due at ``now_s`` and when the next one is due (inf: none)."""
        out: list = []
        next_due = float("inf")
        with self.lock:
            for entry in self._repeats.values():
                build, period, due = entry
                if now_s >= due:
                    try:
                        out.append(build())
                    except Exception:  # noqa: BLE001 - a bad builder must not stop the heartbeat
                        _log.exception("repeated message builder raised")
                    # on a grid; after a stall (or the first time) restart the grid from now, without bursts
                    entry[2] = due + period if now_s - due < period else now_s + period
                next_due = min(next_due, entry[2])
        return out, next_due

    @property
    def names(self) -> tuple[str, ...]:
        """Names of the active repeats."""
        with self.lock:
            return tuple(self._repeats)
