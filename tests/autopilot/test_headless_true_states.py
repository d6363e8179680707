"""The headless loop records the plant's state a row a sample and converts a block at a time:
the same true states and the same ground contact as the world's Truth of every sample."""

from __future__ import annotations

import numpy as np
import pytest

from autopilot.sitl import headless
from autopilot.sitl.headless import FlightCase, fly_prepared, plant_vehicle_of, prepare


def _fly_with_truths(case, vehicle):
    """The flight, and per sample the world's Truth after its advance (an independent conversion)."""
    world, onboard, setpoint = prepare(case, plant_vehicle_of(case, vehicle), vehicle)
    truths = []

    def advance(cmd, dt):
        readings = world.advance(cmd, dt)
        truths.append(world.truth)
        return readings

    result, trace = fly_prepared(case, world, onboard, setpoint, advance=advance)
    return result, trace, truths, world.vehicle.airframe.landing_gear_height_m + 1e-6


@pytest.mark.parametrize("roll0_deg, alt0_m, duration_s", [(40.0, 2.0, 1.3), (175.0, 0.4, 2.0)])
def test_true_states_and_ground_contact_are_the_truths_of_every_sample(vehicle, roll0_deg, alt0_m, duration_s):
    case = FlightCase(controller="lqg", estimator="kalman", roll0_deg=roll0_deg, alt0_m=alt0_m, duration_s=duration_s)
    n = round(duration_s * case.control_rate_hz)
    assert n % headless._TRUE_BLOCK != 0 and n > headless._TRUE_BLOCK  # full blocks and a partial one
    result, trace, truths, ground_z = _fly_with_truths(case, vehicle)
    expected = np.array([t.euler_state() for t in truths])
    assert np.array_equal(trace.true_x, expected)  # bit for bit
    touched = any(t.on_ground or t.position_m[2] <= ground_z for t in truths)
    assert result.touched_ground is touched
    assert touched is (roll0_deg > 90.0)  # the upside-down toss from 0.4 m reaches the ground
