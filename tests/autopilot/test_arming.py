"""The arming checks and the automatic disarm on their own, given sets of conditions."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from autopilot.flight.arming import arm_refusal, auto_disarm_reason, disarm_refusal
from autopilot.flight.mode_types import Mode, ModeConfig, Result

LEVEL = (0.0, 0.0, 1.0)
MAX_TILT = math.radians(10.0)
GOOD = {"landed": True, "mode": Mode.POSCTL, "sticks_active": False, "position_valid": True, "euler_rad": LEVEL,
        "max_tilt_rad": MAX_TILT}  # fmt: skip


def refusal(problems=(), **changes):
    out = arm_refusal(list(problems), **(GOOD | changes))
    return None if out is None else out.reason


def test_all_good_arms():
    assert refusal() is None
    assert refusal(euler_rad=None) is None  # no estimate yet: the tilt is not judged


@pytest.mark.parametrize("problems, changes, reason", [
    (["gyro not calibrated"], {}, "Arming denied: gyro not calibrated"),
    (["a", "b"], {}, "Arming denied: a; b"),
    ([], {"landed": False}, "Arming denied: not landed"),
    ([], {"mode": Mode.MANUAL}, "Arming denied: manual mode needs RC input"),
    ([], {"position_valid": False}, "Arming denied: POSCTL needs a valid position estimate"),
    ([], {"mode": Mode.MISSION, "position_valid": False}, "Arming denied: MISSION needs a valid position estimate"),
    ([], {"euler_rad": (math.radians(12.0), 0.0, 0.0)}, "Arming denied: tilted 12 deg (max 10)"),
    ([], {"euler_rad": (math.radians(8.0), math.radians(8.0), 0.0)}, "Arming denied: tilted 11 deg (max 10)"),
])  # fmt: skip
def test_each_check_refuses_with_its_reason(problems, changes, reason):
    out = arm_refusal(problems, **(GOOD | changes))
    assert out.result == Result.DENIED and out.reason == reason
    assert arm_refusal(problems, **(GOOD | changes), force=True) is None  # forcing skips every check


def test_modes_that_need_no_position_or_sticks():
    assert refusal(mode=Mode.ALTCTL, position_valid=False) is None
    assert refusal(mode=Mode.MANUAL, sticks_active=True, position_valid=False) is None


def test_the_first_failing_check_is_named():
    assert refusal(["x"], landed=False, position_valid=False) == "Arming denied: x"
    assert refusal(landed=False, position_valid=False) == "Arming denied: not landed"


def test_disarm_is_refused_in_flight_unless_forced():
    assert disarm_refusal(flying=False) is None
    assert disarm_refusal(flying=True).reason == "Disarming denied: flying (land first, or force)"
    assert disarm_refusal(flying=True, force=True) is None


def test_auto_disarm_after_landing_and_without_takeoff():
    c = ModeConfig()  # COM_DISARM_LAND 2 s, COM_DISARM_PRFLT 10 s
    assert auto_disarm_reason(10.0, 0.0, None, c) is None  # not more than 10 s yet
    assert auto_disarm_reason(10.01, 0.0, None, c) == "Disarmed: no takeoff within the pre-flight timeout"
    assert auto_disarm_reason(31.99, 0.0, 30.0, c) is None
    assert auto_disarm_reason(32.0, 0.0, 30.0, c) == "Disarmed after landing"
    off = replace(c, disarm_after_land_s=0.0, disarm_preflight_s=0.0)
    assert auto_disarm_reason(1e6, 0.0, None, off) is None and auto_disarm_reason(1e6, 0.0, 1.0, off) is None
