"""The position sensor reports as a GPS: GPS_RAW_INT, SYS_STATUS's GPS bit, and the position estimate's validity.

MAVSDK's ``health.is_global_position_ok`` (and ``is_local_position_ok``) is
the GPS bit of SYS_STATUS present and healthy; its ``gps_info``/``raw_gps``
come from GPS_RAW_INT.  Sans IO, simulated time (`tests.autopilot.flight`).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.flight.failsafes import Failsafe
from autopilot.flight.modes import LandedState, Mode
from autopilot.autopilot import AutopilotOptions
from sim import frames
from tests.autopilot.flight import Flight, M

GPS = M.MAV_SYS_STATUS_SENSOR_GPS


def gps_ok(f: Flight) -> bool:
    """MAVSDK's rule for ``is_global_position_ok``: the GPS bit present and healthy."""
    s = f.last("SYS_STATUS")
    return bool(s.onboard_control_sensors_present & GPS and s.onboard_control_sensors_health & GPS)


def test_the_position_sensor_reports_a_3d_fix_at_its_reading_through_the_home_point(vehicle):
    f = Flight(vehicle, AutopilotOptions(position_sensor=True))
    fixes = {}
    for _ in range(int(2.5 * f.ap.rate_hz)):
        f.step()
        if f.ap.latest.fix is not None:
            fixes[round(f.ap.latest.fix.time_s * 1e6)] = f.ap.latest.fix
    assert gps_ok(f) and f.last("SYS_STATUS").onboard_control_sensors_enabled & GPS
    raw = f.last("GPS_RAW_INT")
    pos = vehicle.sensors.position
    assert raw.fix_type == M.GPS_FIX_TYPE_3D_FIX and raw.satellites_visible == pos.satellites
    assert (raw.eph, raw.epv) == (round(pos.hdop * 100), round(pos.vdop * 100))
    assert (raw.h_acc, raw.v_acc) == (round(pos.noise_m * 1000), round(pos.vertical_noise_m * 1000))
    # lat/lon/alt: the sensor's own fix (not the estimate), converted through sim.frames with --home
    fix = fixes[raw.time_usec]
    origin = f.ap.protocol.origin_m
    n, e, d = frames.zup_to_ned(np.asarray(fix.position_m) - origin)
    lat, lon, alt = frames.ned_to_geodetic(n, e, d, *f.ap.options.home)
    assert raw.lat == pytest.approx(lat * 1e7, abs=1) and raw.lon == pytest.approx(lon * 1e7, abs=1)
    assert raw.alt == pytest.approx(alt * 1000, abs=1)
    assert abs(raw.alt / 1000 - f.ap.options.home[2]) < 0.5  # resting at home: the fix is home's altitude
    assert any(m.get_type() == "GLOBAL_POSITION_INT" for m in f.log)


def test_without_a_position_sensor_there_is_no_gps(vehicle):
    f = Flight(vehicle, AutopilotOptions(position_sensor=False))
    f.run(2.5)
    assert not f.last("SYS_STATUS").onboard_control_sensors_present & GPS
    assert not any(m.get_type() == "GPS_RAW_INT" for m in f.log)


def test_a_failed_gps_clears_its_health_says_no_fix_and_arming_in_position_mode_is_refused(vehicle):
    f = Flight(vehicle, AutopilotOptions(position_sensor=True))
    f.run(2.5)
    assert gps_ok(f) and f.ap.modes.mode == Mode.POSCTL
    f.set_param("SIM_GPS_FAIL", 1)
    f.run(1.2)
    assert not gps_ok(f) and f.last("GPS_RAW_INT").fix_type == M.GPS_FIX_TYPE_NO_FIX
    assert f.last("GPS_RAW_INT").satellites_visible == 0
    assert any("Fault injection: SIM_GPS_FAIL = 1" in t for t in f.texts())
    acks, texts = f.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert acks[0].result == M.MAV_RESULT_DENIED and not f.ap.modes.armed
    assert any("Arming denied: POSCTL needs a valid position estimate" in t for t in texts)
    f.set_param("SIM_GPS_FAIL", 0)
    f.run(1.0)
    assert gps_ok(f) and f.last("GPS_RAW_INT").fix_type == M.GPS_FIX_TYPE_3D_FIX
    acks, texts = f.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert acks[0].result == M.MAV_RESULT_ACCEPTED, texts


def test_gps_lost_in_hold_falls_back_to_land_level_as_px4s_descend_instead_of_chasing_a_drifting_estimate(vehicle):
    # PX4's mode fallback: Hold cannot run without a position, nor can Return or Land, so the vehicle Descends
    # (reported as AUTO.LAND): level, no horizontal control, down at the landing speed, then lands and disarms
    f = Flight(vehicle, AutopilotOptions(position_sensor=True))
    f.take_off()
    assert f.ap.modes.mode == Mode.LOITER
    z0 = float(f.world.truth.position_m[2])
    f.set_param("SIM_GPS_FAIL", 1)
    f.run(1.5)
    assert not f.ap.health.position_valid() and not gps_ok(f)
    assert f.ap.modes.mode == Mode.LAND and Failsafe.POSITION in f.ap.failsafes.active
    assert any("Failsafe: no position estimate in LOITER: landing" in t for t in f.texts())
    assert f.last("SYS_STATUS").errors_count1 & Failsafe.POSITION
    t0 = f.ap.time_s
    f.run(3.0)
    assert float(f.world.truth.position_m[2]) < z0 - 0.5  # descending, not holding the altitude
    # level on an attitude estimate ~1 deg off (the IMU fusion's accuracy, DEFAULT_ATTITUDE_NOISE_RAD) drifts at
    # g sin(1 deg) for the 4.5 s: at most ~0.8 m/s; chasing the drifting estimate flies off faster
    assert np.linalg.norm(f.world.truth.velocity_m_s[:2]) < 9.81 * math.sin(math.radians(1.0)) * 4.5
    f.run_until(lambda: not f.ap.modes.armed, 20, "landed and disarmed without a position")
    assert f.ap.time_s - t0 < 20 and f.ap.modes.landed_state == LandedState.ON_GROUND


def test_gps_lost_in_position_mode_keeps_the_altitude_level_and_is_no_failsafe(vehicle):
    # a manual mode flies on (PX4's COM_POSCTL_NAVL 0: POSCTL falls back to altitude control); only the
    # automatic modes that need a position fall back to a descent
    f = Flight(vehicle, AutopilotOptions(position_sensor=True))
    f.take_off()
    assert f.ap.modes.set_mode(Mode.POSCTL).ok and f.ap.modes.mode == Mode.POSCTL
    f.run(1.0)
    z0 = float(f.world.truth.position_m[2])
    f.set_param("SIM_GPS_FAIL", 1)
    f.run(1.5)
    assert not f.ap.health.position_valid()
    t0 = f.ap.time_s
    f.run(5.0)
    assert f.ap.modes.mode == Mode.POSCTL and Failsafe.POSITION not in f.ap.failsafes.active
    lo, hi = f.altitude_range(t0)
    assert max(abs(lo - z0), abs(hi - z0)) < 0.2
    assert np.linalg.norm(f.world.truth.velocity_m_s[:2]) < 9.81 * math.sin(math.radians(1.0)) * 6.5
