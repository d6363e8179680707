"""The ground's hold on the resting estimate (``ground_clamp`` on the measured thrust), and its ablation.

At rest the clamp used to stop only descents: the noise's upward half was
kept, the height readings kept pulling the estimate down, and ``dz`` walked
to -1 to -1.7 m/s^2 within 4 s on the ground (the SITL's default sensors,
barometer fitted), which the next take-off then flew with.  On the measured
thrust the filter knows the ground still carries the vehicle (no climb
acceleration): it holds the vertical velocity at zero and ``dz`` learns
nothing there.  The ablation sets the lift threshold below any acceleration,
so the ground never holds the estimate, as before.
"""

from __future__ import annotations

import math

import pytest

from autopilot.estimation import compiled, ground
from tests.autopilot.test_takeoff_ramp import take_off


@pytest.mark.parametrize("seed", [0, 3])
def test_the_ground_holds_the_resting_estimate_so_dz_learns_no_lift_before_the_take_off(vehicle, seed, monkeypatch):
    held_error, _, held_dz = take_off(vehicle, seed)  # PX4's spool-up and ramp
    assert abs(held_dz) < 0.05 and held_error < 0.05  # measured 0.000 m/s^2, 0.012-0.016 m
    for module in (compiled, ground):  # the ablation: no acceleration is too small to lift it
        monkeypatch.setattr(module, "GROUND_LIFT_M_S2", -math.inf)
    free_error, _, free_dz = take_off(vehicle, seed)
    assert free_dz < -0.3  # measured -0.93 (seed 0) and -1.69 m/s^2 (seed 3)
    assert free_error > held_error  # measured 0.04 and 0.23 m
