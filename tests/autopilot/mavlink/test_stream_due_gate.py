"""The stream scheduler's one-comparison gate in seconds decides exactly as its µs comparison."""

from __future__ import annotations

import math

import numpy as np

from autopilot.mavlink.streams import _NEVER_US, StreamScheduler, _first_s_at, _to_us


def test_first_s_at_is_the_earliest_time_rounding_to_the_due_microsecond():
    rng = np.random.default_rng(3)
    for us in [0, 1, 2, 999_999, 1_000_000, 2_000_000, 123_456_789, _NEVER_US,
               *rng.integers(0, 10**10, 2000).tolist()]:  # fmt: skip
        s = _first_s_at(us)
        assert _to_us(s) >= us > _to_us(math.nextafter(s, -math.inf)), us


def test_due_at_the_same_samples_as_with_the_microsecond_comparison_alone():
    """A 500 Hz sample clock (accumulated, as the loop's is: times fall just off the µs grid): the same due lists."""
    rates = {0: 1.0, 30: 50.0, 32: 20.0, 33: 3.0, 74: 7.0}
    gated, plain = StreamScheduler(rates), StreamScheduler(rates)
    t, sent = 0.0, 0
    for _ in range(20000):
        plain.next_due_s = -math.inf  # the old path: every call rounds to µs and compares there
        due = plain.due(t)
        assert gated.due(t) == due, t
        sent += len(due)
        t += 0.002
    assert sent > 20000 * 0.002 * 80  # (the streams did run)
