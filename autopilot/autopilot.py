"""The onboard software as one object: estimator and controllers, modes, failsafes, MAVLink.

:class:`Autopilot` never sees the world it flies: it is handed what the
sensors read and what the battery monitor measures, and returns rotor
commands and the datagrams to send.  It is sans IO: :meth:`receive` takes
datagrams; :meth:`step` is one control sample, :meth:`sense` (what arrived,
then telemetry) followed by :meth:`control` (failsafes -> modes pick the
setpoint -> estimator and controller (:class:`Onboard`) -> rotor commands).
:class:`autopilot.sitl.simulated_vehicle.SimulatedVehicle` joins it to the
simulated world (and calls the halves around the world's advance, so that a
datagram received between two samples is answered after the telemetry of
the first, as a flight controller's MAVLink task runs between its samples);
:mod:`autopilot.sitl.loop` paces that (real time, N x, lockstep) and does
the IO.

Hostile traffic cannot stall the loop: :meth:`Autopilot.receive` stops
decoding once the datagrams of one control period have cost
`RX_BUDGET_FRACTION` of the period (the rest are dropped and counted as a
flood); the first `RX_ALWAYS` datagrams of a period are always decoded (a
ground station sends far fewer), so a slow moment never costs a command.

The ``SIM_*`` parameters live in the parameter set (as PX4 SITL's do), but
the autopilot gives them no meaning: the simulator reads them
(:mod:`sim.faults`).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from autopilot import parameters as P
from autopilot.arrivals import LatestReadings
from autopilot.battery import BatteryEstimator
from autopilot.flight import sticks as stick_map
from autopilot.flight.calibration import Calibrations
from autopilot.flight.sensor_corrections import ImuCorrections
from autopilot.control.limits import FeedbackRatios, limit_setpoint
from autopilot.control.linearize import hover_wrench
from autopilot.estimation.options import parse_estimator
from autopilot.flight.failsafes import Failsafe, FailsafeInputs, FailsafeMonitor, estimator_judged_counts
from autopilot.wire._dialect import mavlink
from autopilot.wire.signing import MessageSigning
from autopilot.mavlink.telemetry import DEFAULT_RATES_HZ, GpsReport, VehicleSnapshot
from autopilot.mavlink.vehicle import VehicleProtocol
from autopilot.flight.modes import Estimate, LandedState, ModeMachine, px4_custom_mode
from autopilot.onboard import Onboard
from sim.euler_model import EulerModelParams
from sim.params import Vehicle
from sim.readings import BatteryReading, SensorReadings

_log = logging.getLogger(__name__)
M = mavlink

_SETTLE_S = 2.0  # the estimator's start-up transient: no arming before this much time has run
_SETTLED_ALT_STD_M = 0.05  # ...nor while the altitude estimate is this uncertain

_SENSORS_PRESENT = (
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
#: The position sensor's bits when it is fitted: the sensor (motion-capture/UWB-like: MAVLink's vision-position
#: bit) and the horizontal position control it makes possible.


#: Share of a control period the datagrams received in it may cost before the rest are dropped (a flood).
RX_BUDGET_FRACTION = 0.25
#: Datagrams per control period decoded whatever they cost (a ground station sends one or two).
RX_ALWAYS = 8
_ESTIMATOR_COUNTS_S = 0.1  # how often the estimator's gate counters are read for the failsafe
_SONAR_HEALTH_S = 0.5  # no valid ranging this long: the ultrasonic's SYS_STATUS health bit clears
_GPS_HEALTH_S = 0.5  # no fix this long: the GPS bit's health clears, GPS_RAW_INT says NO_FIX
_POSITION_AID_S = 1.0  # no fix this long: the horizontal position estimate is not valid (modes needing it refused)
#: NAMED_VALUE_FLOATs of input and signing counters sent per NAMED_VALUE_FLOAT emission, in rotation.
_COUNTERS_PER_EMISSION = 4
DEFAULT_NAMED_VALUE_HZ = DEFAULT_RATES_HZ[M.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT]


@dataclass(frozen=True)
class AutopilotOptions:
    """What the command line configures (see ``quad-autopilot --help``)."""

    controller: str = "lqg"  # lqg or sdre
    estimator: str | None = None  # an estimator spec (paper, default-gate, ...): sets KF_SWITCHES; None keeps it
    rate_hz: float = 500.0
    plant_rate_hz: float = 1000.0
    system_id: int = 1
    home: tuple[float, float, float] = (47.397742, 8.545594, 488.0)  # lat deg, lon deg, ground AMSL m
    position_sensor: bool = False
    barometer: bool = True  # every SITL has one; the paper's sensor set (IMU + ultrasonic) has none
    seed: int = 0
    params_file: Path | None = None  # loaded at start (if it exists), rewritten atomically on every change
    params_skip_bad: bool = False  # a bad entry in params_file is skipped and announced, not fatal (stored state)
    wipe_params: bool = False  # start from the defaults, ignoring params_file's values (and overwrite it)
    identity: str = "px4"  # HEARTBEAT autopilot type: "px4" (default) or "generic"; custom_mode is PX4's either way
    signing_key: bytes | None = None  # MAVLink 2 signing: sign all we send, act only on signed input
    signing_link_id: int = 0
    faults: tuple[tuple[float, str, float], ...] = ()  # (simulated s, parameter, value): set at that time


class GyroCalibration(Protocol):
    """The IMU's own at-rest gyro calibration, as its driver commands it (``sim.sensors.Imu`` is one)."""

    def calibrate_gyro(self, duration_s: float) -> None: ...

    @property
    def calibrating(self) -> bool: ...


class Autopilot:
    """Estimator, controllers, modes, failsafes and the MAVLink core, on readings handed in.

    Parameters
    ----------
    vehicle : Vehicle
        The model the onboard software is designed on (airframe, rotors, sensors, battery).
    options : AutopilotOptions
        ``seed``, ``plant_rate_hz`` and ``faults`` are the simulator's (``SimulatedVehicle`` reads them).
    clock : callable
        Unix seconds, the clock of the signing timestamps (``time.time``).
    initial_state : (12,) array or None
        Where the estimator starts (and the local origin): the vehicle at rest
        where it was switched on; None: at rest at the origin.
    battery : BatteryReading or None
        The battery monitor's reading at power-up.
    gyro : GyroCalibration or None
        The IMU's calibration, for MAV_CMD_PREFLIGHT_CALIBRATION and the
        pre-arm check; None: an IMU that needs no command.
    simulator_state : callable or None
        The simulator's true state (quaternion, position_m, velocity_m_s,
        omega_rad_s, specific_force_m_s2), relayed as SIM_STATE as PX4 and
        ArduPilot SITL do; never read by the flight code.  None: no SIM_STATE.
    """

    def __init__(self, vehicle: Vehicle, options: AutopilotOptions = AutopilotOptions(),
                 clock: Callable[[], float] = time.time, *, initial_state=None,
                 battery: BatteryReading | None = None, gyro: GyroCalibration | None = None,
                 simulator_state: Callable[[], object] | None = None):  # fmt: skip
        if options.identity not in ("px4", "generic"):
            raise ValueError(f"identity: must be px4 or generic, got {options.identity!r}")
        if options.controller not in ("lqg", "sdre"):
            raise ValueError(f"controller: must be lqg or sdre, got {options.controller!r}")
        self.vehicle = vehicle
        self.options = options
        self.time_s = 0.0
        self.params = P.make_store()
        self._params_skipped: list[tuple[str, str]] = []
        if options.params_file is not None and Path(options.params_file).exists() and not options.wipe_params:
            # raises ParamFileError naming the entry (unless skipping: then announced once the link is up)
            self.params.load(options.params_file, self._params_skipped if options.params_skip_bad else None)
        self._fault_restore: dict[str, float] = {}  # value before a scheduled fault, written to the file instead
        self._fault_writing = False
        self.params.set("QP_CTRL", 1 if options.controller == "sdre" else 0)
        self.params.set("QP_CTRL_RATE", options.rate_hz)
        if options.estimator is not None:
            chosen = parse_estimator(options.estimator)
            if options.barometer and not chosen.time_varying:
                raise ValueError(f"estimator: {options.estimator}'s fixed gains cannot fuse the barometer "
                                 "(fly without it, or add +time_varying)")  # fmt: skip
            self.params.set("KF_SWITCHES", chosen.bits())
        elif options.barometer and not P.estimator_options(self.params).time_varying:
            # stored by a flight without a barometer: fixed gains cannot fuse one
            stored = int(self.params.get("KF_SWITCHES"))
            if not options.params_skip_bad:
                raise ValueError(f"KF_SWITCHES: {stored} (fixed gains) cannot fuse the barometer this vehicle has")
            self.params.reset("KF_SWITCHES")
            self._params_skipped.append(("KF_SWITCHES", f"{stored} has fixed gains, which cannot fuse the barometer: "
                                                        "the default is used"))  # fmt: skip
        self.ground_z_m = vehicle.airframe.landing_gear_height_m
        if initial_state is None:
            initial_state = np.zeros(12)
            initial_state[2] = self.ground_z_m
        self._initial_state = np.array(initial_state, dtype=float)
        if self._initial_state.shape != (12,) or not np.all(np.isfinite(self._initial_state)):
            raise ValueError(f"initial_state: must be 12 finite numbers, got {initial_state!r}")
        self._gyro = gyro
        self._simulator_state = simulator_state
        self.battery = BatteryEstimator(vehicle.battery, battery)
        em = EulerModelParams.from_vehicle(vehicle)
        self.hover_thrust_n = float(hover_wrench(em)[0])
        self._build_onboard()
        self.onboard.warm_up()  # compile both controllers now, not at the first switch in flight
        self._feedback_ratios = self._ratios()
        self.modes = ModeMachine(self._mode_config(), options.position_sensor, self.ground_z_m,
                                 self.hover_thrust_n)  # fmt: skip
        self.protocol = VehicleProtocol(self.modes, self.params, options.system_id, preflight=self.preflight_problems,
                                        origin_geodetic=options.home,
                                        local_origin_m=tuple(self._initial_state[0:3]))  # fmt: skip
        if options.signing_key is not None:
            self.protocol.codec.enable_signing(MessageSigning(options.signing_key, options.signing_link_id, clock))
        self.failsafes = FailsafeMonitor(P.failsafe_config(self.params), self.modes)
        self.calibration = Calibrations(self._start_gyro_calibration, self._gyro_calibrating,
                                        lambda: self.modes.armed, self.params, vehicle.environment.gravity_m_s2)  # fmt: skip
        self.imu_corrections = ImuCorrections(self.params)  # the stored calibration, on every IMU reading
        #: who hears the vehicle's STATUSTEXTs as they are said (the simulated calibration bench: a person's eyes)
        self.text_listeners: list = []
        self.protocol.commands.register(M.MAV_CMD_PREFLIGHT_CALIBRATION, self.calibration.handle)
        self._motion_limits = P.motion_limits(self.params)
        self.blackout_dropped = 0  # datagrams in and out the link lost (the harness counts them: count_link_loss)
        self.rx_datagrams = 0  # every datagram handed to receive()
        self.rx_flood_dropped = 0  # datagrams dropped for the receive budget
        self.failsafe_errors = 0  # the failsafe monitor raised (a bug; logged, telemetered as fs_errors)
        self._rx_spent_s = 0.0
        self._rx_count = 0
        self.params.add_validator(P.validate)
        self.params.add_validator(self._validate_param)
        self.params.subscribe(self._param_changed)
        for name, reason in self._params_skipped:
            self.protocol.announce(f"Stored parameter {name} skipped: {reason}", M.MAV_SEVERITY_WARNING)
        if options.wipe_params:
            self._save_params()
        self.samples = 0
        self.deadline_misses = 0
        self.schedule_slip_s = 0.0  # wall seconds of control periods the scheduler skipped after stalls (loop.py)
        self.loop_compute_s = 0.0
        self._control_began = time.perf_counter()
        self._ctrl_us_window: list[float] = []
        self._median_us, self._median_at = 0.0, -1000  # cached median of the window, and when it was taken
        self.fallbacks = 0
        self._readings = None
        self.latest = LatestReadings()
        self._altitude_sources = (("barometer",) if options.barometer else ()) + (("GPS",) if options.position_sensor
                                                                                   else ())  # fmt: skip
        self.setpoint = None  # the last sample's setpoint after the limits (None: idle on the ground)
        self._cmd = np.zeros(4)
        self.radio_fields: dict = {}
        self._fallback: str | None = None  # the SDRE's fallback in the last sample, with its reason
        self._estimator_counts: tuple[tuple[str, int, int], ...] = ()
        self._estimator_counts_at = -math.inf
        self._rc_seen = False
        self._link_now_s: float | None = None  # the link clock of the last receive or step (None: simulated time)

    # ------------------------------------------------------------ configuration
    def _mode_config(self):
        """The parameters' mode configuration; ALTCTL kept inside the ultrasonic's beam when it is the only height
        sensor (the paper's electronics: beyond the beam the height goes unmeasured and the failsafe lands)."""
        if self.options.barometer or self.options.position_sensor:
            return P.mode_config(self.params)
        beam = self.vehicle.sensors.ultrasonic.beam_half_angle_rad
        return P.mode_config(self.params, altitude_tilt_max_rad=stick_map.range_tilt_max_rad(beam))

    def _build_onboard(self) -> None:
        """The estimator and controllers at QP_CTRL_RATE; a rebuild starts from the current estimate."""
        self.rate_hz = float(self.params.get("QP_CTRL_RATE"))
        self.dt_s = 1.0 / self.rate_hz
        old = getattr(self, "onboard", None)
        x0 = self._initial_state if old is None else np.array(old.estimator.estimate.x)
        self.onboard = Onboard(self.vehicle, "sdre" if self.params.get("QP_CTRL") == 1 else "lqg",
                               P.estimator_options(self.params),
                               self.rate_hz, initial_state=x0,
                               weights=P.lqr_weights(self.params),
                               position_sensor=self.options.position_sensor, barometer=self.options.barometer,
                               estimator_noise=P.estimator_noise(self.params, self.vehicle),
                               gate_probability=float(self.params.get("KF_GATE")))  # fmt: skip

    def _ratios(self) -> FeedbackRatios:
        """The cascade inside the hover LQR gain (the SDRE's near hover), for the motion limits."""
        return FeedbackRatios.from_gain(self.onboard._controller("lqr").gain("position"))

    def _validate_param(self, name: str, value) -> str | None:
        if name.startswith("KF_") and self.modes.armed:
            return f"{name} can only change while disarmed (the filter is rebuilt)"
        if name == "KF_SWITCHES" and self.options.barometer and P.validate(name, value) is None:
            from autopilot.estimation.options import from_bits

            if not from_bits(value).time_varying:
                return "KF_SWITCHES: fixed gains (time_varying off) cannot fuse the barometer this vehicle has"
        if name == "QP_CTRL_RATE" and self.modes.armed:
            return "QP_CTRL_RATE can only change while disarmed"
        return None

    def _param_changed(self, name: str, value) -> None:
        if name == "QP_CTRL":
            label = "SDRE" if value == 1 else "LQG"
            self.onboard.switch_controller("sdre" if value == 1 else "lqr")
            self.protocol.announce(f"Controller switched to {label}")
        elif name.startswith("LQR_"):
            weights = P.lqr_weights(self.params)
            for ctrl in self.onboard._controllers.values():
                ctrl.set_weights(weights)
        elif name == "QP_CTRL_RATE":
            self._build_onboard()
        elif name in ("SDRE_FACTOR", "SDRE_TILT_Q"):
            self.onboard.configure_sdre("wrench" if self.params.get("SDRE_FACTOR") == 1 else "vertical_thrust",
                                        bool(self.params.get("SDRE_TILT_Q")))  # fmt: skip
        elif name.startswith("KF_"):
            self.onboard.retune_estimator(P.estimator_noise(self.params, self.vehicle), float(self.params.get("KF_GATE")),
                                          P.estimator_options(self.params))  # fmt: skip
            if name == "KF_SWITCHES":
                self.protocol.announce(f"Estimator switches: {self.onboard.estimator_name}")
        # the mode machine's and the failsafes' configuration: cheap to rebuild, so always (nothing to forget)
        self.modes.config = self._mode_config()
        self.failsafes.config = P.failsafe_config(self.params)
        self._motion_limits = P.motion_limits(self.params)
        if name.startswith("LQR_"):
            self._feedback_ratios = self._ratios()
        if not self._fault_writing:
            self._fault_restore.pop(name, None)  # a deliberate write of a faulted parameter is kept
        self._save_params()

    def _save_params(self) -> None:
        """Write the parameter file, if any, with scheduled faults' values left out (a fault is not a setting)."""
        if self.options.params_file is None:
            return
        try:
            Path(self.options.params_file).parent.mkdir(parents=True, exist_ok=True)
            self.params.save(self.options.params_file, self._fault_restore)
        except OSError as err:  # the vehicle keeps flying; the operator is told
            self.protocol.announce(f"Could not save parameters: {err.strerror}", M.MAV_SEVERITY_ERROR)

    def announce(self, text: str, severity: int = M.MAV_SEVERITY_INFO) -> None:
        """A STATUSTEXT to every ground station (the harness tells of the faults it injects this way)."""
        self.protocol.announce(text, severity)

    def set_scheduled(self, name: str, value: float) -> None:
        """Set a parameter as a scheduled change (``--fault``): the parameter file keeps the value before it."""
        self._fault_restore.setdefault(name, self.params.get(name))
        self._fault_writing = True
        try:
            result = self.params.set(name, value)
        finally:
            self._fault_writing = False
        if not result.accepted:
            self.protocol.announce(f"Scheduled {name} = {value:g} refused: {result.reason}", M.MAV_SEVERITY_ERROR)

    def count_link_loss(self, received: int = 0, sent: int = 0) -> None:
        """Datagrams the link lost before they reached us / after we sent them (telemetered as rx_blkout)."""
        self.rx_datagrams += received
        self.blackout_dropped += received + sent

    def _start_gyro_calibration(self, duration_s: float) -> None:
        if self._gyro is not None:
            self._gyro.calibrate_gyro(duration_s)

    def _gyro_calibrating(self) -> bool:
        return self._gyro is not None and self._gyro.calibrating

    # ------------------------------------------------------------ checks
    def preflight_problems(self) -> list[str]:
        """The failed pre-arm checks, in words."""
        problems = []
        if self.time_s - self.latest.imu_s > 0.1:
            problems.append("IMU not responding")
        elif self._gyro_calibrating():
            problems.append("gyro calibrating")
        elif self.calibration.running:
            problems.append("calibration in progress")  # PX4's commander refuses to arm while it calibrates
        if self.time_s - self.latest.sonar_s > 0.5:
            problems.append("ultrasonic sensor not responding")
        est = self.onboard.estimator.estimate
        if not self.estimator_settled():
            problems.append("estimator not settled")
        x = est.x
        if max(abs(x[6]), abs(x[7])) > self.modes.config.arm_max_tilt_rad:
            problems.append("not level")
        if self.battery.soc < self.params.get("BAT_LOW_THR"):
            problems.append(f"battery low ({100 * self.battery.soc:.0f}%)")
        link_now = self.time_s if self._link_now_s is None else self._link_now_s
        if self.failsafes.gcs_link_lost(link_now, self.protocol.gcs_last_link_s):
            problems.append("GCS link lost")  # arming now would be disarmed by the GCS-link failsafe at once
        return problems

    # ------------------------------------------------------------ IO, sans IO
    def receive(self, data: bytes, link_now_s: float | None = None) -> list[bytes]:
        """A datagram from a ground station; returns the replies.

        Dropped unread once this control period's datagrams have cost
        `RX_BUDGET_FRACTION` of the period (a flood: counted in
        ``rx_flood_dropped``).
        """
        self.rx_datagrams += 1
        self._link_now_s = link_now_s
        if self._rx_count >= RX_ALWAYS and self._rx_spent_s > RX_BUDGET_FRACTION * self.dt_s:
            self.rx_flood_dropped += 1
            return []
        t0 = time.perf_counter()
        out = self.protocol.receive(data, self.time_s, link_now_s)
        self._rx_spent_s += time.perf_counter() - t0
        self._rx_count += 1
        return out

    def step(self, time_s: float, readings: SensorReadings | None, battery: BatteryReading | None,
             link_now_s: float | None = None) -> tuple[np.ndarray, list[bytes]]:
        """One control sample at ``time_s``: what arrived since the last, then the commands for the next period.

        Parameters
        ----------
        time_s : float
            Now, s (simulated or the vehicle's clock); not before the last sample.
        readings : SensorReadings or None
            What the sensors reported since the last sample.
        battery : BatteryReading or None
            The battery monitor's latest reading.
        link_now_s : float or None
            The link's clock (monotonic s) for the link timeouts; None: ``time_s``.

        Returns
        -------
        rotor_cmd_rad_s : (4,) ndarray
            Rotor speed commands to hold until the next sample.
        frames : list of bytes
            The MAVLink frames to send.
        """
        frames_out = self.sense(time_s, readings, battery, link_now_s)
        return self.control(link_now_s), frames_out

    def sense(self, time_s: float, readings: SensorReadings | None, battery: BatteryReading | None,
              link_now_s: float | None = None) -> list[bytes]:
        """Take what arrived during the period that ends at ``time_s``; the telemetry then due."""
        if not time_s >= self.time_s:
            raise ValueError(f"time_s: must not go back (last {self.time_s!r}), got {time_s!r}")
        self._link_now_s = link_now_s
        if self.calibration.running and readings is not None:
            self.calibration.note_imu(readings.imu, self.time_s)  # the raw reading: what a calibration measures
        readings = self.imu_corrections.readings(readings)  # the stored calibration applied
        self._readings = readings
        self.latest.note(readings, self.time_s)  # stamped with the time of the sample whose period they arrived in
        if battery is not None:
            self.battery.update(battery)
        for severity, text in self.calibration.tick(self.time_s):
            self.protocol.announce(text, severity)
            for listener in self.text_listeners:
                listener(text, self.time_s)
        self.time_s = time_s
        self.samples += 1
        self.loop_compute_s = time.perf_counter() - self._control_began
        return self.protocol.tick(self.snapshot, self.time_s, link_now_s)  # built only when telemetry is due

    def control(self, link_now_s: float | None = None) -> np.ndarray:
        """Failsafes, modes and the controller on the readings :meth:`sense` took; the rotor commands (rad/s)."""
        self._control_began = time.perf_counter()
        self._rx_spent_s, self._rx_count = 0.0, 0
        self._link_now_s = link_now_s
        x = self.onboard.last_x_hat  # the estimator has not moved since the last sample (no full estimate built)
        estimate = Estimate(x[0:3], x[3:6], x[6:9], position_valid=self.position_valid())
        try:
            self.failsafes.update(self._failsafe_inputs(x, link_now_s))
        except Exception:  # a bug in a failsafe must not take the control loop down with it
            self.failsafe_errors += 1
            _log.exception("failsafe monitor raised")
            if self.failsafe_errors == 1:
                self.protocol.announce("Failsafe monitor error (see the log); flying on", M.MAV_SEVERITY_CRITICAL)
        thrust_cmd = None if self.onboard.last_output is None else float(self.onboard.last_output.wrench_applied[0])
        setpoint = self.modes.update(self.time_s, estimate, thrust_cmd)
        if setpoint is not None:  # PX4's tilt and speed limits, in every mode
            setpoint = limit_setpoint(setpoint, x, self._motion_limits, self._feedback_ratios)
        self.setpoint = setpoint  # what the controller flies (the flight log reads it)
        if self.modes.needs_controller_reset:
            self.onboard.reset()
            self.modes.needs_controller_reset = False
        cmd = self.onboard.step(self.time_s, self._readings, setpoint)
        if not self.modes.armed:
            cmd = np.zeros(4)
        elif setpoint is None:
            cmd = np.full(4, self.vehicle.rotors.speed_min_rad_s)  # armed on the ground: idle
        out = self.onboard.last_output
        self._fallback = None
        if out is not None and out.fallback:
            self.fallbacks += 1
            self._fallback = f"the {out.fallback.replace('_', ' ')} gain ({out.info.get('failure', '?')})"
        if out is not None:
            self._ctrl_us_window.append(out.compute_time_s * 1e6)
            if len(self._ctrl_us_window) > 250:
                del self._ctrl_us_window[:125]
        self._cmd = cmd
        return cmd

    @property
    def rotor_cmd_rad_s(self) -> np.ndarray:
        """The rotor commands of the last :meth:`control` (read-only)."""
        return self._cmd

    def _failsafe_inputs(self, x: np.ndarray, link_now_s: float | None) -> FailsafeInputs:
        if self.time_s >= self._estimator_counts_at + _ESTIMATOR_COUNTS_S:
            self._estimator_counts = estimator_judged_counts(self.onboard.estimator.counters)
            self._estimator_counts_at = self.time_s
        # without a position sensor the horizontal position is not known: the ceiling only
        fence = self.modes.fence_violation(x[0:3]) if self.modes.flying else None
        return FailsafeInputs(
            time_s=self.time_s,
            link_time_s=self.time_s if link_now_s is None else link_now_s,
            gcs_last_s=self.protocol.gcs_last_link_s,
            battery_soc=self.battery.soc,
            ultrasonic_valid_s=self.latest.sonar_valid_s,
            altitude_valid_s=max(self.latest.baro_s, self.latest.fix_s if self.options.position_sensor else -math.inf),
            altitude_sources=self._altitude_sources,
            altitude_std_m=self._altitude_std_m(),
            estimator_counts=self._estimator_counts,
            estimate_finite=bool(np.isfinite(x).all()),
            controller_fallback=self._fallback,
            outside_fence=fence,
        )

    @property
    def gps_fix(self) -> bool:
        """The position sensor (a GPS to MAVLink) is fitted and gave a fix within `_GPS_HEALTH_S`."""
        return self.options.position_sensor and self.time_s - self.latest.fix_s <= _GPS_HEALTH_S

    def estimator_settled(self) -> bool:
        """Past the estimator's start-up transient (`_SETTLE_S`) with a certain altitude: no arming before."""
        return self.time_s >= _SETTLE_S and self.onboard.estimator.estimate.std[2] <= _SETTLED_ALT_STD_M

    def position_valid(self) -> bool:
        """The horizontal position estimate is valid (as PX4's ``xy_valid``): modes needing it may fly.

        The position sensor is fitted, gave a fix within `_POSITION_AID_S`,
        and the estimate's horizontal 1-sigma error is below COM_POS_FS_EPH.
        """
        if not self.options.position_sensor or self.time_s - self.latest.fix_s > _POSITION_AID_S:
            return False
        p = getattr(self.onboard.estimator, "covariance", None)
        if p is None:  # the truth passed through
            return True
        eph = math.sqrt(max(float(p[0, 0]), float(p[1, 1]), 0.0))
        return eph <= self.failsafes.config.position_eph_max_m

    def _altitude_std_m(self) -> float:
        """The altitude estimate's 1-sigma error, m (0 for the truth passed through)."""
        p = getattr(self.onboard.estimator, "covariance", None)
        return 0.0 if p is None else math.sqrt(max(float(p[2, 2]), 0.0))

    def _gps_report(self) -> GpsReport | None:
        if not self.options.position_sensor:
            return None
        fix, pos = self.latest.fix, self.vehicle.sensors.position
        return GpsReport(
            fix=self.gps_fix,
            time_s=self.time_s if fix is None else fix.time_s,
            position_m=None if fix is None else fix.position_m,
            velocity_m_s=None if fix is None else fix.velocity_m_s,
            satellites=pos.satellites if self.gps_fix else 0,
            hdop=pos.hdop,
            vdop=pos.vdop,
            horizontal_accuracy_m=pos.noise_m,
            vertical_accuracy_m=pos.vertical_noise_m,
            velocity_accuracy_m_s=pos.velocity_noise_m_s,
        )

    # ------------------------------------------------------------ telemetry
    def sensors_present(self) -> int:
        """SYS_STATUS present (and enabled) bits: the sensors and controllers, and the geofence when it is on."""
        fence = self.modes.fence.enabled
        rc = self._rc_seen or self.protocol.counters.rc_override > 0 or self.protocol.counters.manual_control > 0
        self._rc_seen = rc
        return (_SENSORS_PRESENT | (M.MAV_SYS_STATUS_GEOFENCE if fence else 0)
                | (M.MAV_SYS_STATUS_SENSOR_RC_RECEIVER if rc else 0)
                | (M.MAV_SYS_STATUS_SENSOR_GPS if self.options.position_sensor else 0)
                | (M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE if self.options.barometer else 0))  # fmt: skip

    def sensor_health(self) -> int:
        """SYS_STATUS health bits: a clear bit is a failed sensor or an active failsafe (see the README table)."""
        health = self.sensors_present()
        active = self.failsafes.active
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
        if health & M.MAV_SYS_STATUS_GEOFENCE and not self.modes.inside_fence(self.onboard.estimator.estimate.x[0:3]):
            health &= ~M.MAV_SYS_STATUS_GEOFENCE  # breached (clients read a clear health bit as a breach)
        elif not self.modes.fence.enabled:
            health |= M.MAV_SYS_STATUS_GEOFENCE  # no fence: not present, and not a breach (MAVProxy reads health alone)
        if self.time_s - self.latest.imu_s > 0.1:
            health &= ~(M.MAV_SYS_STATUS_SENSOR_3D_GYRO | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
                        | M.MAV_SYS_STATUS_SENSOR_3D_MAG | M.MAV_SYS_STATUS_AHRS)  # fmt: skip
        us = self.vehicle.sensors.ultrasonic
        below_max = self.onboard.last_x_hat[2] < us.range_max_m  # above its range a silent ultrasonic is healthy
        if self.time_s - self.latest.sonar_s > _SONAR_HEALTH_S or (
            self.modes.flying and below_max and self.time_s - self.latest.sonar_valid_s > _SONAR_HEALTH_S
        ):
            health &= ~M.MAV_SYS_STATUS_SENSOR_LASER_POSITION
        if self.options.barometer and self.time_s - self.latest.baro_s > _SONAR_HEALTH_S:
            health &= ~M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
        if self.battery.soc < self.params.get("BAT_LOW_THR"):
            health &= ~M.MAV_SYS_STATUS_SENSOR_BATTERY
        if not (self.gps_fix and self.position_valid() and self.estimator_settled()):
            # failed (SIM_GPS_FAIL), silent, or the estimate not (yet) good enough: MAVSDK's is_global_position_ok,
            # the gate of every MAVSDK example before it arms (open before the estimator settled, arming was denied)
            health &= ~M.MAV_SYS_STATUS_SENSOR_GPS
        if self.preflight_problems():
            health &= ~M.MAV_SYS_STATUS_PREARM_CHECK
        return health

    def input_counters(self) -> dict[str, int]:
        """Every class of input, good and refused, as NAMED_VALUE_FLOAT names (10 characters at most)."""
        p, c, cmd = self.protocol.counters, self.protocol.codec.counters, self.protocol.commands.counters
        out = {
            "rx_dgrams": self.rx_datagrams, "rx_msgs": c.messages, "rx_badcrc": c.bad_crc, "rx_badmag": c.bad_magic, "rx_trunc": c.truncated,
            "rx_unkid": c.unknown_id, "rx_badhdr": c.bad_header + c.other_errors, "rx_wrongtg": p.wrong_target,
            "rx_badval": p.bad_values + cmd.bad_params, "rx_rcsysid": p.rc_refused_sysid, "rx_flood": self.rx_flood_dropped,
            "rx_blkout": self.blackout_dropped, "cmd_refuse": cmd.refused, "sp_refuse": p.setpoints_refused,
            "par_refuse": self.protocol.param_protocol.counters.sets_refused, "rx_errors": p.handler_errors,
            "fs_errors": self.failsafe_errors,
        }  # fmt: skip
        signing = self.protocol.codec.signing
        if signing is not None:
            s = signing.counters
            out.update(sig_ok=s.good, sig_bad=s.bad_signature, sig_replay=s.replay, sig_unsign=s.unsigned)
        return out

    def _counter_values(self) -> tuple[tuple[bytes, float], ...]:
        """``fs_flags`` and, in rotation, a few of `input_counters` (all of them every few emissions)."""
        items = list(self.input_counters().items())
        k = int(self.time_s * DEFAULT_NAMED_VALUE_HZ + 1e-6)  # consecutive emissions take the next slice
        n = _COUNTERS_PER_EMISSION
        start = (k * n) % len(items)
        chosen = (items + items)[start : start + n]
        return ((b"fs_flags", float(int(self.failsafes.active))),) + tuple(
            (name.encode(), float(v)) for name, v in chosen
        )

    def _controller_median_us(self, window: list[float]) -> float:
        """Median controller time of the recent samples, recomputed every 50 samples (telemetry needs no more)."""
        if not window:
            return 0.0
        if self.samples - self._median_at >= 50:
            self._median_us = float(np.median(window))
            self._median_at = self.samples
        return self._median_us

    def snapshot(self) -> VehicleSnapshot:
        est = self.onboard.estimator.estimate
        truth = None if self._simulator_state is None else self._simulator_state()
        imu = self.latest.imu
        sonar = self.latest.sonar
        us = self.vehicle.sensors.ultrasonic
        nis = [v for v in est.nis.values() if math.isfinite(v)]
        window = self._ctrl_us_window
        return VehicleSnapshot(
            time_s=self.time_s,
            position_m=est.x[0:3],
            velocity_m_s=est.x[3:6],
            euler_rad=est.x[6:9],
            omega_rad_s=est.x[9:12],
            home_m=self.modes.home_m,
            local_origin_m=self.protocol.origin_m,
            origin_geodetic=self.options.home,
            custom_mode=px4_custom_mode(self.modes.mode),
            armed=self.modes.armed,
            landed_state=int(self.modes.landed_state if self.modes.armed else LandedState.ON_GROUND),
            rotor_cmd_rad_s=self._cmd,
            rotor_speed_max_rad_s=self.vehicle.rotors.speed_max_rad_s,
            battery_voltage_v=self.battery.voltage_v,
            battery_current_a=self.battery.current_a,
            battery_soc=self.battery.soc,
            accel_m_s2=None if imu is None else imu.accel_m_s2,
            gyro_rad_s=None if imu is None else imu.gyro_rad_s,
            mag_t=None if imu is None else imu.mag_t,
            ultrasonic_range_m=None if sonar is None else sonar.range_m,
            ultrasonic_min_m=us.range_min_m,
            ultrasonic_max_m=us.range_max_m,
            controller=self.onboard.label.upper(),
            controller_time_us=self._controller_median_us(window),
            controller_fallbacks=self.fallbacks,
            deadline_miss_pct=100.0 * self.deadline_misses / max(self.samples, 1),
            schedule_slip_s=self.schedule_slip_s,
            loop_compute_us=self.loop_compute_s * 1e6,
            control_period_us=self.dt_s * 1e6,
            innovation_nis=max(nis) if nis else 0.0,
            sensors_present=self.sensors_present(),
            sensors_enabled=self.sensors_present(),
            sensors_health=self.sensor_health(),
            truth_quaternion=None if truth is None else truth.quaternion,
            truth_position_m=None if truth is None else truth.position_m,
            truth_velocity_m_s=None if truth is None else truth.velocity_m_s,
            truth_omega_rad_s=None if truth is None else truth.omega_rad_s,
            truth_specific_force_m_s2=None if truth is None else truth.specific_force_m_s2,
            rc_channels_us=self.protocol.sticks_us,
            radio=self.radio_fields,
            mission_seq=self.protocol.missions.current_seq,
            mission_total=len(self.protocol.missions.mission),
            failsafe_text=self.failsafes.text,
            failsafe_flags=int(self.failsafes.active),
            extra_values=self._counter_values(),
            errors_comm=self.protocol.codec.counters.errors & 0xFFFF,
            capabilities=self.protocol.capabilities,
            autopilot_type=M.MAV_AUTOPILOT_PX4 if self.options.identity == "px4" else M.MAV_AUTOPILOT_GENERIC,
            sysid=self.options.system_id,
            gps=self._gps_report(),
        )
