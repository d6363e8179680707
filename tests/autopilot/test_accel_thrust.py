"""The ``accel_thrust`` estimator switch: predicting with the thrust the accelerometer measures (PX4's EKF2 habit).

The default filter predicts with the measured thrust; the paper's LQE (and this
filter with ``-accel_thrust``) with the commanded one, so while the motors lag
a thrust step its climb runs ahead of the vehicle's.  Two flights show it both
ways: a take-off at arming without the spool-up and ramp, and a 10 m offboard
climb step (README, *Estimator switches*).
"""

from __future__ import annotations

import dataclasses

import pytest

from autopilot.autopilot import AutopilotOptions
from autopilot.estimation.options import parse_estimator
from autopilot.sitl.headless import FlightCase, fly
from tests.autopilot import test_limits
from tests.autopilot.flight import Flight
from tests.autopilot.test_takeoff_ramp import take_off

ACCEL = "default"
COMMANDED = "default-accel_thrust"  # the prediction's collective: the commanded thrust (the paper's input)


def test_the_switch_is_on_by_default_and_is_kf_switches_bit_13():
    options = parse_estimator(ACCEL)
    assert options.accel_thrust and not parse_estimator(COMMANDED).accel_thrust and not parse_estimator("paper").accel_thrust
    assert options.bits() == parse_estimator(COMMANDED).bits() | 1 << 13 == 15871


@pytest.mark.parametrize("seed", [0, 2])
def test_an_abrupt_take_off_keeps_the_measured_thrust_estimate_with_the_vehicle(vehicle, seed):
    commanded_error, commanded_over, _ = take_off(vehicle, seed, 0.0, 0.0, COMMANDED)  # no spool-up or ramp
    measured_error, measured_over, _ = take_off(vehicle, seed, 0.0, 0.0, ACCEL)
    assert commanded_error > 0.3 and measured_error < 0.06  # measured 0.33-0.35 m against 0.02-0.03 m
    assert measured_over < commanded_over - 0.2  # 0.29 m against 0.70-0.72 m


def test_an_offboard_climb_step_overshoots_px4s_limit_on_the_commanded_thrust(vehicle, monkeypatch):
    """test_limits' 10 m step (within PX4's 3 m/s on the default filter) with the commanded thrust: the step's
    saturated thrust leads the estimate ~1.3 m/s ahead of the truth while the motors spin up."""
    monkeypatch.setattr(test_limits, "_STEP_FLIGHTS", {})
    monkeypatch.setattr(test_limits, "Flight", lambda v, options: Flight(v, AutopilotOptions(
        position_sensor=options.position_sensor, estimator=COMMANDED)))  # fmt: skip
    worst_tilt, _, worst_up = test_limits.offboard_steps(vehicle)
    assert worst_up > 3.0 * 1.1 and worst_tilt <= 45.0 + test_limits.TILT_MARGIN_DEG  # measured 3.56 m/s


def test_the_motors_lag_left_out_of_the_prediction_is_what_fails_lqg_from_80_deg(vehicle):
    """The README's ablation of the commanded-thrust filter's LQG limit (70-80 deg from a toss), seeds 1-3.

    On the true state the LQR recovers (the plant's lag is no limit); the filter that predicts with the commanded
    thrust (``-accel_thrust``) does not; predicting with the measured thrust (the default) recovers, and so does the
    commanded-thrust filter when the motors are made ~25 times faster (first-order, 2 ms): the lag it leaves out is
    the cause.
    """
    fast = dataclasses.replace(vehicle, motors=dataclasses.replace(vehicle.motors, model="first_order",
                                                                   time_constant_s=0.002))  # fmt: skip
    for seed in (1, 2, 3):
        def recovered(controller, estimator, v=vehicle):
            return fly(FlightCase(controller=controller, estimator=estimator, roll0_deg=80.0, seed=seed), v).recovered

        assert recovered("lqr", "truth")
        assert not recovered("lqg", COMMANDED)
        assert recovered("lqg", ACCEL)
        assert recovered("lqg", COMMANDED, fast)
