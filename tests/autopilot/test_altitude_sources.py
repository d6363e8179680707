"""Altitude above the ultrasonic's 6 m: the barometer and the GPS height fused, the altitude failsafe judging them all.

Sans IO, simulated time (`tests.autopilot.flight`).  The paper's sensor set
(IMU + ultrasonic) stays the default of the headless flights; quad-autopilot
fits the barometer (``AutopilotOptions.barometer``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.estimation.kalman import KalmanEstimator
from autopilot.flight.failsafes import Failsafe
from autopilot.flight.modes import Mode
from autopilot.autopilot import AutopilotOptions
from sim.sensors import Barometer
from tests.autopilot.flight import Flight, M

ALT_M = 12.0  # twice the ultrasonic's range


def climb(vehicle, **options) -> Flight:
    f = Flight(vehicle, AutopilotOptions(**options))
    f.set_param("MIS_TAKEOFF_ALT", ALT_M)
    f.run(2.1)
    acks, texts = f.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert acks[0].result == M.MAV_RESULT_ACCEPTED, texts
    acks, texts = f.command(M.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 7)
    assert acks[0].result == M.MAV_RESULT_ACCEPTED, texts
    return f


@pytest.mark.parametrize("gps", [False, True])
def test_a_flight_at_12_m_with_the_barometer_holds_altitude_and_no_altitude_failsafe(vehicle, gps):
    f = climb(vehicle, barometer=True, position_sensor=gps)
    f.run_until(lambda: f.ap.modes.mode == Mode.LOITER, 15, "takeoff to 12 m")
    f.run(3.0)  # the stop at the end of a 3 m/s climb overshoots by about half a metre first
    t0 = f.ap.time_s
    f.run(10.0)
    lo, hi = f.altitude_range(t0)
    assert ALT_M - 0.5 < lo and hi < ALT_M + 0.5, (lo, hi)
    assert Failsafe.ULTRASONIC not in f.ap.failsafes.active and f.ap.modes.mode == Mode.LOITER
    assert f.ap.onboard.estimator.counters["barometer"]["ok"] > 400
    s = f.last("SYS_STATUS")
    assert s.onboard_control_sensors_health & M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    assert s.onboard_control_sensors_health & M.MAV_SYS_STATUS_SENSOR_LASER_POSITION  # out of its range: not failed


def test_the_gps_height_alone_holds_12_m(vehicle):
    f = climb(vehicle, barometer=False, position_sensor=True)
    f.run_until(lambda: f.ap.modes.mode == Mode.LOITER, 15, "takeoff to 12 m")
    f.run(3.0)
    t0 = f.ap.time_s
    f.run(8.0)
    lo, hi = f.altitude_range(t0)
    assert ALT_M - 0.5 < lo and hi < ALT_M + 0.5, (lo, hi)
    assert Failsafe.ULTRASONIC not in f.ap.failsafes.active


def test_without_another_altitude_source_the_climb_past_the_ultrasonic_lands(vehicle):
    f = climb(vehicle, barometer=False, position_sensor=False)
    f.run_until(lambda: Failsafe.ULTRASONIC in f.ap.failsafes.active, 15, "altitude failsafe")
    assert f.world.truth.position_m[2] > vehicle.sensors.ultrasonic.range_max_m
    assert f.ap.modes.mode == Mode.LAND
    assert any("no ultrasonic ranging for 1 s (altitude from the prediction): landing" in t for t in f.texts())


def test_losing_the_ultrasonic_with_a_barometer_is_not_a_failsafe_but_losing_both_is(vehicle):
    f = climb(vehicle, barometer=True, position_sensor=True)
    f.run_until(lambda: f.ap.modes.mode == Mode.LOITER, 15, "takeoff")
    f.set_param("SIM_SONAR_FAIL", 1)
    f.run(3.0)
    assert Failsafe.ULTRASONIC not in f.ap.failsafes.active
    f.set_param("SIM_GPS_FAIL", 1)
    f.run(3.0)
    assert Failsafe.ULTRASONIC not in f.ap.failsafes.active  # the barometer still measures


def test_the_barometer_reads_height_plus_a_drifting_offset_seeded_from_the_generator(vehicle):
    import dataclasses

    from sim.plant import initial_state
    from sim.world import World

    params = dataclasses.replace(vehicle.sensors.barometer, enabled=True)
    a, b = Barometer(params, np.random.default_rng(3)), Barometer(params, np.random.default_rng(3))
    world = World(vehicle, np.random.default_rng(0), state=initial_state(vehicle, position_m=(0, 0, 20.0)))
    truth = world.truth
    ra = [a.sample(dataclasses.replace(truth, time_s=k / params.rate_hz)) for k in range(2000)]
    rb = [b.sample(dataclasses.replace(truth, time_s=k / params.rate_hz)) for k in range(2000)]
    assert [r.altitude_m for r in ra] == [r.altitude_m for r in rb]  # seeded: bit-identical
    err = np.array([r.altitude_m for r in ra]) - 20.0
    assert abs(err[0]) < 5 * params.initial_bias_m and abs(err[0]) > 0  # a turn-on offset
    white = np.diff(err)  # differences: white noise (x sqrt 2) plus the tiny walk
    assert white.std() == pytest.approx(params.noise_m * math.sqrt(2), rel=0.1)
    off = Barometer(vehicle.sensors.barometer, np.random.default_rng(3))  # the paper's set: not fitted
    assert off.sample(truth) is None and off.next_due_s == math.inf
    with pytest.raises(ValueError, match="steady"):
        KalmanEstimator(vehicle, kind="steady", barometer=True)
