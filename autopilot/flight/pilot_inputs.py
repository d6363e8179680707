"""The pilot's two live inputs: the RC sticks and the offboard setpoint stream, each with when it was last heard.

Bad values never reach the modes: sticks out of range are clipped and
non-finite ones centred; an offboard field with a non-finite number is taken
as not given.  Whether a stream is live (within COM_RC_LOSS_T,
COM_OF_LOSS_T) is judged on the simulated clock.
"""

from __future__ import annotations

import math

import numpy as np

from autopilot.flight.mode_types import OffboardTarget, Sticks

__all__ = ["PilotInputs", "all_finite", "finite"]


def finite(v) -> bool:
    """A finite number, or a sequence of finite numbers (cheap: called every sample)."""
    if v is None:
        return False
    if isinstance(v, np.ndarray):
        v = v.tolist()  # Python floats: several times cheaper to test than numpy scalars
        if math.isfinite(sum(v)):
            return True  # a sum of numbers is finite only if each is (a large one may overflow it: tested below)
    try:
        for x in v:
            if not math.isfinite(x):
                return False
        return True
    except TypeError:
        return math.isfinite(v)


def all_finite(*arrays: np.ndarray) -> bool:
    """Whether every number of the arrays is finite: :func:`finite` of each, with one test when all are (every sample)."""
    total = 0.0
    for a in arrays:
        if not isinstance(a, np.ndarray):
            return all(finite(v) for v in arrays)
        total += sum(a.tolist())
    return math.isfinite(total) or all(finite(v) for v in arrays)  # (a large sum may overflow: each tested then)


def _clip(v: float, lo: float, hi: float, centre: float) -> float:
    return min(max(float(v), lo), hi) if math.isfinite(v) else centre


class PilotInputs:
    """The last sticks and offboard target, and when each came (simulated seconds; -inf: never)."""

    def __init__(self) -> None:
        self.sticks: Sticks | None = None
        self.sticks_time = -math.inf
        self.offboard: OffboardTarget | None = None
        self.offboard_time = -math.inf

    def set_sticks(self, sticks: Sticks | None, now_s: float) -> None:
        """RC input (None releases the sticks), clipped to range, non-finite values centred."""
        if sticks is not None:
            sticks = Sticks(roll=_clip(sticks.roll, -1.0, 1.0, 0.0), pitch=_clip(sticks.pitch, -1.0, 1.0, 0.0),
                            yaw=_clip(sticks.yaw, -1.0, 1.0, 0.0),
                            throttle=_clip(sticks.throttle, 0.0, 1.0, 0.5))  # fmt: skip
        self.sticks = sticks
        self.sticks_time = now_s if sticks is not None else -math.inf

    def set_offboard(self, target: OffboardTarget, now_s: float) -> None:
        """A setpoint of the offboard stream (fields with a non-finite value are taken as not given)."""

        def ok(v):
            return v if finite(v) else None

        thrust = ok(target.thrust_n)
        self.offboard = OffboardTarget(
            position_m=ok(target.position_m),
            velocity_m_s=ok(target.velocity_m_s),
            yaw_rad=ok(target.yaw_rad),
            attitude=ok(target.attitude),
            thrust_n=None if thrust is None else max(float(thrust), 0.0),
            yaw_rate_rad_s=ok(target.yaw_rate_rad_s),
        )
        self.offboard_time = now_s

    def sticks_live(self, now_s: float, timeout_s: float) -> bool:
        return self.sticks is not None and now_s - self.sticks_time <= timeout_s

    def offboard_live(self, now_s: float, timeout_s: float) -> bool:
        return self.offboard is not None and now_s - self.offboard_time <= timeout_s
