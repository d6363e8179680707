"""What each of quadpilot's parameters means: its unit and one line of description.

Shared by the autopilot (`autopilot.parameters` builds its `ParamSpec` table
from it, so the text is written once) and the ground station, which shows it
next to the value, as QGroundControl shows PX4's parameter metadata.  The
wire protocol carries only names and values; a parameter not in this table
(another autopilot's) simply has no description.  Units are SI, empty when
dimensionless.  This module imports nothing, so either end can use it.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType

__all__ = ["PARAM_META", "ParamMeta", "param_meta"]


@dataclass(frozen=True)
class ParamMeta:
    """A parameter's unit (SI, "" when dimensionless) and one-line description."""

    unit: str
    description: str


_TABLE: tuple[tuple[str, str, str], ...] = (  # name, unit, description
    ('QP_CTRL', '', 'active controller: 0 LQG (LQR on the Kalman estimate), 1 SDRE'),
    ('QP_CTRL_RATE', 'Hz', 'control (sampling) rate; takes effect at once'),
    ('LQR_MAX_XY', 'm', 'Q: horizontal position deviation'),
    ('LQR_MAX_Z', 'm', 'Q: altitude deviation'),
    ('LQR_MAX_VXY', 'm/s', 'Q: horizontal velocity deviation'),
    ('LQR_MAX_VZ', 'm/s', 'Q: vertical velocity deviation'),
    ('LQR_MAX_ATT', 'rad', 'Q: roll and pitch deviation'),
    ('LQR_MAX_YAW', 'rad', 'Q: yaw deviation'),
    ('LQR_MAX_RATE', 'rad/s', 'Q: roll and pitch rate'),
    ('LQR_MAX_YAWRATE', 'rad/s', 'Q: yaw rate'),
    ('LQR_MAX_ZINT', 'm s', 'Q: altitude-error integral'),
    ('LQR_MAX_THR', 'N', 'R: collective thrust deviation'),
    ('LQR_MAX_TRP', 'N m', 'R: roll and pitch torque'),
    ('LQR_MAX_TYAW', 'N m', 'R: yaw torque'),
    ('KF_ACC_XY', 'm/s^2/sqrt(Hz)', 'process noise: horizontal acceleration'),
    ('KF_ACC_Z', 'm/s^2/sqrt(Hz)', 'process noise: vertical acceleration'),
    ('KF_ANG_ACC', 'rad/s^2/sqrt(Hz)', 'process noise: angular acceleration'),
    ('KF_ATT_NOISE', 'rad', 'fusion attitude sigma (0: derived from the IMU)'),
    ('KF_SONAR_NOISE', 'm', 'ultrasonic sigma (0: derived from the sensor)'),
    ('KF_GATE', '', 'chi-square gate probability for innovations'),
    ('KF_SWITCHES', '', 'estimator additions to the paper\'s LQE, a bitmask: 1 time_varying, 2 covariance, 4 gate, '
                        '8 gate_reset, 16 reset_reopen, 32 dz, 64 gyro_bias, 128 drag, 256 yaw_scheduling, '
                        '512 thrust_projection, 1024 ground_clamp, 2048 sonar_tilt, 4096 gyro_clip, 8192 accel_thrust '
                        '(0: the paper\'s)'),
    ('SDRE_FACTOR', '', 'SDC factorisation: 0 vertical thrust (default), 1 wrench'),
    ('SDRE_TILT_Q', '', '1: fade the translational weights beyond 20 deg of tilt (Q(x) hook)'),
    ('MIS_TAKEOFF_ALT', 'm', 'takeoff altitude above home'),
    ('MPC_XY_CRUISE', 'm/s', 'horizontal cruise speed'),
    ('MPC_Z_VEL_MAX_UP', 'm/s', 'climb speed, and the climb limit in every mode'),
    ('MPC_LAND_SPEED', 'm/s', 'landing descent speed'),
    ('RTL_RETURN_ALT', 'm', 'return altitude above home'),
    ('NAV_ACC_RAD', 'm', 'default waypoint acceptance radius'),
    ('MPC_MAN_TILT_MAX', 'deg', 'manual tilt at full stick'),
    ('COM_OF_LOSS_T', 's', 'offboard setpoint loss timeout (then hold)'),
    ('COM_RC_LOSS_T', 's', 'RC override timeout (then sticks released)'),
    ('BAT_LOW_THR', '', 'low battery state of charge'),
    ('COM_DISARM_LAND', 's', 'auto-disarm after landing'),
    ('COM_DISARM_PRFLT', 's', 'auto-disarm when not taking off'),
    ('GF_MAX_HOR_DIST', 'm', 'fence radius around home (0: off)'),
    ('GF_MAX_VER_DIST', 'm', 'fence height above home (0: off)'),
    ('MAV_GCS_SYSID', '', '0: RC override and manual control from any system (PX4); N: only from system N'),
    ('SIM_WIND_SPD', 'm/s', 'mean wind speed'),
    ('SIM_WIND_DIR', 'deg', 'direction the wind blows from, clockwise from north'),
    ('SIM_WIND_TURB', 'm/s', 'turbulence sigma'),
    ('SIM_TOSS_RATE', '1/s', 'random tosses per second'),
    ('SIM_TOSS_TORQ', 'N m', 'toss torque'),
    ('COM_DL_LOSS_T', 's', 'GCS heartbeat loss timeout, link (wall-clock) time'),
    ('NAV_DLL_ACT', '', 'GCS loss action after the hold: 0 none, 1 hold, 2 return, 3 land'),
    ('COM_FAIL_ACT_T', 's', 'hold this long before the GCS-loss/battery action'),
    ('COM_LOW_BAT_ACT', '', 'battery: 0 warning, 1 return, 2 land, 3 return at critical and land at emergency charge'),
    ('BAT_CRIT_THR', '', 'critical battery state of charge (COM_LOW_BAT_ACT)'),
    ('BAT_EMERGEN_THR', '', 'emergency battery state of charge (land)'),
    ('GF_ACTION', '', 'geofence breach: 0 none, 1 warning, 2 hold, 3 return, 5 land'),
    ('COM_OBL_RC_ACT', '', 'offboard loss: 0 position hold, 1 altitude hold, 3 return, 4 land, 5 hold'),
    ('QP_SONAR_LOSS_T', 's', 'no ultrasonic ranging this long: land'),
    ('QP_EST_REJ', '', 'estimator failsafe (land): fraction of the readings of any fused group gated out (1: off)'),
    ('QP_EST_WIN_T', 's', 'estimator failsafe: over this window'),
    ('SIM_NOISE_SCALE', '', "every sensor's white noise times this"),
    ('SIM_GYR_BIAS_X', 'rad/s', 'gyro bias added, body FRD x (a step when changed)'),
    ('SIM_GYR_BIAS_Y', 'rad/s', 'gyro bias added, body FRD y'),
    ('SIM_GYR_BIAS_Z', 'rad/s', 'gyro bias added, body FRD z'),
    ('SIM_ACC_STUCK', '', '1: the accelerometer repeats its last reading'),
    ('SIM_SONAR_FAIL', '', '1: every ultrasonic ranging is lost'),
    ('SIM_ENGINE_FAIL', '', 'motors losing thrust, bitmask (bit 0 = motor 1)'),
    ('SIM_ENGINE_MUL', '', 'fraction of its thrust a failed motor still gives'),
    ('SIM_LINK_BLK', 's', 'radio blackout for this long from when set (back to 0 after)'),
    ('SIM_GPS_FAIL', '', '1: the position sensor (GPS) gives no fix'),
    ('COM_POS_FS_EPH', 'm', 'horizontal position estimate invalid above this 1-sigma error (modes needing it refused)'),
    ('MPC_TILTMAX_AIR', 'deg', 'maximum tilt in flight, every mode'),
    ('MPC_XY_VEL_MAX', 'm/s', 'maximum horizontal speed, every mode'),
    ('MPC_Z_VEL_MAX_DN', 'm/s', 'maximum descent speed, every mode'),
    ('FLW_TGT_HT', 'm', 'follow target: height above home (or the target)'),
    ('FLW_TGT_DST', 'm', 'follow target: distance from the target'),
    ('FLW_TGT_FA', 'deg', "follow target: side, clockwise from the target's course (0 front, 90 right, 180 behind)"),
    ('FLW_TGT_RS', '', 'follow target: smoothing (0 raw, 1 never moves)'),
    ('FLW_TGT_ALT_M', '', 'follow target altitude: 0 above home, 2 above the target (1, terrain, is flown as 0)'),
    ('FLW_TGT_MAX_VEL', 'm/s', 'follow target: top horizontal speed'),
    ('SYS_FAILURE_EN', '', "1: MAV_CMD_INJECT_FAILURE sets the SIM_* faults (PX4's failure injection)"),
    ('MPC_TKO_SPEED', 'm/s', "take-off climb speed (PX4's MPC_TKO_SPEED; at most MPC_Z_VEL_MAX_UP)"),
    ('MPC_TKO_RAMP_T', 's', "take-off: the climb ramps from 0 to MPC_TKO_SPEED over this long (0: no ramp; PX4's)"),
    ('COM_SPOOLUP_TIME', 's', "after arming the rotors idle this long before the vehicle may move (PX4's)"),
    ('MPC_ACC_HOR', 'm/s^2', "automatic moves: horizontal acceleration and braking (PX4's)"),
    ('CAL_ACC0_XOFF', 'm/s^2', 'accelerometer offset, sensor FRD x (set by the accelerometer calibration)'),
    ('CAL_ACC0_YOFF', 'm/s^2', 'accelerometer offset, sensor FRD y'),
    ('CAL_ACC0_ZOFF', 'm/s^2', 'accelerometer offset, sensor FRD z'),
    ('CAL_ACC0_XSCALE', '', 'accelerometer scale, sensor FRD x: a = scale (raw - offset)'),
    ('CAL_ACC0_YSCALE', '', 'accelerometer scale, sensor FRD y'),
    ('CAL_ACC0_ZSCALE', '', 'accelerometer scale, sensor FRD z'),
    ('CAL_MAG0_XOFF', 'gauss', 'magnetometer hard-iron offset, sensor FRD x (set by the magnetometer calibration)'),
    ('CAL_MAG0_YOFF', 'gauss', 'magnetometer hard-iron offset, sensor FRD y'),
    ('CAL_MAG0_ZOFF', 'gauss', 'magnetometer hard-iron offset, sensor FRD z'),
    ('SENS_BOARD_X_OFF', 'deg', 'board roll relative to the body (set by the level-horizon calibration)'),
    ('SENS_BOARD_Y_OFF', 'deg', 'board pitch relative to the body (set by the level-horizon calibration)'),
    ('SIM_ACC_SCL_X', '', 'simulated accelerometer scale error, body FRD x (1: none)'),
    ('SIM_ACC_SCL_Y', '', 'simulated accelerometer scale error, body FRD y'),
    ('SIM_ACC_SCL_Z', '', 'simulated accelerometer scale error, body FRD z'),
    ('SIM_MAG_OFF_X', 'gauss', 'simulated magnetometer hard-iron offset, body FRD x (0: none)'),
    ('SIM_MAG_OFF_Y', 'gauss', 'simulated magnetometer hard-iron offset, body FRD y'),
    ('SIM_MAG_OFF_Z', 'gauss', 'simulated magnetometer hard-iron offset, body FRD z'),
)  # fmt: skip

#: Name to metadata, for every parameter quadpilot's autopilot has.
PARAM_META = MappingProxyType({name: ParamMeta(unit, text) for name, unit, text in _TABLE})


def param_meta(name: str) -> ParamMeta | None:
    """The metadata of ``name``, or None for a parameter quadpilot does not have."""
    return PARAM_META.get(name)
