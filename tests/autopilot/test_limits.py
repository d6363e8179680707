"""PX4's motion limits in every mode: MPC_TILTMAX_AIR, MPC_XY_VEL_MAX, MPC_Z_VEL_MAX_UP/DN, on the true state.

An offboard position step flown as given asked the LQR for 87 deg of tilt,
7.5 m/s across and 7 m/s up; :mod:`autopilot.control.limits` saturates the
position-to-velocity-to-attitude cascade inside its gain as PX4's position
controller does.  Sans IO, simulated time.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.control.interface import Setpoint
from autopilot.control.limits import FeedbackRatios, MotionLimits, limit_setpoint
from autopilot.control.lqr import LqrController
from autopilot.flight.modes import Mode
from autopilot.autopilot import AutopilotOptions
from sim.rotations import quat_to_euler
from tests.autopilot.flight import VEHICLE, Flight, M

TILT_MARGIN_DEG = 3.0


def offboard_position(f: Flight, north: float, east: float, down: float) -> None:
    mask = 0b0000_1111_1111_1000  # position only (MAVSDK's set_position_ned, yaw aside)
    f.send(M.MAVLink_set_position_target_local_ned_message(0, *VEHICLE, M.MAV_FRAME_LOCAL_NED, mask, north, east,
                                                           down, 0, 0, 0, 0, 0, 0, 0, 0))  # fmt: skip


def tilt_deg(f: Flight) -> float:
    roll, pitch, _ = quat_to_euler(f.world.truth.quaternion)
    return math.degrees(math.acos(math.cos(roll) * math.cos(pitch)))


def test_the_limits_are_px4s_defaults(vehicle):
    f = Flight(vehicle, AutopilotOptions(position_sensor=True))
    g = f.ap.params.get
    assert (g("MPC_TILTMAX_AIR"), g("MPC_XY_VEL_MAX"), g("MPC_Z_VEL_MAX_UP"), g("MPC_Z_VEL_MAX_DN")) == (
        pytest.approx(45.0), 12.0, 3.0, 1.5)  # fmt: skip
    assert (g("GF_MAX_HOR_DIST"), g("GF_MAX_VER_DIST")) == (0.0, 0.0)  # PX4: the geofence is off


_STEP_FLIGHTS: dict = {}


def offboard_steps(vehicle) -> tuple[float, float, float]:
    """The worst tilt (deg), horizontal speed and climb (m/s) of three 10 m offboard steps (flown once)."""
    if id(vehicle) in _STEP_FLIGHTS:
        return _STEP_FLIGHTS[id(vehicle)]
    f = Flight(vehicle, AutopilotOptions(position_sensor=True))
    f.take_off()
    origin = f.ap.protocol.origin_m
    n0, e0, d0 = (float(c) for c in (f.world.truth.position_m - origin) * np.array([1, -1, -1]))
    for _ in range(10):  # the stream first (as MAVSDK's offboard.start needs), then the mode
        offboard_position(f, n0, e0, d0)
        f.run(0.05)
    acks, texts = f.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6)
    assert acks[0].result == M.MAV_RESULT_ACCEPTED, texts
    worst_tilt = worst_vxy = worst_up = 0.0
    for target in ((n0 + 10.0, e0, d0 - 10.0), (n0 + 10.0, e0 + 10.0, d0), (n0, e0, d0)):
        for _ in range(int(12.0 / 0.05)):
            offboard_position(f, *target)
            for _ in range(int(0.05 * f.ap.rate_hz)):
                f.step()
                v = f.world.truth.velocity_m_s
                worst_tilt = max(worst_tilt, tilt_deg(f))
                worst_vxy = max(worst_vxy, float(np.hypot(v[0], v[1])))
                worst_up = max(worst_up, float(v[2]))
        assert f.ap.modes.mode == Mode.OFFBOARD
        here = (f.world.truth.position_m - origin) * np.array([1, -1, -1])
        assert np.linalg.norm(here - np.array(target)) < 0.5  # it got there
    _STEP_FLIGHTS[id(vehicle)] = worst_tilt, worst_vxy, worst_up
    return worst_tilt, worst_vxy, worst_up


def test_an_offboard_10_m_step_keeps_tilt_and_speed_within_px4s_limits(vehicle):
    worst_tilt, worst_vxy, _ = offboard_steps(vehicle)
    assert worst_tilt <= 45.0 + TILT_MARGIN_DEG  # MPC_TILTMAX_AIR, PX4's default
    assert worst_vxy <= 12.0  # MPC_XY_VEL_MAX


def test_an_offboard_10_m_step_keeps_the_climb_within_px4s_limit(vehicle):
    """Predicting with the measured thrust (the default filter): predicting with the commanded one, the step's
    saturated thrust led the estimate ahead of the truth while the motors spun up (test_accel_thrust)."""
    assert offboard_steps(vehicle)[2] <= 3.0 * 1.1  # MPC_Z_VEL_MAX_UP, PX4's default


def test_limits_leave_a_setpoint_alone_until_they_act():
    ratios = FeedbackRatios.from_gain(LqrController(_vehicle()).gain("position"))
    lim = MotionLimits()
    x = np.zeros(12)
    x[2] = 2.0
    near = Setpoint(mode="position", position_m=(0.5, 0.0, 2.2))
    assert limit_setpoint(near, x, lim, ratios) is near
    far = limit_setpoint(Setpoint(mode="position", position_m=(100.0, 0.0, 50.0)), x, lim, ratios)
    assert far.position_m == (0.0, 0.0, 2.0)  # velocity form: the command saturated
    vxy = math.hypot(*far.velocity_m_s[:2])
    assert vxy == pytest.approx(lim.tilt_max_rad / ratios.xy_velocity_to_tilt_rad_s_m)  # the tilt limit first
    assert far.velocity_m_s[2] == pytest.approx(lim.climb_max_m_s)
    down = limit_setpoint(Setpoint(mode="altitude", position_m=(0.0, 0.0, -40.0)), x, lim, ratios)
    assert down.velocity_m_s[2] == pytest.approx(-lim.descent_max_m_s)
    steep = limit_setpoint(Setpoint(mode="attitude", roll_rad=math.radians(80), pitch_rad=0.0), x, lim, ratios)
    assert math.degrees(steep.roll_rad) == pytest.approx(45.0)
    with pytest.raises(ValueError, match="tilt_max_rad"):
        MotionLimits(tilt_max_rad=math.radians(90))


def _vehicle():
    from sim.params import load_vehicle

    return load_vehicle("default")
