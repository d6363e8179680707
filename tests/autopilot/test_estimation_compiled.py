"""The estimator's compiled path (`autopilot.estimation.compiled`) against its reference path, bit for bit.

Both paths are run on the same inputs, call by call: random sequences (wrenches,
steps, every sensor group, clipped gyros, non-finite readings, jumps that end
in gate resets) and closed-loop flights, for several switch specs; the state,
the covariance, the counters and the estimate must be the same bits.
"""

from __future__ import annotations

import math
import zlib

import numpy as np
import pytest

from autopilot.estimation.compiled import builds_compiled, reference_estimators
from autopilot.estimation.kalman import KalmanEstimator
from autopilot.estimation.options import parse_estimator
from autopilot.sitl.headless import FlightCase, fly_traced
from sim.params import load_vehicle
from sim.readings import BarometerReading, ImuReading, PositionReading, SensorReadings, UltrasonicReading

VEHICLE = load_vehicle("default")
SPECS = ("kalman", "paper", "ekf", "default+accel_thrust", "default-gate", "default-gyro_bias-dz-drag", "paper+covariance",
         "paper+gate+ground_clamp", "default-yaw_scheduling-sonar_tilt-gyro_clip")  # fmt: skip


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.tobytes() == b.tobytes()


def _pair(spec: str, **kw):
    opts = parse_estimator(spec)
    return (KalmanEstimator(VEHICLE, options=opts, compiled=True, **kw),
            KalmanEstimator(VEHICLE, options=opts, compiled=False, **kw))  # fmt: skip


def _random_readings(rng, t: float, k: int, gyro_range: float, jump: float) -> SensorReadings | None:
    """Readings of sample ``k``: an IMU at 100 Hz, a sonar at 20 Hz, a position fix and a barometer at 10 Hz."""
    imu = sonar = fix = baro = None
    if k % 5 == 0:
        euler = rng.normal(scale=0.01, size=3) + np.array([jump, 0.0, 0.0])
        gyro = rng.normal(scale=0.02, size=3)
        u = rng.uniform()
        if u < 0.1:
            gyro[rng.integers(3)] = gyro_range * rng.choice((-1.0, 1.0))  # a clipped axis
        elif u < 0.13:
            euler[rng.integers(3)] = math.nan
        elif u < 0.15:
            gyro = [float(g) for g in gyro]  # not an ndarray: the reference validation on both paths
        z = np.zeros(3)
        imu = ImuReading(t, z, gyro, z, np.array([1.0, 0.0, 0.0, 0.0]), euler)
    if k % 25 == 0:
        reason = "ok" if rng.uniform() > 0.1 else "dropout"
        rng_m = float(rng.normal(1.5, 0.02)) + jump if reason == "ok" else None
        sonar = UltrasonicReading(t, rng_m, reason)
    if k % 50 == 0:
        fix = PositionReading(t, rng.normal(scale=0.05, size=3) + jump, rng.normal(scale=0.05, size=3))
        baro = BarometerReading(t, float(rng.normal(1.5, 0.1)) + jump)
    # odd readings of the compiled groups after the ground and the resets (no random draws, so the sequences
    # above stay): non-finite, and fields that are not floats or float (3,) arrays (the reference validation)
    if k in (1125, 1350) and sonar is not None:
        sonar = UltrasonicReading(t, math.nan if k == 1125 else 2, "ok")
    if k in (1150, 1400) and fix is not None:
        fix = PositionReading(t, np.array([math.nan, 0.0, 0.0]), fix.velocity_m_s) if k == 1150 else \
            PositionReading(t, [0.0, 0.0, 1.5], [0.0, 0.0, 0.0])  # fmt: skip
    if k in (1200, 1450) and baro is not None:
        baro = BarometerReading(t, math.inf if k == 1200 else 1)
    if imu is sonar is fix is baro is None:
        return None
    return SensorReadings(imu, sonar, fix, baro)


def _check(a: KalmanEstimator, b: KalmanEstimator, where: str) -> None:
    assert _same(a.x, b.x), where
    assert _same(a.covariance, b.covariance), where


@pytest.mark.parametrize("spec", SPECS)
@pytest.mark.parametrize("sensors", ["imu_sonar", "all"])
def test_compiled_estimator_is_the_reference_bit_for_bit_on_random_sequences(spec, sensors):
    opts = parse_estimator(spec)
    kw = {"position_sensor": sensors == "all", "barometer": sensors == "all" and opts.time_varying}
    rng = np.random.default_rng(zlib.crc32(f"{spec}/{sensors}".encode()))
    a, b = _pair(spec, initial_state=np.r_[0.0, 0.0, 1.5, np.zeros(9)], **kw)
    assert a.compiled and not b.compiled
    hover = a.model.hover_wrench
    gyro_range = VEHICLE.sensors.imu.gyro_range_rad_s
    t = 0.0
    for k in range(1500):
        dt = 0.002 if rng.uniform() > 0.05 else float(rng.choice((0.001, 0.004, 0.0025)))
        w = hover + rng.normal(scale=(0.5, 0.02, 0.02, 0.01))
        if 600 <= k < 650:
            w[0] = 0.0  # rotors stopped: the estimate falls to the ground clamp
        jump = 0.8 if 900 <= k < 1100 else 0.0  # persistent: the gate rejects, then resets
        readings = _random_readings(rng, t, k, gyro_range, jump)
        for e in (a, b):
            e.predict(w, dt)
        _check(a, b, f"predict {k}")
        for e in (a, b):
            e.update(readings)
        _check(a, b, f"update {k}")
        assert _same(a.current_x(), b.current_x())
        t += dt
    assert a.counters == b.counters
    ea, eb = a.estimate, b.estimate
    assert _same(ea.x, eb.x) and _same(ea.std, eb.std) and dict(ea.nis) == dict(eb.nis)
    assert a.counters.accepted("imu") > 0


def test_the_random_sequences_reach_resets_clipping_and_the_ground():
    """The sequence above exercises what it claims to: gate resets, clipped gyros, non-finite readings."""
    a, _ = _pair("kalman", initial_state=np.r_[0.0, 0.0, 1.5, np.zeros(9)])
    rng = np.random.default_rng(1)
    hover = a.model.hover_wrench
    rested = False
    t = 0.0
    for k in range(1500):
        w = hover + rng.normal(scale=(0.5, 0.02, 0.02, 0.01))
        if 600 <= k < 650:
            w[0] = 0.0
        a.predict(w, 0.002)
        a.update(_random_readings(rng, t, k, VEHICLE.sensors.imu.gyro_range_rad_s, 0.8 if 900 <= k < 1100 else 0.0))
        rested |= a.x[2] == VEHICLE.airframe.landing_gear_height_m
        t += 0.002
    reasons = {r for counts in a.counters.counts.values() for r, n in counts.items() if n}
    assert {"reset", "saturated", "non_finite", "gate", "ok"} <= reasons, reasons
    assert rested


def test_the_random_sequences_take_the_compiled_group_updates(monkeypatch):
    """The ultrasonic, position and barometer readings of the sequences go through their kernels (and the odd
    ones through the reference validation)."""
    from autopilot.estimation import compiled

    calls = {"ultrasonic": 0, "position": 0, "barometer": 0}
    for name in calls:
        kernel = getattr(compiled, f"{name}_step")

        def counted(*args, _kernel=kernel, _name=name):
            calls[_name] += 1
            return _kernel(*args)

        monkeypatch.setattr(compiled, f"{name}_step", counted)
    a, _ = _pair("kalman", initial_state=np.r_[0.0, 0.0, 1.5, np.zeros(9)], position_sensor=True, barometer=True)
    rng = np.random.default_rng(2)
    t = 0.0
    for k in range(1500):
        a.predict(a.model.hover_wrench, 0.002)
        a.update(_random_readings(rng, t, k, VEHICLE.sensors.imu.gyro_range_rad_s, 0.0))
        t += 0.002
    assert all(n > 20 for n in calls.values()), calls
    counts = a.counters.counts
    for group in calls:
        assert counts[group].get("non_finite", 0) > 0, (group, counts[group])


@pytest.mark.parametrize("spec", ["kalman", "paper", "ekf"])
@pytest.mark.parametrize("controller", ["lqg", "sdre"])
def test_compiled_estimator_flies_the_reference_flight(spec, controller):
    case = FlightCase(controller=controller, estimator=spec, roll0_deg=40.0, duration_s=1.5)
    new, tn = fly_traced(case, VEHICLE)
    with reference_estimators():
        assert not builds_compiled()
        old, to = fly_traced(case, VEHICLE)
    assert builds_compiled()
    assert _same(tn.est_x, to.est_x) and _same(tn.true_x, to.true_x)
    assert (new.recovered, new.settle_time_s, new.fallbacks) == (old.recovered, old.settle_time_s, old.fallbacks)


@pytest.mark.parametrize("compiled", [True, False])
def test_a_non_finite_wrench_raises_and_changes_nothing_on_either_path(compiled):
    est = KalmanEstimator(VEHICLE, compiled=compiled, initial_state=np.r_[0.0, 0.0, 1.0, np.zeros(9)])
    est.predict(est.model.hover_wrench, 0.002)
    x, p = est.x.copy(), est.covariance.copy()
    with pytest.raises(ValueError, match="wrench"):
        est.predict(np.array([math.nan, 0.0, 0.0, 0.0]), 0.002)
    assert _same(est.x, x) and _same(est.covariance, p)


def test_compiled_must_be_a_bool():
    with pytest.raises(TypeError, match="compiled"):
        KalmanEstimator(VEHICLE, compiled=1)


def test_reference_estimators_builds_the_reference_path():
    with reference_estimators():
        assert not KalmanEstimator(VEHICLE).compiled
    assert KalmanEstimator(VEHICLE).compiled
    assert not KalmanEstimator(VEHICLE, compiled=False).compiled


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_a_copied_compiled_estimator_keeps_its_state_on_its_own_buffer(how):
    """A copy's x and P stay the views its kernels write (numpy would otherwise copy a view on its own)."""
    import copy
    import pickle

    a, b = _pair("kalman", initial_state=np.r_[0.0, 0.0, 1.5, np.zeros(9)])
    gyro_range = VEHICLE.sensors.imu.gyro_range_rad_s

    def run(e, k0, k1):
        for k in range(k0, k1):
            e.predict(e.model.hover_wrench + 0.01 * np.arange(4), 0.002)
            jump = 0.8 if 150 <= k < 250 else 0.0  # gate rejections and resets after the copy
            e.update(_random_readings(np.random.default_rng(k), k * 0.002, k, gyro_range, jump))

    run(a, 0, 100)
    run(b, 0, 100)
    c = copy.deepcopy(a) if how == "deepcopy" else pickle.loads(pickle.dumps(a))
    run(c, 100, 300)
    run(b, 100, 300)
    _check(c, b, how)
    assert c.counters == b.counters
    assert not np.shares_memory(c.x, a.x)
    assert c.counters["imu"].get("reset", 0) > 0


def test_compiled_estimator_flies_the_reference_flight_with_the_position_sensor():
    """The position sensor's readings in a closed loop (the compiled group update), bit for bit."""
    case = FlightCase(controller="lqg", estimator="kalman", roll0_deg=30.0, duration_s=1.5, position_sensor=True)
    new, tn = fly_traced(case, VEHICLE)
    with reference_estimators():
        old, to = fly_traced(case, VEHICLE)
    assert _same(tn.est_x, to.est_x) and _same(tn.true_x, to.true_x)
    assert (new.recovered, new.settle_time_s) == (old.recovered, old.settle_time_s)
