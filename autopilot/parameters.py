"""Every tunable of the autopilot as a MAVLink parameter.

Names follow PX4 where a client reads them (MAVSDK writes ``MIS_TAKEOFF_ALT``,
reads ``MPC_XY_CRUISE`` and ``RTL_RETURN_ALT``); our own carry a ``QP_``,
``LQR_``, ``KF_`` or ``SIM_`` prefix.  The order of this table fixes
the protocol's ``param_index``: append, never insert.

LQR weights are Bryson's-rule maximum deviations (``Q = diag(1/x_max^2)``,
``R = diag(1/u_max^2)``), the form a control engineer tunes by.
"""

from __future__ import annotations

import dataclasses
import math

from autopilot.control.limits import MotionLimits
from autopilot.control.lqr import LqrWeights
from autopilot.estimation.model import EstimatorNoise
from autopilot.failsafes import BATTERY_ACTIONS, GEOFENCE_ACTIONS, Action, FailsafeConfig
from autopilot.flight.follow import FollowConfig
from autopilot.mavlink._dialect import mavlink
from autopilot.mavlink.params import ParamSpec, ParamStore
from autopilot.modes import OFFBOARD_LOSS_ACTIONS, ModeConfig

REAL32 = mavlink.MAV_PARAM_TYPE_REAL32
INT32 = mavlink.MAV_PARAM_TYPE_INT32
UINT8 = mavlink.MAV_PARAM_TYPE_UINT8

CONTROLLER_IDS = {0: "lqg", 1: "sdre"}

_W = LqrWeights()
_M = ModeConfig()
_F = FailsafeConfig()
_L = MotionLimits()


def _r(name, default, low, high, unit, description):
    return ParamSpec(name, REAL32, default, low, high, description, unit)


def _i(name, default, low, high, description, unit=""):
    return ParamSpec(name, INT32, default, low, high, description, unit)


SPECS: tuple[ParamSpec, ...] = (
    # --- controller
    _i("QP_CTRL", 0, 0, 1, "active controller: 0 LQG (LQR on the Kalman estimate), 1 SDRE"),
    _r("QP_CTRL_RATE", 500.0, 50.0, 2000.0, "Hz", "control (sampling) rate; takes effect at once"),
    # --- LQR / SDRE weights (Bryson maximum deviations)
    _r("LQR_MAX_XY", _W.horizontal_position_m, 0.01, 100.0, "m", "Q: horizontal position deviation"),
    _r("LQR_MAX_Z", _W.altitude_m, 0.01, 100.0, "m", "Q: altitude deviation"),
    _r("LQR_MAX_VXY", _W.horizontal_velocity_m_s, 0.01, 100.0, "m/s", "Q: horizontal velocity deviation"),
    _r("LQR_MAX_VZ", _W.vertical_velocity_m_s, 0.01, 100.0, "m/s", "Q: vertical velocity deviation"),
    _r("LQR_MAX_ATT", _W.roll_pitch_rad, 0.01, 3.0, "rad", "Q: roll and pitch deviation"),
    _r("LQR_MAX_YAW", _W.yaw_rad, 0.01, 3.2, "rad", "Q: yaw deviation"),
    _r("LQR_MAX_RATE", _W.roll_pitch_rate_rad_s, 0.01, 50.0, "rad/s", "Q: roll and pitch rate"),
    _r("LQR_MAX_YAWRATE", _W.yaw_rate_rad_s, 0.01, 50.0, "rad/s", "Q: yaw rate"),
    _r("LQR_MAX_ZINT", _W.altitude_integral_m_s, 0.01, 100.0, "m s", "Q: altitude-error integral"),
    _r("LQR_MAX_THR", _W.collective_n, 0.01, 100.0, "N", "R: collective thrust deviation"),
    _r("LQR_MAX_TRP", _W.roll_pitch_torque_n_m, 1e-4, 10.0, "N m", "R: roll and pitch torque"),
    _r("LQR_MAX_TYAW", _W.yaw_torque_n_m, 1e-4, 10.0, "N m", "R: yaw torque"),
    # --- Kalman filter noise figures
    _r("KF_ACC_XY", 0.3, 1e-4, 100.0, "m/s^2/sqrt(Hz)", "process noise: horizontal acceleration"),
    _r("KF_ACC_Z", 0.1, 1e-4, 100.0, "m/s^2/sqrt(Hz)", "process noise: vertical acceleration"),
    _r("KF_ANG_ACC", 1.0, 1e-4, 1000.0, "rad/s^2/sqrt(Hz)", "process noise: angular acceleration"),
    _r("KF_ATT_NOISE", 0.0, 0.0, 1.0, "rad", "fusion attitude sigma (0: derived from the IMU)"),
    _r("KF_SONAR_NOISE", 0.0, 0.0, 1.0, "m", "ultrasonic sigma (0: derived from the sensor)"),
    _r("KF_GATE", 0.999, 0.5, 0.999999, "", "chi-square gate probability for innovations"),
    # --- SDRE options
    _i("SDRE_FACTOR", 0, 0, 1, "SDC factorisation: 0 vertical thrust (default), 1 wrench"),
    _i("SDRE_TILT_Q", 0, 0, 1, "1: fade the translational weights beyond 20 deg of tilt (Q(x) hook)"),
    # --- flight (PX4 names)
    _r("MIS_TAKEOFF_ALT", _M.takeoff_altitude_m, 0.3, 30.0, "m", "takeoff altitude above home"),
    _r("MPC_XY_CRUISE", _M.cruise_speed_m_s, 0.1, 15.0, "m/s", "horizontal cruise speed"),
    _r("MPC_Z_VEL_MAX_UP", _M.climb_speed_m_s, 0.1, 8.0, "m/s", "climb speed, and the climb limit in every mode"),
    _r("MPC_LAND_SPEED", _M.land_speed_m_s, 0.1, 3.0, "m/s", "landing descent speed"),
    _r("RTL_RETURN_ALT", _M.rtl_altitude_m, 0.5, 30.0, "m", "return altitude above home"),
    _r("NAV_ACC_RAD", _M.acceptance_radius_m, 0.05, 10.0, "m", "default waypoint acceptance radius"),
    _r("MPC_MAN_TILT_MAX", math.degrees(_M.manual_tilt_max_rad), 5.0, 60.0, "deg", "manual tilt at full stick"),
    # --- failsafes of the mode machine
    _r("COM_OF_LOSS_T", _M.offboard_timeout_s, 0.1, 60.0, "s", "offboard setpoint loss timeout (then hold)"),
    _r("COM_RC_LOSS_T", _M.rc_timeout_s, 0.1, 60.0, "s", "RC override timeout (then sticks released)"),
    _r("BAT_LOW_THR", 0.2, 0.05, 0.5, "", "low battery state of charge"),
    _r("COM_DISARM_LAND", _M.disarm_after_land_s, 0.0, 60.0, "s", "auto-disarm after landing"),
    _r("COM_DISARM_PRFLT", _M.disarm_preflight_s, 0.0, 600.0, "s", "auto-disarm when not taking off"),
    # --- geofence
    _r("GF_MAX_HOR_DIST", _M.geofence_radius_m, 0.0, 10000.0, "m", "fence radius around home (0: off)"),
    _r("GF_MAX_VER_DIST", _M.geofence_altitude_m, 0.0, 1000.0, "m", "fence height above home (0: off)"),
    # --- follow target (PX4's FLW_TGT_*)
    _r("FLW_TGT_HT", _M.follow.height_m, 8.0, 100.0, "m", "follow target: height above home (or the target)"),
    _r("FLW_TGT_DST", _M.follow.distance_m, 1.0, 100.0, "m", "follow target: distance from the target"),
    _r("FLW_TGT_FA", math.degrees(_M.follow.angle_rad), -180.0, 180.0, "deg",
       "follow target: side, clockwise from the target's course (0 front, 90 right, 180 behind)"),  # fmt: skip
    _r("FLW_TGT_RS", _M.follow.responsiveness, 0.0, 1.0, "", "follow target: smoothing (0 raw, 1 never moves)"),
    _i("FLW_TGT_ALT_M", _M.follow.altitude_mode, 0, 2, "follow target altitude: 0 above home, 2 above the target "
                                                       "(1, terrain, is flown as 0)"),  # fmt: skip
    _r("FLW_TGT_MAX_VEL", _M.follow.max_speed_m_s, 0.1, 20.0, "m/s", "follow target: top horizontal speed"),
    # --- link
    _i("MAV_GCS_SYSID", 255, 1, 255, "the only system allowed to send RC override and manual control"),
    # --- simulator
    _r("SIM_WIND_SPD", 0.0, 0.0, 30.0, "m/s", "mean wind speed"),
    _r("SIM_WIND_DIR", 0.0, 0.0, 360.0, "deg", "direction the wind blows from, clockwise from north"),
    _r("SIM_WIND_TURB", 0.0, 0.0, 10.0, "m/s", "turbulence sigma"),
    _r("SIM_TOSS_RATE", 0.0, 0.0, 10.0, "1/s", "random tosses per second"),
    _r("SIM_TOSS_TORQ", 0.05, 0.0, 2.0, "N m", "toss torque"),
    # --- failsafes (autopilot.failsafes; PX4 names and numbers where PX4 has them)
    _r("COM_DL_LOSS_T", _F.gcs_timeout_s, 1.0, 300.0, "s", "GCS heartbeat loss timeout, link (wall-clock) time"),
    _i("NAV_DLL_ACT", int(_F.gcs_action), 0, 3, "GCS loss action after the hold: 0 none, 1 hold, 2 return, 3 land"),
    _r("COM_FAIL_ACT_T", _F.action_delay_s, 0.0, 25.0, "s", "hold this long before the GCS-loss/battery action"),
    _i(
        "COM_LOW_BAT_ACT",
        _F.battery_action,
        0,
        3,
        "battery: 0 warning, 1 return, 2 land, 3 return at critical and land at emergency charge",
    ),  # fmt: skip
    _r("BAT_CRIT_THR", _F.battery_critical, 0.05, 0.5, "", "critical battery state of charge (COM_LOW_BAT_ACT)"),
    _r("BAT_EMERGEN_THR", _F.battery_emergency, 0.03, 0.5, "", "emergency battery state of charge (land)"),
    _i("GF_ACTION", _F.geofence_action, 0, 5, "geofence breach: 0 none, 1 warning, 2 hold, 3 return, 5 land"),
    _i(
        "COM_OBL_RC_ACT",
        _M.offboard_loss_action,
        0,
        5,
        "offboard loss: 0 position hold, 1 altitude hold, 3 return, 4 land, 5 hold",
    ),  # fmt: skip
    _r("QP_SONAR_LOSS_T", _F.ultrasonic_timeout_s, 0.1, 30.0, "s", "no ultrasonic ranging this long: land"),
    _r(
        "QP_EST_REJ",
        _F.estimator_reject_fraction,
        0.05,
        1.0,
        "",
        "estimator failsafe (land): fraction of IMU/ultrasonic readings gated out (1: off)",
    ),  # fmt: skip
    _r("QP_EST_WIN_T", _F.estimator_window_s, 0.2, 10.0, "s", "estimator failsafe: over this window"),
    # --- fault injection (simulator; durations in simulated seconds)
    _r("SIM_NOISE_SCALE", 1.0, 0.0, 10.0, "", "every sensor's white noise times this"),
    _r("SIM_GYR_BIAS_X", 0.0, -2.0, 2.0, "rad/s", "gyro bias added, body FRD x (a step when changed)"),
    _r("SIM_GYR_BIAS_Y", 0.0, -2.0, 2.0, "rad/s", "gyro bias added, body FRD y"),
    _r("SIM_GYR_BIAS_Z", 0.0, -2.0, 2.0, "rad/s", "gyro bias added, body FRD z"),
    _i("SIM_ACC_STUCK", 0, 0, 1, "1: the accelerometer repeats its last reading"),
    _i("SIM_SONAR_FAIL", 0, 0, 1, "1: every ultrasonic ranging is lost"),
    _i("SIM_ENGINE_FAIL", 0, 0, 15, "motors losing thrust, bitmask (bit 0 = motor 1)"),
    _r("SIM_ENGINE_MUL", 1.0, 0.0, 1.0, "", "fraction of its thrust a failed motor still gives"),
    _r("SIM_LINK_BLK", 0.0, 0.0, 600.0, "s", "radio blackout for this long from when set (back to 0 after)"),
    _i("SYS_FAILURE_EN", 0, 0, 1, "1: MAV_CMD_INJECT_FAILURE sets the SIM_* faults (PX4's failure injection)"),
    # --- position sensor (reported as a GPS)
    _i("SIM_GPS_FAIL", 0, 0, 1, "1: the position sensor (GPS) gives no fix"),
    _r("COM_POS_FS_EPH", _F.position_eph_max_m, 0.1, 100.0, "m",
       "horizontal position estimate invalid above this 1-sigma error (modes needing it refused)"),  # fmt: skip
    # --- motion limits in every mode (autopilot.control.limits; PX4's names and defaults)
    _r("MPC_TILTMAX_AIR", math.degrees(_L.tilt_max_rad), 20.0, 89.0, "deg", "maximum tilt in flight, every mode"),
    _r("MPC_XY_VEL_MAX", _L.xy_speed_max_m_s, 0.5, 20.0, "m/s", "maximum horizontal speed, every mode"),
    _r("MPC_Z_VEL_MAX_DN", _L.descent_max_m_s, 0.1, 4.0, "m/s", "maximum descent speed, every mode"),
)


def make_store() -> ParamStore:
    """A fresh parameter store with every default."""
    return ParamStore(SPECS)


def lqr_weights(store: ParamStore) -> LqrWeights:
    """The LQR/SDRE weights the parameters describe."""
    g = store.get
    return dataclasses.replace(
        LqrWeights(),
        horizontal_position_m=g("LQR_MAX_XY"),
        altitude_m=g("LQR_MAX_Z"),
        horizontal_velocity_m_s=g("LQR_MAX_VXY"),
        vertical_velocity_m_s=g("LQR_MAX_VZ"),
        roll_pitch_rad=g("LQR_MAX_ATT"),
        yaw_rad=g("LQR_MAX_YAW"),
        roll_pitch_rate_rad_s=g("LQR_MAX_RATE"),
        yaw_rate_rad_s=g("LQR_MAX_YAWRATE"),
        altitude_integral_m_s=g("LQR_MAX_ZINT"),
        collective_n=g("LQR_MAX_THR"),
        roll_pitch_torque_n_m=g("LQR_MAX_TRP"),
        yaw_torque_n_m=g("LQR_MAX_TYAW"),
    )


def mode_config(store: ParamStore) -> ModeConfig:
    """The mode machine's configuration the parameters describe."""
    g = store.get
    return dataclasses.replace(
        ModeConfig(),
        takeoff_altitude_m=g("MIS_TAKEOFF_ALT"),
        cruise_speed_m_s=g("MPC_XY_CRUISE"),
        climb_speed_m_s=g("MPC_Z_VEL_MAX_UP"),
        descent_speed_m_s=g("MPC_Z_VEL_MAX_DN"),
        land_speed_m_s=g("MPC_LAND_SPEED"),
        rtl_altitude_m=g("RTL_RETURN_ALT"),
        acceptance_radius_m=g("NAV_ACC_RAD"),
        manual_tilt_max_rad=math.radians(g("MPC_MAN_TILT_MAX")),
        offboard_timeout_s=g("COM_OF_LOSS_T"),
        rc_timeout_s=g("COM_RC_LOSS_T"),
        disarm_after_land_s=g("COM_DISARM_LAND"),
        disarm_preflight_s=g("COM_DISARM_PRFLT"),
        geofence_radius_m=g("GF_MAX_HOR_DIST"),
        geofence_altitude_m=g("GF_MAX_VER_DIST"),
        offboard_loss_action=g("COM_OBL_RC_ACT"),
        follow=FollowConfig(g("FLW_TGT_HT"), g("FLW_TGT_DST"), math.radians(g("FLW_TGT_FA")), g("FLW_TGT_RS"),
                            int(g("FLW_TGT_ALT_M")), g("FLW_TGT_MAX_VEL")),  # fmt: skip
    )


def motion_limits(store: ParamStore) -> MotionLimits:
    """The tilt and speed limits the parameters describe (the climb limit is MPC_Z_VEL_MAX_UP)."""
    g = store.get
    return MotionLimits(tilt_max_rad=math.radians(g("MPC_TILTMAX_AIR")), xy_speed_max_m_s=g("MPC_XY_VEL_MAX"),
                        climb_max_m_s=g("MPC_Z_VEL_MAX_UP"), descent_max_m_s=g("MPC_Z_VEL_MAX_DN"))


def failsafe_config(store: ParamStore) -> FailsafeConfig:
    """The failsafe monitor's configuration the parameters describe."""
    g = store.get
    return FailsafeConfig(
        gcs_timeout_s=g("COM_DL_LOSS_T"),
        gcs_action=Action(g("NAV_DLL_ACT")),
        action_delay_s=g("COM_FAIL_ACT_T"),
        battery_low=g("BAT_LOW_THR"),
        battery_critical=g("BAT_CRIT_THR"),
        battery_emergency=g("BAT_EMERGEN_THR"),
        battery_action=g("COM_LOW_BAT_ACT"),
        geofence_action=g("GF_ACTION"),
        ultrasonic_timeout_s=g("QP_SONAR_LOSS_T"),
        estimator_reject_fraction=g("QP_EST_REJ"),
        estimator_window_s=g("QP_EST_WIN_T"),
        position_eph_max_m=g("COM_POS_FS_EPH"),
    )


def validate(name: str, value) -> str | None:
    """Values inside a parameter's range that still mean nothing here (a ParamStore validator)."""
    if name == "GF_ACTION" and value not in GEOFENCE_ACTIONS:
        return f"GF_ACTION {value} (terminate) is not supported: use 0, 1, 2, 3 or 5"
    if name == "COM_OBL_RC_ACT" and value not in OFFBOARD_LOSS_ACTIONS:
        return f"COM_OBL_RC_ACT {value} is not supported: use 0, 1, 3, 4 or 5"
    if name == "COM_LOW_BAT_ACT" and value not in BATTERY_ACTIONS:
        return f"COM_LOW_BAT_ACT {value} is not supported: use 0..3"
    return None


def estimator_noise(store: ParamStore, vehicle) -> EstimatorNoise:
    """The Kalman filter's noise figures (0 = derived from the sensor)."""
    g = store.get
    overrides = {
        "accel_horizontal_m_s2_sqrt_hz": g("KF_ACC_XY"),
        "accel_vertical_m_s2_sqrt_hz": g("KF_ACC_Z"),
        "angular_accel_rad_s2_sqrt_hz": g("KF_ANG_ACC"),
    }
    if g("KF_ATT_NOISE") > 0:
        overrides["attitude_rad"] = (g("KF_ATT_NOISE"),) * 3
    if g("KF_SONAR_NOISE") > 0:
        overrides["ultrasonic_m"] = g("KF_SONAR_NOISE")
    return EstimatorNoise.from_vehicle(vehicle, **overrides)
