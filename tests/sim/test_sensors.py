"""Tests of sim.sensors: IMU (noise, bias, range, resolution, field, fusion), ultrasonic, position, suite.

Noise convention tested: Kalibr.  A white-noise density ``sigma_c`` gives a
discrete standard deviation ``sigma_c * sqrt(rate_hz)`` per sample, and its
*one-sided* power spectral density (scipy.signal.welch, default
``return_onesided=True``, ``scaling="density"``) is ``2 * sigma_c**2``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal

from sim import sensors as S
from sim.params import load_vehicle
from sim.plant import Plant, Truth, initial_state
from sim.rotations import euler_to_quat, quat_to_euler, quat_to_rotmat, tilt_angle

VEHICLE = load_vehicle("default")
G = VEHICLE.environment.gravity_m_s2
# The fusion laws are tested with the classic Mahony gains (kp 1/s, kp/ki = 50 s), whose time
# constants fit a short test; the shipped vehicles use gentler ones (see default.toml).
IMU = dataclasses.replace(VEHICLE.sensors.imu, fusion_kp=1.0, fusion_ki=0.02)
US = VEHICLE.sensors.ultrasonic
POS = VEHICLE.sensors.position
DEG = math.pi / 180.0

# an IMU without noise, bias, walk or quantisation: what is left is the model
IDEAL_IMU = dataclasses.replace(
    IMU,
    gyro_noise_density_rad_s_sqrt_hz=0.0,
    gyro_bias_random_walk_rad_s2_sqrt_hz=0.0,
    gyro_initial_bias_rad_s=0.0,
    gyro_resolution_rad_s=0.0,
    accel_noise_density_m_s2_sqrt_hz=0.0,
    accel_bias_random_walk_m_s3_sqrt_hz=0.0,
    accel_initial_bias_m_s2=0.0,
    accel_resolution_m_s2=0.0,
    mag_noise_t=0.0,
    mag_resolution_t=0.0,
)
# noise and quantisation only: no bias, no walk (an accelerometer bias tilts the fused estimate,
# and through the field's dip a tilt error turns into a heading error of about tan(dip) times it)
NOISE_ONLY_IMU = dataclasses.replace(
    IMU,
    gyro_initial_bias_rad_s=0.0,
    gyro_bias_random_walk_rad_s2_sqrt_hz=0.0,
    accel_initial_bias_m_s2=0.0,
    accel_bias_random_walk_m_s3_sqrt_hz=0.0,
)
IDEAL_US = dataclasses.replace(US, noise_m=0.0, dropout_probability=0.0)


def truth(
    time_s=0.0,
    position_m=(0.0, 0.0, 1.0),
    velocity_m_s=(0.0, 0.0, 0.0),
    euler_rad=(0.0, 0.0, 0.0),
    omega_rad_s=(0.0, 0.0, 0.0),
    specific_force_m_s2=None,
    quaternion=None,
) -> Truth:
    """A Truth; the specific force defaults to resting, R^T (0, 0, g)."""
    q = euler_to_quat(*map(float, euler_rad)) if quaternion is None else np.asarray(quaternion, float)
    f = quat_to_rotmat(q)[2, :] * G if specific_force_m_s2 is None else np.asarray(specific_force_m_s2, float)
    return Truth(
        time_s=float(time_s),
        position_m=np.asarray(position_m, float),
        velocity_m_s=np.asarray(velocity_m_s, float),
        quaternion=q,
        omega_rad_s=np.asarray(omega_rad_s, float),
        rotor_speed_rad_s=np.zeros(4),
        motor_current_a=np.zeros(4),
        specific_force_m_s2=f,
        battery_voltage_v=12.0,
        battery_current_a=0.0,
        battery_soc=1.0,
        on_ground=False,
    )


def run_imu(imu: S.Imu, n: int, start_index: int = 0, **kwargs) -> list[S.ImuReading]:
    """Feed ``imu`` the same truth at ``n`` consecutive grid times; every call gives a reading."""
    base = truth(**kwargs)
    out = []
    for k in range(start_index, start_index + n):
        reading = imu.sample(dataclasses.replace(base, time_s=k / imu.rate_hz))
        assert reading is not None
        out.append(reading)
    return out


def stack(readings, field: str) -> np.ndarray:
    return np.array([getattr(r, field) for r in readings])


def wrap(angle):
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


def hover_truths(n: int, z_m: float = 2.0) -> list[Truth]:
    plant = Plant(VEHICLE, state=initial_state(VEHICLE, position_m=(0.0, 0.0, z_m)))
    return [plant.step([VEHICLE.hover_rotor_speed_rad_s] * 4) for _ in range(n)]


# ================================================================ IMU: raw readings
def test_accelerometer_reads_plus_g_on_z_at_rest_level():
    plant = Plant(VEHICLE)  # resting on the ground
    imu = S.Imu(IMU, G, np.random.default_rng(1))
    readings = [r for _ in range(2000) if (r := imu.sample(plant.step([0.0] * 4))) is not None]
    assert plant.truth().on_ground
    accel = stack(readings, "accel_m_s2")
    # turn-on bias is 0.02 m/s^2 (1 sigma), white noise averages away
    np.testing.assert_allclose(accel.mean(axis=0), [0.0, 0.0, G], atol=0.1)
    gyro = stack(readings, "gyro_rad_s")
    np.testing.assert_allclose(gyro.mean(axis=0), 0.0, atol=5 * IMU.gyro_initial_bias_rad_s)


def test_accelerometer_reads_plus_g_in_hover():
    imu = S.Imu(IMU, G, np.random.default_rng(2))
    readings = [r for t in hover_truths(1000) if (r := imu.sample(t)) is not None]
    np.testing.assert_allclose(stack(readings, "accel_m_s2").mean(axis=0), [0.0, 0.0, G], atol=0.1)


@pytest.mark.parametrize("rate_hz", [100.0, 400.0])
def test_white_noise_std_is_density_times_sqrt_rate(rate_hz):
    params = dataclasses.replace(
        IDEAL_IMU,
        rate_hz=rate_hz,
        gyro_noise_density_rad_s_sqrt_hz=IMU.gyro_noise_density_rad_s_sqrt_hz,
        accel_noise_density_m_s2_sqrt_hz=IMU.accel_noise_density_m_s2_sqrt_hz,
        mag_noise_t=IMU.mag_noise_t,
    )
    imu = S.Imu(params, G, np.random.default_rng(3))
    readings = run_imu(imu, 12000, omega_rad_s=(0.1, -0.2, 0.3))
    gyro_noise = stack(readings, "gyro_rad_s") - [0.1, -0.2, 0.3]
    accel_noise = stack(readings, "accel_m_s2") - [0.0, 0.0, G]
    mag_noise = stack(readings, "mag_t") - S.mag_field_k0_t(IMU.mag_field_ned_t)
    n = gyro_noise.size  # 36000 draws: the std estimate is good to ~0.4 %
    assert gyro_noise.std() == pytest.approx(IMU.gyro_noise_density_rad_s_sqrt_hz * math.sqrt(rate_hz), rel=0.03)
    assert accel_noise.std() == pytest.approx(IMU.accel_noise_density_m_s2_sqrt_hz * math.sqrt(rate_hz), rel=0.03)
    assert mag_noise.std() == pytest.approx(IMU.mag_noise_t, rel=0.03)  # per sample, whatever the rate
    assert abs(gyro_noise.mean()) < 4 * gyro_noise.std() / math.sqrt(n)


def test_white_noise_one_sided_psd_is_twice_density_squared():
    params = dataclasses.replace(
        IDEAL_IMU,
        gyro_noise_density_rad_s_sqrt_hz=IMU.gyro_noise_density_rad_s_sqrt_hz,
        accel_noise_density_m_s2_sqrt_hz=IMU.accel_noise_density_m_s2_sqrt_hz,
    )
    imu = S.Imu(params, G, np.random.default_rng(4))
    readings = run_imu(imu, 16384)
    fs = IMU.rate_hz
    for field, density, offset in (
        ("gyro_rad_s", IMU.gyro_noise_density_rad_s_sqrt_hz, np.zeros(3)),
        ("accel_m_s2", IMU.accel_noise_density_m_s2_sqrt_hz, np.array([0.0, 0.0, G])),
    ):
        noise = stack(readings, field) - offset
        freq, psd = signal.welch(noise, fs=fs, nperseg=256, axis=0)  # one-sided, density
        inner = (freq > 0) & (freq < fs / 2)  # DC and Nyquist bins are not doubled
        assert psd[inner].mean() == pytest.approx(2 * density**2, rel=0.05)
        # and it is white: low and high halves agree
        low, high = psd[inner & (freq < fs / 4)].mean(), psd[inner & (freq >= fs / 4)].mean()
        assert low == pytest.approx(high, rel=0.1)


def test_bias_random_walk_variance_grows_linearly_in_time():
    rw_g, rw_a = 1e-3, 2e-3
    params = dataclasses.replace(
        IDEAL_IMU, gyro_bias_random_walk_rad_s2_sqrt_hz=rw_g, accel_bias_random_walk_m_s3_sqrt_hz=rw_a
    )
    imu = S.Imu(params, G, np.random.default_rng(5))
    readings = run_imu(imu, 40000)  # 400 s at 100 Hz; with no white noise the reading is the bias
    gyro_bias = stack(readings, "gyro_rad_s")
    accel_bias = stack(readings, "accel_m_s2") - [0.0, 0.0, G]
    dt = 1.0 / IMU.rate_hz
    for bias, rw in ((gyro_bias, rw_g), (accel_bias, rw_a)):
        for lag, (low, high) in ((10, (0.9, 1.1)), (100, (0.75, 1.3)), (1000, (0.55, 1.6))):
            steps = bias[::lag]
            increments = np.diff(steps, axis=0)  # non-overlapping, independent
            ratio = increments.var() / (rw**2 * lag * dt)
            assert low < ratio < high, (lag, ratio)
    np.testing.assert_allclose(imu.gyro_bias_rad_s, gyro_bias[-1] + 0.0, atol=10 * rw_g * math.sqrt(dt))


def test_turn_on_bias_is_drawn_once_with_the_configured_sigma():
    rng = np.random.default_rng(6)
    biases = [S.Imu(IMU, G, rng) for _ in range(600)]
    gyro = np.array([b.gyro_bias_rad_s for b in biases])
    accel = np.array([b.accel_bias_m_s2 for b in biases])
    assert gyro.std() == pytest.approx(IMU.gyro_initial_bias_rad_s, rel=0.1)
    assert accel.std() == pytest.approx(IMU.accel_initial_bias_m_s2, rel=0.1)
    # without random walk the bias stays put
    imu = S.Imu(dataclasses.replace(IMU, gyro_bias_random_walk_rad_s2_sqrt_hz=0.0), G, np.random.default_rng(7))
    before = imu.gyro_bias_rad_s
    run_imu(imu, 100)
    np.testing.assert_array_equal(imu.gyro_bias_rad_s, before)


def _is_multiple(values, resolution):
    k = np.asarray(values) / resolution
    return np.allclose(k, np.round(k), rtol=0.0, atol=1e-6)


@settings(max_examples=60, deadline=None)
@given(
    f=st.lists(st.floats(-200.0, 200.0), min_size=3, max_size=3),
    w=st.lists(st.floats(-20.0, 20.0), min_size=3, max_size=3),
    seed=st.integers(0, 2**32 - 1),
)
def test_readings_saturate_at_range_and_are_quantised(f, w, seed):
    imu = S.Imu(IMU, G, np.random.default_rng(seed))
    r = imu.sample(truth(specific_force_m_s2=f, omega_rad_s=w))
    assert np.all(np.abs(r.accel_m_s2) <= IMU.accel_range_m_s2)
    assert np.all(np.abs(r.gyro_rad_s) <= IMU.gyro_range_rad_s)
    assert np.all(np.abs(r.mag_t) <= IMU.mag_range_t)
    assert _is_multiple(r.accel_m_s2, IMU.accel_resolution_m_s2)
    assert _is_multiple(r.gyro_rad_s, IMU.gyro_resolution_rad_s)
    assert _is_multiple(r.mag_t, IMU.mag_resolution_t)
    for value, true, limit, res in (
        (r.accel_m_s2, f, IMU.accel_range_m_s2, IMU.accel_resolution_m_s2),
        (r.gyro_rad_s, w, IMU.gyro_range_rad_s, IMU.gyro_resolution_rad_s),
    ):
        for v, t in zip(value, true, strict=True):
            if abs(t) > limit + 1.0:  # far beyond the range: pinned at full scale
                assert abs(v) == pytest.approx(limit, abs=res) and np.sign(v) == np.sign(t)


def test_quantisation_rounds_to_nearest_step_and_zero_resolution_is_none():
    step = 0.1
    params = dataclasses.replace(IDEAL_IMU, accel_resolution_m_s2=step, gyro_resolution_rad_s=0.0)
    imu = S.Imu(params, G, np.random.default_rng(8))
    r = imu.sample(truth(specific_force_m_s2=(0.04, 0.06, -0.149), omega_rad_s=(0.123456789, 0.0, 0.0)))
    np.testing.assert_allclose(r.accel_m_s2, [0.0, 0.1, -0.1], atol=1e-12)
    assert r.gyro_rad_s[0] == 0.123456789
    # full scale is the largest multiple of the step within the range: 50 -> 49.9
    params = dataclasses.replace(IDEAL_IMU, accel_resolution_m_s2=0.3, accel_range_m_s2=50.0)
    r = S.Imu(params, G, np.random.default_rng(8)).sample(truth(specific_force_m_s2=(1e3, -1e3, 0.0)))
    assert r.accel_m_s2[0] == pytest.approx(49.8) and r.accel_m_s2[1] == pytest.approx(-49.8)


def test_magnetometer_level_north_reads_the_field_in_k0_axes():
    imu = S.Imu(IDEAL_IMU, G, np.random.default_rng(9))
    r = imu.sample(truth())
    n, e, d = IMU.mag_field_ned_t
    np.testing.assert_allclose(r.mag_t, [n, -e, -d], rtol=1e-12)  # K0: x north, y west, z up
    assert r.mag_t[2] < 0  # the field dips downwards in the northern hemisphere


@settings(max_examples=50, deadline=None)
@given(
    roll=st.floats(-math.pi, math.pi),
    pitch=st.floats(-1.5, 1.5),
    yaw=st.floats(-math.pi, math.pi),
)
def test_magnetometer_reads_the_field_rotated_into_the_body(roll, pitch, yaw):
    params = dataclasses.replace(IDEAL_IMU, mag_resolution_t=IMU.mag_resolution_t)
    imu = S.Imu(params, G, np.random.default_rng(10))
    r = imu.sample(truth(euler_rad=(roll, pitch, yaw)))
    expected = quat_to_rotmat(euler_to_quat(roll, pitch, yaw)).T @ S.mag_field_k0_t(IMU.mag_field_ned_t)
    np.testing.assert_allclose(r.mag_t, expected, rtol=0.0, atol=0.5 * IMU.mag_resolution_t + 1e-15)


def test_mag_field_k0_conversion():
    np.testing.assert_array_equal(S.mag_field_k0_t((1.0, 2.0, 3.0)), [1.0, -2.0, -3.0])
    with pytest.raises(ValueError, match="mag_field_ned_t"):
        S.mag_field_k0_t((1.0, 2.0))


# ================================================================ IMU: fusion
def test_fusion_initialises_from_the_first_reading():
    imu = S.Imu(IDEAL_IMU, G, np.random.default_rng(11))
    r = imu.sample(truth(euler_rad=(0.3, -0.2, 1.0)))
    np.testing.assert_allclose(r.euler_rad, [0.3, -0.2, 1.0], atol=1e-9)
    np.testing.assert_allclose(quat_to_euler(r.quaternion), r.euler_rad, atol=1e-12)
    no_mag = S.Imu(dataclasses.replace(IDEAL_IMU, use_magnetometer=False), G, np.random.default_rng(11))
    r = no_mag.sample(truth(euler_rad=(0.3, -0.2, 1.0)))
    np.testing.assert_allclose(r.euler_rad, [0.3, -0.2, 0.0], atol=1e-9)


def test_fusion_converges_to_the_true_attitude_at_rest():
    """Started level, the estimate is then 8 deg roll, -6 deg pitch, 15 deg yaw off (the truth jumps).

    No turn-on biases here: a gyro bias b adds a tilt error of about b/kp
    until the integral term learns it (next test), an accelerometer bias b_a
    one of b_a/g.  (A much larger jump winds up the integral term, whose error then decays
    with kp/ki = 50 s: physical for a Mahony filter, but not "a few seconds".)
    """
    imu = S.Imu(NOISE_ONLY_IMU, G, np.random.default_rng(12))
    run_imu(imu, 10)
    target = (8 * DEG, -6 * DEG, 15 * DEG)
    readings = run_imu(imu, 800, start_index=10, euler_rad=target)  # 8 s: e^-8 of the initial error left
    q_true = euler_to_quat(*target)
    final = readings[-1]
    np.testing.assert_allclose(final.euler_rad[:2], target[:2], atol=0.5 * DEG)
    assert abs(wrap(final.euler_rad[2] - target[2])) < 1.0 * DEG
    assert abs(np.dot(final.quaternion, q_true)) > math.cos(0.5 * 1.0 * DEG)
    # level at rest too, within a few seconds
    imu = S.Imu(NOISE_ONLY_IMU, G, np.random.default_rng(13))
    readings = run_imu(imu, 300)
    assert np.all(np.abs(stack(readings[100:], "euler_rad")[:, :2]) < 0.5 * DEG)


def test_fusion_with_turn_on_gyro_bias_has_the_physical_tilt_error_then_learns_the_bias():
    """A constant gyro bias b gives a tilt error near b/kp until the integral term learns b."""
    imu = S.Imu(NOISE_ONLY_IMU, G, np.random.default_rng(14))
    bias = np.array([0.0175, -0.0175, 0.01])
    imu.inject_gyro_bias_step(bias)
    readings = run_imu(imu, 30000)  # 300 s
    euler = stack(readings, "euler_rad")
    # after ~5 s the roll/pitch error is close to b/kp (here 1 deg): the estimate runs ahead of the bias
    roll_5s, pitch_5s = euler[500, 0], euler[500, 1]
    assert roll_5s == pytest.approx(bias[0] / IMU.fusion_kp, rel=0.25)
    assert pitch_5s == pytest.approx(bias[1] / IMU.fusion_kp, rel=0.25)
    # the integral converges with a time constant of about kp/ki = 50 s
    np.testing.assert_allclose(imu.fusion_gyro_bias_estimate_rad_s, bias, atol=2e-3)
    assert np.all(np.abs(euler[-1000:, :2]) < 0.5 * DEG)
    assert np.all(np.abs(wrap(euler[-1000:, 2])) < 0.5 * DEG)


def _accelerating_run(imu: S.Imu, altitude_hold: bool, theta_rad: float = 10 * DEG):
    """Level 3 s, pitch to ``theta`` over 1 s, hold it 6 s.

    ``altitude_hold``: the thrust (along body z) holds altitude, so the vehicle
    accelerates horizontally at g tan(theta) and the accelerometer reads
    (0, 0, g / cos theta) -- it looks level.  Otherwise the vehicle rests on
    a slope and reads R^T (0, 0, g).
    """
    rate = imu.rate_hz
    pitch_rate = theta_rad / 1.0
    out = []
    for k in range(int(10 * rate)):
        t = k / rate
        if t < 3.0:
            pitch, omega = 0.0, 0.0
        elif t < 4.0:
            pitch, omega = pitch_rate * (t - 3.0), pitch_rate
        else:
            pitch, omega = theta_rad, 0.0
        q = euler_to_quat(0.0, pitch, 0.0)
        f = (0.0, 0.0, G / math.cos(pitch)) if altitude_hold else quat_to_rotmat(q)[2, :] * G
        out.append((pitch, imu.sample(truth(t, quaternion=q, omega_rad_s=(0.0, omega, 0.0), specific_force_m_s2=f))))
    return out


def test_fusion_tilt_error_under_sustained_horizontal_acceleration():
    theta = 10 * DEG
    accelerating = _accelerating_run(S.Imu(NOISE_ONLY_IMU, G, np.random.default_rng(15)), True, theta)
    pitch_true, reading = accelerating[-1]
    assert abs(reading.euler_rad[1] - pitch_true) > 0.8 * theta  # it believes it is nearly level
    assert tilt_angle(reading.quaternion) < 0.2 * theta
    # right after the manoeuvre the gyro had carried it there
    pitch_true, reading = accelerating[int(4.0 * IMU.rate_hz)]
    assert abs(reading.euler_rad[1] - pitch_true) < 0.5 * theta
    # same attitude history, but at rest on a slope: no error
    resting = _accelerating_run(S.Imu(NOISE_ONLY_IMU, G, np.random.default_rng(15)), False, theta)
    pitch_true, reading = resting[-1]
    assert abs(reading.euler_rad[1] - pitch_true) < 0.5 * DEG


def test_fusion_without_magnetometer_yaw_drifts_with_the_gyro_bias():
    bias_z = 0.01  # rad/s
    duration_s = 30.0
    n = int(duration_s * IMU.rate_hz)
    finals = {}
    for use_mag in (False, True):
        params = dataclasses.replace(NOISE_ONLY_IMU, use_magnetometer=use_mag)
        imu = S.Imu(params, G, np.random.default_rng(16))
        run_imu(imu, 1)
        imu.inject_gyro_bias_step((0.0, 0.0, bias_z))
        readings = run_imu(imu, n, start_index=1)
        finals[use_mag] = stack(readings, "euler_rad")[:, 2]
    yaw_no_mag = finals[False]
    t = np.arange(1, n + 1) / IMU.rate_hz
    # yaw error grows like bias * t (the gyro's white noise adds ~ density sqrt(t) = 5 mrad)
    assert yaw_no_mag[-1] == pytest.approx(bias_z * duration_s, abs=0.03)
    slope = np.polyfit(t, yaw_no_mag, 1)[0]
    assert slope == pytest.approx(bias_z, rel=0.05)
    # with the magnetometer the yaw error stays near bias/kp and then shrinks
    assert np.max(np.abs(wrap(finals[True]))) < 1.5 * bias_z / IMU.fusion_kp + 0.005
    assert abs(wrap(finals[True][-1])) < bias_z / IMU.fusion_kp


def test_fusion_ignores_the_accelerometer_far_from_g():
    """In free fall (|a| = 0) or at 3 g the fusion only integrates the gyro."""
    for f in ((0.0, 0.0, 0.0), (3 * G, 0.0, 0.0)):
        imu = S.Imu(dataclasses.replace(IDEAL_IMU, use_magnetometer=False), G, np.random.default_rng(17))
        run_imu(imu, 1)
        readings = run_imu(imu, 200, start_index=1, specific_force_m_s2=f, omega_rad_s=(0.1, 0.0, 0.0))
        # 200 steps of 0.1 rad/s at 100 Hz: 0.2 rad of roll, straight from the gyro
        assert readings[-1].euler_rad[0] == pytest.approx(0.2, abs=1e-9)


def test_mahony_functions_are_pure():
    q = euler_to_quat(0.1, 0.2, 0.3)
    integral = np.array([1e-3, -1e-3, 0.0])
    gyro, accel, mag = np.array([0.1, 0.0, 0.0]), np.array([0.5, 0.2, 9.7]), np.array([2e-5, 1e-6, -4e-5])
    mref = S.mag_field_k0_t(IMU.mag_field_ned_t)
    copies = [a.copy() for a in (q, integral, gyro, accel, mag, mref)]
    q1, i1 = S.mahony_update(q, integral, gyro, accel, mag, mref, 0.01, 1.0, 0.02, G, 0.2, True)
    q2, i2 = S.mahony_update(q, integral, gyro, accel, mag, mref, 0.01, 1.0, 0.02, G, 0.2, True)
    for a, b in zip((q, integral, gyro, accel, mag, mref), copies, strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(q1, q2)
    np.testing.assert_array_equal(i1, i2)
    assert np.linalg.norm(q1) == pytest.approx(1.0, abs=1e-12)
    # the accel error turns the estimate towards the measurement: a roll error shrinks
    q_err = euler_to_quat(0.2, 0.0, 0.0)
    level = np.array([0.0, 0.0, G])
    q_next, _ = S.mahony_update(q_err, np.zeros(3), np.zeros(3), level, mag, mref, 0.01, 1.0, 0.0, G, 0.2, False)
    assert 0.0 < quat_to_euler(q_next)[0] < 0.2


# ================================================================ IMU: faults
def test_stuck_accelerometer_repeats_its_last_reading():
    imu = S.Imu(IMU, G, np.random.default_rng(18))
    last = run_imu(imu, 5)[-1]
    imu.stick_accelerometer(True)
    stuck = run_imu(imu, 5, start_index=5, specific_force_m_s2=(3.0, 0.0, 9.0))
    for r in stuck:
        np.testing.assert_array_equal(r.accel_m_s2, last.accel_m_s2)
    imu.stick_accelerometer(False)
    freed = run_imu(imu, 1, start_index=10, specific_force_m_s2=(3.0, 0.0, 9.0))[0]
    assert freed.accel_m_s2[0] == pytest.approx(3.0, abs=0.2)
    with pytest.raises(TypeError, match="stuck"):
        imu.stick_accelerometer("yes")


def test_gyro_bias_step_shows_in_the_readings_and_does_not_shift_the_noise():
    a = S.Imu(IMU, G, np.random.default_rng(19))
    b = S.Imu(IMU, G, np.random.default_rng(19))
    b.inject_gyro_bias_step((0.0, 0.5, 0.0))
    ra, rb = run_imu(a, 50), run_imu(b, 50)
    diff = stack(rb, "gyro_rad_s") - stack(ra, "gyro_rad_s")
    np.testing.assert_allclose(diff, np.tile([0.0, 0.5, 0.0], (50, 1)), atol=IMU.gyro_resolution_rad_s * 1.01)
    with pytest.raises(ValueError, match="step_rad_s"):
        a.inject_gyro_bias_step((1.0, 2.0))


# ================================================================ rates and timing
@pytest.mark.parametrize("rate_hz", [100.0, 120.0, 333.0])
def test_imu_gives_exactly_rate_hz_readings_per_simulated_second_on_an_exact_grid(rate_hz):
    imu = S.Imu(dataclasses.replace(IMU, rate_hz=rate_hz), G, np.random.default_rng(20))
    base = truth()
    plant_dt = 0.001
    time_s = 0.0
    times = []
    for _ in range(5000):  # 5 s of a 1 kHz plant, time accumulated like Plant.step does
        time_s += plant_dt
        r = imu.sample(dataclasses.replace(base, time_s=time_s))
        if r is not None:
            times.append(r.time_s)
    seconds = np.floor(np.array(times) - 1e-9).astype(int)  # readings stamped in (s, s+1]
    assert np.bincount(seconds).tolist() == [round(rate_hz)] * 5
    k = np.arange(1, len(times) + 1)
    assert times == (k / rate_hz).tolist()  # exact grid times, no drift


def test_first_reading_comes_at_the_first_grid_point_and_slow_plants_get_one_per_step():
    imu = S.Imu(IMU, G, np.random.default_rng(21))
    assert imu.sample(truth(0.003)) is None  # first grid point after 0.003 is 0.01
    assert imu.sample(truth(0.0099999999)).time_s == 0.01  # within the tolerance
    assert imu.sample(truth(0.015)) is None
    # a plant step of 35 ms: one reading per step, the latest grid point
    r = imu.sample(truth(0.05))
    assert r.time_s == 0.05
    assert imu.sample(truth(0.05)) is None  # the same time twice: nothing new
    assert S.Imu(IMU, G, np.random.default_rng(21)).sample(truth(0.0)).time_s == 0.0


def test_suite_rates_in_a_hovering_plant():
    truths = hover_truths(2000)  # 2 s at 1 kHz
    for enabled, position_count in ((False, 0), (True, 2 * round(POS.rate_hz))):
        suite = S.SensorSuite(VEHICLE.sensors, G, np.random.default_rng(22), position_enabled=enabled)
        counts = {"imu": 0, "ultrasonic": 0, "position": 0}
        for t in truths:
            r = suite.sample(t)
            assert isinstance(r, S.SensorReadings)
            for name in counts:
                counts[name] += getattr(r, name) is not None
        assert counts == {
            "imu": 2 * round(IMU.rate_hz),
            "ultrasonic": 2 * round(US.rate_hz),
            "position": position_count,
        }


def test_position_sensor_silent_when_disabled_noisy_when_enabled():
    off = S.PositionSensor(POS, np.random.default_rng(23))
    assert not POS.enabled
    assert all(off.sample(truth(k / 100)) is None for k in range(500))
    assert off.next_due_s == math.inf
    on = S.PositionSensor(dataclasses.replace(POS, enabled=True), np.random.default_rng(23))
    base = truth(position_m=(1.0, -2.0, 3.0), velocity_m_s=(0.5, 0.0, -0.5))
    readings = [on.sample(dataclasses.replace(base, time_s=k / POS.rate_hz)) for k in range(4000)]
    assert all(r is not None for r in readings)
    pos = np.array([r.position_m for r in readings]) - [1.0, -2.0, 3.0]
    vel = np.array([r.velocity_m_s for r in readings]) - [0.5, 0.0, -0.5]
    assert pos[:, :2].std() == pytest.approx(POS.noise_m, rel=0.05)
    assert pos[:, 2].std() == pytest.approx(POS.vertical_noise_m, rel=0.05)  # a GPS's height is noisier
    assert vel.std() == pytest.approx(POS.velocity_noise_m_s, rel=0.05)
    np.testing.assert_allclose(pos.mean(axis=0), 0.0, atol=5 * POS.vertical_noise_m / math.sqrt(4000))
    assert abs(np.corrcoef(pos[:-1, 0], pos[1:, 0])[0, 1]) < 0.1  # white


def test_a_failed_position_sensor_gives_no_fix_and_keeps_its_noise_sequence():
    params = dataclasses.replace(POS, enabled=True)
    clean, faulty = S.PositionSensor(params, np.random.default_rng(5)), S.PositionSensor(params, np.random.default_rng(5))
    base = truth(position_m=(1.0, -2.0, 3.0))
    for k in range(60):
        t = dataclasses.replace(base, time_s=k / POS.rate_hz)
        faulty.force_failure(20 <= k < 40)
        a, b = clean.sample(t), faulty.sample(t)
        if 20 <= k < 40:
            assert b is None and faulty.failed
        else:
            np.testing.assert_array_equal(a.position_m, b.position_m)  # the same draws after the fault
    with pytest.raises(TypeError, match="on: must be a bool"):
        faulty.force_failure(1)


# ================================================================ ultrasonic
def us_truth(z_m, roll=0.0, pitch=0.0, yaw=0.0, t=0.0):
    return truth(t, position_m=(0.3, -0.2, z_m), euler_rad=(roll, pitch, yaw))


@settings(max_examples=80, deadline=None)
@given(
    z=st.floats(0.2, 5.5),
    tilt=st.floats(0.0, 0.46),
    azimuth=st.floats(-math.pi, math.pi),
    yaw=st.floats(-math.pi, math.pi),
)
def test_ultrasonic_slant_range_within_the_cone(z, tilt, azimuth, yaw):
    # tilt the body about a horizontal axis at ``azimuth``, then yaw it
    axis = np.array([math.cos(azimuth), math.sin(azimuth), 0.0])
    q_tilt = np.concatenate(([math.cos(tilt / 2)], math.sin(tilt / 2) * axis))
    q_yaw = euler_to_quat(0.0, 0.0, yaw)
    q = np.array(  # q_tilt * q_yaw: yaw does not change the tilt
        [
            q_tilt[0] * q_yaw[0] - q_tilt[3] * q_yaw[3],
            q_tilt[1] * q_yaw[0] + q_tilt[2] * q_yaw[3],
            q_tilt[2] * q_yaw[0] - q_tilt[1] * q_yaw[3],
            q_tilt[0] * q_yaw[3] + q_tilt[3] * q_yaw[0],
        ]
    )
    assert tilt_angle(q) == pytest.approx(tilt, abs=1e-7)  # acos loses digits near 0
    us = S.Ultrasonic(IDEAL_US, np.random.default_rng(24))
    r = us.sample(truth(position_m=(0.0, 0.0, z), quaternion=q))
    height = z - US.offset_below_cg_m * math.cos(tilt)
    slant = height / math.cos(tilt)
    if slant > US.range_max_m:
        assert r.reason == "out_of_range" and r.range_m is None
        return
    assert r.reason == "ok"
    assert r.range_m == pytest.approx(slant, abs=0.5 * US.resolution_m + 1e-9)
    assert _is_multiple(r.range_m, US.resolution_m)


def test_ultrasonic_readings_are_multiples_of_one_centimetre():
    us = S.Ultrasonic(US, np.random.default_rng(25))
    heights = np.random.default_rng(26).uniform(0.1, 5.0, 2000)
    pairs = [(z, us.sample(us_truth(z, t=k / US.rate_hz)).range_m) for k, z in enumerate(heights)]
    pairs = [(z, r) for z, r in pairs if r is not None]
    assert len(pairs) > 1800  # 2 % dropouts
    assert US.resolution_m == 0.01
    z, ranges = np.array(pairs).T
    assert _is_multiple(ranges, 0.01)
    errors = ranges - (z - US.offset_below_cg_m)
    assert np.all(np.abs(errors) < 5 * US.noise_m + 0.005)


def test_ultrasonic_noise_has_the_configured_sigma():
    params = dataclasses.replace(US, resolution_m=1e-4, dropout_probability=0.0)
    us = S.Ultrasonic(params, np.random.default_rng(27))
    readings = [us.sample(us_truth(1.03, t=k / US.rate_hz)) for k in range(4000)]
    values = np.array([r.range_m for r in readings])
    assert values.mean() == pytest.approx(1.0, abs=1e-3)
    assert values.std() == pytest.approx(US.noise_m, rel=0.05)


@pytest.mark.parametrize(
    ("roll", "pitch"),
    [(0.48, 0.0), (0.0, -0.48), (0.35, 0.35), (math.pi / 2, 0.0), (math.pi, 0.0), (2.5, 0.3)],
)
def test_ultrasonic_no_echo_beyond_the_cone_or_upside_down(roll, pitch):
    us = S.Ultrasonic(US, np.random.default_rng(28))
    q = euler_to_quat(roll, pitch, 0.0)
    assert tilt_angle(q) > US.beam_half_angle_rad
    r = us.sample(truth(position_m=(0.0, 0.0, 1.0), quaternion=q))
    assert r.range_m is None and r.reason == "beyond_cone"


def test_ultrasonic_just_inside_the_cone_echoes():
    us = S.Ultrasonic(IDEAL_US, np.random.default_rng(29))
    r = us.sample(us_truth(1.0, roll=US.beam_half_angle_rad - 1e-3))
    assert r.reason == "ok"
    assert r.range_m == pytest.approx((1.0 - 0.03 * math.cos(0.469)) / math.cos(0.469), abs=0.005 + 1e-9)


def test_ultrasonic_out_of_range_below_min_and_above_max():
    us = S.Ultrasonic(IDEAL_US, np.random.default_rng(30))
    off = US.offset_below_cg_m
    cases = [
        (off + 0.5 * US.range_min_m, "out_of_range"),  # too close
        (off - 0.01, "out_of_range"),  # sensor below the ground plane
        (off + US.range_min_m + 0.005, "ok"),
        (off + US.range_max_m - 0.005, "ok"),
        (off + US.range_max_m + 0.01, "out_of_range"),  # too far
    ]
    for k, (z, reason) in enumerate(cases):
        r = us.sample(us_truth(z, t=k / US.rate_hz))
        assert r.reason == reason, (z, r)
        assert (r.range_m is None) == (reason != "ok")
    # a tilt can push the slant range beyond the maximum
    r = us.sample(us_truth(off * math.cos(0.4) + 5.8, roll=0.4, t=10.0))
    assert r.reason == "out_of_range"


def test_ultrasonic_on_the_ground_is_too_close():
    plant = Plant(VEHICLE)
    us = S.Ultrasonic(US, np.random.default_rng(31))
    readings = [r for _ in range(200) if (r := us.sample(plant.step([0.0] * 4))) is not None]
    assert len(readings) == 4
    assert all(r.reason == "out_of_range" for r in readings)  # 2 cm below the 3 cm minimum


def test_ultrasonic_dropouts_at_about_the_configured_rate():
    us = S.Ultrasonic(US, np.random.default_rng(32))
    n = 20000
    reasons = [us.sample(us_truth(1.5, t=k / US.rate_hz)).reason for k in range(n)]
    p = US.dropout_probability
    dropouts = reasons.count("dropout")
    assert abs(dropouts - n * p) < 4 * math.sqrt(n * p * (1 - p))
    assert reasons.count("ok") == n - dropouts


def test_ultrasonic_forced_dropout():
    us = S.Ultrasonic(IDEAL_US, np.random.default_rng(33))
    us.force_dropout(True)
    assert all(us.sample(us_truth(1.0, t=k / US.rate_hz)).reason == "dropout" for k in range(10))
    us.force_dropout(False)
    assert us.sample(us_truth(1.0, t=1.0)).reason == "ok"
    with pytest.raises(TypeError, match="on"):
        us.force_dropout(1)


def test_ultrasonic_rate():
    us = S.Ultrasonic(US, np.random.default_rng(34))
    count = sum(us.sample(us_truth(1.0, t=k / 1000)) is not None for k in range(1, 3001))
    assert count == 3 * round(US.rate_hz)


# ================================================================ determinism, independence
def _collect(suite: S.SensorSuite, truths) -> list:
    out = []
    for t in truths:
        r = suite.sample(t)
        if r.imu is not None:
            out.append(("imu", r.imu.time_s, r.imu.accel_m_s2, r.imu.gyro_rad_s, r.imu.mag_t, r.imu.quaternion))
        if r.ultrasonic is not None:
            out.append(("us", r.ultrasonic.time_s, r.ultrasonic.range_m, r.ultrasonic.reason))
        if r.position is not None:
            out.append(("pos", r.position.time_s, r.position.position_m, r.position.velocity_m_s))
    return out


def _same(a, b) -> bool:
    if len(a) != len(b):
        return False
    for x, y in zip(a, b, strict=True):
        for u, v in zip(x, y, strict=True):
            if isinstance(u, np.ndarray):
                if not np.array_equal(u, v):
                    return False
            elif u != v:
                return False
    return True


@pytest.fixture(scope="module")
def hover_2s():
    return hover_truths(2000)


def test_same_seed_gives_identical_readings_different_seed_different(hover_2s):
    run = lambda seed: _collect(  # noqa: E731
        S.SensorSuite(VEHICLE.sensors, G, np.random.default_rng(seed), position_enabled=True), hover_2s
    )
    a, b, c = run(42), run(42), run(43)
    assert len(a) > 0
    assert _same(a, b)
    assert not _same(a, c)
    imu_a = np.array([x[2] for x in a if x[0] == "imu"])
    imu_c = np.array([x[2] for x in c if x[0] == "imu"])
    assert not np.any(np.all(imu_a == imu_c, axis=1))


def test_switching_the_position_sensor_does_not_change_the_other_sensors(hover_2s):
    def run(enabled):
        readings = _collect(
            S.SensorSuite(VEHICLE.sensors, G, np.random.default_rng(7), position_enabled=enabled), hover_2s
        )
        return [r for r in readings if r[0] != "pos"], [r for r in readings if r[0] == "pos"]

    (others_on, pos_on), (others_off, pos_off) = run(True), run(False)
    assert len(pos_on) == 40 and pos_off == []
    assert _same(others_on, others_off)
    # and the default (None) follows the vehicle file
    default = _collect(S.SensorSuite(VEHICLE.sensors, G, np.random.default_rng(7)), hover_2s)
    assert _same(default, others_off)


def test_suite_returns_empty_readings_between_samples():
    suite = S.SensorSuite(VEHICLE.sensors, G, np.random.default_rng(8))
    first = suite.sample(truth(0.0))
    assert first.imu is not None and first.ultrasonic is not None and first.position is None
    quiet = suite.sample(truth(0.001))
    assert quiet == S.SensorReadings(None, None, None)


# ================================================================ input checks
def test_bad_arguments_are_named():
    rng = np.random.default_rng(0)
    with pytest.raises(TypeError, match="rng"):
        S.Imu(IMU, G, 42)
    with pytest.raises(TypeError, match="rng"):
        S.Ultrasonic(US, np.random.RandomState(0))
    with pytest.raises(TypeError, match="rng"):
        S.PositionSensor(POS, None)
    with pytest.raises(TypeError, match="rng"):
        S.SensorSuite(VEHICLE.sensors, G, 1)
    with pytest.raises(TypeError, match="params"):
        S.Imu(US, G, rng)
    with pytest.raises(TypeError, match="params"):
        S.Ultrasonic(IMU, rng)
    with pytest.raises(TypeError, match="params"):
        S.PositionSensor(US, rng)
    with pytest.raises(TypeError, match="sensors"):
        S.SensorSuite(IMU, G, rng)
    for g in (0.0, -9.8, float("nan"), "9.8"):
        with pytest.raises(ValueError, match="gravity_m_s2"):
            S.Imu(IMU, g, rng)
    with pytest.raises(ValueError, match="accel_gate_fraction"):
        S.Imu(IMU, G, rng, accel_gate_fraction=1.5)
    with pytest.raises(TypeError, match="position_enabled"):
        S.SensorSuite(VEHICLE.sensors, G, rng, position_enabled="yes")


def test_readings_keep_the_interface_types():
    sensors = dataclasses.replace(VEHICLE.sensors, ultrasonic=IDEAL_US)  # no dropout
    suite = S.SensorSuite(sensors, G, np.random.default_rng(9), position_enabled=True)
    r = suite.sample(truth(0.0))
    assert isinstance(r.imu, S.ImuReading) and isinstance(r.ultrasonic, S.UltrasonicReading)
    assert isinstance(r.position, S.PositionReading)
    assert r.imu.accel_m_s2.shape == (3,) and r.imu.quaternion.shape == (4,) and r.imu.euler_rad.shape == (3,)
    assert isinstance(r.ultrasonic.range_m, float) and isinstance(r.imu.time_s, float)
    # each reading owns its arrays: a later sample does not overwrite an earlier one
    keep = r.imu.accel_m_s2.copy()
    suite.sample(truth(0.01, specific_force_m_s2=(1.0, 2.0, 3.0)))
    np.testing.assert_array_equal(r.imu.accel_m_s2, keep)


def test_reset_fusion_sets_attitude_and_learnt_bias():
    from sim.params import load_vehicle
    from sim.plant import Plant, initial_state
    from sim.rotations import euler_to_quat, quat_to_euler
    from sim.sensors import Imu

    v = load_vehicle("default")
    plant = Plant(v, state=initial_state(v, position_m=(0, 0, 2.0), euler_rad=(0.4, -0.2, 0.3)))
    imu = Imu(v.sensors.imu, v.environment.gravity_m_s2, np.random.default_rng(3))
    imu.reset_fusion(euler_to_quat(0.4, -0.2, 0.3), imu.gyro_bias_rad_s)
    assert np.allclose(imu.fusion_gyro_bias_estimate_rad_s, imu.gyro_bias_rad_s)
    omega = v.hover_rotor_speed_rad_s
    errors = []
    for _ in range(200):
        reading = imu.sample(plant.step([omega] * 4))
        if reading is not None:
            errors.append(np.abs(reading.euler_rad - quat_to_euler(plant.truth().quaternion)).max())
    # it does not re-initialise from the accelerometer (which reads "level" in tilted hovering flight) ...
    assert errors[0] < np.radians(0.5)
    # ... but the accelerometer then pulls it toward level at about kp x tilt: the physical error
    assert errors[-1] == pytest.approx(v.sensors.imu.fusion_kp * 0.45 * 0.2, rel=0.5)
    with pytest.raises(ValueError, match="quaternion"):
        imu.reset_fusion([0, 0, 0, 0])


def test_gyro_calibration_at_rest_gives_the_fusion_the_bias():
    imu = S.Imu(IMU, G, np.random.default_rng(21))
    imu.calibrate_gyro(1.0)
    assert imu.calibrating
    run_imu(imu, 100)
    assert not imu.calibrating
    # the average of 100 samples: within the noise of the mean (sigma sqrt(rate) / sqrt(100))
    sigma_mean = IMU.gyro_noise_density_rad_s_sqrt_hz * math.sqrt(IMU.rate_hz) / 10
    assert np.all(np.abs(imu.fusion_gyro_bias_estimate_rad_s - imu.gyro_bias_rad_s) < 5 * sigma_mean + 2e-4)
    with pytest.raises(ValueError, match="duration_s"):
        imu.calibrate_gyro(0.0)
