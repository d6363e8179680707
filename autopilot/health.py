"""The vehicle's condition as flight software judges it: SYS_STATUS bits, pre-arm checks, failsafe inputs.

:class:`Health` owns no flight state but the RC receiver's latch: it reads
the parts it is handed (the latest readings, the estimate, the modes, the
failsafes, the battery estimate, the link's counters), as PX4's commander
reads the topics it subscribes to.  What it reports is what
MAVLink clients gate on (MAVSDK's ``is_global_position_ok``, MAVProxy's
health display) and what the arming check refuses on.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from autopilot.flight.failsafes import Failsafe, FailsafeInputs, estimator_judged_counts
from autopilot.flight.pilot_inputs import finite
from autopilot.wire._dialect import mavlink as M

if TYPE_CHECKING:
    from autopilot.arrivals import LatestReadings
    from autopilot.autopilot import AutopilotOptions
    from autopilot.battery import BatteryEstimator
    from autopilot.flight.failsafes import FailsafeMonitor
    from autopilot.flight.modes import ModeMachine
    from autopilot.mavlink.params import ParamStore
    from autopilot.mavlink.vehicle import VehicleProtocol
    from autopilot.onboard import Onboard
    from sim.params import Ultrasonic

SETTLE_S = 2.0  # the estimator's start-up transient: no arming before this much time has run
SETTLED_ALT_STD_M = 0.05  # ...nor while the altitude estimate is this uncertain
SONAR_HEALTH_S = 0.5  # no valid ranging this long: the ultrasonic's SYS_STATUS health bit clears
GPS_HEALTH_S = 0.5  # no fix this long: the GPS bit's health clears, GPS_RAW_INT says NO_FIX
POSITION_AID_S = 1.0  # no fix this long: the horizontal position estimate is not valid (modes needing it refused)
ESTIMATOR_COUNTS_S = 0.1  # how often the estimator's gate counters are read for the failsafe

SENSORS_PRESENT = (
    M.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | M.MAV_SYS_STATUS_SENSOR_3D_MAG
    | M.MAV_SYS_STATUS_SENSOR_LASER_POSITION  # the ultrasonic height sensor (no sonar bit in MAVLink)
    | M.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | M.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | M.MAV_SYS_STATUS_SENSOR_BATTERY
    | M.MAV_SYS_STATUS_AHRS
    | M.MAV_SYS_STATUS_PREARM_CHECK
)


class Health:
    """SYS_STATUS bits, pre-arm checks, the validity of the estimate and the failsafes' inputs, of one autopilot.

    Parameters
    ----------
    options : AutopilotOptions
        Which sensors are fitted (barometer, position sensor).
    ultrasonic : sim.params.Ultrasonic
        The height sensor's range.
    clock, link_clock : callable
        The time of the last sample, s, and the link's clock (the GCS-link check).
    onboard : callable
        The estimator and controllers now (:class:`Onboard`; rebuilt on a rate change).
    latest : LatestReadings
        When each sensor last reported.
    battery : BatteryEstimator
    params : ParamStore
        BAT_LOW_THR.
    modes : ModeMachine
        Armed, flying, the geofence, the pre-arm tilt limit.
    failsafes : FailsafeMonitor
        The active failsafes, COM_POS_FS_EPH and the GCS-link timeout.
    protocol : VehicleProtocol
        The RC input counters and when a ground station was last heard.
    gyro_calibrating, calibrating : callable
        The IMU's gyro calibration runs; a sensor calibration runs (no arming during either).

    All are read, never written.
    """

    def __init__(self, options: AutopilotOptions, ultrasonic: Ultrasonic, *, clock: Callable[[], float],
                 link_clock: Callable[[], float], onboard: Callable[[], Onboard], latest: LatestReadings,
                 battery: BatteryEstimator, params: ParamStore, modes: ModeMachine, failsafes: FailsafeMonitor,
                 protocol: VehicleProtocol, gyro_calibrating: Callable[[], bool],
                 calibrating: Callable[[], bool]) -> None:  # fmt: skip
        self._options, self._ultrasonic = options, ultrasonic
        self._clock, self._link_clock, self._onboard = clock, link_clock, onboard
        self._latest, self._battery, self._params = latest, battery, params
        self._modes, self._failsafes, self._protocol = modes, failsafes, protocol
        self._gyro_calibrating, self._calibrating = gyro_calibrating, calibrating
        self._rc_seen = False
        o = options
        self._altitude_sources = (("barometer",) if o.barometer else ()) + (("GPS",) if o.position_sensor else ())
        self._estimator_counts: tuple[tuple[str, int, int], ...] = ()
        self._estimator_counts_at = -math.inf

    def failsafe_inputs(self, x: np.ndarray, link_now_s: float | None, controller_fallback: str | None) -> FailsafeInputs:
        """What the failsafe monitor judges this sample, on the state estimate ``x`` the controller flies."""
        return self.control_inputs(x, link_now_s, controller_fallback)[1]

    def control_inputs(self, x: np.ndarray, link_now_s: float | None,
                       controller_fallback: str | None) -> tuple[bool, FailsafeInputs]:  # fmt: skip
        """`position_valid` and `failsafe_inputs`, as a control sample asks for both: the covariance read once."""
        now = self._clock()
        latest = self._latest
        if now >= self._estimator_counts_at + ESTIMATOR_COUNTS_S:
            self._estimator_counts = estimator_judged_counts(self._onboard().estimator.counters)
            self._estimator_counts_at = now
        modes = self._modes
        # without a position sensor the horizontal position is not known: the ceiling only
        fence = modes.fence_violation(x) if modes.flying else None  # (it reads x[0:3] only)
        eph_m, std_z_m = self._position_stds_m()
        position_valid = self._position_valid(now, eph_m)
        sensor = self._options.position_sensor
        baro_s, fix_s = latest.baro_s, latest.fix_s if sensor else -math.inf
        return position_valid, FailsafeInputs(
            now,  # time_s (the fields in order, as positional arguments: every sample)
            now if link_now_s is None else link_now_s,  # link_time_s
            self._protocol.gcs_last_link_s,  # gcs_last_s
            self._battery.soc,  # battery_soc
            latest.sonar_valid_s,  # ultrasonic_valid_s
            fix_s if fix_s > baro_s else baro_s,  # altitude_valid_s: max(baro_s, fix_s)
            self._altitude_sources,  # altitude_sources
            std_z_m,  # altitude_std_m
            self._estimator_counts,  # estimator_counts
            finite(x),  # estimate_finite
            controller_fallback,  # controller_fallback
            fence,  # outside_fence
            position_valid,  # position_valid
        )

    def _position_stds_m(self) -> tuple[float, float]:
        """The estimate's horizontal (the larger of x and y) and vertical 1-sigma errors, m (0 for the truth)."""
        p = getattr(self._onboard().estimator, "covariance", None)
        if p is None:  # the truth passed through
            return 0.0, 0.0
        item = p.item  # (Python floats straight from the array: no numpy scalar a sample)
        return math.sqrt(max(item(0, 0), item(1, 1), 0.0)), math.sqrt(max(item(2, 2), 0.0))

    def _position_valid(self, now: float, eph_m: float) -> bool:
        if not self._options.position_sensor or now - self._latest.fix_s > POSITION_AID_S:
            return False
        return eph_m <= self._failsafes.config.position_eph_max_m

    @property
    def gps_fix(self) -> bool:
        """The position sensor (a GPS to MAVLink) is fitted and gave a fix within `GPS_HEALTH_S`."""
        return self._options.position_sensor and self._clock() - self._latest.fix_s <= GPS_HEALTH_S

    def estimator_settled(self) -> bool:
        """Past the estimator's start-up transient (`SETTLE_S`) with a certain altitude: no arming before."""
        return self._clock() >= SETTLE_S and self._onboard().estimator.estimate.std[2] <= SETTLED_ALT_STD_M

    def position_valid(self) -> bool:
        """The horizontal position estimate is valid (as PX4's ``xy_valid``): modes needing it may fly.

        The position sensor is fitted, gave a fix within `POSITION_AID_S`,
        and the estimate's horizontal 1-sigma error is below COM_POS_FS_EPH.
        """
        now = self._clock()
        return self._position_valid(now, self._position_stds_m()[0])

    def altitude_std_m(self) -> float:
        """The altitude estimate's 1-sigma error, m (0 for the truth passed through)."""
        return self._position_stds_m()[1]

    def preflight_problems(self) -> list[str]:
        """The failed pre-arm checks, in words."""
        now = self._clock()
        problems = []
        if now - self._latest.imu_s > 0.1:
            problems.append("IMU not responding")
        elif self._gyro_calibrating():
            problems.append("gyro calibrating")
        elif self._calibrating():
            problems.append("calibration in progress")  # PX4's commander refuses to arm while it calibrates
        if now - self._latest.sonar_s > 0.5:
            problems.append("ultrasonic sensor not responding")
        est = self._onboard().estimator.estimate
        if not self.estimator_settled():
            problems.append("estimator not settled")
        x = est.x
        if max(abs(x[6]), abs(x[7])) > self._modes.config.arm_max_tilt_rad:
            problems.append("not level")
        if self._battery.soc < self._params.get("BAT_LOW_THR"):
            problems.append(f"battery low ({100 * self._battery.soc:.0f}%)")
        if self._failsafes.gcs_link_lost(self._link_clock(), self._protocol.gcs_last_link_s):
            problems.append("GCS link lost")  # arming now would be disarmed by the GCS-link failsafe at once
        return problems

    def sensors_present(self) -> int:
        """SYS_STATUS present (and enabled) bits: the sensors and controllers, and the geofence when it is on."""
        fence = self._modes.fence.enabled
        rc = self._rc_seen or self._protocol.counters.rc_override > 0 or self._protocol.counters.manual_control > 0
        self._rc_seen = rc
        return (SENSORS_PRESENT | (M.MAV_SYS_STATUS_GEOFENCE if fence else 0)
                | (M.MAV_SYS_STATUS_SENSOR_RC_RECEIVER if rc else 0)
                | (M.MAV_SYS_STATUS_SENSOR_GPS if self._options.position_sensor else 0)
                | (M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE if self._options.barometer else 0))  # fmt: skip

    def sensor_health(self) -> int:
        """SYS_STATUS health bits: a clear bit is a failed sensor or an active failsafe (see the README table)."""
        now = self._clock()
        health = self.sensors_present()
        active = self._failsafes.active
        if Failsafe.RC in active:
            health &= ~M.MAV_SYS_STATUS_SENSOR_RC_RECEIVER
        if Failsafe.ESTIMATOR in active:
            health &= ~M.MAV_SYS_STATUS_AHRS
        if Failsafe.CONTROLLER in active:
            health &= ~M.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
        if Failsafe.ULTRASONIC in active:
            health &= ~(M.MAV_SYS_STATUS_SENSOR_LASER_POSITION | M.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL)
        if active & (Failsafe.BATTERY_CRITICAL | Failsafe.BATTERY_EMERGENCY):
            health &= ~M.MAV_SYS_STATUS_SENSOR_BATTERY
        position_m = self._onboard().estimator.estimate.x[0:3]
        if health & M.MAV_SYS_STATUS_GEOFENCE and not self._modes.inside_fence(position_m):
            health &= ~M.MAV_SYS_STATUS_GEOFENCE  # breached (clients read a clear health bit as a breach)
        elif not self._modes.fence.enabled:
            health |= M.MAV_SYS_STATUS_GEOFENCE  # no fence: not present, and not a breach (MAVProxy reads health alone)
        latest = self._latest
        if now - latest.imu_s > 0.1:
            health &= ~(M.MAV_SYS_STATUS_SENSOR_3D_GYRO | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
                        | M.MAV_SYS_STATUS_SENSOR_3D_MAG | M.MAV_SYS_STATUS_AHRS)  # fmt: skip
        us = self._ultrasonic
        below_max = self._onboard().last_x_hat[2] < us.range_max_m  # above its range a silent ultrasonic is healthy
        if now - latest.sonar_s > SONAR_HEALTH_S or (
            self._modes.flying and below_max and now - latest.sonar_valid_s > SONAR_HEALTH_S
        ):
            health &= ~M.MAV_SYS_STATUS_SENSOR_LASER_POSITION
        if self._options.barometer and now - latest.baro_s > SONAR_HEALTH_S:
            health &= ~M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
        if self._battery.soc < self._params.get("BAT_LOW_THR"):
            health &= ~M.MAV_SYS_STATUS_SENSOR_BATTERY
        if not (self.gps_fix and self.position_valid() and self.estimator_settled()):
            # failed (SIM_GPS_FAIL), silent, or the estimate not (yet) good enough: MAVSDK's is_global_position_ok,
            # the gate of every MAVSDK example before it arms (open before the estimator settled, arming was denied)
            health &= ~M.MAV_SYS_STATUS_SENSOR_GPS
        if self.preflight_problems():
            health &= ~M.MAV_SYS_STATUS_PREARM_CHECK
        return health
