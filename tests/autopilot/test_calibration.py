"""PX4's accelerometer, magnetometer and level-horizon calibrations in a real `Autopilot`, with the bench turning it.

Sans IO: MAVLink 2 bytes both ways through `Flight`, simulated time only.
What MAVSDK's ``calibration.py`` does: MAV_CMD_PREFLIGHT_CALIBRATION, then
the ``[cal]`` STATUSTEXTs until "calibration done".
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.flight.side_calibration import SIDE_ORDER, accel_offsets_scales, sphere_fit
from sim import frames
from tests.autopilot.flight import Flight, M, texts_of

ACCEL, MAG, LEVEL = (0, 0, 0, 0, 1, 0, 0), (0, 1, 0, 0, 0, 0, 0), (0, 0, 0, 0, 2, 0, 0)


def calibrate(f: Flight, params, max_s: float = 120.0, settle_s: float = 1.2) -> list[str]:
    """Run one calibration to its end (and ``settle_s`` more: the bench puts the vehicle back); its [cal] texts."""
    n0 = len(f.log)
    acks, texts = f.command(M.MAV_CMD_PREFLIGHT_CALIBRATION, *params)
    assert acks[0].result == M.MAV_RESULT_ACCEPTED, texts
    f.run_until(lambda: not f.ap.calibration.running, max_s, "calibration end")
    f.run(settle_s)
    return [t for t in texts_of(f.log[n0:]) if t.startswith("[cal]")]


@pytest.fixture
def flight(vehicle) -> Flight:
    f = Flight(vehicle)
    f.run(2.5)
    return f


def test_accelerometer_six_sides_find_the_bias_and_the_reading_is_corrected(flight):
    f = flight
    texts = calibrate(f, ACCEL)
    assert texts[0] == "[cal] calibration started: 2 accel" and texts[-1] == "[cal] calibration done: accel"
    assert texts[1] == "[cal] pending: back front left right up down"
    for side in SIDE_ORDER:  # each side detected once, in the order the bench turned to them
        assert texts.count(f"[cal] {side} orientation detected") == 1
        assert f"[cal] {side} side done, rotate to a different side" in texts
    assert f.world.bench.sides_turned == list(SIDE_ORDER) and not f.world.bench.holding
    true_bias = frames.flu_to_frd(f.world.sensors.imu.accel_bias_m_s2)
    found = np.array([f.ap.params.get(f"CAL_ACC0_{a}OFF") for a in "XYZ"])
    assert np.abs(true_bias).max() > 0.01  # the seeded turn-on bias (1 sigma 0.02 m/s^2) is there to find
    assert np.abs(found - true_bias).max() < 0.01, (found, true_bias)
    scales = np.array([f.ap.params.get(f"CAL_ACC0_{a}SCALE") for a in "XYZ"])
    assert np.abs(scales - 1.0).max() < 0.005  # the simulated accelerometer has no scale error
    # applied: the reading the onboard software gets at rest is the true specific force within the noise
    acc = []
    for _ in range(200):
        f.step()
        acc.append(frames.flu_to_frd(f.ap.latest.imu.accel_m_s2))
    residual = np.mean(acc, axis=0) - np.array([0.0, 0.0, -f.ap.vehicle.environment.gravity_m_s2])
    assert np.abs(residual).max() < 0.01, residual
    assert not f.ap.preflight_problems()  # back on its gear and ready to arm


def test_level_horizon_stores_the_board_tilt_and_the_attitude_reads_level(flight):
    f = flight

    def mean_roll_pitch_deg():
        rp = []
        for _ in range(100):
            f.step()
            rp.append(frames.euler_zup_to_ned(*f.ap.latest.imu.euler_rad)[:2])
        return np.degrees(np.mean(rp, axis=0))

    # the IMU fusion's tilt at rest (its accelerometer bias, ~b/g, and a slow wander of its own: ~0.1 deg/s,
    # so the attitude is compared just before and just after the 0.5 s calibration)
    before = mean_roll_pitch_deg()
    assert np.abs(before).max() > 0.15
    texts = calibrate(f, LEVEL, settle_s=0.0)
    assert texts[0] == "[cal] calibration started: 2 level" and texts[-1] == "[cal] calibration done: level"
    assert "[cal] progress <100>" in texts
    stored = np.array([f.ap.params.get("SENS_BOARD_X_OFF"), f.ap.params.get("SENS_BOARD_Y_OFF")])
    assert np.abs(stored - before).max() < 0.05, (stored, before)
    after = mean_roll_pitch_deg()
    assert np.abs(after).max() < 0.1 < np.abs(before).max(), (before, after)


def test_magnetometer_six_sides_turned_about_the_vertical(flight):
    f = flight
    texts = calibrate(f, MAG)
    assert texts[0] == "[cal] calibration started: 2 mag" and texts[-1] == "[cal] calibration done: mag"
    assert texts.count("[cal] Rotate vehicle around the detected orientation") == 6
    assert "[cal] down side calibration: progress <100>" in texts  # the form MAVSDK parses as progress
    offsets = np.array([f.ap.params.get(f"CAL_MAG0_{a}OFF") for a in "XYZ"])
    assert np.abs(offsets).max() < 0.005  # the simulated magnetometer has no hard-iron offset


def test_seeded_scale_errors_and_hard_iron_offset_are_found_and_taken_out(flight):
    """SIM_ACC_SCL_* / SIM_MAG_OFF_* (default: none) give the calibrations a scale error and an offset to find."""
    f = flight
    scale_err, mag_off = (0.98, 1.0, 1.03), (0.12, -0.05, 0.2)  # FRD; gauss
    for a, v in zip("XYZ", scale_err, strict=True):
        f.set_param(f"SIM_ACC_SCL_{a}", v)
    for a, v in zip("XYZ", mag_off, strict=True):
        f.set_param(f"SIM_MAG_OFF_{a}", v)
    assert calibrate(f, ACCEL)[-1] == "[cal] calibration done: accel"
    scales = np.array([f.ap.params.get(f"CAL_ACC0_{a}SCALE") for a in "XYZ"])
    assert np.abs(scales * np.array(scale_err) - 1.0).max() < 0.003, scales  # the inverse of the error
    assert calibrate(f, MAG)[-1] == "[cal] calibration done: mag"
    offsets = np.array([f.ap.params.get(f"CAL_MAG0_{a}OFF") for a in "XYZ"])
    assert np.abs(offsets - mag_off).max() < 0.005, offsets
    # the corrected field at rest is the site's field again (within the noise)
    field_frd_gauss = np.array(f.ap.vehicle.sensors.imu.mag_field_ned_t) * 1e4  # level, heading north: NED = FRD
    mags = []
    for _ in range(100):
        f.step()
        mags.append(frames.flu_to_frd(f.ap.latest.imu.mag_t) * 1e4)
    heading = f.world.truth.euler_rad[2]
    c, s = math.cos(heading), math.sin(heading)  # K0 yaw (counter-clockwise from north): FRD sees the field turned
    expected = np.array([c * field_frd_gauss[0] - s * field_frd_gauss[1], s * field_frd_gauss[0] + c * field_frd_gauss[1],
                         field_frd_gauss[2]])  # fmt: skip
    assert np.abs(np.mean(mags, axis=0) - expected).max() < 0.01, (np.mean(mags, axis=0), expected)


def test_calibration_cancel_puts_the_vehicle_back(flight):
    f = flight
    acks, _ = f.command(M.MAV_CMD_PREFLIGHT_CALIBRATION, *ACCEL)
    assert acks[0].result == M.MAV_RESULT_ACCEPTED
    f.run(5.0)
    assert f.world.bench.holding
    acks, texts = f.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)  # no arming while it calibrates (PX4)
    assert acks[0].result != M.MAV_RESULT_ACCEPTED and not f.ap.modes.armed
    acks, _ = f.command(M.MAV_CMD_PREFLIGHT_CALIBRATION, 0, 0, 0, 0, 0, 0, 0)
    assert acks[0].result == M.MAV_RESULT_ACCEPTED
    f.run(0.1)
    assert "[cal] calibration cancelled" in f.texts() and not f.ap.calibration.running
    f.run(1.5)
    assert not f.world.bench.holding
    assert f.ap.params.get("CAL_ACC0_XOFF") == 0.0  # nothing stored


def test_calibrations_refused_while_armed_and_others_unsupported(flight):
    f = flight
    acks, _ = f.command(M.MAV_CMD_PREFLIGHT_CALIBRATION, 0, 0, 1, 0, 0, 0, 0)  # ground pressure
    assert acks[0].result == M.MAV_RESULT_UNSUPPORTED
    acks, _ = f.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert acks[0].result == M.MAV_RESULT_ACCEPTED
    for params in (ACCEL, MAG, LEVEL):
        acks, _ = f.command(M.MAV_CMD_PREFLIGHT_CALIBRATION, *params)
        assert acks[0].result == M.MAV_RESULT_TEMPORARILY_REJECTED


def test_px4_accel_calibration_values_recover_offset_and_scale():
    g = 9.80665
    offs, scale = np.array([0.3, -0.2, 0.1]), np.array([1.02, 0.97, 1.01])
    axes = {"back": (1, 0, 0), "front": (-1, 0, 0), "left": (0, 1, 0), "right": (0, -1, 0), "up": (0, 0, 1),
            "down": (0, 0, -1)}  # fmt: skip
    means = {s: g * np.array(a) / scale + offs for s, a in axes.items()}  # raw = true / scale + offset
    o, s = accel_offsets_scales(means, g)
    assert np.allclose(o, offs) and np.allclose(s, scale)


def test_sphere_fit_finds_a_hard_iron_offset():
    rng = np.random.default_rng(1)
    d = rng.standard_normal((400, 3))
    pts = 0.5 * d / np.linalg.norm(d, axis=1)[:, None] + np.array([0.1, -0.05, 0.2])
    c, r = sphere_fit(pts)
    assert np.allclose(c, [0.1, -0.05, 0.2], atol=1e-9) and math.isclose(r, 0.5, rel_tol=1e-9)
