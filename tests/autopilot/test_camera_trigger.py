"""Distance triggering (PX4's camera_trigger in distance mode), without a vehicle."""

from __future__ import annotations

import math

from autopilot.flight.camera_trigger import DistanceTrigger


def test_a_photo_every_distance_horizontally_from_the_last_and_none_when_off():
    t = DistanceTrigger()
    assert not t.update((5.0, 0.0, 3.0))  # off
    assert t.configure(2.0, True, (0.0, 0.0, 3.0))  # one at once (param3 1)
    shots = [x for x in (0.5, 1.0, 1.9, 2.0, 2.5, 3.9, 4.1) if t.update((x, 0.0, 3.0 + x))]
    assert shots == [2.0, 4.1] and t.shots == 3  # from the last photo's place; height ignored
    assert not t.configure(0.0, True, (0.0, 0.0, 0.0)) and not t.update((100.0, 0.0, 0.0))  # 0: off
    assert not t.configure(math.nan, True, (0.0, 0.0, 0.0)) and t.distance_m == 0.0
    assert not t.configure(1.0, False, (0.0, 0.0, 0.0)) and t.update((0.6, 0.8, 0.0))  # 1 m on the diagonal
