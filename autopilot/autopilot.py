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

It holds its concerns as parts: the health bits, pre-arm checks and the
failsafes' inputs (:mod:`autopilot.health`), the telemetry snapshot
(:mod:`autopilot.snapshot`), the parameter set and its file
(:mod:`autopilot.param_file`) and what a change of one does
(:mod:`autopilot.param_changes`); each is handed the parts, values and
callbacks it reads (the onboard stack through a getter: a rate change
rebuilds it), never the Autopilot.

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
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Protocol

import numpy as np

from autopilot import parameters as P
from autopilot.arrivals import LatestReadings
from autopilot.battery import BatteryEstimator
from autopilot.control.limits import limit_setpoint
from autopilot.control.linearize import hover_wrench
from autopilot.flight.calibration import Calibrations
from autopilot.flight.failsafes import FailsafeMonitor
from autopilot.flight.modes import Estimate, Mode, ModeMachine
from autopilot.flight.sensor_corrections import ImuCorrections
from autopilot.frozen_fields import build_frozen
from autopilot.health import Health
from autopilot.mavlink.telemetry import VehicleSnapshot
from autopilot.mavlink.vehicle import VehicleProtocol
from autopilot.param_changes import ParamChanges, build_onboard, mode_config
from autopilot.param_file import StoredParameters
from autopilot.snapshot import LoopFigures, SnapshotBuilder
from autopilot.wire._dialect import mavlink
from autopilot.wire.signing import MessageSigning
from sim.euler_model import EulerModelParams
from sim.params import Vehicle
from sim.readings import BatteryReading, SensorReadings

# members read every sample, bound once (an Enum class's attribute lookup runs EnumType's __getattr__ hook)
_OFFBOARD = Mode.OFFBOARD

_log = logging.getLogger(__name__)
M = mavlink

#: Share of a control period the datagrams received in it may cost before the rest are dropped (a flood).
RX_BUDGET_FRACTION = 0.25
#: Datagrams per control period decoded whatever they cost (a ground station sends one or two).
RX_ALWAYS = 8


@dataclass(frozen=True)
class AutopilotOptions:
    """What the command line configures (see ``quad-autopilot --help``)."""

    controller: str = "lqg"  # lqg or sdre
    estimator: str | None = None  # an estimator spec (paper, default-gate, ...): sets KF_SWITCHES; None keeps it
    rate_hz: float = 500.0
    system_id: int = 1
    home: tuple[float, float, float] = (47.397742, 8.545594, 488.0)  # lat deg, lon deg, ground AMSL m
    position_sensor: bool = False
    barometer: bool = True  # every SITL has one; the paper's sensor set (IMU + ultrasonic) has none
    params_file: Path | None = None  # loaded at start (if it exists), rewritten atomically on every change
    params_skip_bad: bool = False  # a bad entry in params_file is skipped and announced, not fatal (stored state)
    wipe_params: bool = False  # start from the defaults, ignoring params_file's values (and overwrite it)
    identity: str = "px4"  # HEARTBEAT autopilot type: "px4" (default) or "generic"; custom_mode is PX4's either way
    signing_key: bytes | None = None  # MAVLink 2 signing: sign all we send, act only on signed input
    signing_link_id: int = 0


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
        The onboard software's settings (the simulator's are ``SimulatorOptions``, ``autopilot.sitl.simulated_vehicle``).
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
        #: the parameter set, its file and its scheduled changes (:mod:`autopilot.param_file`)
        self.stored_params = StoredParameters(options)
        self.params = self.stored_params.store
        self.ground_z_m = vehicle.airframe.landing_gear_height_m
        if initial_state is None:
            initial_state = np.zeros(12)
            initial_state[2] = self.ground_z_m
        self._initial_state = np.array(initial_state, dtype=float)
        if self._initial_state.shape != (12,) or not np.all(np.isfinite(self._initial_state)):
            raise ValueError(f"initial_state: must be 12 finite numbers, got {initial_state!r}")
        self._gyro = gyro
        self.battery = BatteryEstimator(vehicle.battery, battery)
        em = EulerModelParams.from_vehicle(vehicle)
        self.hover_thrust_n = float(hover_wrench(em)[0])
        self.rebuild_onboard(self._initial_state)
        self.onboard.warm_up()  # compile both controllers now, not at the first switch in flight
        self.modes = ModeMachine(mode_config(self.params, vehicle, options), options.position_sensor, self.ground_z_m,
                                 self.hover_thrust_n)  # fmt: skip
        self.protocol = VehicleProtocol(self.modes, self.params, options.system_id,
                                        preflight=self.preflight_problems, origin_geodetic=options.home,
                                        local_origin_m=tuple(self._initial_state[0:3]))  # fmt: skip
        if options.signing_key is not None:
            self.protocol.codec.enable_signing(MessageSigning(options.signing_key, options.signing_link_id, clock))
        self.failsafes = FailsafeMonitor(P.failsafe_config(self.params), self.modes)
        self.calibration = Calibrations(self._start_gyro_calibration, self.gyro_calibrating,
                                        lambda: self.modes.armed, self.params, vehicle.environment.gravity_m_s2)  # fmt: skip
        self.imu_corrections = ImuCorrections(self.params)  # the stored calibration, on every IMU reading
        self.latest = LatestReadings()
        #: SYS_STATUS bits, pre-arm checks, position validity (:mod:`autopilot.health`)
        self.health = Health(options, vehicle.sensors.ultrasonic, clock=lambda: self.time_s,
                             link_clock=lambda: self.link_now_s, onboard=lambda: self.onboard, latest=self.latest,
                             battery=self.battery, params=self.params, modes=self.modes, failsafes=self.failsafes,
                             protocol=self.protocol, gyro_calibrating=self.gyro_calibrating,
                             calibrating=lambda: self.calibration.running)  # fmt: skip
        #: who hears the vehicle's STATUSTEXTs as they are said (the simulated calibration bench: a person's eyes)
        self.text_listeners: list = []
        self.protocol.commands.register(M.MAV_CMD_PREFLIGHT_CALIBRATION, self.calibration.handle)
        self.protocol.commands.register(M.MAV_CMD_PREFLIGHT_STORAGE, lambda cmd, now_s: self.stored_params
                                        .storage_command(cmd.param1, self.modes.armed, self.protocol.announce))  # fmt: skip
        self.blackout_dropped = 0  # datagrams in and out the link lost (the harness counts them: count_link_loss)
        self.rx_datagrams = 0  # every datagram handed to receive()
        self.rx_flood_dropped = 0  # datagrams dropped for the receive budget
        self.failsafe_errors = 0  # the failsafe monitor raised (a bug; logged, telemetered as fs_errors)
        self._rx_spent_s = 0.0
        self._rx_count = 0
        #: what a parameter change does, and the motion limits the parameters set (:mod:`autopilot.param_changes`)
        self._param_changes = ParamChanges(self.stored_params, vehicle, options, onboard=lambda: self.onboard,
                                           rebuild_onboard=self.rebuild_onboard, modes=self.modes,
                                           failsafes=self.failsafes, announce=self.protocol.announce)  # fmt: skip
        self.params.add_validator(P.validate)
        self.params.add_validator(self._param_changes.validate)
        self.params.subscribe(self._param_changes.changed)
        for name, reason in self.stored_params.skipped:
            self.protocol.announce(f"Stored parameter {name} skipped: {reason}", M.MAV_SEVERITY_WARNING)
        if options.wipe_params:
            self.stored_params.save(self.protocol.announce)
        self.samples = 0
        self.deadline_misses = 0
        self.schedule_slip_s = 0.0  # wall seconds of control periods the scheduler skipped after stalls (loop.py)
        self.loop_compute_s = 0.0
        self._control_began = time.perf_counter()
        #: the telemetry snapshot (:mod:`autopilot.snapshot`)
        self.telemetry = SnapshotBuilder(vehicle, options, loop=self.loop_figures, onboard=lambda: self.onboard,
                                         latest=self.latest, battery=self.battery, modes=self.modes,
                                         failsafes=self.failsafes, health=self.health, protocol=self.protocol,
                                         simulator_state=simulator_state)  # fmt: skip
        self.fallbacks = 0
        self._readings = None
        self.setpoint = None  # the last sample's setpoint after the limits (None: idle on the ground)
        self._cmd = np.zeros(4)
        self.radio_fields: dict = {}
        self._fallback: str | None = None  # the SDRE's fallback in the last sample, with its reason
        self._link_now_s: float | None = None  # the link clock of the last receive or step (None: simulated time)

    # ------------------------------------------------------------ configuration
    def rebuild_onboard(self, initial_state) -> None:
        """The estimator and controllers at QP_CTRL_RATE, the estimate starting at ``initial_state``."""
        self.onboard = build_onboard(self.params, self.vehicle, self.options, initial_state)
        self.rate_hz = self.onboard.rate_hz
        self.dt_s = self.onboard.dt_s

    def announce(self, text: str, severity: int = M.MAV_SEVERITY_INFO) -> None:
        """A STATUSTEXT to every ground station (the harness tells of the faults it injects this way)."""
        self.protocol.announce(text, severity)

    def set_scheduled(self, name: str, value: float) -> None:
        """Set a parameter as a scheduled change (``--fault``): the parameter file keeps the value before it."""
        self.stored_params.set_scheduled(name, value, self.protocol.announce)

    def count_link_loss(self, received: int = 0, sent: int = 0) -> None:
        """Datagrams the link lost before they reached us / after we sent them (telemetered as rx_blkout)."""
        self.rx_datagrams += received
        self.blackout_dropped += received + sent

    def _start_gyro_calibration(self, duration_s: float) -> None:
        if self._gyro is not None:
            self._gyro.calibrate_gyro(duration_s)

    def gyro_calibrating(self) -> bool:
        """The IMU's gyro calibration is running."""
        return self._gyro is not None and self._gyro.calibrating

    motion_limits = property(lambda self: self._param_changes.motion_limits, doc="PX4's tilt and speed limits now.")
    feedback_ratios = property(lambda self: self._param_changes.feedback_ratios, doc="The hover gain's cascade.")

    @property
    def link_now_s(self) -> float:
        """The link clock of the last receive or sample (simulated time when none was given)."""
        return self.time_s if self._link_now_s is None else self._link_now_s

    # ------------------------------------------------------------ health and telemetry (delegated; the SYS_STATUS
    # bits, the GPS fix and the estimator's settling are the health part's: ``autopilot.health``)
    def preflight_problems(self) -> list[str]:
        """The failed pre-arm checks, in words (:meth:`Health.preflight_problems`)."""
        return self.health.preflight_problems()

    def loop_figures(self) -> LoopFigures:
        """The control loop's own figures now, for the telemetry snapshot."""
        return build_frozen(LoopFigures, dict(
            time_s=self.time_s, samples=self.samples, dt_s=self.dt_s, deadline_misses=self.deadline_misses,
            schedule_slip_s=self.schedule_slip_s, loop_compute_s=self.loop_compute_s, fallbacks=self.fallbacks,
            rotor_cmd_rad_s=self._cmd, radio=self.radio_fields, rx_datagrams=self.rx_datagrams,
            rx_flood_dropped=self.rx_flood_dropped, blackout_dropped=self.blackout_dropped,
            failsafe_errors=self.failsafe_errors))  # fmt: skip

    def input_counters(self) -> dict[str, int]:
        """Every class of input, good and refused (:meth:`SnapshotBuilder.input_counters`)."""
        return self.telemetry.input_counters()

    def snapshot(self) -> VehicleSnapshot:
        """The state the telemetry reports (:meth:`SnapshotBuilder.snapshot`)."""
        return self.telemetry.snapshot()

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
        if self.calibration.ticking:
            for severity, text in self.calibration.tick(self.time_s):
                self.protocol.announce(text, severity)
                for listener in self.text_listeners:
                    listener(text, self.time_s)
        self.time_s = time_s
        self.samples += 1
        self.loop_compute_s = time.perf_counter() - self._control_began
        return self.protocol.tick(self.telemetry.snapshot, self.time_s, link_now_s)  # built only when telemetry is due

    def control(self, link_now_s: float | None = None) -> np.ndarray:
        """Failsafes, modes and the controller on the readings :meth:`sense` took; the rotor commands (rad/s)."""
        self._control_began = time.perf_counter()
        self._rx_spent_s, self._rx_count = 0.0, 0
        self._link_now_s = link_now_s
        x = self.onboard.last_x_hat  # the estimator has not moved since the last sample (no full estimate built)
        try:
            position_valid, inputs = self.health.control_inputs(x, link_now_s, self._fallback)
        except Exception:  # a bug in a failsafe's input must not take the control loop down with it
            position_valid, inputs = self.health.position_valid(), None
            self._failsafe_error()
        # (the failsafe inputs tested the whole estimate: when finite, the mode machine need not test its part again)
        estimate = Estimate(x[0:3], x[3:6], x[6:9], position_valid=position_valid,
                            finite=inputs is not None and inputs.estimate_finite)  # fmt: skip
        if inputs is not None:
            try:
                self.failsafes.update(inputs)
            except Exception:  # nor a bug in a failsafe
                self._failsafe_error()
        onboard, modes = self.onboard, self.modes
        thrust_cmd = onboard.last_thrust_n  # (the ControlOutput is built only when a reader asks for it)
        setpoint = modes.update(self.time_s, estimate, thrust_cmd)
        if setpoint is not None:  # PX4's tilt and speed limits, in every mode
            changes = self._param_changes
            limits = changes.motion_limits
            if modes.mode is _OFFBOARD:  # flown as given, its climb ramped at a take-off (PX4's)
                ramp_up = modes.takeoff_ramp.climb_limit_m_s()
                if ramp_up < limits.climb_max_m_s:
                    limits = replace(limits, climb_max_m_s=max(ramp_up, 1e-3))
            setpoint = limit_setpoint(setpoint, x.tolist(), limits, changes.feedback_ratios)
        self.setpoint = setpoint  # what the controller flies (the flight log reads it)
        if modes.needs_controller_reset:
            onboard.reset()
            modes.needs_controller_reset = False
        cmd = onboard.step(self.time_s, self._readings, setpoint)
        if not modes.arming.armed:
            cmd = np.zeros(4)
        elif setpoint is None:
            cmd = np.full(4, self.vehicle.rotors.speed_min_rad_s)  # armed on the ground: idle
        self._fallback = None
        onboard = self.onboard  # (as it is after the sample)
        fallback = onboard.last_fallback
        if fallback:
            self.fallbacks += 1
            failure = onboard.last_output.info.get("failure", "?")
            self._fallback = f"the {fallback.replace('_', ' ')} gain ({failure})"
        compute_time_s = onboard.last_compute_time_s
        if compute_time_s is not None:
            self.telemetry.note_controller_time(compute_time_s)
        self._cmd = cmd
        return cmd

    def _failsafe_error(self) -> None:
        self.failsafe_errors += 1
        _log.exception("failsafe monitor raised")
        if self.failsafe_errors == 1:
            self.protocol.announce("Failsafe monitor error (see the log); flying on", M.MAV_SEVERITY_CRITICAL)

    @property
    def rotor_cmd_rad_s(self) -> np.ndarray:
        """The rotor commands of the last :meth:`control` (read-only)."""
        return self._cmd
