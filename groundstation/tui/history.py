"""The last 30 s of a few telemetry values, for the plots (sans IO).

Samples are appended as messages arrive (cheap: a deque append); the plots
read them on a timer.  Time is the vehicle's (``time_boot_ms`` of the
message, in seconds), so a replayed recording draws the same picture as the
live flight did.
"""

from __future__ import annotations

import math
from collections import deque

__all__ = ["History"]


class History:
    """Named series of ``(time_s, value)`` over a sliding window.

    Parameters
    ----------
    window_s : float
        How far back to keep, in the samples' clock (s).
    max_rate_hz : float
        Keep at most one sample per 1/max_rate_hz slot of time per series (ATTITUDE comes
        at 50 Hz; a 40-column plot needs far fewer).
    """

    def __init__(self, window_s: float = 30.0, max_rate_hz: float = 10.0) -> None:
        if not (math.isfinite(window_s) and window_s > 0):
            raise ValueError(f"window_s must be > 0, got {window_s!r}")
        if not (math.isfinite(max_rate_hz) and max_rate_hz > 0):
            raise ValueError(f"max_rate_hz must be > 0, got {max_rate_hz!r}")
        self.window_s = window_s
        self._min_dt = 1.0 / max_rate_hz
        self._series: dict[str, deque[tuple[float, float]]] = {}
        self.latest_s = -math.inf
        self.version = 0  # bumps on every kept sample: the plots redraw only when it moved

    def add(self, name: str, time_s: float, value: float) -> None:
        """Append one sample (ignored when non-finite, or closer than 1/max_rate_hz to the last one)."""
        if not (math.isfinite(time_s) and math.isfinite(value)):
            return
        series = self._series.setdefault(name, deque())
        if series and time_s < series[-1][0]:
            series.clear()  # the vehicle rebooted (its clock went back): start over
            self.latest_s = time_s
        elif series and math.floor(time_s / self._min_dt) == math.floor(series[-1][0] / self._min_dt):
            return  # one sample per 1/max_rate_hz slot
        series.append((time_s, value))
        self.latest_s = max(self.latest_s, time_s)
        cutoff = self.latest_s - self.window_s
        while series and series[0][0] < cutoff:
            series.popleft()
        self.version += 1

    def series(self, name: str) -> tuple[list[float], list[float]]:
        """``(seconds before the latest sample (<= 0), values)`` of one series within the window."""
        cutoff = self.latest_s - self.window_s
        points = [(t - self.latest_s, v) for t, v in self._series.get(name, ()) if t >= cutoff]
        return [t for t, _ in points], [v for _, v in points]

    def clear(self) -> None:
        self._series.clear()
        self.latest_s = -math.inf
        self.version += 1
