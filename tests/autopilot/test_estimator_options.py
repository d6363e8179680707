"""The estimator's switches: the spec parser, the presets, and what the paper's filter does and does not do.

``paper`` must be the steady-state LQE of eq. 11-15 with nothing added: the
tests check its behaviour (an outlier fused with the fixed gain, the
covariance never moving, no extra states, the heading-0 hover model), and
that each switch turned on over it brings its addition back.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from autopilot.estimation import DEFAULT, PAPER, SWITCHES, EstimatorOptions, KalmanEstimator, parse_estimator
from autopilot.onboard import Onboard
from autopilot.sitl.headless import FlightCase, fly
from sim.params import load_vehicle
from sim.sensors import SensorReadings
from tests.autopilot.test_estimation import DT, HOVER_M, RATE_HZ, X0, imu_reading, run_synthetic, us_reading

VEHICLE = load_vehicle()


# ---------------------------------------------------------------- the spec syntax
def test_presets_and_switches_parse_left_to_right():
    assert parse_estimator("paper") == PAPER and not PAPER.on()
    assert parse_estimator("default") == parse_estimator("kalman") == DEFAULT == EstimatorOptions()
    assert parse_estimator("ekf") == replace(DEFAULT, thrust_projection=True)
    assert parse_estimator("paper+gate+dz").on() == ("gate", "dz")
    assert parse_estimator("default-dz+dz") == DEFAULT
    assert parse_estimator(" Paper+DZ ") == replace(PAPER, dz=True)


def test_a_switch_brings_what_it_needs_and_takes_what_needs_it():
    assert parse_estimator("paper+reset_reopen").on() == ("covariance", "gate", "gate_reset", "reset_reopen")
    assert parse_estimator("paper+time_varying").on() == ("time_varying", "covariance")
    off = parse_estimator("default-gate")
    assert not (off.gate or off.gate_reset or off.reset_reopen) and off.time_varying
    off = parse_estimator("default-covariance")
    assert not (off.covariance or off.time_varying or off.reset_reopen) and off.gate_reset


@pytest.mark.parametrize("spec", ["paper", "default", "ekf"] + [f"default-{s}" for s in SWITCHES]
                         + [f"paper+{s}" for s in SWITCHES])  # fmt: skip
def test_spec_writes_out_options_that_parse_back_to_them(spec):
    options = parse_estimator(spec)
    assert parse_estimator(options.spec()) == options


@pytest.mark.parametrize(("spec", "named"), [
    ("ukf", "'ukf'"), ("paper+gat", "'gat'"), ("default-", "''"), ("", "empty"), ("paper++gate", "''"),
])  # fmt: skip
def test_a_bad_spec_is_one_line_naming_what_is_wrong(spec, named):
    with pytest.raises(ValueError) as err:
        parse_estimator(spec)
    assert named in str(err.value) and "\n" not in str(err.value)


def test_inconsistent_options_are_refused_naming_the_switch():
    with pytest.raises(ValueError, match="^gate_reset: needs gate"):
        replace(PAPER, gate_reset=True)
    with pytest.raises(ValueError, match="^time_varying: needs covariance"):
        replace(PAPER, time_varying=True)
    with pytest.raises(ValueError, match="^dz: must be True or False"):
        EstimatorOptions(dz=1)


# ---------------------------------------------------------------- the presets in the filter
def test_the_default_filter_is_the_one_built_without_options():
    legacy = KalmanEstimator(VEHICLE, RATE_HZ, initial_state=X0)
    assert legacy.options == DEFAULT
    assert KalmanEstimator(VEHICLE, RATE_HZ, kind="steady").options == replace(DEFAULT, time_varying=False)
    assert KalmanEstimator(VEHICLE, RATE_HZ, nonlinear_prediction=True).options == parse_estimator("ekf")
    with pytest.raises(ValueError, match="^kind: give it in options"):
        KalmanEstimator(VEHICLE, RATE_HZ, kind="steady", options=PAPER)


def _paper(**changes) -> KalmanEstimator:
    return KalmanEstimator(VEHICLE, RATE_HZ, initial_state=X0, options=replace(PAPER, **changes))


def test_the_paper_filter_has_the_hover_model_and_nothing_else():
    est = _paper()
    assert est.layout.n == 12 and est.kind == "steady"  # no dz, no gyro bias
    assert est.model.a[3, 3] == est.model.a[4, 4] == est.model.a[5, 5] == 0.0  # no drag: eq. 16
    assert np.isinf(est.model.a).sum() == 0
    assert set(est.gate_reset_s.values()) == {None}


def test_the_paper_filter_fuses_an_outlier_with_its_fixed_gain_and_its_covariance_never_moves():
    """No gate: a 3 m sonar jump is fused (counted ok) as x += L nu; P stays eq. 14's solution throughout."""
    est = _paper()
    p0 = est.covariance.copy()
    assert np.isinf(p0[0, 0]) and np.isinf(p0[3, 3])  # the horizontal states: unobserved, no steady covariance
    step = run_synthetic(est, 1.0)
    np.testing.assert_array_equal(est.covariance, p0)
    before = est.x.copy()
    wild = HOVER_M + 3.0
    est.update(SensorReadings(None, us_reading(wild, step * DT), None))
    assert est.counters["ultrasonic"].get("gate", 0) == 0 and est.counters.accepted("ultrasonic") == 21
    gain = est.steady["ultrasonic"].gain[:, 0]
    np.testing.assert_allclose(est.x - before, gain * (wild - before[2]), rtol=1e-12, atol=1e-15)
    run_synthetic(est, 1.0, start_step=step)
    np.testing.assert_array_equal(est.covariance, p0)
    # the default gates the same reading out
    default = KalmanEstimator(VEHICLE, RATE_HZ, initial_state=X0)
    step = run_synthetic(default, 1.0)
    default.update(SensorReadings(None, us_reading(wild, step * DT), None))
    assert default.counters.rejected("ultrasonic", "gate") == 1


def test_gate_on_the_paper_filter_gates_on_the_fixed_covariance():
    est = _paper(gate=True)
    step = run_synthetic(est, 1.0)
    p0 = est.covariance.copy()
    est.update(SensorReadings(None, us_reading(HOVER_M + 3.0, step * DT), None))
    assert est.counters.rejected("ultrasonic", "gate") == 1
    np.testing.assert_array_equal(est.covariance, p0)


def test_covariance_on_the_paper_filter_propagates_it():
    est = _paper(covariance=True)
    p0 = est.covariance.copy()
    run_synthetic(est, 0.5)
    assert not np.array_equal(est.covariance, p0) and np.all(np.isfinite(est.covariance))


def test_sonar_tilt_off_takes_the_range_as_the_height():
    """Tilted 30 deg, the range is 1/cos(30) of the height: the paper's filter reads it as it is."""
    roll = math.radians(30.0)
    offset = VEHICLE.sensors.ultrasonic.offset_below_cg_m
    results = {}
    for tilt in (False, True):
        est = _paper(sonar_tilt=tilt)
        step = run_synthetic(est, 1.0, euler=(roll, 0.0, 0.0), height_m=HOVER_M)
        est.x[6] = roll  # the attitude estimate (exact readings)
        slant = HOVER_M / math.cos(roll) - offset
        z, _ = est._measurements.ultrasonic(type(us_reading(1.0))(step * DT, slant, "ok"), est.x, est.covariance)
        results[tilt] = float(z[0])
    assert results[False] == pytest.approx(HOVER_M / math.cos(roll))
    assert results[True] == pytest.approx(HOVER_M, abs=1e-3)


def test_yaw_scheduling_off_keeps_the_heading_0_model():
    x0 = X0.copy()
    x0[8] = math.radians(90.0)
    fixed = KalmanEstimator(VEHICLE, RATE_HZ, initial_state=x0, options=PAPER)
    turned = KalmanEstimator(VEHICLE, RATE_HZ, initial_state=x0, options=replace(PAPER, yaw_scheduling=True))
    phi0 = fixed.model.discretize(DT)[0]
    np.testing.assert_array_equal(fixed._prediction.phi, phi0)
    assert not np.allclose(turned._prediction.phi, phi0)


def test_ground_clamp_off_lets_the_estimate_fall_through_the_floor():
    ground = VEHICLE.airframe.landing_gear_height_m
    x0 = np.r_[0.0, 0.0, ground, np.zeros(9)]
    for clamp in (False, True):
        est = KalmanEstimator(VEHICLE, RATE_HZ, initial_state=x0, options=replace(PAPER, ground_clamp=clamp))
        for _ in range(100):
            est.predict(np.zeros(4), DT)  # rotors stopped, nothing measured
        assert (est.x[2] < ground - 0.1) is not clamp


def test_gyro_clip_off_fuses_a_saturated_axis_with_its_usual_variance():
    limit = VEHICLE.sensors.imu.gyro_range_rad_s
    for clip in (False, True):
        est = _paper(gyro_clip=clip, covariance=True)
        z, r = est._measurements.imu(imu_reading(gyro=(limit, 0.0, 0.0)), est.x, est.covariance)
        assert bool(r[3, 3] == pytest.approx(est._measurements.gyro_limit**2)) is clip


@pytest.mark.parametrize("switch", ["dz", "gyro_bias", "drag", "thrust_projection", "time_varying"])
def test_each_state_or_model_switch_changes_a_flight_of_the_paper_filter(switch):
    """A 1 s flight from 30 deg of roll: the estimate differs from the paper filter's once the switch is on."""
    def estimate(spec):
        x0 = np.r_[0.0, 0.0, 2.0, 0.0, 0.0, 0.0, math.radians(30.0), 0.0, 0.0, 0.0, 0.0, 0.0]
        onboard = Onboard(VEHICLE, "lqg", spec, RATE_HZ, initial_state=x0)
        est = onboard.estimator
        for k in range(1, 101):  # 0.2 s: a biased gyro, the sonar 0.2 m off
            est.predict(est.model.hover_wrench, DT)
            imu = imu_reading(k * DT, (math.radians(30.0), 0.0, 0.0), (0.02, 0.0, 0.0)) if k % 5 == 0 else None
            est.update(SensorReadings(imu, us_reading(2.2, k * DT) if k % 25 == 0 else None, None))
        return est.x[:12].copy()

    assert not np.allclose(estimate("paper"), estimate(f"paper+{switch}"), rtol=0, atol=1e-9)


# ---------------------------------------------------------------- flights say which filter flew
def test_a_flight_reports_its_estimator_and_switches():
    r = fly(FlightCase(controller="lqg", estimator="paper+gate", roll0_deg=10.0, duration_s=0.2), VEHICLE)
    assert r.estimator == "paper+gate"
    assert [k for k, v in r.estimator_switches.items() if v] == ["gate"]
    truth = fly(FlightCase(controller="sdre", duration_s=0.1), VEHICLE)
    assert truth.estimator == "truth" and truth.estimator_switches is None
    with pytest.raises(ValueError, match="unknown switch 'gat'"):
        FlightCase(estimator="paper+gat")


def test_a_retuned_filter_keeps_its_switches_or_takes_new_ones():
    from autopilot.estimation import EstimatorNoise

    onboard = Onboard(VEHICLE, "lqg", "paper+gate", RATE_HZ, initial_state=X0)
    noise = EstimatorNoise.from_vehicle(VEHICLE)
    onboard.retune_estimator(noise, 0.99)
    assert onboard.estimator.options == replace(PAPER, gate=True) and onboard.estimator_name == "paper+gate"
    onboard.retune_estimator(noise, 0.99, DEFAULT)
    assert onboard.estimator.options == DEFAULT and onboard.estimator_name == "default" and onboard.label == "lqg"
