"""The paper's claims, flown on the full closed loop (default vehicle, its sensors, 500 Hz / 1 kHz).

* The LQG controller stabilises near-hover flight, also under tosses.
* With only the IMU and the ultrasonic sensor, the horizontal position drifts
  without bound; a position sensor makes position regulation possible.
* LQG recovers from small roll and pitch offsets.

The measured recovery limits (where LQG and SDRE stop recovering) are in the
README, with the commands that reproduce them; here the flights are short.
"""

from __future__ import annotations

import numpy as np
import pytest

from autopilot.sitl.headless import FlightCase, fly, fly_traced
from sim.environment import Toss

POSITION_HOLD_BOUND_M = 0.3  # stated in the README


def test_lqg_holds_hover_under_random_tosses_for_60_s(vehicle):
    r = fly(FlightCase(controller="lqg", duration_s=60.0, toss_rate_per_s=0.5, seed=7), vehicle)
    assert r.recovered, r
    assert not r.touched_ground
    assert r.worst_altitude_loss_m < 0.1
    assert r.fallbacks == 0


def test_lqg_recovers_from_a_hard_scheduled_toss(vehicle):
    # 0.3 N m for 50 ms about roll: about 2 rad/s of roll rate, a hand slap
    tosses = (Toss(time_s=1.0, torque_n_m=(0.3, 0.0, 0.0), duration_s=0.05),)
    r = fly(FlightCase(controller="lqg", duration_s=6.0, tosses=tosses), vehicle)
    assert r.recovered, r


@pytest.mark.parametrize("controller", ["lqg", "sdre"])
def test_a_toss_the_model_does_not_know_is_followed_by_the_estimate(vehicle, controller):
    """0.6 N m for 50 ms (4 rad/s of roll rate), and 1.0 N m (6.7 rad/s: the gyro clips at 5.2 rad/s).

    The chi-square gate used to refuse the IMU for 0.5 s after such a toss, and a clipped gyro reading was
    dropped: the attitude estimate stayed level while the vehicle rolled into the ground.  After the clipped
    toss the IMU's own fusion is a few degrees off (it integrated the clipped rate) and takes seconds to
    level out, which the recovery criterion's 2 deg may not wait for; the vehicle flies on.
    """
    tosses = (Toss(time_s=1.0, torque_n_m=(0.6, 0.0, 0.0), duration_s=0.05),)
    r, trace = fly_traced(FlightCase(controller=controller, estimator="kalman", duration_s=5.0, tosses=tosses), vehicle)
    assert r.recovered, r
    assert np.degrees(np.abs(trace.est_x[:, 6] - trace.true_x[:, 6])).max() < 5.0
    tosses = (Toss(time_s=1.0, torque_n_m=(1.0, 0.0, 0.0), duration_s=0.05),)
    r, trace = fly_traced(FlightCase(controller=controller, estimator="kalman", duration_s=5.0, tosses=tosses), vehicle)
    assert not r.touched_ground and r.worst_altitude_loss_m < 0.5, r
    assert np.degrees(np.abs(trace.est_x[:, 6] - trace.true_x[:, 6])).max() < 15.0
    assert abs(np.degrees(trace.true_x[-1, 6])) < 3.0


@pytest.mark.parametrize("seed", [1, 2])
def test_without_a_position_sensor_the_position_drifts_without_bound(vehicle, seed):
    """IMU + ultrasonic only: nothing observes the horizontal position, so it random-walks away."""
    short = fly(FlightCase(controller="lqg", duration_s=15.0, seed=seed), vehicle)
    long = fly(FlightCase(controller="lqg", duration_s=60.0, seed=seed), vehicle)
    assert short.recovered and long.recovered  # attitude and altitude are held all the while
    assert long.max_horizontal_drift_m > 1.0
    assert long.max_horizontal_drift_m > 1.5 * short.max_horizontal_drift_m
    # and the estimator knows it does not know: its horizontal error grows too
    assert long.estimator_error_rms["horizontal_position_m"] > short.estimator_error_rms["horizontal_position_m"]


def test_with_the_position_sensor_position_hold_keeps_it_within_the_bound(vehicle):
    r = fly(FlightCase(controller="lqg", duration_s=60.0, position_sensor=True, seed=3), vehicle)
    assert r.recovered
    assert r.max_horizontal_drift_m < POSITION_HOLD_BOUND_M


@pytest.mark.parametrize("axis", ["roll", "pitch"])
@pytest.mark.parametrize("angle_deg", [10.0, 20.0])
def test_lqg_recovers_from_small_roll_and_pitch_offsets(vehicle, axis, angle_deg):
    kwargs = {"roll0_deg": angle_deg} if axis == "roll" else {"pitch0_deg": angle_deg}
    r = fly(FlightCase(controller="lqg", duration_s=5.0, **kwargs), vehicle)
    assert r.recovered, r
    assert r.settle_time_s < 3.0


def test_sdre_recovers_with_the_same_sensors_and_estimator(vehicle):
    r = fly(FlightCase(controller="sdre", estimator="kalman", roll0_deg=30.0, duration_s=5.0), vehicle)
    assert r.recovered, r
    assert r.fallbacks == 0


def test_headless_flights_repeat_bit_for_bit(vehicle):
    a = fly(FlightCase(controller="lqg", duration_s=2.0, roll0_deg=15.0, toss_rate_per_s=2.0, seed=5), vehicle)
    b = fly(FlightCase(controller="lqg", duration_s=2.0, roll0_deg=15.0, toss_rate_per_s=2.0, seed=5), vehicle)
    assert a.final_state == b.final_state
    c = fly(FlightCase(controller="lqg", duration_s=2.0, roll0_deg=15.0, toss_rate_per_s=2.0, seed=6), vehicle)
    assert not np.allclose(a.final_state["position_m"], c.final_state["position_m"], rtol=0, atol=1e-12)


def test_lqg_recovers_from_the_50_deg_roll_that_the_gate_reset_turned_into_a_limit_cycle(vehicle):
    """Repeat 1 of ``quad-study roa`` (seed 0) at 50 deg of roll, LQG on the default estimator.

    The sonar sees the ground again at 0.25 s; ``dz`` has learnt -2 m/s^2 from the tilted fall (the hover
    model's thrust error) and the vertical channel is confident: the gate rejects the sonar from 0.65 s, and
    the reset that followed set the height only, so the velocity and ``dz`` stayed wrong and the next reading
    failed the gate again.  It was a reset every 0.55 s, the estimate descending at 3 m/s while the vehicle
    climbed to 5 m; the reset now re-opens the vertical velocity and ``dz``, and one reset suffices.
    """
    seed = 11539782348902174461  # trial_seed(0, 1)
    r = fly(FlightCase(controller="lqg", roll0_deg=50.0, duration_s=5.0, seed=seed), vehicle)
    assert r.recovered, r
    assert abs(r.final_state["position_m"][2] - 2.0) < 0.1
