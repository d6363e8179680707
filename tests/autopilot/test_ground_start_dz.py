"""The README's ablation of the ground start's later settling: the vertical-disturbance state the carry taught.

After a ground start the filter's ``dz`` has learnt the hands' lift (about
-2 m/s^2 at the throw); the claim is that this alone makes a 10 deg toss
settle after about 1.4 s instead of 0.5 s.  The ablation keeps everything the
carry left but sets ``dz`` back to zero at the throw: the flight then settles
as one from the true start does.
"""

from __future__ import annotations

import pytest

from autopilot.sitl.headless import FlightCase, fly_prepared, plant_vehicle_of, prepare

SEED = 2635072618980576772  # repeat 0 of quad-study roa (the README's g10)


def _fly_ground_start(vehicle, zero_dz: bool):
    case = FlightCase(controller="lqg", estimator="kalman", roll0_deg=10.0, seed=SEED, estimator_start="ground")
    world, onboard, setpoint = prepare(case, plant_vehicle_of(case, vehicle), vehicle)
    dz = onboard.estimator.layout.dz
    learnt = float(onboard.estimator.x[dz])
    if zero_dz:
        onboard.estimator.x[dz] = 0.0  # the live state vector: only the learnt lift is undone
    result, _ = fly_prepared(case, world, onboard, setpoint)
    return learnt, result


def test_the_learnt_lift_in_dz_is_what_delays_a_ground_start_s_settling(vehicle):
    learnt, as_left = _fly_ground_start(vehicle, zero_dz=False)
    _, zeroed = _fly_ground_start(vehicle, zero_dz=True)
    assert learnt < -1.0  # the carry taught dz the hands' lift
    assert as_left.recovered and as_left.settle_time_s == pytest.approx(1.438, abs=0.01)  # the README's g10 trial
    assert zeroed.recovered and zeroed.settle_time_s < 0.55  # as from the true start (0.50 s)
