"""Telemetry: MAVLink messages built from one :class:`VehicleSnapshot`.

The snapshot is what the control sample produced (the same estimate the
controller used); each builder is a pure function of it.  Every frame
conversion goes through :mod:`sim.frames` (paper z-up/FLU to NED/FRD), and
every timestamp is simulated time (``time_boot_ms`` = simulated ms since the
autopilot started).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from autopilot.wire._dialect import mavlink
from sim import frames
from sim.rotations import euler_to_quat, quat_to_euler

M = mavlink

#: Default stream rates, Hz (0 = available on request only).
DEFAULT_RATES_HZ: dict[int, float] = {
    M.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    M.MAVLINK_MSG_ID_SYS_STATUS: 2.0,
    M.MAVLINK_MSG_ID_ATTITUDE: 50.0,
    M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 50.0,
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 20.0,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 20.0,
    M.MAVLINK_MSG_ID_GPS_RAW_INT: 5.0,
    M.MAVLINK_MSG_ID_HOME_POSITION: 0.5,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 2.0,
    M.MAVLINK_MSG_ID_HIGHRES_IMU: 10.0,
    M.MAVLINK_MSG_ID_DISTANCE_SENSOR: 10.0,
    M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: 10.0,
    M.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS: 10.0,
    M.MAVLINK_MSG_ID_RC_CHANNELS: 5.0,
    M.MAVLINK_MSG_ID_BATTERY_STATUS: 1.0,
    M.MAVLINK_MSG_ID_RADIO_STATUS: 1.0,
    M.MAVLINK_MSG_ID_SIM_STATE: 10.0,
    M.MAVLINK_MSG_ID_VFR_HUD: 5.0,
    M.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
    M.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT: 5.0,
    M.MAVLINK_MSG_ID_AUTOPILOT_VERSION: 0.0,
    M.MAVLINK_MSG_ID_SYSTEM_TIME: 0.0,
}


#: The snapshot's parts that cost the most to gather, and the only messages whose builders read them: a
#: snapshot built for other messages may carry them as last gathered (`autopilot.snapshot.SnapshotBuilder`).
PARTS: dict[str, frozenset[int]] = {
    "health": frozenset({M.MAVLINK_MSG_ID_SYS_STATUS}),  # sensors_present, sensors_enabled, sensors_health
    "counters": frozenset({M.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT}),  # controller_time_us, innovation_nis, extra_values
    "gps": frozenset({M.MAVLINK_MSG_ID_GPS_RAW_INT}),  # gps
    "truth": frozenset({M.MAVLINK_MSG_ID_SIM_STATE}),  # truth_*
}


@dataclass(frozen=True)
class GpsReport:
    """The position sensor as a GPS receiver reports it (GPS_RAW_INT); paper frames, SI.

    ``fix`` False: no fix within the sensor's timeout (failed, or not yet);
    ``position_m`` and ``velocity_m_s`` are then those of the last fix (or None).
    """

    fix: bool
    time_s: float  # of the last fix
    position_m: np.ndarray | None  # K0 z-up, the reading itself (not the estimate)
    velocity_m_s: np.ndarray | None
    satellites: int
    hdop: float
    vdop: float
    horizontal_accuracy_m: float  # 1 sigma
    vertical_accuracy_m: float
    velocity_accuracy_m_s: float


@dataclass(frozen=True)
class VehicleSnapshot:
    """The state of the vehicle after one control sample, for telemetry (paper frames, SI)."""

    time_s: float
    position_m: np.ndarray  # estimate, K0 z-up, relative to the start point
    velocity_m_s: np.ndarray
    euler_rad: np.ndarray  # roll, pitch, yaw (paper convention)
    omega_rad_s: np.ndarray  # body FLU
    home_m: np.ndarray  # K0, where the vehicle last armed (CG height)
    local_origin_m: np.ndarray  # K0 point that LOCAL_NED calls zero: the CG resting at the start
    origin_geodetic: tuple[float, float, float]  # lat deg, lon deg, alt m AMSL of local_origin_m
    custom_mode: int
    armed: bool
    landed_state: int  # MAV_LANDED_STATE
    rotor_cmd_rad_s: np.ndarray
    rotor_speed_max_rad_s: float
    battery_voltage_v: float
    battery_current_a: float
    battery_soc: float
    accel_m_s2: np.ndarray | None  # last IMU sample, body FLU
    gyro_rad_s: np.ndarray | None
    mag_t: np.ndarray | None
    ultrasonic_range_m: float | None
    ultrasonic_min_m: float
    ultrasonic_max_m: float
    controller: str  # "LQG", "SDRE", ...
    controller_time_us: float
    controller_fallbacks: int
    deadline_miss_pct: float
    loop_compute_us: float
    control_period_us: float
    innovation_nis: float  # largest normalised innovation of the last sample
    sensors_present: int  # MAV_SYS_STATUS_SENSOR bits
    sensors_enabled: int
    sensors_health: int
    truth_quaternion: np.ndarray | None  # SIM_STATE: simulator truth (w, x, y, z) K0/FLU; None: no simulator
    truth_position_m: np.ndarray | None
    truth_velocity_m_s: np.ndarray | None
    truth_omega_rad_s: np.ndarray | None
    truth_specific_force_m_s2: np.ndarray | None
    rc_channels_us: tuple[int, ...] = (0,) * 18
    rc_rssi: int = 255
    radio: dict = field(default_factory=dict)
    mission_seq: int = 0
    mission_total: int = 0
    mission_state: int = 0
    mission_mode: int = 0
    failsafe_text: str = ""
    failsafe_flags: int = 0  # active failsafes (autopilot.flight.failsafes.Failsafe bits): SYS_STATUS errors_count1
    extra_values: tuple[tuple[bytes, float], ...] = ()  # more NAMED_VALUE_FLOATs (name <= 10 bytes, value)
    drop_rate_comm: int = 0  # SYS_STATUS, centi-percent
    errors_comm: int = 0
    autopilot_type: int = M.MAV_AUTOPILOT_PX4
    capabilities: int = 0
    imu_time_s: float = -math.inf  # simulated time the last IMU sample (accel_m_s2, gyro_rad_s, mag_t) was taken
    sysid: int = 1
    schedule_slip_s: float = 0.0  # wall seconds of control periods skipped after the host stalled the loop
    gps: GpsReport | None = None  # None: no position sensor fitted (no GPS_RAW_INT, as PX4 without a GPS)

    @property
    def time_boot_ms(self) -> int:
        return int(self.time_s * 1000) & 0xFFFFFFFF

    @property
    def time_usec(self) -> int:
        return int(self.time_s * 1e6)


def _local_ned(s: VehicleSnapshot, position_zup) -> np.ndarray:
    """A K0 position in LOCAL_NED (relative to the local origin)."""
    return frames.zup_to_ned(np.asarray(position_zup) - np.asarray(s.local_origin_m))


def _local_ned_xyz(s: VehicleSnapshot, position_zup: np.ndarray) -> tuple[float, float, float]:
    """:func:`_local_ned` of a K0 position array as three floats (the per-message path: no array built)."""
    (x, y, z), (x0, y0, z0) = position_zup.tolist(), np.asarray(s.local_origin_m, dtype=float).tolist()
    return frames.zup_to_ned_xyz(x - x0, y - y0, z - z0)


def _geodetic(s: VehicleSnapshot, position_zup) -> tuple[float, float, float]:
    lat0, lon0, alt0 = s.origin_geodetic
    n, e, d = _local_ned(s, position_zup)
    return frames.ned_to_geodetic(n, e, d, lat0, lon0, alt0)


_MANUAL, _STABILIZE, _GUIDED = (M.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED, M.MAV_MODE_FLAG_STABILIZE_ENABLED,
                                 M.MAV_MODE_FLAG_GUIDED_ENABLED)  # fmt: skip
_AUTO = M.MAV_MODE_FLAG_AUTO_ENABLED | _STABILIZE | _GUIDED
#: HEARTBEAT base_mode flags per PX4 main mode, as PX4's get_mavlink_navigation_mode sets them for a multicopter
#: (MANUAL 1, ALTCTL 2, POSCTL 3 and its ORBIT, AUTO 4, ACRO 5, OFFBOARD 6, STABILIZED 7): tools that read
#: base_mode (pymavlink's mavsummarize counts AUTO_ENABLED sections) see the flight as PX4's.
_MODE_FLAGS = {1: _MANUAL | _STABILIZE, 2: _MANUAL | _STABILIZE, 3: _MANUAL | _STABILIZE | _GUIDED, 4: _AUTO,
               5: _MANUAL, 6: _AUTO, 7: _MANUAL | _STABILIZE}  # fmt: skip


def base_mode(s: VehicleSnapshot) -> int:
    mode = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | _MODE_FLAGS.get((s.custom_mode >> 16) & 0xFF, 0)
    if s.armed:
        mode |= M.MAV_MODE_FLAG_SAFETY_ARMED
    return mode


def heartbeat(s: VehicleSnapshot):
    state = M.MAV_STATE_ACTIVE if s.armed else M.MAV_STATE_STANDBY
    if s.failsafe_text:
        state = M.MAV_STATE_CRITICAL
    return M.MAVLink_heartbeat_message(M.MAV_TYPE_QUADROTOR, s.autopilot_type, base_mode(s), s.custom_mode, state, 3)


def sys_status(s: VehicleSnapshot):
    load = int(min(1000, max(0, 1000 * s.loop_compute_us / max(s.control_period_us, 1.0))))
    voltage_mv = int(min(65534, max(0, s.battery_voltage_v * 1000)))
    current_ca = int(min(32767, max(-1, s.battery_current_a * 100)))
    return M.MAVLink_sys_status_message(
        s.sensors_present, s.sensors_enabled, s.sensors_health, load, voltage_mv, current_ca,
        int(max(0, min(100, round(s.battery_soc * 100)))), s.drop_rate_comm, s.errors_comm,
        s.failsafe_flags & 0xFFFF, 0, 0, 0,
    )  # fmt: skip


def attitude(s: VehicleSnapshot):
    roll, pitch, yaw = frames.euler_zup_to_ned(*s.euler_rad.tolist())
    p, q, r = frames.flu_to_frd_xyz(*s.omega_rad_s.tolist())
    return M.MAVLink_attitude_message(s.time_boot_ms, roll, pitch, yaw, p, q, r)


def attitude_quaternion(s: VehicleSnapshot):
    q = frames.quaternion_zup_to_ned_wxyz(*euler_to_quat(*s.euler_rad.tolist()).tolist())
    p, qq, r = frames.flu_to_frd_xyz(*s.omega_rad_s.tolist())
    return M.MAVLink_attitude_quaternion_message(s.time_boot_ms, *q, p, qq, r, [0.0, 0.0, 0.0, 0.0])


def local_position_ned(s: VehicleSnapshot):
    n, e, d = _local_ned_xyz(s, s.position_m)
    vn, ve, vd = frames.zup_to_ned_xyz(*s.velocity_m_s.tolist())
    return M.MAVLink_local_position_ned_message(s.time_boot_ms, n, e, d, vn, ve, vd)


def global_position_int(s: VehicleSnapshot):
    lat, lon, alt = frames.ned_to_geodetic(*_local_ned_xyz(s, s.position_m), *s.origin_geodetic)
    position = s.position_m.tolist()
    rel = position[2] - float(s.home_m[2])
    vn, ve, vd = frames.zup_to_ned_xyz(*s.velocity_m_s.tolist())
    hdg = int(round(math.degrees(frames.wrap_pi(-float(s.euler_rad[2]))) % 360 * 100)) % 36000
    return M.MAVLink_global_position_int_message(
        s.time_boot_ms, int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt * 1000)), int(round(rel * 1000)),
        _i16(vn * 100), _i16(ve * 100), _i16(vd * 100), hdg,
    )  # fmt: skip


def home_position(s: VehicleSnapshot):
    lat, lon, alt = _geodetic(s, s.home_m)
    n, e, d = _local_ned(s, s.home_m)
    return M.MAVLink_home_position_message(int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt * 1000)),
                                           float(n), float(e), float(d), [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0,
                                           s.time_usec)  # fmt: skip


_UNKNOWN_U16 = 0xFFFF


def gps_raw_int(s: VehicleSnapshot):
    """The position sensor's own fix as GPS_RAW_INT (3D fix while it reports, else NO_FIX); lat/lon via --home."""
    g = s.gps
    if g is None:
        return None
    if not g.fix or g.position_m is None:
        return M.MAVLink_gps_raw_int_message(int(g.time_s * 1e6), M.GPS_FIX_TYPE_NO_FIX, 0, 0, 0, _UNKNOWN_U16,
                                             _UNKNOWN_U16, _UNKNOWN_U16, _UNKNOWN_U16, 0)  # fmt: skip
    lat, lon, alt = _geodetic(s, g.position_m)
    vn, ve, _ = frames.zup_to_ned(g.velocity_m_s)
    speed = math.hypot(vn, ve)
    cog = int(round(math.degrees(math.atan2(ve, vn)) % 360 * 100)) % 36000 if speed > 0.1 else _UNKNOWN_U16

    def mm(v: float) -> int:
        return int(min(max(round(v * 1000), 0), 0xFFFFFFFF))

    return M.MAVLink_gps_raw_int_message(
        int(g.time_s * 1e6), M.GPS_FIX_TYPE_3D_FIX, int(round(lat * 1e7)), int(round(lon * 1e7)),
        int(round(alt * 1000)), min(int(round(g.hdop * 100)), _UNKNOWN_U16 - 1),
        min(int(round(g.vdop * 100)), _UNKNOWN_U16 - 1), min(int(round(speed * 100)), _UNKNOWN_U16 - 1), cog,
        g.satellites, 0, mm(g.horizontal_accuracy_m), mm(g.vertical_accuracy_m), mm(g.velocity_accuracy_m_s),
    )  # fmt: skip


def extended_sys_state(s: VehicleSnapshot):
    return M.MAVLink_extended_sys_state_message(M.MAV_VTOL_STATE_MC, s.landed_state)


def highres_imu(s: VehicleSnapshot):
    """The last IMU sample, FRD, stamped with the sample's own time (``imu_time_s``), as PX4 stamps it."""
    if s.accel_m_s2 is None:
        return None
    ax, ay, az = frames.flu_to_frd(s.accel_m_s2)  # FRD: reads -g on z at rest
    gx, gy, gz = frames.flu_to_frd(s.gyro_rad_s)
    mx, my, mz = frames.flu_to_frd(s.mag_t) * 1e4  # tesla to gauss
    alt = float(s.position_m[2])
    time_usec = int(round(s.imu_time_s * 1e6)) if math.isfinite(s.imu_time_s) else s.time_usec
    return M.MAVLink_highres_imu_message(time_usec, float(ax), float(ay), float(az), float(gx), float(gy), float(gz),
                                         float(mx), float(my), float(mz), 1013.25, 0.0, alt, 25.0, 0x1FFF)  # fmt: skip


def distance_sensor(s: VehicleSnapshot):
    # current_distance in cm; UINT16_MAX-1? The spec: max_distance+1 means no object detected
    max_cm = int(round(s.ultrasonic_max_m * 100))
    cur = max_cm + 1 if s.ultrasonic_range_m is None else int(round(s.ultrasonic_range_m * 100))
    return M.MAVLink_distance_sensor_message(s.time_boot_ms, int(round(s.ultrasonic_min_m * 100)), max_cm, cur,
                                             M.MAV_DISTANCE_SENSOR_ULTRASOUND, 0, M.MAV_SENSOR_ROTATION_PITCH_270,
                                             255)  # fmt: skip


def _pwm(omega: float, omega_max: float) -> int:
    return int(round(1000 + 1000 * min(max(omega / omega_max, 0.0), 1.0)))


def servo_output_raw(s: VehicleSnapshot):
    pwm = [_pwm(float(o), s.rotor_speed_max_rad_s) if s.armed else 900 for o in s.rotor_cmd_rad_s]
    return M.MAVLink_servo_output_raw_message(s.time_usec & 0xFFFFFFFF, 0, *pwm, 0, 0, 0, 0)


def actuator_output_status(s: VehicleSnapshot):
    values = [float(o) for o in s.rotor_cmd_rad_s] + [0.0] * 28
    return M.MAVLink_actuator_output_status_message(s.time_usec, 0b1111, values)


def rc_channels(s: VehicleSnapshot):
    ch = list(s.rc_channels_us) + [0] * (18 - len(s.rc_channels_us))
    count = sum(1 for c in ch if c)
    return M.MAVLink_rc_channels_message(s.time_boot_ms, count, *ch[:18], s.rc_rssi)


def battery_status(s: VehicleSnapshot):
    cells = [65535] * 10
    cells[0] = int(min(65534, s.battery_voltage_v * 1000))  # total in cell 0 when cells are unknown
    return M.MAVLink_battery_status_message(0, M.MAV_BATTERY_FUNCTION_ALL, M.MAV_BATTERY_TYPE_LIPO, 32767, cells,
                                            int(min(32767, s.battery_current_a * 100)), -1, -1,
                                            int(round(s.battery_soc * 100)))  # fmt: skip


def radio_status(s: VehicleSnapshot):
    r = s.radio
    if not r:
        return None
    return M.MAVLink_radio_status_message(r.get("rssi", 255), r.get("remrssi", 255), r.get("txbuf", 100),
                                          r.get("noise", 0), r.get("remnoise", 0), r.get("rxerrors", 0),
                                          r.get("fixed", 0))  # fmt: skip


def sim_state(s: VehicleSnapshot):
    if s.truth_quaternion is None:  # no simulator behind the autopilot
        return None
    q = frames.quaternion_zup_to_ned(s.truth_quaternion)
    roll, pitch, yaw = frames.euler_zup_to_ned(*map(float, quat_to_euler(s.truth_quaternion)))
    ax, ay, az = frames.flu_to_frd(s.truth_specific_force_m_s2)
    gx, gy, gz = frames.flu_to_frd(s.truth_omega_rad_s)
    lat, lon, alt = _geodetic(s, s.truth_position_m)
    vn, ve, vd = frames.zup_to_ned(s.truth_velocity_m_s)
    return M.MAVLink_sim_state_message(*map(float, q), roll, pitch, yaw, float(ax), float(ay), float(az), float(gx),
                                       float(gy), float(gz), float(lat), float(lon), float(alt), 0.0, 0.0,
                                       float(vn), float(ve), float(vd), int(round(lat * 1e7)),
                                       int(round(lon * 1e7)))  # fmt: skip


def vfr_hud(s: VehicleSnapshot):
    lat, lon, alt = _geodetic(s, s.position_m)
    speed = float(np.hypot(s.velocity_m_s[0], s.velocity_m_s[1]))
    hdg = int(round(math.degrees(frames.wrap_pi(-float(s.euler_rad[2]))))) % 360
    thrust_fraction = float(np.mean(np.square(s.rotor_cmd_rad_s))) / s.rotor_speed_max_rad_s**2
    throttle = int(round(min(100.0, max(0.0, 100.0 * thrust_fraction))))
    return M.MAVLink_vfr_hud_message(speed, speed, hdg, throttle, float(alt), float(s.velocity_m_s[2]))


def mission_current(s: VehicleSnapshot):
    return M.MAVLink_mission_current_message(s.mission_seq, s.mission_total, s.mission_state, s.mission_mode)


def named_values(s: VehicleSnapshot) -> list:
    """Controller internals, as NAMED_VALUE_FLOAT (names up to 10 characters)."""
    t = s.time_boot_ms
    return [
        M.MAVLink_named_value_float_message(t, b"ctrl_us", float(s.controller_time_us)),
        M.MAVLink_named_value_float_message(t, b"ctrl_fb", float(s.controller_fallbacks)),
        M.MAVLink_named_value_float_message(t, b"miss_pct", float(s.deadline_miss_pct)),
        M.MAVLink_named_value_float_message(t, b"slip_s", float(s.schedule_slip_s)),
        M.MAVLink_named_value_float_message(t, b"loop_us", float(s.loop_compute_us)),
        M.MAVLink_named_value_float_message(t, b"innov_nis", float(s.innovation_nis)),
        M.MAVLink_named_value_float_message(t, b"ctrl_sdre", 1.0 if s.controller == "SDRE" else 0.0),
    ] + [M.MAVLink_named_value_float_message(t, name, float(value)) for name, value in s.extra_values]


def autopilot_version(s: VehicleSnapshot):
    return M.MAVLink_autopilot_version_message(s.capabilities, 0x01000000, 0x01000000, 0, 0, [0] * 8, [0] * 8, [0] * 8,
                                               0, 0, s.sysid, [0] * 18)  # fmt: skip


def system_time(s: VehicleSnapshot):
    return M.MAVLink_system_time_message(0, s.time_boot_ms)


def _i16(v: float) -> int:
    return int(max(-32767, min(32767, round(v))))


BUILDERS: dict[int, Callable[[VehicleSnapshot], object]] = {
    M.MAVLINK_MSG_ID_HEARTBEAT: heartbeat,
    M.MAVLINK_MSG_ID_SYS_STATUS: sys_status,
    M.MAVLINK_MSG_ID_ATTITUDE: attitude,
    M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: attitude_quaternion,
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: local_position_ned,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: global_position_int,
    M.MAVLINK_MSG_ID_GPS_RAW_INT: gps_raw_int,
    M.MAVLINK_MSG_ID_HOME_POSITION: home_position,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: extended_sys_state,
    M.MAVLINK_MSG_ID_HIGHRES_IMU: highres_imu,
    M.MAVLINK_MSG_ID_DISTANCE_SENSOR: distance_sensor,
    M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: servo_output_raw,
    M.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS: actuator_output_status,
    M.MAVLINK_MSG_ID_RC_CHANNELS: rc_channels,
    M.MAVLINK_MSG_ID_BATTERY_STATUS: battery_status,
    M.MAVLINK_MSG_ID_RADIO_STATUS: radio_status,
    M.MAVLINK_MSG_ID_SIM_STATE: sim_state,
    M.MAVLINK_MSG_ID_VFR_HUD: vfr_hud,
    M.MAVLINK_MSG_ID_MISSION_CURRENT: mission_current,
    M.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT: named_values,
    M.MAVLINK_MSG_ID_AUTOPILOT_VERSION: autopilot_version,
    M.MAVLINK_MSG_ID_SYSTEM_TIME: system_time,
}


def build(msg_id: int, snapshot: VehicleSnapshot) -> list:
    """The message(s) for ``msg_id`` from ``snapshot`` (empty when there is nothing to report)."""
    out = BUILDERS[msg_id](snapshot)
    if out is None:
        return []
    return out if isinstance(out, list) else [out]
