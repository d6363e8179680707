"""RC override from the keyboard: four sticks, sans IO.

A terminal sends key presses (and key repeats), never key releases, so a
spring stick cannot be "held": each press deflects it by one step, and a
stick that has not been touched for ``hold_s`` springs back toward centre at
``return_per_s`` (full deflection per second).  Throttle is not sprung (as on
a mode-2 transmitter): it stays where it was put.

Channels follow the autopilot's RC_CHANNELS_OVERRIDE convention (README):
ch1 roll (2000 = right), ch2 pitch (1000 = stick forward, nose down), ch3
throttle (1000 = idle, 1500 = hover / hold altitude, 2000 = full), ch4 yaw
(2000 = right).  Sending, repeating and releasing them is the client's job
(`VehicleClient.rc_override`, `VehicleClient.release_rc`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["AXES", "RcSticks", "StickState"]

#: The four axes a key can move.
AXES = ("roll", "pitch", "yaw", "throttle")


@dataclass(frozen=True)
class StickState:
    """Stick positions, normalised: roll, pitch, yaw in [-1, 1], throttle in [0, 1] (0.5 = hover).

    ``pitch`` is positive forward (nose down), ``roll`` and ``yaw`` positive right.
    """

    roll: float = 0.0
    pitch: float = 0.0
    yaw: float = 0.0
    throttle: float = 0.5

    def channels_us(self) -> tuple[int, int, int, int]:
        """RC channels 1-4 (µs): roll, pitch, throttle, yaw."""
        return (
            _pwm(1500 + 500 * self.roll),
            _pwm(1500 - 500 * self.pitch),  # 1000 = stick forward
            _pwm(1000 + 1000 * self.throttle),
            _pwm(1500 + 500 * self.yaw),
        )


def _pwm(us: float) -> int:
    return int(round(min(2000.0, max(1000.0, us))))


class RcSticks:
    """Keyboard-driven sticks with auto-centering of the sprung ones.

    Parameters
    ----------
    step : float
        Deflection of a sprung stick per key press, as a fraction of full stick (0 < step <= 1).
    throttle_step : float
        Throttle change per key press, fraction of its travel (0.1 = 100 µs; in
        ALTCTL a tenth of the climb speed).
    hold_s : float
        Seconds a sprung stick stays put after its last key press (covers the
        terminal's key-repeat delay), in the caller's clock.
    return_per_s : float
        Centering speed afterwards, full deflections per second.
    """

    def __init__(self, step: float = 0.2, hold_s: float = 0.6, return_per_s: float = 2.0,
                 throttle_step: float = 0.1) -> None:  # fmt: skip
        for name, value in (("step", step), ("throttle_step", throttle_step)):
            if not 0 < value <= 1:
                raise ValueError(f"{name} must be in (0, 1], got {value!r}")
        if not (math.isfinite(hold_s) and hold_s >= 0):
            raise ValueError(f"hold_s must be >= 0, got {hold_s!r}")
        if not (math.isfinite(return_per_s) and return_per_s > 0):
            raise ValueError(f"return_per_s must be > 0, got {return_per_s!r}")
        self.step = step
        self.throttle_step = throttle_step
        self.hold_s = hold_s
        self.return_per_s = return_per_s
        self._pos = {"roll": 0.0, "pitch": 0.0, "yaw": 0.0, "throttle": 0.5}
        self._touched = {axis: -math.inf for axis in AXES}
        self._now = -math.inf

    def reset(self, throttle: float = 0.5) -> None:
        """Centre every stick and put the throttle at ``throttle`` (0..1)."""
        if not 0 <= throttle <= 1:
            raise ValueError(f"throttle must be in [0, 1], got {throttle!r}")
        self._pos = {"roll": 0.0, "pitch": 0.0, "yaw": 0.0, "throttle": float(throttle)}
        self._touched = {axis: -math.inf for axis in AXES}

    def nudge(self, axis: str, direction: int, now_s: float) -> StickState:
        """Move ``axis`` one step in ``direction`` (+1 or -1) at time ``now_s``; the new state."""
        if axis not in AXES:
            raise ValueError(f"axis must be one of {AXES}, got {axis!r}")
        if direction not in (-1, 1):
            raise ValueError(f"direction must be +1 or -1, got {direction!r}")
        self.tick(now_s)
        low = 0.0 if axis == "throttle" else -1.0
        step = self.throttle_step if axis == "throttle" else self.step
        self._pos[axis] = min(1.0, max(low, self._pos[axis] + direction * step))
        self._touched[axis] = now_s
        return self.state

    def centre(self) -> StickState:
        """Centre every stick at once: roll, pitch, yaw to 0 and the throttle to mid (hover; ALTCTL/POSCTL: hold)."""
        for axis in ("roll", "pitch", "yaw"):
            self._pos[axis] = 0.0
        self._pos["throttle"] = 0.5
        return self.state

    def tick(self, now_s: float) -> StickState:
        """Advance the springs to ``now_s``; the state then."""
        if self._now != -math.inf and now_s > self._now:
            for axis in ("roll", "pitch", "yaw"):
                # only the part of [self._now, now_s] after the hold time springs back
                start = max(self._now, self._touched[axis] + self.hold_s)
                if now_s > start:
                    v = self._pos[axis]
                    back = self.return_per_s * (now_s - start)
                    self._pos[axis] = math.copysign(max(0.0, abs(v) - back), v) if v else 0.0
        self._now = max(self._now, now_s)
        return self.state

    @property
    def state(self) -> StickState:
        """The sticks now (without advancing the springs)."""
        return StickState(**self._pos)
