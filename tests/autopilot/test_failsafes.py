"""Every failsafe in flight, sans IO: the condition, the STATUSTEXT, the action flown, SYS_STATUS and telemetry.

Each test flies a real `Autopilot` (plant, sensors, estimator, LQG) from a
pymavlink ground station over MAVLink bytes (`tests.autopilot.flight`), makes
a failsafe happen the way it would in the field (the link goes quiet, a
sensor fails through a ``SIM_*`` fault parameter, the charge runs low, the
fence is crossed) and checks what the vehicle does about it.  Simulated time
only: about 0.5 s of wall time per flight.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from autopilot.flight.failsafes import (Failsafe, FailsafeConfig, FailsafeInputs, FailsafeMonitor,
                                 estimator_judged_counts)
from autopilot.flight.modes import LandedState, Mode
from autopilot.autopilot import AutopilotOptions
from autopilot.sitl.simulated_vehicle import SimulatorOptions
from tests.autopilot.flight import VEHICLE, Flight, M, ground_mav, rc_override


def flying(vehicle, position_sensor: bool = True, barometer: bool = True, **kw) -> Flight:
    f = Flight(vehicle, AutopilotOptions(position_sensor=position_sensor, barometer=barometer), **kw)
    f.take_off()
    return f


def sys_status_flags(f: Flight) -> int:
    return f.last("SYS_STATUS").errors_count1


def health(f: Flight) -> int:
    return f.last("SYS_STATUS").onboard_control_sensors_health


def landed_and_disarmed(f: Flight) -> bool:
    return not f.ap.modes.armed and f.ap.modes.landed_state == LandedState.ON_GROUND


def has_text(f: Flight, *words: str) -> bool:
    return any(all(w in t for w in words) for t in f.texts())


# ---------------------------------------------------------------------- GCS link
def test_gcs_heartbeat_loss_holds_then_returns_and_lands(vehicle):
    f = flying(vehicle)
    f.set_param("COM_DL_LOSS_T", 2.0)
    f.set_param("COM_FAIL_ACT_T", 2.0)
    f.heartbeat = False
    f.run_until(lambda: f.ap.modes.mode == Mode.LOITER and Failsafe.GCS_LINK in f.ap.failsafes.active, 4, "hold")
    assert f.ap.time_s - f.last_sent_s == pytest.approx(2.0, abs=0.01)  # COM_DL_LOSS_T after its last message
    assert has_text(f, "GCS link lost", "holding, then return")
    f.run(1.1)
    assert sys_status_flags(f) & Failsafe.GCS_LINK
    assert f.last("HEARTBEAT").system_status == M.MAV_STATE_CRITICAL
    assert f.named("fs_flags") == Failsafe.GCS_LINK
    f.run_until(lambda: f.ap.modes.mode == Mode.RTL, 3, "return after COM_FAIL_ACT_T")
    assert has_text(f, "GCS link still lost: return")
    f.run_until(lambda: landed_and_disarmed(f), 40, "RTL lands and disarms")
    assert np.hypot(*f.world.truth.position_m[:2]) < 0.6  # at home


def test_gcs_loss_without_position_sensor_lands_and_regained_link_is_announced(vehicle):
    f = flying(vehicle, position_sensor=False)
    f.set_param("COM_DL_LOSS_T", 2.0)
    f.set_param("COM_FAIL_ACT_T", 1.0)
    f.heartbeat = False
    f.run_until(lambda: f.ap.modes.mode == Mode.LAND, 6, "land")
    assert has_text(f, "no position sensor to return with, landing")
    f.heartbeat = True
    f.run(1.5)
    assert has_text(f, "GCS link regained")
    assert f.ap.modes.mode == Mode.LAND  # the operator decides what next
    assert Failsafe.GCS_LINK not in f.ap.failsafes.active


def test_no_gcs_ever_heard_means_no_gcs_failsafe(vehicle):
    f = Flight(vehicle, AutopilotOptions(position_sensor=True), heartbeat=False)
    f.ap.params.set("COM_DL_LOSS_T", 1.0)
    f.take_off()
    f.run(6.0)
    assert f.ap.modes.mode == Mode.LOITER and f.ap.modes.flying
    assert not f.ap.failsafes.active


def test_gcs_loss_on_the_ground_disarms(vehicle):
    f = Flight(vehicle)
    f.ap.params.set("COM_DL_LOSS_T", 1.0)
    f.ap.params.set("COM_DISARM_PRFLT", 0.0)  # not the pre-flight auto-disarm
    f.run(2.1)
    acks, _ = f.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert acks[0].result == M.MAV_RESULT_ACCEPTED
    f.heartbeat = False
    f.run_until(lambda: not f.ap.modes.armed, 4, "disarm on the ground")
    assert has_text(f, "GCS link lost", "on the ground: disarming")


def test_radio_blackout_fault_triggers_the_gcs_failsafe(vehicle):
    """SIM_LINK_BLK: nothing in or out; the GCS heartbeats do not arrive, the vehicle holds, the link comes back."""
    f = flying(vehicle)
    f.set_param("COM_DL_LOSS_T", 1.5)
    f.set_param("NAV_DLL_ACT", 1)  # hold only
    f.set_param("SIM_LINK_BLK", 4.0)
    during = f.run(3.9)
    assert during == [] and f.ap.blackout_dropped > 0
    assert f.ap.modes.mode == Mode.LOITER and Failsafe.GCS_LINK in f.ap.failsafes.active
    f.run(1.5)
    assert f.ap.params.get("SIM_LINK_BLK") == 0.0
    # what was said during the blackout was lost with it; the failsafe shows in its counter and the texts after
    assert f.ap.failsafes.triggered["GCS_LINK"] == 1 and not has_text(f, "GCS link lost")
    assert has_text(f, "SIM_LINK_BLK = 0") and has_text(f, "GCS link regained")
    assert f.ap.modes.mode == Mode.LOITER and f.ap.modes.flying


# ---------------------------------------------------------------------- offboard and RC
@pytest.mark.parametrize("action, mode", [(5, Mode.LOITER), (4, Mode.LAND)])
def test_offboard_stream_loss_holds_by_default_or_lands_per_com_obl_rc_act(vehicle, action, mode):
    f = flying(vehicle)
    f.set_param("COM_OBL_RC_ACT", action)
    target = M.MAVLink_set_position_target_local_ned_message(0, *VEHICLE, M.MAV_FRAME_LOCAL_NED, 0b110111111000,
                                                             0.0, 0.0, -2.5, 0, 0, 0, 0, 0, 0, 0, 0)  # fmt: skip
    f.send(target)
    acks, _ = f.command(M.MAV_CMD_DO_SET_MODE, 129, 6, 0)
    assert acks[0].result == M.MAV_RESULT_ACCEPTED
    for _ in range(10):
        f.send(target)
        f.run(0.1)
    f.run_until(lambda: f.ap.modes.mode != Mode.OFFBOARD, 1.0, "offboard lost")
    assert f.ap.modes.mode == mode
    assert has_text(f, "Offboard setpoints lost")
    f.run(0.6)
    assert sys_status_flags(f) & Failsafe.OFFBOARD


def test_rc_override_timeout_releases_the_sticks_and_holds_altitude(vehicle):
    f = flying(vehicle, position_sensor=False)  # ALTCTL after takeoff? the mode is LOITER: fly ALTCTL on sticks
    acks, _ = f.command(M.MAV_CMD_DO_SET_MODE, 129, 2, 0)  # ALTCTL
    assert acks[0].result == M.MAV_RESULT_ACCEPTED
    for _ in range(20):  # sticks centred, a little right roll stick
        f.run(0.05)
        f.send(rc_override(1550, 1500, 1500, 1500))
    assert f.ap.modes.sticks_active
    z0 = float(f.world.truth.position_m[2])
    t_last = f.ap.time_s
    f.run_until(lambda: not f.ap.modes.sticks_active, 1.0, "sticks released")
    assert f.ap.time_s - t_last == pytest.approx(f.ap.params.get("COM_RC_LOSS_T"), abs=0.01)
    assert has_text(f, "RC override lost", "sticks released, altitude held")
    f.run(4.0)
    lo, hi = f.altitude_range(t_last)
    assert max(abs(lo - z0), abs(hi - z0)) < 0.15
    assert f.ap.modes.mode == Mode.ALTCTL
    assert sys_status_flags(f) & Failsafe.RC
    assert f.last("SYS_STATUS").onboard_control_sensors_present & M.MAV_SYS_STATUS_SENSOR_RC_RECEIVER
    assert not health(f) & M.MAV_SYS_STATUS_SENSOR_RC_RECEIVER
    for _ in range(12):
        f.send(rc_override(1500, 1500, 1500, 1500))
        f.run(0.05)
    assert not f.ap.failsafes.active & Failsafe.RC
    assert health(f) & M.MAV_SYS_STATUS_SENSOR_RC_RECEIVER


# ---------------------------------------------------------------------- battery
def low_charge_vehicle(vehicle, soc: float):
    return vehicle.replace(battery=dataclasses.replace(vehicle.battery, initial_soc=soc))


def test_critical_battery_holds_then_returns_and_lands(vehicle):
    f = flying(low_charge_vehicle(vehicle, 0.3))
    f.set_param("COM_FAIL_ACT_T", 1.0)
    f.set_param("BAT_CRIT_THR", 0.35)  # the charge is now below the critical level
    f.run(0.2)
    assert f.ap.modes.mode == Mode.LOITER and has_text(f, "battery critical", "holding, then return")
    f.run_until(lambda: f.ap.modes.mode == Mode.RTL, 1.5, "return")
    f.run(0.6)
    assert sys_status_flags(f) & Failsafe.BATTERY_CRITICAL
    assert not health(f) & M.MAV_SYS_STATUS_SENSOR_BATTERY
    f.run_until(lambda: landed_and_disarmed(f), 40, "RTL lands")


def test_emergency_battery_lands_at_once_and_battery_warning_on_the_ground(vehicle):
    f = flying(low_charge_vehicle(vehicle, 0.3))
    f.set_param("BAT_EMERGEN_THR", 0.35)
    f.run(0.1)
    assert f.ap.modes.mode == Mode.LAND and has_text(f, "battery emergency", "landing")
    f.run_until(lambda: landed_and_disarmed(f), 15, "landed")
    g = Flight(low_charge_vehicle(vehicle, 0.3))
    g.ap.params.set("BAT_LOW_THR", 0.4)
    g.run(2.2)
    assert has_text(g, "battery low (30%)")
    acks, texts = g.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert acks[0].result == M.MAV_RESULT_DENIED and any("battery low" in t for t in texts)


def test_battery_action_zero_only_warns(vehicle):
    f = flying(low_charge_vehicle(vehicle, 0.3))
    f.set_param("COM_LOW_BAT_ACT", 0)
    f.set_param("BAT_CRIT_THR", 0.35)
    f.run(3.0)
    assert f.ap.modes.mode == Mode.LOITER and has_text(f, "battery critical")
    assert Failsafe.BATTERY_CRITICAL in f.ap.failsafes.active


# ---------------------------------------------------------------------- sensors and estimator
def test_ultrasonic_loss_predicts_for_a_bounded_time_then_lands(vehicle):
    f = flying(vehicle, position_sensor=False, barometer=False)  # the paper's sensors: no other altitude source
    f.run(3.0)  # settled after the 3 m/s climb's stop
    z0 = float(f.world.truth.position_m[2])
    failed_at = f.ap.time_s
    f.set_param("SIM_SONAR_FAIL", 1)
    f.run_until(lambda: f.ap.modes.mode == Mode.LAND, 1.5, "land on ultrasonic loss")
    assert f.ap.time_s - failed_at == pytest.approx(f.ap.params.get("QP_SONAR_LOSS_T"), abs=0.1)
    lo, hi = f.altitude_range(failed_at)
    assert max(abs(lo - z0), abs(hi - z0)) < 0.1  # the prediction held the altitude meanwhile
    assert has_text(f, "Fault injection: SIM_SONAR_FAIL = 1")
    assert has_text(f, "no ultrasonic ranging", "altitude from the prediction", "landing")
    f.run(0.6)
    assert sys_status_flags(f) & Failsafe.ULTRASONIC
    assert not health(f) & M.MAV_SYS_STATUS_SENSOR_LASER_POSITION
    f.run_until(lambda: landed_and_disarmed(f), 20, "landed on the prediction")
    assert not has_text(f, "Ultrasonic sensor back")  # it is not back


@pytest.mark.xfail(strict=True, reason="with PX4's tilt limits the vehicle no longer tumbles: it flies 30-50 deg tilted "
                   "on an attitude estimate that agrees with the biased IMU; only the GPS innovations show it, and "
                   "they are not judged yet (the hover-model prediction refuses 95 % of them in sound hard flight)")
def test_estimator_divergence_after_a_gyro_bias_step_lands(vehicle):
    f = flying(vehicle, barometer=False)
    before = f.world.sensors.imu.gyro_bias_rad_s
    f.set_param("SIM_GYR_BIAS_X", 0.3)  # 17 deg/s: the IMU's fusion and the filter part ways
    assert f.world.sensors.imu.gyro_bias_rad_s - before == pytest.approx([0.3, 0.0, 0.0])  # FRD x = FLU x
    f.run_until(lambda: Failsafe.ESTIMATOR in f.ap.failsafes.active, 10, "estimator failsafe")
    assert f.ap.modes.mode == Mode.LAND
    assert has_text(f, "estimator innovations out of bounds (position:", "landing")  # the IMU agrees with itself
    f.run(0.6)
    assert sys_status_flags(f) & Failsafe.ESTIMATOR and not health(f) & M.MAV_SYS_STATUS_AHRS
    f.run_until(lambda: landed_and_disarmed(f), 20, "landed")


def feed_counts(monitor, t0: float, seconds: float, per_s: dict[str, tuple[int, int]], dt_s: float = 0.102,
                since_s: float = 0.0) -> None:
    """Feed ``monitor`` estimator counts growing by ``per_s[name] = (refused, judged)`` a second from ``t0``.

    One input per ``dt_s`` (the vehicle samples the counters every 0.1 s plus a
    control period), from ``since_s`` to ``seconds`` after ``t0``.
    """
    for k in range(math.ceil(since_s / dt_s), int(seconds / dt_s) + 1):
        t = t0 + k * dt_s
        counts = tuple((name, round(r * (t - t0)), round(n * (t - t0))) for name, (r, n) in per_s.items())
        monitor.update(FailsafeInputs(time_s=t, link_time_s=t, ultrasonic_valid_s=t, estimator_counts=counts))


def test_estimator_failsafe_pools_imu_with_ultrasonic_and_does_not_judge_the_aiding_groups_yet(vehicle):
    f = flying(vehicle)
    t0 = f.ap.time_s
    # the paper's sensors, as before: every ultrasonic reading refused is 20 of 120 readings, no verdict
    quiet = FailsafeMonitor(FailsafeConfig(), f.ap.modes)
    feed_counts(quiet, t0, 3.0, {"IMU and ultrasonic": (20, 120)})
    assert Failsafe.ESTIMATOR not in quiet.active and f.ap.modes.mode == Mode.LOITER
    # the position sensor refused at 18 of its 20 readings a second while the IMU passes: not judged (see the xfail)
    m = FailsafeMonitor(FailsafeConfig(), f.ap.modes)
    feed_counts(m, t0, 3.5, {"IMU and ultrasonic": (5, 120), "position": (18, 20)})
    assert Failsafe.ESTIMATOR not in m.active and f.ap.modes.mode == Mode.LOITER


def test_estimator_failsafe_window_holds_with_samples_a_control_period_late(vehicle):
    # samples 0.102 s apart used to leave a window of 0.92 s, short of the 0.95 s a verdict needed: never a verdict
    f = flying(vehicle)
    m = FailsafeMonitor(FailsafeConfig(), f.ap.modes)
    feed_counts(m, f.ap.time_s, 1.5, {"IMU and ultrasonic": (70, 120)})
    assert Failsafe.ESTIMATOR in m.active and f.ap.modes.mode == Mode.LAND
    assert estimator_judged_counts(f.ap.onboard.estimator.counters)[0][0] == "IMU and ultrasonic"


def test_non_finite_estimate_lands_at_once(vehicle):
    f = flying(vehicle)
    f.ap.failsafes.update(f.ap.health.failsafe_inputs(np.full(12, math.nan), None, None))
    f.step()
    assert f.ap.modes.mode == Mode.LAND and has_text(f, "state estimate not finite")


def test_sdre_solve_failure_flies_on_the_fallback_and_says_so(vehicle):
    f = flying(vehicle)
    f.set_param("QP_CTRL", 1)
    f.run(1.0)
    sdre = f.ap.onboard.controller
    assert f.ap.onboard.controller_name == "sdre"

    def broken(a, b, q, r):
        raise np.linalg.LinAlgError("injected")

    sdre.care_solver = broken
    z0 = float(f.world.truth.position_m[2])
    t0 = f.ap.time_s
    f.run(2.0)
    assert has_text(f, "SDRE solve failed, flying on the last good gain (care_failed)")
    assert Failsafe.CONTROLLER in f.ap.failsafes.active
    assert sys_status_flags(f) & Failsafe.CONTROLLER
    assert not health(f) & M.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    assert f.named("ctrl_fb") > 500  # every sample of the last second
    lo, hi = f.altitude_range(t0)
    assert max(abs(lo - z0), abs(hi - z0)) < 0.1 and f.ap.modes.mode == Mode.LOITER
    sdre.care_solver = None
    f.run(1.5)
    assert has_text(f, "SDRE solving again") and Failsafe.CONTROLLER not in f.ap.failsafes.active


# ---------------------------------------------------------------------- geofence
def test_horizontal_geofence_breach_returns_home(vehicle):
    f = flying(vehicle)
    acks, _ = f.command(M.MAV_CMD_DO_REPOSITION, -1, 0, 0, math.nan, 47.397742 + 3.0 / 111_195, 8.545594, math.nan)
    assert acks[0].result == M.MAV_RESULT_ACCEPTED
    f.run(5.0)
    assert f.world.truth.position_m[0] > 2.5
    f.set_param("GF_MAX_HOR_DIST", 2.0)  # now outside
    f.run(0.1)
    assert f.ap.modes.mode == Mode.RTL and has_text(f, "geofence breached (beyond its radius): returning")
    f.run(0.6)
    assert sys_status_flags(f) & Failsafe.GEOFENCE and not health(f) & M.MAV_SYS_STATUS_GEOFENCE
    f.run_until(lambda: Failsafe.GEOFENCE not in f.ap.failsafes.active, 10, "back inside")
    assert has_text(f, "Back inside the geofence")
    f.run_until(lambda: landed_and_disarmed(f), 30, "landed at home")
    assert np.hypot(*f.world.truth.position_m[:2]) < 0.6


def test_vertical_geofence_breach_returns_below_the_ceiling(vehicle):
    f = flying(vehicle)
    f.set_param("GF_MAX_VER_DIST", 1.5)  # hovering at 2.5 m: above the ceiling
    f.run(0.1)
    assert f.ap.modes.mode == Mode.RTL and has_text(f, "geofence breached (above its ceiling)")
    f.run(8.0)
    assert f.world.truth.position_m[2] < 1.5  # RTL's return altitude is kept under the ceiling
    f.run_until(lambda: landed_and_disarmed(f), 30, "landed")


# ---------------------------------------------------------------------- faults that the controller absorbs
def test_motor_losing_thrust_is_absorbed_and_the_stuck_accelerometer_repeats(vehicle):
    f = flying(vehicle)
    z0 = float(f.world.truth.position_m[2])
    f.set_param("SIM_ENGINE_MUL", 0.7)
    f.set_param("SIM_ENGINE_FAIL", 1)  # motor 1 gives 70 % of its thrust
    assert list(f.world.motor_thrust_fraction) == pytest.approx([0.7, 1, 1, 1])
    t0 = f.ap.time_s
    f.run(4.0)
    lo, hi = f.altitude_range(t0)
    assert max(abs(lo - z0), abs(hi - z0)) < 0.3 and f.ap.modes.mode == Mode.LOITER
    cmd = f.ap.rotor_cmd_rad_s
    assert cmd[0] > 1.1 * np.mean(cmd[1:])  # the integrator asks motor 1 for more
    f.set_param("SIM_ACC_STUCK", 1)
    f.run(0.1)
    a1 = f.ap.latest.imu.accel_m_s2.copy()
    f.run(0.3)
    assert np.array_equal(a1, f.ap.latest.imu.accel_m_s2)
    f.set_param("SIM_ACC_STUCK", 0)
    f.run(0.1)
    assert not np.array_equal(a1, f.ap.latest.imu.accel_m_s2)


def test_scheduled_faults_fire_at_their_simulated_time(vehicle):
    f = Flight(vehicle, AutopilotOptions(position_sensor=False, barometer=False),
               simulator=SimulatorOptions(faults=((9.0, "SIM_SONAR_FAIL", 1.0),)))  # fmt: skip
    f.take_off()
    assert f.ap.time_s < 9.0 and f.ap.params.get("SIM_SONAR_FAIL") == 0
    f.run_until(lambda: f.ap.params.get("SIM_SONAR_FAIL") == 1, 5, "scheduled fault")
    assert f.ap.time_s == pytest.approx(9.0, abs=0.01)
    f.run_until(lambda: f.ap.modes.mode == Mode.LAND, 2, "ultrasonic failsafe")
    with pytest.raises(ValueError, match="SIM_NOPE"):
        Flight(vehicle, AutopilotOptions(), simulator=SimulatorOptions(faults=((1.0, "SIM_NOPE", 1.0),)))


def test_failsafe_never_steps_down_from_a_safer_mode(vehicle):
    f = flying(vehicle)
    acks, _ = f.command(M.MAV_CMD_NAV_LAND)
    assert acks[0].result == M.MAV_RESULT_ACCEPTED
    f.set_param("GF_MAX_VER_DIST", 1.0)  # breach while landing: return would be a step down from LAND
    f.run(0.2)
    assert f.ap.modes.mode == Mode.LAND and Failsafe.GEOFENCE in f.ap.failsafes.active


def test_a_command_from_the_gcs_regains_a_lost_link_and_arming_stays_armed(vehicle):
    """Issue 13: a new client's first command (no HEARTBEAT yet) after the link counted as lost.

    Before, the arm was accepted and the GCS-link failsafe disarmed the vehicle
    in the next sample ("on the ground: disarming"); now any message from
    MAV_GCS_SYSID is link activity, as ArduPilot counts traffic from its GCS.
    """
    f = Flight(vehicle)
    f.ap.params.set("COM_DL_LOSS_T", 1.0)
    f.ap.params.set("COM_DISARM_PRFLT", 0.0)  # not the pre-flight auto-disarm
    f.run(2.2)
    f.heartbeat = False
    f.run(1.5)  # lost, on the ground, disarmed: nothing to do
    assert f.ap.failsafes.gcs_link_lost(f.ap.time_s, f.ap.protocol.gcs_last_link_s)
    assert not f.ap.failsafes.active & Failsafe.GCS_LINK
    acks, texts = f.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert acks[0].result == M.MAV_RESULT_ACCEPTED, texts
    f.heartbeat = True  # the new client's heartbeats follow
    f.run(3.0)
    assert f.ap.modes.armed and not has_text(f, "GCS link lost")


def test_arming_is_refused_with_a_reason_while_the_gcs_link_counts_as_lost(vehicle):
    """An arm command from another system (not the GCS's id) while the GCS link is lost: denied, and said why."""
    f = Flight(vehicle)
    f.ap.params.set("COM_DL_LOSS_T", 1.0)
    f.run(2.2)
    f.heartbeat = False
    f.run(1.5)
    companion = ground_mav(sysid=42, compid=191)
    acks, texts = f.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, mav=companion)
    assert acks[0].result == M.MAV_RESULT_DENIED
    assert any("Arming denied" in t and "GCS link lost" in t for t in texts), texts
    assert not f.ap.modes.armed
    f.run(1.1)
    assert not health(f) & M.MAV_SYS_STATUS_PREARM_CHECK  # the pre-arm check shows it too
    f.send(M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3))  # the GCS is back
    acks, texts = f.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, mav=companion)
    assert acks[0].result == M.MAV_RESULT_ACCEPTED, texts
