"""Kalman estimators (paper eq. 11-15): gains, multi-rate fusion, validation, observability.

Most tests fly the real simulator (plant at 1 kHz, sensors, readings gathered
per 2 ms control period by :class:`sim.world.World`) open-loop at the hover
rotor speed, which holds a hover, and feed the estimator the hover wrench.
Both filter kinds run the same behavioural tests.
"""

from __future__ import annotations

import copy
import dataclasses
import math

import numpy as np
import pytest
import scipy.linalg

from autopilot.control.linearize import allocation_matrix, hover_linearization
from autopilot.estimation import (
    DEFAULT_GATE_RESET_S,
    GROUPS,
    KINDS,
    ChiSquareGate,
    Estimator,
    EstimatorModel,
    EstimatorNoise,
    KalmanEstimator,
    StateEstimate,
    TruthEstimator,
    height_from_range,
    wrap_angle,
)
from autopilot.estimation.options import DEFAULT as DEFAULT_OPTIONS
from sim.euler_model import EulerModelParams
from sim.params import load_vehicle
from sim.plant import initial_state
from sim.rotations import euler_to_quat
from sim.sensors import ImuReading, PositionReading, SensorReadings, Ultrasonic, UltrasonicReading
from sim.world import World

VEHICLE = load_vehicle()
RATE_HZ = 500.0
DT = 1.0 / RATE_HZ
HOVER_M = 1.0
X0 = np.r_[0.0, 0.0, HOVER_M, np.zeros(9)]
DEG = math.pi / 180.0
kinds = pytest.mark.parametrize("kind", KINDS)


# ---------------------------------------------------------------- helpers
def applied_wrench(vehicle, rotor_speed_rad_s) -> np.ndarray:
    """[U, tau] the rotor speeds give (what ControlOutput.wrench_applied carries)."""
    m = allocation_matrix(EulerModelParams.from_vehicle(vehicle))
    return m @ np.asarray(rotor_speed_rad_s, dtype=float) ** 2


@dataclasses.dataclass
class Flight:
    estimator: KalmanEstimator
    world: World
    time_s: np.ndarray  # (N,)
    error: np.ndarray  # (N, 12) estimate - truth
    std: np.ndarray  # (N, 12)
    fusion_error: np.ndarray  # (M, 3) IMU fusion euler - truth, at the IMU samples
    fusion_time_s: np.ndarray  # (M,)
    ultrasonic_reasons: list  # reason of every ultrasonic reading delivered


def fly(kind, seconds, *, plant_vehicle=VEHICLE, seed=0, position_sensor=False, state=None, x0=X0,
        rotor_speed=None, **estimator_kwargs) -> Flight:  # fmt: skip
    """Open-loop hover (or ``rotor_speed``) of the simulator with the estimator alongside."""
    if state is None:
        state = initial_state(plant_vehicle, position_m=(0.0, 0.0, HOVER_M))
    world = World(plant_vehicle, np.random.default_rng(seed), state=state, position_sensor=position_sensor)
    est = KalmanEstimator(VEHICLE, RATE_HZ, kind=kind, position_sensor=position_sensor, initial_state=x0,
                          **estimator_kwargs)  # fmt: skip
    cmd = [plant_vehicle.hover_rotor_speed_rad_s] * 4 if rotor_speed is None else rotor_speed
    wrench = applied_wrench(VEHICLE, cmd)
    times, errors, stds, f_err, f_t, reasons = [], [], [], [], [], []
    for _ in range(round(seconds / DT)):
        readings = world.advance(cmd, DT)
        est.predict(wrench, DT)
        est.update(readings)
        truth = world.truth
        e = est.estimate
        err = e.x - truth.euler_state()
        err[8] = wrap_angle(err[8])
        times.append(truth.time_s)
        errors.append(err)
        stds.append(e.std)
        if readings is not None and readings.imu is not None:
            f_err.append(wrap_angle(readings.imu.euler_rad - truth.euler_rad))
            f_t.append(truth.time_s)
        if readings is not None and readings.ultrasonic is not None:
            reasons.append(readings.ultrasonic.reason)
    return Flight(
        est, world, np.array(times), np.array(errors), np.array(stds), np.array(f_err), np.array(f_t), reasons
    )


@pytest.fixture(scope="module", params=KINDS)
def hover(request) -> Flight:
    """12 s of hover at 1 m, IMU + ultrasonic (the paper's sensors); estimate starts 5 cm low."""
    x0 = X0.copy()
    x0[2] -= 0.05
    return fly(request.param, 12.0, x0=x0)


@pytest.fixture(scope="module", params=KINDS)
def hover_with_position(request) -> Flight:
    """8 s of hover with the position sensor."""
    return fly(request.param, 8.0, position_sensor=True)


def imu_reading(t=0.0, euler=(0.0, 0.0, 0.0), gyro=(0.0, 0.0, 0.0)) -> ImuReading:
    q = euler_to_quat(*map(float, euler))
    return ImuReading(t, np.array([0.0, 0.0, 9.8]), np.asarray(gyro, float), np.zeros(3), q, np.asarray(euler, float))


def us_reading(height_m, t=0.0) -> UltrasonicReading:
    """A level ultrasonic reading of a CG at ``height_m``."""
    return UltrasonicReading(t, height_m - VEHICLE.sensors.ultrasonic.offset_below_cg_m, "ok")


def run_synthetic(est, seconds, *, height_m=HOVER_M, euler=(0.0, 0.0, 0.0), position=None, start_step=0):
    """Exact readings on the nominal schedule (IMU 100 Hz, ultrasonic and position 20 Hz)."""
    wrench = est.model.hover_wrench
    n = round(seconds / DT)
    for k in range(start_step + 1, start_step + n + 1):
        est.predict(wrench, DT)
        imu = imu_reading(k * DT, euler) if k % 5 == 0 else None
        us = us_reading(height_m, k * DT) if k % 25 == 0 else None
        pos = (
            PositionReading(k * DT, np.asarray(position, float), np.zeros(3))
            if (position is not None and k % 25 == 0)
            else None
        )
        est.update(SensorReadings(imu, us, pos))
    return start_step + n


# ---------------------------------------------------------------- model and noise
def test_noise_derived_from_sensor_parameters():
    s = VEHICLE.sensors
    noise = EstimatorNoise.from_vehicle(VEHICLE)
    gyro = math.hypot(
        s.imu.gyro_noise_density_rad_s_sqrt_hz * math.sqrt(s.imu.rate_hz), s.imu.gyro_resolution_rad_s / math.sqrt(12)
    )
    assert noise.gyro_rad_s == pytest.approx(gyro)
    assert noise.ultrasonic_m == pytest.approx(math.sqrt(s.ultrasonic.noise_m**2 + s.ultrasonic.resolution_m**2 / 12))
    assert noise.position_m == s.position.noise_m and noise.velocity_m_s == s.position.velocity_noise_m_s
    assert noise.gyro_bias_rad_s2_sqrt_hz == pytest.approx(10 * s.imu.gyro_bias_random_walk_rad_s2_sqrt_hz)
    assert noise.initial_gyro_bias_rad_s == s.imu.gyro_initial_bias_rad_s
    d = EstimatorModel(VEHICLE, noise).diagonals()
    np.testing.assert_allclose(d["r_imu"], np.r_[np.square(noise.attitude_rad), [gyro**2] * 3])
    np.testing.assert_allclose(d["r_ultrasonic"], [noise.ultrasonic_m**2])
    assert d["process_density"].shape == (10,) and d["initial_std"].shape == (16,)
    assert EstimatorNoise.from_vehicle(VEHICLE, ultrasonic_m=0.02).ultrasonic_m == 0.02


def test_noise_rejects_bad_figures_by_name():
    with pytest.raises(ValueError, match="gyro_rad_s"):
        EstimatorNoise(gyro_rad_s=-1.0)
    with pytest.raises(ValueError, match=r"attitude_rad\[2\]"):
        EstimatorNoise(attitude_rad=(0.01, 0.01, math.nan))
    with pytest.raises(ValueError, match="no_such_field"):
        EstimatorNoise.from_vehicle(VEHICLE, no_such_field=1.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        EstimatorNoise().gyro_rad_s = 1.0


def test_observable_states_of_each_group():
    m = EstimatorModel(VEHICLE, EstimatorNoise.from_vehicle(VEHICLE))
    names = m.layout.names
    assert [names[i] for i in m.observable_states("imu")] == ["roll", "pitch", "yaw", "p", "q", "r", "bp", "bq", "br"]
    assert [names[i] for i in m.observable_states("ultrasonic")] == ["z", "vz", "dz"]
    # the horizontal position is only in the position sensor's reach
    assert {"x", "y", "vx", "vy"} <= {names[i] for i in m.observable_states("position")}


@pytest.mark.parametrize("yaw", [0.4, 2.0, -2.7])
def test_heading_rotation_is_the_linearisation_at_that_heading(yaw):
    """T Phi(0) T^T equals expm(A(psi) dt) with A(psi) of hover_linearization(yaw_rad=psi)."""
    m = EstimatorModel(VEHICLE, EstimatorNoise.from_vehicle(VEHICLE))
    phi0, gamma0, q0 = m.discretize(0.01)
    t = m.heading_rotation(yaw)
    a = m.a.copy()
    a12, _ = hover_linearization(EulerModelParams.from_vehicle(VEHICLE), "wrench", yaw_rad=yaw)
    a[3:5, 6:8] = a12[3:5, 6:8]
    m_yaw = copy.copy(m)
    m_yaw.a = a
    phi, gamma, q = m_yaw.discretize(0.01)
    np.testing.assert_allclose(t @ phi0 @ t.T, phi, atol=1e-12)
    np.testing.assert_allclose(t @ gamma0, gamma, atol=1e-12)
    np.testing.assert_allclose(t @ q0 @ t.T, q, atol=1e-15)


def test_height_from_range_inverts_the_sensor_geometry():
    us = Ultrasonic(VEHICLE.sensors.ultrasonic, np.random.default_rng(0))
    rng = np.random.default_rng(1)
    for _ in range(50):
        roll, pitch = rng.uniform(-0.3, 0.3, 2)
        z = rng.uniform(0.3, 4.0)
        slant, reason = us.slant_range_m(np.array([0.0, 0.0, z]), euler_to_quat(roll, pitch, rng.uniform(-3, 3)))
        assert reason == "ok"
        assert height_from_range(slant, roll, pitch, VEHICLE.sensors.ultrasonic.offset_below_cg_m) == pytest.approx(
            z, abs=1e-12
        )


def test_wrap_angle_range():
    a = wrap_angle(np.array([math.pi, -math.pi, 3 * math.pi, 0.1, -0.1 - 4 * math.pi]))
    np.testing.assert_allclose(a, [math.pi, math.pi, math.pi, 0.1, -0.1], atol=1e-12)


def test_gate_thresholds_are_chi_square_quantiles():
    from scipy.stats import chi2  # (here: scipy.stats costs every xdist worker half a second at collection)

    gate = ChiSquareGate(0.999)
    for d in range(1, 7):
        assert gate.threshold(d) == pytest.approx(chi2.ppf(0.999, d))
    assert gate.nis(np.array([2.0]), np.array([[4.0]])) == pytest.approx(1.0)
    assert gate.nis(np.array([1.0, 0.0]), np.zeros((2, 2))) == math.inf
    with pytest.raises(ValueError, match="probability"):
        ChiSquareGate(1.0)


# ---------------------------------------------------------------- steady-state gains
@pytest.mark.parametrize("group", ["imu", "ultrasonic"])
def test_steady_gain_is_dlqe_of_the_group_at_its_rate(group):
    """The gain is control.dlqe's on the group's observable subsystem over its sample period."""
    import control  # (imported here: python-control pulls in scipy.signal and matplotlib, seconds a worker)

    est = KalmanEstimator(VEHICLE, RATE_HZ, kind="steady")
    m = est.model
    rate = est.rates_hz[group]
    idx = m.observable_states(group)
    ix = np.ix_(idx, idx)
    phi, _, q = m.discretize(1.0 / rate)
    h, r = m.h(group)[:, idx], m.r(group)
    l_pred, p_prior, _ = control.dlqe(phi[ix], np.eye(idx.size), h, q[ix], r)
    k_filter = np.linalg.solve(phi[ix], l_pred)  # dlqe gives the predictor gain Phi K
    sg = est.steady[group]
    assert sg.period_s == pytest.approx(1.0 / rate)
    np.testing.assert_allclose(sg.gain[idx], k_filter, rtol=1e-6, atol=1e-10)
    # and it is P- H^T S^-1 with dlqe's P (the a-priori covariance)
    k_from_p = p_prior @ h.T @ np.linalg.inv(h @ p_prior @ h.T + r)
    np.testing.assert_allclose(sg.gain[idx], k_from_p, rtol=1e-6, atol=1e-10)
    others = np.setdiff1d(np.arange(m.layout.n), idx)
    np.testing.assert_allclose(sg.gain[others], 0.0, atol=1e-9)  # decoupled: nothing leaks into other states


@pytest.mark.parametrize("position_sensor", [False, True])
def test_the_steady_design_equals_python_control_s_dlqe_bit_for_bit(position_sensor):
    """The flight code solves dlqe without importing python-control: the same arithmetic, the same bits."""
    import control

    from autopilot.estimation.model import _dlqe

    est = KalmanEstimator(VEHICLE, RATE_HZ, kind="steady", position_sensor=position_sensor)
    m = est.model
    for group, sg in est.steady.items():
        idx = sg.states
        phi, _, q = m.discretize(sg.period_s)
        ix = np.ix_(idx, idx)
        h = np.vstack([m.h(d)[:, idx] for d in sg.design_groups])
        r = scipy.linalg.block_diag(*(m.r(d) * (est.rates_hz[group] / est.rates_hz[d]) for d in sg.design_groups))
        l_ours, p_ours = _dlqe(phi[ix], h, q[ix], r)
        l_ref, p_ref, _ = control.dlqe(phi[ix], np.eye(idx.size), h, q[ix], r)
        assert np.array_equal(l_ours, l_ref) and np.array_equal(p_ours, p_ref), group
        np.testing.assert_array_equal(sg.p_prior, p_ref)


def test_steady_covariance_is_a_fixed_point_of_the_time_varying_filter():
    """Start the time-varying filter at dlqe's P (IMU states), update, predict one IMU period: P again."""
    steady = KalmanEstimator(VEHICLE, RATE_HZ, kind="steady").steady["imu"]
    tv = KalmanEstimator(VEHICLE, RATE_HZ, kind="time_varying", initial_state=X0)
    idx = steady.states
    p = np.diag(tv.model.initial_std() ** 2)
    p[np.ix_(idx, idx)] = steady.p_prior
    tv._kf.P = p
    tv.update(SensorReadings(imu_reading(), None, None))
    np.testing.assert_allclose(tv._kf.K[idx], steady.gain[idx], rtol=1e-9, atol=1e-12)
    for _ in range(5):
        tv.predict(tv.model.hover_wrench, DT)
    np.testing.assert_allclose(tv.covariance[np.ix_(idx, idx)], steady.p_prior, rtol=1e-8, atol=1e-16)


def test_time_varying_covariance_converges_to_the_steady_one():
    """IMU + ultrasonic on their nominal schedule: the time-varying P and K reach dlqe's.

    (Without the gyro bias state, whose tiny random walk makes it converge over minutes.)
    """
    tv = KalmanEstimator(VEHICLE, RATE_HZ, kind="time_varying", initial_state=X0, gyro_bias=False)
    steady = KalmanEstimator(VEHICLE, RATE_HZ, kind="steady", gyro_bias=False).steady
    step = run_synthetic(tv, 20.0)  # ends right after an update of both
    imu_idx = tv.model.observable_states("imu")
    us_idx = tv.model.observable_states("ultrasonic")
    for _ in range(5):  # to the next IMU-only instant
        tv.predict(tv.model.hover_wrench, DT)
    step += 5
    np.testing.assert_allclose(tv.covariance[np.ix_(imu_idx, imu_idx)], steady["imu"].p_prior, rtol=1e-3, atol=1e-12)
    tv.update(SensorReadings(imu_reading(step * DT), None, None))
    np.testing.assert_allclose(tv._kf.K[imu_idx], steady["imu"].gain[imu_idx], rtol=1e-3, atol=1e-9)
    for _ in range(20):  # to the next ultrasonic instant
        tv.predict(tv.model.hover_wrench, DT)
    sub = np.searchsorted(steady["ultrasonic"].states, us_idx)
    p_us = steady["ultrasonic"].p_prior[np.ix_(sub, sub)]
    np.testing.assert_allclose(tv.covariance[np.ix_(us_idx, us_idx)], p_us, rtol=1e-3)
    tv.update(SensorReadings(None, us_reading(HOVER_M), None))
    np.testing.assert_allclose(tv._kf.K[us_idx, 0], steady["ultrasonic"].gain[us_idx, 0], rtol=1e-3)


def test_steady_filter_with_position_sensor_is_close_to_optimal():
    """IMU shares the horizontal chain with the 20 Hz position fixes: the lumped design stays near the optimum."""
    # (no gyro bias state: the steady filter's bias gain is tiny and its covariance converges over minutes)
    ests = {
        k: KalmanEstimator(VEHICLE, RATE_HZ, kind=k, position_sensor=True, initial_state=X0, gyro_bias=False)
        for k in KINDS
    }
    for est in ests.values():
        run_synthetic(est, 15.0, position=(0.0, 0.0, HOVER_M))
    ratio = ests["steady"].estimate.std / ests["time_varying"].estimate.std
    assert np.all(ratio > 0.999) and np.all(ratio < 1.15), ratio
    # without the lumped IMU, the position fixes would tilt the attitude: the roll gain per m/s must be small
    k_pos = ests["steady"].steady["position"].gain
    assert np.abs(k_pos[6:8, 3:5]).max() < 0.01


# ---------------------------------------------------------------- behaviour at hover
def test_hover_estimate_converges_to_truth(hover):
    late = hover.time_s > 2.0
    assert np.abs(hover.error[late, 2]).max() < 0.03, "altitude within 3 cm"
    assert np.abs(hover.error[late, 5]).max() < 0.15
    # attitude: as good as the IMU's fusion, which carries the gyro's turn-on bias for a while
    last = hover.time_s > 6.0
    f_last = hover.fusion_time_s > 6.0
    est_err = np.abs(hover.error[last, 6:9]).mean(axis=0)
    fusion_err = np.abs(hover.fusion_error[f_last]).mean(axis=0)
    assert np.all(est_err <= fusion_err + 0.3 * DEG), (np.degrees(est_err), np.degrees(fusion_err))
    assert np.all(est_err < 3 * DEG)
    assert hover.estimator.counters.rejected("imu") == 0


@kinds
def test_hover_attitude_within_a_degree_with_an_unbiased_gyro(kind):
    imu = dataclasses.replace(VEHICLE.sensors.imu, gyro_initial_bias_rad_s=0.0)
    plant_vehicle = VEHICLE.replace(sensors=dataclasses.replace(VEHICLE.sensors, imu=imu))
    f = fly(kind, 6.0, plant_vehicle=plant_vehicle, seed=3)
    late = f.time_s > 2.0
    assert np.abs(f.error[late, 6:9]).max() < 1.0 * DEG
    assert np.sqrt(np.mean(f.error[late, 9:12] ** 2)) < 0.02
    assert np.abs(f.error[late, 2]).max() < 0.03


def test_horizontal_std_grows_without_position_sensor(hover):
    """The paper's point: IMU + ultrasonic cannot see horizontal drift; the filter says so."""
    std_x = [hover.std[np.searchsorted(hover.time_s, t), 0] for t in (3.0, 6.0, 9.0, 11.99)]
    assert np.all(np.diff(std_x) > 0) and std_x[-1] > 1.0, std_x
    assert hover.std[-1, 1] == pytest.approx(hover.std[-1, 0], rel=1e-6)
    assert hover.std[-1, 2] < 0.02  # the height stays observed
    assert hover.estimator.counters["position"] == {}


def test_horizontal_std_bounded_with_position_sensor(hover_with_position):
    f = hover_with_position
    late = f.time_s > 2.0
    assert f.std[late, 0:2].max() < 0.05
    assert np.abs(f.error[late, 0:2]).max() < 0.1
    assert np.abs(f.error[late, 3:5]).max() < 0.2
    assert f.std[-1, 0] <= f.std[np.searchsorted(f.time_s, 4.0), 0] * 1.01
    c = f.estimator.counters
    assert c.accepted("position") == 20 * 8 - c.rejected("position")
    assert c.rejected("position", "gate") <= 2


@kinds
def test_a_heavier_vehicle_is_felt_by_the_measured_thrust_or_absorbed_by_dz(kind):
    """10 % more mass than the parameters, z and vz unbiased either way.

    Predicting with the thrust the accelerometer measures (the default) the model's mass cancels: the
    measured specific force is the true one, so ``dz`` stays near 0.  Predicting with the commanded thrust
    (``-accel_thrust``, the paper's input), ``dz`` takes the 0.1 g the model gets wrong.
    """
    heavy = VEHICLE.replace(airframe=dataclasses.replace(VEHICLE.airframe, mass_kg=1.1 * VEHICLE.airframe.mass_kg))
    cmd = [heavy.hover_rotor_speed_rad_s] * 4
    state = initial_state(heavy, position_m=(0.0, 0.0, HOVER_M))
    g = VEHICLE.environment.gravity_m_s2
    commanded = dataclasses.replace(DEFAULT_OPTIONS, accel_thrust=False, time_varying=kind == "time_varying")
    late = None
    for options, dz in ((dataclasses.replace(commanded, accel_thrust=True), 0.0), (commanded, -0.1 * g)):
        f = fly(None, 10.0, plant_vehicle=heavy, state=state, rotor_speed=cmd, seed=4, options=options)
        late = f.time_s > 6.0
        assert abs(f.error[late, 2].mean()) < 0.01
        assert abs(f.error[late, 5].mean()) < 0.02
        assert f.estimator.estimate.vertical_disturbance_m_s2 == pytest.approx(dz, abs=0.15)
    if kind == "time_varying":  # the commanded-thrust flight without the disturbance state goes wrong
        # (4.8 cm mean height error and 7 gate resets; 1.2 m and 15 resets before the resets re-opened vz)
        no_dz = dataclasses.replace(commanded, dz=False)
        f0 = fly(None, 10.0, plant_vehicle=heavy, state=state, rotor_speed=cmd, seed=4, options=no_dz)
        assert abs(f0.error[late, 2].mean()) > 10 * abs(f.error[late, 2].mean()) + 0.02
        assert f0.estimator.counters.rejected("ultrasonic", "reset") > f.estimator.counters.rejected("ultrasonic", "reset")
        assert math.isnan(f0.estimator.estimate.vertical_disturbance_m_s2)


@kinds
def test_yaw_scheduling_turns_the_horizontal_model_with_the_heading(kind):
    """Nose down (pitch > 0, FLU) at heading 90 deg: the thrust pushes along K0 +y (west), not +x."""
    x0 = X0.copy()
    x0[7], x0[8] = 0.05, math.pi / 2
    for scheduled in (True, False):
        est = KalmanEstimator(VEHICLE, RATE_HZ, kind=kind, initial_state=x0, yaw_scheduling=scheduled)
        run_synthetic(est, 1.0, euler=(0.0, 0.05, math.pi / 2))
        vx, vy = est.estimate.x[3:5]
        if scheduled:
            assert vy > 0.3 and abs(vx) < 0.05, (vx, vy)
        else:
            assert vx > 0.3 and abs(vy) < 0.05, (vx, vy)


@kinds
def test_yaw_innovation_is_wrapped(kind):
    x0 = X0.copy()
    x0[8] = math.pi - 0.01
    est = KalmanEstimator(VEHICLE, RATE_HZ, kind=kind, initial_state=x0)
    run_synthetic(est, 1.0, euler=(0.0, 0.0, -math.pi + 0.01))
    yaw = est.estimate.x[8]
    assert -math.pi < yaw <= math.pi
    assert abs(wrap_angle(yaw - (-math.pi + 0.01))) < 0.01  # from 0.02 rad off, the short way round
    assert est.counters.rejected("imu") == 0 and est.counters.accepted("imu") == 100


# ---------------------------------------------------------------- validation
def test_ultrasonic_dropouts_are_counted_by_reason(hover):
    c = hover.estimator.counters["ultrasonic"]
    n_dropout = hover.ultrasonic_reasons.count("dropout")
    assert n_dropout > 0
    assert c.get("dropout", 0) == n_dropout
    assert c.get("ok", 0) + c.get("gate", 0) == hover.ultrasonic_reasons.count("ok")
    assert c.get("gate", 0) <= 3
    assert sum(c.values()) == len(hover.ultrasonic_reasons) == 20 * 12


@kinds
def test_ultrasonic_out_of_range_and_beyond_cone_from_the_simulator(kind):
    # on the ground: the sensor is 2 cm above it, under its 3 cm minimum
    ground = fly(kind, 1.0, state=initial_state(VEHICLE), x0=None, rotor_speed=[0.0] * 4)
    c = ground.estimator.counters["ultrasonic"]
    assert c == {"out_of_range": 20}
    # the ground holds it: the height stays at the landing gear's, with a bounded std (it can arm)
    np.testing.assert_allclose(ground.error[:, 2], 0.0, atol=1e-9)
    assert ground.std[-1, 2] <= 0.011
    # tilted past the beam's half angle
    tilted = initial_state(VEHICLE, position_m=(0.0, 0.0, 2.0), euler_rad=(0.6, 0.0, 0.0))
    x0 = np.r_[0.0, 0.0, 2.0, 0.6, np.zeros(8)]
    f = fly(kind, 0.3, state=tilted, x0=x0)
    assert f.estimator.counters["ultrasonic"] == {"beyond_cone": 6}


@kinds
def test_ultrasonic_invalid_readings_rejected_by_reason(kind):
    est = KalmanEstimator(VEHICLE, RATE_HZ, kind=kind, initial_state=X0)
    run_synthetic(est, 1.0)
    before = est.x.copy()
    for reason in ("out_of_range", "beyond_cone", "dropout", "dropout"):
        est.update(SensorReadings(None, UltrasonicReading(1.0, None, reason), None))
    est.update(SensorReadings(None, UltrasonicReading(1.0, 0.97, "dropout"), None))  # a value with a bad reason
    est.update(SensorReadings(None, UltrasonicReading(1.0, math.nan, "ok"), None))
    c = est.counters
    assert c["ultrasonic"]["out_of_range"] == 1 and c["ultrasonic"]["beyond_cone"] == 1
    assert c.rejected("ultrasonic", "dropout") == 3 and c.rejected("ultrasonic", "non_finite") == 1
    assert c.accepted("ultrasonic") == 20
    np.testing.assert_array_equal(est.x, before)


@kinds
def test_outliers_are_rejected_by_the_gate(kind):
    f = fly(kind, 3.0)
    est, truth = f.estimator, f.world.truth
    before = est.x.copy()
    slant = (truth.position_m[2] - VEHICLE.sensors.ultrasonic.offset_below_cg_m) + 2.0
    est.update(SensorReadings(None, UltrasonicReading(truth.time_s, slant, "ok"), None))
    assert est.counters.rejected("ultrasonic", "gate") == 1
    assert est.estimate.nis["ultrasonic"] > 1000
    np.testing.assert_array_equal(est.x, before)
    est.update(SensorReadings(imu_reading(truth.time_s, euler=(20 * DEG, 0.0, 0.0)), None, None))
    assert est.counters.rejected("imu", "gate") == 1
    np.testing.assert_array_equal(est.x, before)


@kinds
def test_non_finite_readings_are_rejected(kind):
    est = KalmanEstimator(VEHICLE, RATE_HZ, kind=kind, position_sensor=True, initial_state=X0)
    run_synthetic(est, 0.5, position=(0.0, 0.0, HOVER_M))
    before, p_before = est.x.copy(), est.covariance.copy()
    est.update(SensorReadings(imu_reading(gyro=(0.0, math.nan, 0.0)), None, None))
    est.update(SensorReadings(imu_reading(euler=(math.inf, 0.0, 0.0)), None, None))
    est.update(SensorReadings(None, UltrasonicReading(0.5, math.nan, "ok"), None))
    est.update(SensorReadings(None, None, PositionReading(0.5, np.array([0.0, math.nan, 1.0]), np.zeros(3))))
    c = est.counters
    assert c.rejected("imu", "non_finite") == 2
    assert c.rejected("ultrasonic", "non_finite") == 1
    assert c.rejected("position", "non_finite") == 1
    np.testing.assert_array_equal(est.x, before)
    np.testing.assert_array_equal(est.covariance, p_before)
    assert np.all(np.isfinite(est.estimate.x))


@kinds
def test_saturated_gyro_and_unused_position_are_counted(kind):
    est = KalmanEstimator(VEHICLE, RATE_HZ, kind=kind, initial_state=X0)
    est.update(SensorReadings(imu_reading(gyro=(VEHICLE.sensors.imu.gyro_range_rad_s, 0.0, 0.0)), None, None))
    est.update(SensorReadings(None, None, PositionReading(0.0, np.zeros(3), np.zeros(3))))
    c = est.counters
    assert c["imu"]["saturated"] == 1 and c.accepted("imu") == 1 and c.rejected("imu") == 0  # fused, widened
    assert est.counters.rejected("position", "unused") == 1


@kinds
def test_gate_reset_recovers_from_a_persistent_jump(kind):
    """The ground rises 0.5 m: rejected by the gate at first, then a reset lets the estimate follow."""
    est = KalmanEstimator(VEHICLE, RATE_HZ, kind=kind, initial_state=X0)
    step = run_synthetic(est, 3.0)
    run_synthetic(est, 3.0, height_m=HOVER_M - 0.5, start_step=step)
    c = est.counters
    assert c.rejected("ultrasonic", "gate") >= 10
    assert c.rejected("ultrasonic", "reset") == 1
    assert est.estimate.x[2] == pytest.approx(HOVER_M - 0.5, abs=0.02)
    never = KalmanEstimator(VEHICLE, RATE_HZ, kind=kind, initial_state=X0, gate_reset_s=None)
    step = run_synthetic(never, 3.0)
    run_synthetic(never, 3.0, height_m=HOVER_M - 0.5, start_step=step)
    assert never.counters.rejected("ultrasonic", "reset") == 0
    # without resets it is locked out, or fuses the jump late with a large wrong velocity correction
    assert never.counters.rejected("ultrasonic", "gate") > 2 * c.rejected("ultrasonic", "gate")


def _climb(est, rate_m_s: float, seconds: float, start_step: int) -> None:
    """An unmodelled climb at ``rate_m_s`` from ``start_step`` (hover wrench predicted), exact readings."""
    wrench = est.model.hover_wrench
    for k in range(start_step + 1, start_step + round(seconds / DT) + 1):
        est.predict(wrench, DT)
        height = HOVER_M + rate_m_s * (k - start_step) * DT
        est.update(SensorReadings(imu_reading(k * DT) if k % 5 == 0 else None,
                                  us_reading(height, k * DT) if k % 25 == 0 else None, None))  # fmt: skip


@kinds
def test_a_gate_reset_reopens_the_vertical_channel(kind):
    """An unmodelled climb at 0.8 m/s: the gate rejects the ultrasonic, and its reset must re-open the vertical
    velocity and ``dz``, or the next reading, the velocity still confidently zero, fails the gate again.

    Before the fix the reset set the height only: a reset every 0.55 s, the velocity estimate never following
    (the limit cycle of the 50 deg roll flight in ``test_paper.py``).  That was the time-varying filter's
    failure; the steady filter's fixed gains follow the climb with or without the re-opened covariance.
    """
    est = KalmanEstimator(VEHICLE, RATE_HZ, kind=kind, initial_state=X0)
    step = run_synthetic(est, 2.0)
    _climb(est, 0.8, 4.0, step)
    c = est.counters
    assert c.rejected("ultrasonic", "reset") == 1
    assert est.estimate.x[5] == pytest.approx(0.8, abs=0.1)
    assert est.estimate.x[2] == pytest.approx(HOVER_M + 0.8 * 4.0, abs=0.05)
    assert est.estimate.nis["ultrasonic"] < est.gate.threshold(1)


def _toss(est, rate_rad_s: float, readings: int, start_step: int) -> None:
    """An unmodelled roll at ``rate_rad_s`` from ``start_step`` (hover wrench predicted), IMU at 100 Hz."""
    wrench = est.model.hover_wrench
    for k in range(start_step + 1, start_step + 5 * readings + 1):
        est.predict(wrench, DT)
        if k % 5 == 0:
            roll = rate_rad_s * (k - start_step) * DT
            est.update(SensorReadings(imu_reading(k * DT, euler=(roll, 0.0, 0.0), gyro=(rate_rad_s, 0.0, 0.0)),
                                      None, None))  # fmt: skip


@kinds
def test_the_imu_gate_lets_an_unmodelled_rotation_through_within_three_readings(kind):
    """A toss rolls the vehicle at 4 rad/s: the model (hover wrench) does not know, the IMU does.

    The gate rejects the first two readings (a glitch of one or two looks the same) and resets the attitude
    to the third; with the ultrasonic's 0.5 s the estimate would stay level through 115 degrees of roll.
    """
    est = KalmanEstimator(VEHICLE, RATE_HZ, kind=kind, initial_state=X0)
    step = run_synthetic(est, 1.0)
    _toss(est, 4.0, 3, step)
    c = est.counters
    assert c.rejected("imu", "gate") == 2 and c.rejected("imu", "reset") == 1
    assert est.estimate.x[6] == pytest.approx(4.0 * 15 * DT, abs=1 * DEG)  # the third reading's roll
    assert est.estimate.x[9] == pytest.approx(4.0, abs=0.05)
    slow = KalmanEstimator(VEHICLE, RATE_HZ, kind=kind, initial_state=X0, gate_reset_s={"imu": 0.5})
    step = run_synthetic(slow, 1.0)
    _toss(slow, 4.0, 3, step)
    assert slow.counters.rejected("imu", "reset") == 0 and abs(slow.estimate.x[6]) < 1 * DEG


def test_gate_reset_windows_per_group():
    assert dict(KalmanEstimator(VEHICLE, RATE_HZ).gate_reset_s) == dict(DEFAULT_GATE_RESET_S)
    assert DEFAULT_GATE_RESET_S["imu"] < DEFAULT_GATE_RESET_S["ultrasonic"]
    assert KalmanEstimator(VEHICLE, RATE_HZ, gate_reset_s=0.2).gate_reset_s == dict.fromkeys(GROUPS, 0.2)
    assert set(KalmanEstimator(VEHICLE, RATE_HZ, gate_reset_s=None).gate_reset_s.values()) == {None}
    mixed = KalmanEstimator(VEHICLE, RATE_HZ, gate_reset_s={"ultrasonic": None}).gate_reset_s
    assert mixed == {**DEFAULT_GATE_RESET_S, "ultrasonic": None}
    with pytest.raises(ValueError, match=r"gate_reset_s\['imu'\]: must be a finite number > 0"):
        KalmanEstimator(VEHICLE, RATE_HZ, gate_reset_s={"imu": 0.0})
    with pytest.raises(ValueError, match="gate_reset_s: unknown group"):
        KalmanEstimator(VEHICLE, RATE_HZ, gate_reset_s={"gps": 1.0})
    with pytest.raises(ValueError, match="gate_reset_s: must be a number, a mapping"):
        KalmanEstimator(VEHICLE, RATE_HZ, gate_reset_s="fast")


@kinds
def test_resting_on_the_ground_the_estimate_neither_sinks_nor_slides(kind):
    """Rotors stopped, the IMU's fusion 2 deg off level (as it is for a while after start): the hover model reads
    the tilt as a horizontal acceleration (g theta), which used to walk the position estimate metres away."""
    est = KalmanEstimator(VEHICLE, RATE_HZ, kind=kind)  # level, at rest on the ground
    ground = VEHICLE.airframe.landing_gear_height_m
    stopped = np.zeros(4)
    for k in range(1, round(30.0 / DT) + 1):
        est.predict(stopped, DT)
        if k % 5 == 0:
            est.update(SensorReadings(imu_reading(k * DT, euler=(1.0 * DEG, 2.0 * DEG, 0.0)), None, None))
    x = est.estimate.x
    assert x[2] == ground and x[5] >= 0.0
    assert abs(x[0]) < 0.01 and abs(x[1]) < 0.01 and x[3] == 0.0 and x[4] == 0.0
    assert est.estimate.std[3] < 0.05 and est.estimate.std[4] < 0.05


# ---------------------------------------------------------------- interface
@kinds
def test_estimate_is_frozen_and_complete(kind):
    est = KalmanEstimator(VEHICLE, RATE_HZ, kind=kind, initial_state=X0)
    assert isinstance(est, Estimator)
    run_synthetic(est, 0.2)
    e = est.estimate
    assert isinstance(e, StateEstimate)
    assert e.x.shape == (12,) and e.std.shape == (12,) and e.gyro_bias_rad_s.shape == (3,)
    assert e.time_s == pytest.approx(0.2)
    assert set(e.nis) == {"imu", "ultrasonic", "position", "barometer"} and math.isnan(e.nis["position"])
    assert e.counters.accepted("imu") == 20 and e.counters.accepted("ultrasonic") == 4
    with pytest.raises(dataclasses.FrozenInstanceError):
        e.time_s = 1.0
    with pytest.raises(ValueError):
        e.x[0] = 1.0
    assert est.estimate is e  # cached until something changes
    est.predict(est.model.hover_wrench, DT)
    assert est.estimate is not e
    est.reset()
    assert est.estimate.x[2] == VEHICLE.airframe.landing_gear_height_m
    assert est.counters.accepted("imu") == 0


def test_input_checks_name_the_argument():
    with pytest.raises(ValueError, match="kind"):
        KalmanEstimator(VEHICLE, RATE_HZ, kind="extended")
    with pytest.raises(ValueError, match="rate_hz"):
        KalmanEstimator(VEHICLE, 0.0)
    with pytest.raises(TypeError, match="noise"):
        KalmanEstimator(VEHICLE, RATE_HZ, noise={"gyro_rad_s": 0.1})
    with pytest.raises(ValueError, match="initial_state"):
        KalmanEstimator(VEHICLE, RATE_HZ, initial_state=np.zeros(5))
    with pytest.raises(ValueError, match="gate_probability|probability"):
        KalmanEstimator(VEHICLE, RATE_HZ, gate_probability=1.5)
    with pytest.raises(ValueError, match="gate_reset_s"):
        KalmanEstimator(VEHICLE, RATE_HZ, gate_reset_s=-1.0)
    est = KalmanEstimator(VEHICLE, RATE_HZ)
    with pytest.raises(ValueError, match="wrench_applied"):
        est.predict(np.zeros(3), DT)
    with pytest.raises(ValueError, match="wrench_applied"):
        est.predict(np.array([math.nan, 0, 0, 0]), DT)
    with pytest.raises(ValueError, match="dt_s"):
        est.predict(est.model.hover_wrench, -DT)
    with pytest.raises(TypeError, match="readings"):
        est.update(object())
    est.update(None)  # nothing arrived: fine


def test_other_time_steps_are_discretised_on_demand():
    """A 1 ms step twice is a 2 ms step."""
    a = KalmanEstimator(VEHICLE, RATE_HZ, kind="steady", initial_state=X0)
    b = KalmanEstimator(VEHICLE, RATE_HZ, kind="steady", initial_state=X0)
    w = a.model.hover_wrench + np.array([0.3, 1e-3, -2e-3, 5e-4])
    a.predict(w, DT)
    b.predict(w, DT / 2)
    b.predict(w, DT / 2)
    np.testing.assert_allclose(a.x, b.x, atol=1e-14)
    np.testing.assert_allclose(a.covariance, b.covariance, rtol=1e-9, atol=1e-18)


def test_truth_estimator_passes_the_state_through():
    world = World(
        VEHICLE,
        np.random.default_rng(0),
        state=initial_state(VEHICLE, position_m=(0.3, -0.2, 1.0), euler_rad=(0.1, -0.05, 0.7)),
    )
    est = TruthEstimator()
    assert isinstance(est, Estimator)
    readings = world.advance([VEHICLE.hover_rotor_speed_rad_s] * 4, DT)
    est.predict(np.array([VEHICLE.airframe.mass_kg * 9.8, 0, 0, 0]), DT)
    est.update(readings)
    est.observe_truth(world.truth)
    e = est.estimate
    np.testing.assert_array_equal(e.x, world.truth.euler_state())
    np.testing.assert_array_equal(e.std, np.zeros(12))
    assert e.time_s == world.truth.time_s
    assert e.counters.accepted("imu") == (1 if readings.imu is not None else 0)


@pytest.mark.parametrize("kind", ["time_varying", "steady"])
def test_nonlinear_prediction_projects_thrust_with_the_estimated_attitude(kind):
    """Tilted 40 deg with the thrust that holds altitude there: the linear model believes it climbs."""
    import math

    from sim.params import load_vehicle as _load

    vehicle = _load("default")
    m, g = vehicle.airframe.mass_kg, vehicle.environment.gravity_m_s2
    x0 = np.zeros(12)
    x0[2], x0[6] = 2.0, math.radians(40.0)
    thrust = np.array([m * g / math.cos(x0[6]), 0.0, 0.0, 0.0])
    vz = {}
    for nonlinear in (False, True):
        est = KalmanEstimator(vehicle, kind=kind, initial_state=x0, nonlinear_prediction=nonlinear)
        for _ in range(100):  # 0.2 s, no measurements
            est.predict(thrust, 0.002)
        vz[nonlinear] = est.estimate.x[5]
    assert vz[False] > 0.5  # (1/cos 40 - 1) g t = 0.6 m/s of imaginary climb
    assert abs(vz[True]) < 0.01
