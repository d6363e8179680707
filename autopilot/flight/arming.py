"""Arming: whether the vehicle may arm or disarm now, and when it disarms on its own.

PX4's commander keeps these apart from flying: the pre-arm checks (here the
failed pre-flight checks handed in, landed, RC for MANUAL, a valid position
for the modes that need one, level within ``arm_max_tilt_rad``), the refusal
to disarm in flight unless forced, and the automatic disarm after landing
(COM_DISARM_LAND) or without a take-off (COM_DISARM_PRFLT).  Pure functions:
the mode machine applies what they decide.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from autopilot.flight.mode_types import NEEDS_POSITION, NEEDS_STICKS, Mode, ModeConfig, Outcome, Result

__all__ = ["arm_refusal", "auto_disarm_reason", "disarm_refusal"]


def arm_refusal(preflight_problems: Sequence[str], *, landed: bool, mode: Mode, sticks_active: bool,
                position_valid: bool, euler_rad: Sequence[float] | None, max_tilt_rad: float,
                force: bool = False) -> Outcome | None:  # fmt: skip
    """Why arming is denied (an Outcome), or None to arm; ``force`` skips every check.

    ``euler_rad`` is the last estimate's roll, pitch, yaw (None: no estimate yet, tilt not judged).
    """
    if force:
        return None
    if preflight_problems:
        return Outcome(Result.DENIED, "Arming denied: " + "; ".join(preflight_problems))
    if not landed:
        return Outcome(Result.DENIED, "Arming denied: not landed")
    if mode in NEEDS_STICKS and not sticks_active:
        return Outcome(Result.DENIED, "Arming denied: manual mode needs RC input")
    if mode in NEEDS_POSITION and not position_valid:
        return Outcome(Result.DENIED, f"Arming denied: {mode.value} needs a valid position estimate")
    if euler_rad is not None:
        roll, pitch = float(euler_rad[0]), float(euler_rad[1])
        tilt = math.acos(max(-1.0, min(1.0, math.cos(roll) * math.cos(pitch))))
        if tilt > max_tilt_rad:
            return Outcome(Result.DENIED, f"Arming denied: tilted {math.degrees(tilt):.0f} deg "
                                          f"(max {math.degrees(max_tilt_rad):.0f})")  # fmt: skip
    return None


def disarm_refusal(flying: bool, force: bool = False) -> Outcome | None:
    """Why disarming is denied (flying, not forced), or None to disarm."""
    if flying and not force:
        return Outcome(Result.DENIED, "Disarming denied: flying (land first, or force)")
    return None


def auto_disarm_reason(now_s: float, armed_at_s: float, landed_at_s: float | None, config: ModeConfig) -> str | None:
    """On the ground and armed: the announcement of an automatic disarm due now, or None.

    ``landed_at_s`` is when landing was detected since arming (None: not yet
    flown, COM_DISARM_PRFLT counts from arming); a timeout of 0 is off.
    """
    if landed_at_s is None:
        if config.disarm_preflight_s > 0 and now_s - armed_at_s > config.disarm_preflight_s:
            return "Disarmed: no takeoff within the pre-flight timeout"
    elif config.disarm_after_land_s > 0 and now_s - landed_at_s >= config.disarm_after_land_s:
        return "Disarmed after landing"
    return None
