"""The real-time schedule (`autopilot.sitl.loop.Pacer`), on a made-up clock: no sleeping, no sockets."""

from __future__ import annotations

import math

import pytest

from autopilot.sitl.loop import Pacer

PERIOD = 0.002  # 500 Hz


def test_on_time_samples_wait_for_their_slot_and_miss_nothing():
    p = Pacer(PERIOD, start_s=10.0)
    for k in range(1, 101):
        finished = 10.0 + (k - 1) * PERIOD + 0.0003  # 0.3 ms of work after each slot opens
        assert p.sample_done(finished) == pytest.approx(PERIOD - 0.0003)
    assert p.misses == 0 and p.slip_s == 0.0 and not p.missed


def test_late_by_less_than_a_period_is_one_miss_and_keeps_the_grid():
    p = Pacer(PERIOD, start_s=0.0)
    assert p.sample_done(0.0025) == pytest.approx(-0.0005)  # due at 2 ms: late, start the next at once
    assert p.missed and p.misses == 1 and p.skipped_s == 0.0
    assert p.sample_done(0.0030) == pytest.approx(0.0010)  # the next is due at 4 ms, as planned
    assert not p.missed and p.misses == 1


def test_a_stall_is_one_miss_and_its_whole_periods_are_skipped_not_caught_up():
    p = Pacer(PERIOD, start_s=0.0)
    wait = p.sample_done(0.0305)  # due at 2 ms, the host stalled the process for ~28 ms
    assert p.missed and p.misses == 1
    assert p.skipped_s == pytest.approx(14 * PERIOD) and p.slip_s == pytest.approx(14 * PERIOD)
    assert -PERIOD < wait <= 0.0  # the next sample starts now, inside its own period
    # the following samples are on the shifted grid: on time, no burst of misses
    for k in range(2, 50):
        now = 0.0305 + (k - 2) * PERIOD + 0.0002
        p.sample_done(now)
    assert p.misses == 1 and p.slip_s == pytest.approx(14 * PERIOD)


def test_slip_adds_up_over_stalls():
    p = Pacer(PERIOD, start_s=0.0)
    t = 0.0101  # due at 2 ms: 4 whole periods lost
    wait = p.sample_done(t)
    for _ in range(10):  # then on time: each sample starts when due and takes 0.5 ms
        t += max(wait, 0.0) + 0.0005
        wait = p.sample_done(t)
    assert p.misses == 1
    t += max(wait, 0.0) + 6.5 * PERIOD  # a 13 ms stall inside a sample: 5 whole periods past its deadline
    p.sample_done(t)
    assert p.misses == 2 and p.skipped_s == pytest.approx(5 * PERIOD)
    assert p.slip_s == pytest.approx(9 * PERIOD)


@pytest.mark.parametrize("period", [0.0, -1.0, math.nan, math.inf])
def test_bad_period_named(period):
    with pytest.raises(ValueError, match="period_s"):
        Pacer(period, 0.0)
