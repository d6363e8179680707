"""The README's ablation of the ground start's later settling: the vertical-disturbance state the carry taught.

Predicting with the commanded thrust (``-accel_thrust``), after a ground start
the filter's ``dz`` has learnt the hands' lift (about -2 m/s^2 at the throw);
the claim is that this alone makes a 10 deg toss settle after about 1.4 s
instead of 0.5 s.  The ablation keeps everything the carry left but sets
``dz`` back to zero at the throw: the flight then settles as one from the true
start does.  The default filter predicts with the thrust the accelerometer
measures, which feels the hands: its ``dz`` learns no lift and it settles as
from the true start.
"""

from __future__ import annotations

import pytest

from autopilot.sitl.headless import FlightCase, fly_prepared, plant_vehicle_of, prepare

SEEDS = (2635072618980576772, 11539782348902174461, 17794728303100841390)  # repeats 0-2 of quad-study roa (g10)


def _fly_ground_start(vehicle, controller: str, seed: int, zero_dz: bool, estimator: str = "kalman"):
    case = FlightCase(controller=controller, estimator=estimator, roll0_deg=10.0, seed=seed, estimator_start="ground")
    world, onboard, setpoint = prepare(case, plant_vehicle_of(case, vehicle), vehicle)
    dz = onboard.estimator.layout.dz
    learnt = float(onboard.estimator.x[dz])
    if zero_dz:
        onboard.estimator.x[dz] = 0.0  # the live state vector: only the learnt lift is undone
    result, _ = fly_prepared(case, world, onboard, setpoint)
    return learnt, result


@pytest.mark.parametrize("controller", ["lqg", "sdre"])
@pytest.mark.parametrize("seed", SEEDS)
def test_the_learnt_lift_in_dz_is_what_delays_a_ground_start_s_settling(vehicle, controller, seed):
    learnt, as_left = _fly_ground_start(vehicle, controller, seed, zero_dz=False, estimator="default-accel_thrust")
    _, zeroed = _fly_ground_start(vehicle, controller, seed, zero_dz=True, estimator="default-accel_thrust")
    assert learnt < -1.5  # the carry taught dz the hands' lift (-2.0 to -2.3 m/s^2)
    assert as_left.recovered and 1.3 < as_left.settle_time_s < 1.5  # the README's g10: 1.34-1.45 s
    assert zeroed.recovered and zeroed.settle_time_s < 0.5  # as from the true start (0.50 s): 0.44-0.48 s


@pytest.mark.parametrize("controller", ["lqg", "sdre"])
@pytest.mark.parametrize("seed", SEEDS)
def test_the_measured_thrust_feels_the_hands_so_dz_learns_no_lift(vehicle, controller, seed):
    learnt, result = _fly_ground_start(vehicle, controller, seed, zero_dz=False)  # the default filter
    assert abs(learnt) < 0.1  # measured: -0.04 to 0.01 m/s^2
    assert result.recovered and result.settle_time_s < 0.5  # as from the true start: 0.44-0.48 s


def test_the_ground_start_s_dz_zeroed_option_flies_the_hand_zeroed_flight(vehicle):
    _, by_hand = _fly_ground_start(vehicle, "lqg", SEEDS[1], zero_dz=True)
    case = FlightCase(controller="lqg", estimator="kalman", roll0_deg=10.0, seed=SEEDS[1],
                      estimator_start="ground:dz=zeroed")  # fmt: skip
    assert case.estimator_start == "ground:dz=zeroed"
    world, onboard, setpoint = prepare(case, plant_vehicle_of(case, vehicle), vehicle)
    result, _ = fly_prepared(case, world, onboard, setpoint)
    assert result.settle_time_s == by_hand.settle_time_s and result.final_state == by_hand.final_state
    assert result.estimate_at_start["vertical_disturbance_m_s2"] == 0.0


@pytest.mark.parametrize(
    ("estimator", "start", "words"),
    [("paper", "ground:dz=zeroed", "needs a filter with the dz state"),
     ("default-dz", "ground:dz=zeroed", "needs a filter with the dz state"),
     ("kalman", "error:roll_deg=5:dz=zeroed", "unknown key 'dz'"),
     ("kalman", "ground:dz=maybe", "dz must be learnt or zeroed"),
     ("paper", "error:dz_m_s2=-2", "dz_m_s2 needs a filter with the dz state"),
     ("kalman", "ground:dz_m_s2=-2", "unknown key 'dz_m_s2'"),
     ("kalman", "error:dz_m_s2=nan", "dz_m_s2 must be a finite number")],
)  # fmt: skip
def test_dz_zeroed_is_refused_where_it_means_nothing_naming_the_option(estimator, start, words):
    with pytest.raises(ValueError, match=words) as err:
        FlightCase(controller="lqg", estimator=estimator, estimator_start=start)
    assert str(err.value).startswith("estimator_start:")


def test_an_error_start_s_dz_m_s2_is_the_filter_s_vertical_disturbance_as_the_flight_starts(vehicle):
    case = FlightCase(controller="lqg", estimator="kalman", roll0_deg=10.0, duration_s=0.2, seed=SEEDS[0],
                      estimator_start="error:dz_m_s2=-2:roll_deg=1")  # fmt: skip
    assert case.estimator_start == "error:roll_deg=1:dz_m_s2=-2"  # canonical: the keys in their order
    world, onboard, setpoint = prepare(case, plant_vehicle_of(case, vehicle), vehicle)
    assert onboard.estimator.estimate.vertical_disturbance_m_s2 == -2.0
    assert onboard.estimator.estimate.x[2] == world.truth.euler_state()[2]  # the height is not offset by it
    result, _ = fly_prepared(case, world, onboard, setpoint)
    assert result.estimate_at_start["vertical_disturbance_m_s2"] == -2.0
    assert result.estimator_error_at_start["roll_deg"] == pytest.approx(1.0)
