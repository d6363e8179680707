"""The land detector on its own, fed scripted state sequences at 500 Hz (no mode machine, no vehicle)."""

from __future__ import annotations

import math

import pytest

from autopilot.flight.land_detector import LandDetector, commanded_thrust, wants_climb
from autopilot.flight.mode_types import LandedState, Mode, OffboardTarget, Sticks

G = 0.1  # CG height when resting, m
HOVER = 9.81  # N
DT = 0.002


def detector(state=LandedState.IN_AIR) -> LandDetector:
    d = LandDetector(G, HOVER)
    d.state = state
    return d


def run(d: LandDetector, t0: float, seconds: float, **sample):
    """Feed the same sample for ``seconds``; the (time, event) pairs that came out."""
    events = []
    for k in range(round(seconds / DT)):
        t = t0 + k * DT
        args = {"z_m": G, "vz_m_s": 0.0, "thrust_n": 0.5 * HOVER, "wants_climb": False} | sample
        e = d.update(t, args.pop("z_m"), args.pop("vz_m_s"), args.pop("thrust_n"), args.pop("wants_climb"), **args)
        if e is not None:
            events.append((t, e))
    return events


def test_low_still_and_weak_for_half_a_second_is_landed():
    d = detector()
    events = run(d, 0.0, 1.0)
    assert [e for _, e in events] == ["landed"]
    assert events[0][0] == pytest.approx(0.5, abs=1.5 * DT)
    assert d.state == LandedState.ON_GROUND and d.landed_at == events[0][0]


@pytest.mark.parametrize("sample", [
    {"thrust_n": HOVER},  # thrust at hover: still holding itself up
    {"vz_m_s": -0.3},  # still coming down
    {"z_m": G + 0.1},  # above the ground
    {"wants_climb": True},  # asked to climb
])  # fmt: skip
def test_any_condition_missing_is_not_landed(sample):
    d = detector()
    assert run(d, 0.0, 3.0, **sample) == []
    assert d.state == LandedState.IN_AIR


def test_a_break_restarts_the_timer():
    d = detector()
    assert run(d, 0.0, 0.4) == []
    assert run(d, 0.4, 0.01, thrust_n=HOVER) == []  # one gust of thrust
    events = run(d, 0.41, 1.0)
    assert events[0][0] == pytest.approx(0.91, abs=1.5 * DT)


def test_land_mode_low_and_still_for_two_seconds_is_landed_whatever_the_thrust():
    assert run(detector(), 0.0, 3.0, thrust_n=1.5 * HOVER) == []
    events = run(detector(), 0.0, 3.0, thrust_n=1.5 * HOVER, landing_mode=True)
    assert [e for _, e in events] == ["landed"] and events[0][0] == pytest.approx(2.0, abs=1.5 * DT)


def test_unknown_thrust_counts_as_low():
    assert [e for _, e in run(detector(), 0.0, 1.0, thrust_n=None)] == ["landed"]


def test_on_the_ground_a_climb_request_is_a_takeoff_and_a_manual_rise_is_flight():
    d = detector(LandedState.ON_GROUND)
    assert run(d, 0.0, 0.5) == []
    assert run(d, 0.5, DT, wants_climb=True) == [(0.5, "takeoff")]
    assert d.state == LandedState.TAKEOFF
    d = detector(LandedState.ON_GROUND)
    assert run(d, 0.0, DT, z_m=G + 0.1, manual=True) == []  # not yet above AIRBORNE_M
    assert run(d, 0.0, DT, z_m=G + 0.2, manual=True) == [(0.0, "takeoff")]
    assert d.state == LandedState.IN_AIR


def test_taking_off_becomes_in_air_above_the_ground_unless_the_mode_finishes_it():
    d = detector(LandedState.TAKEOFF)
    run(d, 0.0, DT, z_m=G + 0.2, wants_climb=True, own_takeoff=True)
    assert d.state == LandedState.TAKEOFF
    run(d, 0.0, DT, z_m=G + 0.2, wants_climb=True)
    assert d.state == LandedState.IN_AIR


def test_disarmed_a_fall_is_in_air_and_rest_is_on_the_ground():
    d = detector(LandedState.ON_GROUND)
    d.update_disarmed(G + 2.0, -1.0)
    assert d.state == LandedState.IN_AIR
    d.update_disarmed(G + 0.4, 0.0)  # between the two bands: unchanged
    assert d.state == LandedState.IN_AIR
    d.update_disarmed(G + 0.1, 0.1)
    assert d.state == LandedState.ON_GROUND


def test_what_is_flown_asks_to_climb():
    up = Sticks(throttle=0.7)
    mid = Sticks(throttle=0.5)
    assert wants_climb(Mode.MANUAL, up, None, None, G, HOVER)
    assert not wants_climb(Mode.MANUAL, mid, None, 5.0, G, HOVER)  # MANUAL: the stick alone
    assert wants_climb(Mode.POSCTL, up, None, None, G, HOVER)
    assert not wants_climb(Mode.POSCTL, mid, None, G + 0.05, G, HOVER)
    assert wants_climb(Mode.POSCTL, mid, None, G + 0.2, G, HOVER)  # the carrot above the ground
    assert wants_climb(Mode.OFFBOARD, None, OffboardTarget(position_m=(0.0, 0.0, G + 0.2)), None, G, HOVER)
    assert not wants_climb(Mode.OFFBOARD, None, OffboardTarget(position_m=(0.0, 0.0, G)), None, G, HOVER)
    assert wants_climb(Mode.OFFBOARD, None, OffboardTarget(velocity_m_s=(0.0, 0.0, 0.5)), None, G, HOVER)
    attitude = OffboardTarget(attitude=(0.0, 0.0, 0.0), thrust_n=1.1 * HOVER)
    assert wants_climb(Mode.OFFBOARD, None, attitude, None, G, HOVER)
    assert not wants_climb(Mode.OFFBOARD, None, OffboardTarget(attitude=(0.0, 0.0, 0.0)), None, G, HOVER)


def test_the_thrust_judged():
    assert commanded_thrust(3.0, Mode.MANUAL, Sticks(throttle=1.0), None, HOVER) == 3.0
    assert commanded_thrust(math.nan, Mode.MANUAL, Sticks(throttle=0.25), None, HOVER) == pytest.approx(0.5 * HOVER)
    target = OffboardTarget(attitude=(0.0, 0.0, 0.0))
    assert commanded_thrust(None, Mode.OFFBOARD, None, target, HOVER) == HOVER
    assert commanded_thrust(None, Mode.POSCTL, Sticks(), target, HOVER) is None
