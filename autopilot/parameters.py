"""Every tunable of the autopilot as a MAVLink parameter.

Names follow PX4 where a client reads them (MAVSDK writes ``MIS_TAKEOFF_ALT``,
reads ``MPC_XY_CRUISE`` and ``RTL_RETURN_ALT``); our own carry a ``QP_``,
``LQR_``, ``KF_`` or ``SIM_`` prefix.  The order of this table fixes
the protocol's ``param_index``: append, never insert.  Each parameter's unit
and description are in `autopilot.wire.param_meta` (the ground station
shows them too).

LQR weights are Bryson's-rule maximum deviations (``Q = diag(1/x_max^2)``,
``R = diag(1/u_max^2)``), the form a control engineer tunes by.
"""

from __future__ import annotations

import dataclasses
import math

from autopilot.control.limits import MotionLimits
from autopilot.control.lqr import LqrWeights
from autopilot.estimation import options as _EST
from autopilot.estimation.model import EstimatorNoise
from autopilot.flight.failsafes import BATTERY_ACTIONS, GEOFENCE_ACTIONS, Action, FailsafeConfig
from autopilot.flight.follow import FollowConfig
from autopilot.wire._dialect import mavlink
from autopilot.wire.param_meta import PARAM_META
from autopilot.mavlink.params import ParamSpec, ParamStore
from autopilot.flight.modes import OFFBOARD_LOSS_ACTIONS, ModeConfig

REAL32 = mavlink.MAV_PARAM_TYPE_REAL32
INT32 = mavlink.MAV_PARAM_TYPE_INT32
UINT8 = mavlink.MAV_PARAM_TYPE_UINT8

CONTROLLER_IDS = {0: "lqg", 1: "sdre"}

_W = LqrWeights()
_M = ModeConfig()
_F = FailsafeConfig()
_L = MotionLimits()


def _spec(name, param_type, default, low, high):
    meta = PARAM_META.get(name)
    if meta is None:
        raise KeyError(f"parameter {name}: no unit and description in autopilot.wire.param_meta")
    return ParamSpec(name, param_type, default, low, high, meta.description, meta.unit)


def _r(name, default, low, high):
    return _spec(name, REAL32, default, low, high)


def _i(name, default, low, high):
    return _spec(name, INT32, default, low, high)


SPECS: tuple[ParamSpec, ...] = (
    # --- controller
    _i("QP_CTRL", 0, 0, 1),
    _r("QP_CTRL_RATE", 500.0, 50.0, 2000.0),
    # --- LQR / SDRE weights (Bryson maximum deviations)
    _r("LQR_MAX_XY", _W.horizontal_position_m, 0.01, 100.0),
    _r("LQR_MAX_Z", _W.altitude_m, 0.01, 100.0),
    _r("LQR_MAX_VXY", _W.horizontal_velocity_m_s, 0.01, 100.0),
    _r("LQR_MAX_VZ", _W.vertical_velocity_m_s, 0.01, 100.0),
    _r("LQR_MAX_ATT", _W.roll_pitch_rad, 0.01, 3.0),
    _r("LQR_MAX_YAW", _W.yaw_rad, 0.01, 3.2),
    _r("LQR_MAX_RATE", _W.roll_pitch_rate_rad_s, 0.01, 50.0),
    _r("LQR_MAX_YAWRATE", _W.yaw_rate_rad_s, 0.01, 50.0),
    _r("LQR_MAX_ZINT", _W.altitude_integral_m_s, 0.01, 100.0),
    _r("LQR_MAX_THR", _W.collective_n, 0.01, 100.0),
    _r("LQR_MAX_TRP", _W.roll_pitch_torque_n_m, 1e-4, 10.0),
    _r("LQR_MAX_TYAW", _W.yaw_torque_n_m, 1e-4, 10.0),
    # --- Kalman filter noise figures
    _r("KF_ACC_XY", 0.3, 1e-4, 100.0),
    _r("KF_ACC_Z", 0.1, 1e-4, 100.0),
    _r("KF_ANG_ACC", 1.0, 1e-4, 1000.0),
    _r("KF_ATT_NOISE", 0.0, 0.0, 1.0),
    _r("KF_SONAR_NOISE", 0.0, 0.0, 1.0),
    _r("KF_GATE", 0.999, 0.5, 0.999999),
    _i("KF_SWITCHES", _EST.DEFAULT.bits(), 0, (1 << len(_EST.SWITCHES)) - 1),
    # --- SDRE options
    _i("SDRE_FACTOR", 0, 0, 1),
    _i("SDRE_TILT_Q", 0, 0, 1),
    # --- flight (PX4 names)
    _r("MIS_TAKEOFF_ALT", _M.takeoff_altitude_m, 0.3, 30.0),
    _r("MPC_XY_CRUISE", _M.cruise_speed_m_s, 0.1, 15.0),
    _r("MPC_Z_VEL_MAX_UP", _M.climb_speed_m_s, 0.1, 8.0),
    _r("MPC_LAND_SPEED", _M.land_speed_m_s, 0.1, 3.0),
    _r("RTL_RETURN_ALT", _M.rtl_altitude_m, 0.5, 30.0),
    _r("NAV_ACC_RAD", _M.acceptance_radius_m, 0.05, 10.0),
    _r("MPC_MAN_TILT_MAX", math.degrees(_M.manual_tilt_max_rad), 5.0, 60.0),
    # --- failsafes of the mode machine
    _r("COM_OF_LOSS_T", _M.offboard_timeout_s, 0.1, 60.0),
    _r("COM_RC_LOSS_T", _M.rc_timeout_s, 0.1, 60.0),
    _r("BAT_LOW_THR", 0.2, 0.05, 0.5),
    _r("COM_DISARM_LAND", _M.disarm_after_land_s, 0.0, 60.0),
    _r("COM_DISARM_PRFLT", _M.disarm_preflight_s, 0.0, 600.0),
    # --- geofence
    _r("GF_MAX_HOR_DIST", _M.geofence_radius_m, 0.0, 10000.0),
    _r("GF_MAX_VER_DIST", _M.geofence_altitude_m, 0.0, 1000.0),
    # --- link
    _i("MAV_GCS_SYSID", 0, 0, 255),
    # --- simulator
    _r("SIM_WIND_SPD", 0.0, 0.0, 30.0),
    _r("SIM_WIND_DIR", 0.0, 0.0, 360.0),
    _r("SIM_WIND_TURB", 0.0, 0.0, 10.0),
    _r("SIM_TOSS_RATE", 0.0, 0.0, 10.0),
    _r("SIM_TOSS_TORQ", 0.05, 0.0, 2.0),
    # --- failsafes (autopilot.flight.failsafes; PX4 names and numbers where PX4 has them)
    _r("COM_DL_LOSS_T", _F.gcs_timeout_s, 1.0, 300.0),
    _i("NAV_DLL_ACT", int(_F.gcs_action), 0, 3),
    _r("COM_FAIL_ACT_T", _F.action_delay_s, 0.0, 25.0),
    _i("COM_LOW_BAT_ACT", _F.battery_action, 0, 3),  # fmt: skip
    _r("BAT_CRIT_THR", _F.battery_critical, 0.05, 0.5),
    _r("BAT_EMERGEN_THR", _F.battery_emergency, 0.03, 0.5),
    _i("GF_ACTION", _F.geofence_action, 0, 5),
    _i("COM_OBL_RC_ACT", _M.offboard_loss_action, 0, 5),  # fmt: skip
    _r("QP_SONAR_LOSS_T", _F.ultrasonic_timeout_s, 0.1, 30.0),
    _r("QP_EST_REJ", _F.estimator_reject_fraction, 0.05, 1.0),  # fmt: skip
    _r("QP_EST_WIN_T", _F.estimator_window_s, 0.2, 10.0),
    # --- fault injection (simulator; durations in simulated seconds)
    _r("SIM_NOISE_SCALE", 1.0, 0.0, 10.0),
    _r("SIM_GYR_BIAS_X", 0.0, -2.0, 2.0),
    _r("SIM_GYR_BIAS_Y", 0.0, -2.0, 2.0),
    _r("SIM_GYR_BIAS_Z", 0.0, -2.0, 2.0),
    _i("SIM_ACC_STUCK", 0, 0, 1),
    _i("SIM_SONAR_FAIL", 0, 0, 1),
    _i("SIM_ENGINE_FAIL", 0, 0, 15),
    _r("SIM_ENGINE_MUL", 1.0, 0.0, 1.0),
    _r("SIM_LINK_BLK", 0.0, 0.0, 600.0),
    # --- position sensor (reported as a GPS)
    _i("SIM_GPS_FAIL", 0, 0, 1),
    _r("COM_POS_FS_EPH", _F.position_eph_max_m, 0.1, 100.0),  # fmt: skip
    # --- motion limits in every mode (autopilot.control.limits; PX4's names and defaults)
    _r("MPC_TILTMAX_AIR", math.degrees(_L.tilt_max_rad), 20.0, 89.0),
    _r("MPC_XY_VEL_MAX", _L.xy_speed_max_m_s, 0.5, 20.0),
    _r("MPC_Z_VEL_MAX_DN", _L.descent_max_m_s, 0.1, 4.0),
    # --- follow target (PX4's FLW_TGT_*)
    _r("FLW_TGT_HT", _M.follow.height_m, 8.0, 100.0),
    _r("FLW_TGT_DST", _M.follow.distance_m, 1.0, 100.0),
    _r("FLW_TGT_FA", math.degrees(_M.follow.angle_rad), -180.0, 180.0),
    _r("FLW_TGT_RS", _M.follow.responsiveness, 0.0, 1.0),
    _i("FLW_TGT_ALT_M", _M.follow.altitude_mode, 0, 2),
    _r("FLW_TGT_MAX_VEL", _M.follow.max_speed_m_s, 0.1, 20.0),
    # --- failure injection (PX4's)
    _i("SYS_FAILURE_EN", 0, 0, 1),
    _r("MPC_TKO_SPEED", _M.takeoff_speed_m_s, 0.1, 5.0),
    _r("MPC_TKO_RAMP_T", _M.takeoff_ramp_s, 0.0, 5.0),
    _r("COM_SPOOLUP_TIME", _M.spoolup_s, 0.0, 30.0),
    _r("MPC_ACC_HOR", _M.horizontal_accel_m_s2, 2.0, 15.0),
    # --- sensor calibration (PX4's names; autopilot.flight.sensor_corrections applies them)
    _r("CAL_ACC0_XOFF", 0.0, -10.0, 10.0),
    _r("CAL_ACC0_YOFF", 0.0, -10.0, 10.0),
    _r("CAL_ACC0_ZOFF", 0.0, -10.0, 10.0),
    _r("CAL_ACC0_XSCALE", 1.0, 0.5, 2.0),
    _r("CAL_ACC0_YSCALE", 1.0, 0.5, 2.0),
    _r("CAL_ACC0_ZSCALE", 1.0, 0.5, 2.0),
    _r("CAL_MAG0_XOFF", 0.0, -5.0, 5.0),
    _r("CAL_MAG0_YOFF", 0.0, -5.0, 5.0),
    _r("CAL_MAG0_ZOFF", 0.0, -5.0, 5.0),
    _r("SENS_BOARD_X_OFF", 0.0, -90.0, 90.0),
    _r("SENS_BOARD_Y_OFF", 0.0, -90.0, 90.0),
    # --- simulated sensor errors for the calibrations to find (none by default)
    _r("SIM_ACC_SCL_X", 1.0, 0.8, 1.2),
    _r("SIM_ACC_SCL_Y", 1.0, 0.8, 1.2),
    _r("SIM_ACC_SCL_Z", 1.0, 0.8, 1.2),
    _r("SIM_MAG_OFF_X", 0.0, -1.0, 1.0),
    _r("SIM_MAG_OFF_Y", 0.0, -1.0, 1.0),
    _r("SIM_MAG_OFF_Z", 0.0, -1.0, 1.0),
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


def mode_config(store: ParamStore, altitude_tilt_max_rad: float = math.inf) -> ModeConfig:
    """The mode machine's configuration the parameters describe (and ALTCTL's tilt limit from the height sensor)."""
    g = store.get
    return dataclasses.replace(
        ModeConfig(),
        altitude_tilt_max_rad=altitude_tilt_max_rad,
        takeoff_altitude_m=g("MIS_TAKEOFF_ALT"),
        cruise_speed_m_s=g("MPC_XY_CRUISE"),
        horizontal_accel_m_s2=g("MPC_ACC_HOR"),
        climb_speed_m_s=g("MPC_Z_VEL_MAX_UP"),
        takeoff_speed_m_s=g("MPC_TKO_SPEED"),
        takeoff_ramp_s=g("MPC_TKO_RAMP_T"),
        spoolup_s=g("COM_SPOOLUP_TIME"),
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
    if name == "KF_SWITCHES":
        try:
            _EST.from_bits(value)
        except ValueError as err:
            return str(err)
    return None


def estimator_options(store: ParamStore) -> _EST.EstimatorOptions:
    """The estimator's switches (``KF_SWITCHES``)."""
    return _EST.from_bits(store.get("KF_SWITCHES"))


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
