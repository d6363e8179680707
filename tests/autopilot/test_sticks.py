"""Every mode's stick behaviour, as PX4's, measured on a real in-process flight (issue 13 item 7).

Each test flies an `Autopilot` (plant, sensors, estimator, LQG) sans IO,
holds the sticks with RC_CHANNELS_OVERRIDE or MANUAL_CONTROL at 20 Hz of
simulated time, and measures the response in the vehicle's own telemetry
(ATTITUDE, LOCAL_POSITION_NED: NED, roll right / nose down / clockwise as
MAVLink has them).  Simulated time only.
"""

from __future__ import annotations

import dataclasses
import math

import pytest

from autopilot.flight.modes import Mode, Sticks
from autopilot.flight.sticks import HOLD_DEADBAND, climb_rate_m_s, range_tilt_max_rad, tilt_rad
from autopilot.autopilot import AutopilotOptions
from tests.autopilot.flight import VEHICLE, Flight, M, rc_override

PX4 = {"ALTCTL": (2, 0), "POSCTL": (3, 0), "MANUAL": (1, 0), "LOITER": (4, 3)}


def flying(vehicle, mode: str, position_sensor: bool = True) -> Flight:
    """Hovering in ``mode``: with the SITL's position sensor and barometer, or with the paper's sensors only."""
    f = Flight(vehicle, AutopilotOptions(position_sensor=position_sensor, barometer=position_sensor))
    f.take_off()
    f.run(2.0)  # the take-off's climb (MPC_Z_VEL_MAX_UP) settled
    if mode == "MANUAL":
        hold(f, rc_override(1500, 1500, 1500, 1500), 0.2)  # MANUAL needs the sticks first
    acks, texts = f.command(M.MAV_CMD_DO_SET_MODE, 129, *PX4[mode])
    assert acks[0].result == M.MAV_RESULT_ACCEPTED, texts
    return f


def hold(f: Flight, msg, seconds: float) -> list:
    """Send ``msg`` every 50 ms of simulated time for ``seconds``; the vehicle's messages meanwhile."""
    out = []
    for _ in range(int(round(seconds / 0.05))):
        f.send(msg)
        out += f.run(0.05)
    return out


def last(msgs, kind: str):
    return next(m for m in reversed(msgs) if m.get_type() == kind)


def test_the_mappings_are_px4s():
    from autopilot.flight.modes import ModeConfig

    c = ModeConfig()
    assert tilt_rad(Sticks(roll=1.0), c) == pytest.approx((c.manual_tilt_max_rad, 0.0))
    assert math.hypot(*tilt_rad(Sticks(roll=1.0, pitch=1.0), c)) == pytest.approx(c.manual_tilt_max_rad)
    assert climb_rate_m_s(Sticks(throttle=0.5 + HOLD_DEADBAND / 2 * 0.99), c) == 0.0  # inside MPC_HOLD_DZ
    assert climb_rate_m_s(Sticks(throttle=1.0), c) == pytest.approx(c.climb_speed_m_s)
    assert climb_rate_m_s(Sticks(throttle=0.0), c) == pytest.approx(-c.descent_speed_m_s)  # MPC_Z_VEL_MAX_DN
    narrow = dataclasses.replace(c, altitude_tilt_max_rad=math.radians(20.0))
    assert tilt_rad(Sticks(pitch=-1.0), narrow, altitude_hold=True) == pytest.approx((0.0, -math.radians(20.0)))
    assert tilt_rad(Sticks(pitch=-1.0), narrow) == pytest.approx((0.0, -c.manual_tilt_max_rad))  # MANUAL: not
    assert range_tilt_max_rad(math.radians(27.0)) == pytest.approx(math.radians(24.0))
    with pytest.raises(ValueError, match="beam_half_angle_rad"):
        range_tilt_max_rad(0.0)


@pytest.mark.parametrize("position_sensor", [False, True])
def test_altctl_roll_and_pitch_sticks_tilt_the_vehicle_and_the_altitude_is_held(vehicle, position_sensor):
    """Issue 13: full roll stick for 1.5 s in ALTCTL gave 0.0 deg (the sticks only climbed and yawed).

    With the paper's sensors full stick tilts to MPC_MAN_TILT_MAX or, when
    that is wider, to a margin inside the ultrasonic's beam: beyond it
    (30 deg against a 27 deg beam) the height went unmeasured, the vehicle
    sank 0.6 m in 1.5 s while the estimate held, and the ultrasonic failsafe
    landed it after 1 s.  With another height source (the position sensor's
    height) full stick is MPC_MAN_TILT_MAX, as PX4's.
    """
    f = flying(vehicle, "ALTCTL", position_sensor)
    z0 = float(f.world.truth.position_m[2])
    out = hold(f, rc_override(2000, 1500, 1500, 1500), 1.5)  # full right roll, throttle centred
    beam = vehicle.sensors.ultrasonic.beam_half_angle_rad
    manual = f.ap.modes.config.manual_tilt_max_rad
    tilt_max = math.degrees(manual if position_sensor else min(manual, range_tilt_max_rad(beam)))
    assert math.degrees(beam) < math.degrees(manual)  # the case in point: full stick is beyond the beam
    assert math.degrees(last(out, "ATTITUDE").roll) == pytest.approx(tilt_max, abs=2.0)
    lo, hi = f.altitude_range(f.ap.time_s - 1.5)
    assert max(abs(lo - z0), abs(hi - z0)) < 0.5  # the altitude is held while tilted
    assert last(out, "LOCAL_POSITION_NED").vy > 1.0 or not position_sensor  # and it moves east (right)
    out = hold(f, rc_override(1500, 1000, 1500, 1500), 1.5)  # full forward: nose down
    assert math.degrees(last(out, "ATTITUDE").pitch) == pytest.approx(-tilt_max, abs=3.0)
    out = hold(f, rc_override(1500, 1500, 1500, 1500), 1.5)  # centred: level again
    att = last(out, "ATTITUDE")
    assert abs(math.degrees(att.roll)) < 2.0 and abs(math.degrees(att.pitch)) < 2.0
    assert f.ap.modes.mode == Mode.ALTCTL
    assert not [t for t in f.texts() if "ultrasonic" in t.lower() or "altitude" in t.lower()]  # no height failsafe
    lo, hi = f.altitude_range(f.ap.time_s - 4.5)
    assert max(abs(lo - z0), abs(hi - z0)) < 0.5


def test_altctl_tilt_is_mpc_man_tilt_max_inside_the_beam(vehicle):
    """MPC_MAN_TILT_MAX narrower than the ultrasonic's beam is ALTCTL's full stick, as PX4's."""
    f = flying(vehicle, "ALTCTL", position_sensor=False)
    f.set_param("MPC_MAN_TILT_MAX", 15.0)
    out = hold(f, rc_override(1000, 1500, 1500, 1500), 1.5)  # full left roll
    assert math.degrees(last(out, "ATTITUDE").roll) == pytest.approx(-15.0, abs=1.5)
    assert tilt_rad(Sticks(roll=1.0), f.ap.modes.config)[0] == pytest.approx(math.radians(15.0))  # MANUAL's too


def test_altctl_throttle_is_climb_rate_with_a_deadband_and_yaw_stick_is_yaw_rate(vehicle):
    f = flying(vehicle, "ALTCTL", position_sensor=False)
    z0 = float(f.world.truth.position_m[2])
    hold(f, rc_override(1500, 1500, 1540, 1500), 2.0)  # within the deadband: hold
    assert abs(float(f.world.truth.position_m[2]) - z0) < 0.1
    out = hold(f, rc_override(1500, 1500, 2000, 1500), 1.0)  # full up: MPC_Z_VEL_MAX_UP (kept under the 6 m sonar)
    assert -last(out, "LOCAL_POSITION_NED").vz == pytest.approx(f.ap.modes.config.climb_speed_m_s, abs=0.3)
    out = hold(f, rc_override(1500, 1500, 1000, 1500), 1.5)  # full down: MPC_Z_VEL_MAX_DN
    assert 1.0 < last(out, "LOCAL_POSITION_NED").vz < f.ap.modes.config.descent_speed_m_s + 0.3  # down, bounded
    out = hold(f, rc_override(1500, 1500, 1500, 2000), 1.5)  # full right yaw: clockwise at MPC_MAN_Y_MAX
    rate = math.degrees(last(out, "ATTITUDE").yawspeed)
    assert rate == pytest.approx(math.degrees(f.ap.modes.config.manual_yaw_rate_max_rad_s), rel=0.15)


def test_manual_sticks_are_attitude_and_thrust_over_manual_control(vehicle):
    f = flying(vehicle, "MANUAL", position_sensor=False)
    # MANUAL_CONTROL: x pitch (+ forward), y roll (+ right), z thrust 0..1000 (500 hover), r yaw
    out = hold(f, M.MAVLink_manual_control_message(VEHICLE[0], 0, -1000, 500, 0, 0), 1.0)
    att = last(out, "ATTITUDE")
    tilt_max = math.degrees(f.ap.modes.config.manual_tilt_max_rad)
    assert math.degrees(att.roll) == pytest.approx(-tilt_max, abs=3.0)  # y -1000: full left
    assert f.ap.modes.mode == Mode.MANUAL
    z0 = float(f.world.truth.position_m[2])
    out = hold(f, M.MAVLink_manual_control_message(VEHICLE[0], 0, 0, 800, 0, 0), 0.6)  # more thrust: it climbs
    assert float(f.world.truth.position_m[2]) > z0 + 0.1 and last(out, "LOCAL_POSITION_NED").vz < -0.3


def test_posctl_sticks_are_horizontal_velocity(vehicle):
    f = flying(vehicle, "POSCTL")
    out = hold(f, rc_override(1500, 1000, 1500, 1500), 3.0)  # full forward
    pos = last(out, "LOCAL_POSITION_NED")
    assert pos.vx == pytest.approx(f.ap.modes.config.manual_speed_max_m_s, abs=0.5) and abs(pos.vy) < 0.5
    out = hold(f, rc_override(1500, 1500, 1500, 1500), 4.0)  # centred: it stops and holds
    pos = last(out, "LOCAL_POSITION_NED")
    assert math.hypot(pos.vx, pos.vy) < 0.2


def test_auto_modes_ignore_the_sticks(vehicle):
    """LOITER (PX4's COM_RC_OVERRIDE 0 for auto modes): full sticks neither tilt, move, climb nor change the mode."""
    f = flying(vehicle, "LOITER")
    p0 = f.world.truth.position_m.copy()
    out = hold(f, rc_override(2000, 1000, 2000, 2000), 2.0)
    att = last(out, "ATTITUDE")
    assert abs(math.degrees(att.roll)) < 2.0 and abs(math.degrees(att.pitch)) < 2.0
    assert float(abs(f.world.truth.position_m - p0).max()) < 0.2
    assert f.ap.modes.mode == Mode.LOITER
