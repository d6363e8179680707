"""The lock-step step, trimmed for speed, flies the same flight: every message and state as recorded before."""

from __future__ import annotations

import json

from tests.autopilot.lockstep_witness import GOLDEN, digests, record


def test_a_seeded_lockstep_flight_sends_the_same_messages_at_the_same_times_as_recorded():
    expected = json.loads(GOLDEN.read_text())
    got = digests(record())
    differing = [(e, g) for e, g in zip(expected, got, strict=False) if e != g]
    assert not differing and len(got) == len(expected), (
        f"first differing simulated second [second, lines, digest]: expected {differing[0][0]}, got {differing[0][1]}"
        if differing else f"{len(got)} seconds recorded, {len(expected)} expected"
    )  # fmt: skip
