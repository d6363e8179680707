"""How fast the vehicle's clock runs against ours: the real-time factor a user reads to know the machine keeps up.

quadpilot's autopilot stamps its telemetry with simulated time
(``time_boot_ms``) and paces it to the wall clock, N times faster, or as fast
as it can (lockstep).  The ground station measures the factor itself, from
the vehicle's stamps against its own arrival times over a sliding window: it
needs nothing from the vehicle beyond what every autopilot sends, and it is
what the user experiences.  When the host cannot keep up, the autopilot's
scheduler skips control periods and telemeters the wall time it skipped
(NAMED_VALUE_FLOAT ``slip_s``, cumulative): growth of that within the window
says the factor is low because the machine is too slow, not by choice.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

__all__ = ["Pace", "PaceMeter"]

#: The vehicle's clock going back by more than this is a restart: start measuring again.
_RESTART_BACKSTEP_S = 0.5


@dataclass(frozen=True)
class Pace:
    """The vehicle's pace over the last window.

    Attributes
    ----------
    real_time_factor : float
        Vehicle (simulated) seconds per receiver (wall) second: 1 real time, 3 for ``--speedup 3``.
    window_s : float
        Receiver seconds the factor was measured over.
    slip_s : float or None
        Wall seconds of control periods the vehicle's scheduler skipped within the window (its ``slip_s``
        grew by this much); None when the vehicle does not report it.
    """

    real_time_factor: float
    window_s: float
    slip_s: float | None = None

    @property
    def slipping(self) -> bool:
        """The vehicle skipped control periods in the window: the host is too slow for the pace asked."""
        return self.slip_s is not None and self.slip_s > 0.0


class PaceMeter:
    """Measures `Pace` from (vehicle time, receiver time) pairs over a sliding window.

    Parameters
    ----------
    window_s : float
        Receiver seconds of samples kept (> 0).
    min_span_s : float
        No factor until the samples span this many receiver seconds (0 < min_span_s <= window_s): a
        shorter span is dominated by the link's jitter.
    """

    def __init__(self, window_s: float = 5.0, min_span_s: float = 1.0) -> None:
        if not (math.isfinite(window_s) and window_s > 0):
            raise ValueError(f"window_s must be a positive number, got {window_s!r}")
        if not (math.isfinite(min_span_s) and 0 < min_span_s <= window_s):
            raise ValueError(f"min_span_s must be in (0, window_s], got {min_span_s!r}")
        self.window_s = window_s
        self.min_span_s = min_span_s
        self._clock: deque[tuple[float, float]] = deque()  # (receiver s, vehicle s)
        self._slip: deque[tuple[float, float]] = deque()  # (receiver s, cumulative slip s)

    def reset(self) -> None:
        """Forget every sample (the vehicle restarted)."""
        self._clock.clear()
        self._slip.clear()

    def add_clock(self, vehicle_s: float, receiver_s: float) -> None:
        """One timestamped message: the vehicle's stamp and when it arrived."""
        if not (math.isfinite(vehicle_s) and math.isfinite(receiver_s)):
            return
        if self._clock:
            last_rx, last_vehicle = self._clock[-1]
            if vehicle_s < last_vehicle - _RESTART_BACKSTEP_S or receiver_s < last_rx:
                self.reset()
            elif vehicle_s < last_vehicle:
                return  # a late packet: the clock does not go back
        self._clock.append((receiver_s, vehicle_s))
        self._trim(self._clock, receiver_s)

    def add_slip(self, slip_s: float, receiver_s: float) -> None:
        """The vehicle's cumulative schedule slip (``slip_s``), as it arrived."""
        if not (math.isfinite(slip_s) and math.isfinite(receiver_s)):
            return
        if self._slip and (slip_s < self._slip[-1][1] or receiver_s < self._slip[-1][0]):
            self._slip.clear()  # a new process counts from zero
        self._slip.append((receiver_s, slip_s))
        self._trim(self._slip, receiver_s)

    def _trim(self, samples: deque, now_s: float) -> None:
        while len(samples) > 1 and now_s - samples[0][0] > self.window_s:
            samples.popleft()

    def pace(self) -> Pace | None:
        """The pace over the window, None until the samples span ``min_span_s``."""
        if len(self._clock) < 2:
            return None
        (rx0, v0), (rx1, v1) = self._clock[0], self._clock[-1]
        span = rx1 - rx0
        if span < self.min_span_s:
            return None
        slip = None
        if self._slip:
            slip = self._slip[-1][1] - self._slip[0][1]
        return Pace((v1 - v0) / span, span, slip)
