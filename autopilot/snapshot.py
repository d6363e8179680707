"""What the telemetry reports of the autopilot: the :class:`VehicleSnapshot` the MAVLink streams are built from.

:class:`SnapshotBuilder` gathers one snapshot from the parts it is handed
(estimate, modes, battery estimate, latest readings, health bits, the link's
counters) and the loop's own figures (:class:`LoopFigures`, asked of the
autopilot) when a stream is due; it keeps the controller's recent compute
times for the median it reports.  The parts only one message reads
(`telemetry.PARTS`: SYS_STATUS's health bits, NAMED_VALUE_FLOAT's counters,
GPS_RAW_INT's report, SIM_STATE's truth) are gathered when that message is
due, as PX4's streams read only the topics they send.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from autopilot.flight.modes import LandedState, px4_custom_mode
from autopilot.frozen_fields import build_frozen
from autopilot.mavlink.telemetry import DEFAULT_RATES_HZ, PARTS, GpsReport, VehicleSnapshot
from autopilot.wire._dialect import mavlink as M

# members read every sample, bound once (an Enum class's attribute lookup runs EnumType's __getattr__ hook)
_ON_GROUND = LandedState.ON_GROUND

if TYPE_CHECKING:
    from autopilot.arrivals import LatestReadings
    from autopilot.autopilot import AutopilotOptions
    from autopilot.battery import BatteryEstimator
    from autopilot.flight.failsafes import FailsafeMonitor
    from autopilot.flight.modes import ModeMachine
    from autopilot.health import Health
    from autopilot.mavlink.vehicle import VehicleProtocol
    from autopilot.onboard import Onboard
    from sim.params import Vehicle

#: NAMED_VALUE_FLOATs of input and signing counters sent per NAMED_VALUE_FLOAT emission, in rotation.
COUNTERS_PER_EMISSION = 4
DEFAULT_NAMED_VALUE_HZ = DEFAULT_RATES_HZ[M.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT]
_WINDOW_MAX = 250  # controller times kept (the oldest half dropped past this)
_MEDIAN_EVERY = 50  # samples between two medians of the window


@dataclass(frozen=True)
class LoopFigures:
    """The control loop's own figures at one moment, as the autopilot hands them to the snapshot."""

    time_s: float
    samples: int
    dt_s: float
    deadline_misses: int
    schedule_slip_s: float
    loop_compute_s: float
    fallbacks: int
    rotor_cmd_rad_s: np.ndarray
    radio: dict
    rx_datagrams: int
    rx_flood_dropped: int
    blackout_dropped: int
    failsafe_errors: int


class SnapshotBuilder:
    """The telemetry snapshot of one autopilot, built when a stream is due.

    Parameters
    ----------
    vehicle : Vehicle
        The model's rotor limit and sensor specifications.
    options : AutopilotOptions
        Identity, system id, home, the sensors fitted.
    loop : callable
        The loop's figures now (:class:`LoopFigures`).
    onboard : callable
        The estimator and controllers now (:class:`Onboard`; rebuilt on a rate change).
    latest : LatestReadings
    battery : BatteryEstimator
    modes : ModeMachine
    failsafes : FailsafeMonitor
    health : Health
    protocol : VehicleProtocol
        Its counters, origin, sticks, mission progress and capabilities.
    simulator_state : callable or None
        The simulator's true state, relayed as SIM_STATE (None: no SIM_STATE).

    All are read, never written.
    """

    def __init__(self, vehicle: Vehicle, options: AutopilotOptions, *, loop: Callable[[], LoopFigures],
                 onboard: Callable[[], Onboard], latest: LatestReadings, battery: BatteryEstimator,
                 modes: ModeMachine, failsafes: FailsafeMonitor, health: Health, protocol: VehicleProtocol,
                 simulator_state: Callable[[], object] | None = None) -> None:  # fmt: skip
        self._vehicle, self._options, self._loop, self._onboard = vehicle, options, loop, onboard
        self._latest, self._battery, self._modes = latest, battery, modes
        self._failsafes, self._health, self._protocol = failsafes, health, protocol
        self._simulator_state = simulator_state
        self._ctrl_us_window: list[float] = []
        self._median_us, self._median_at = 0.0, -1000  # cached median of the window, and when it was taken
        self._last_parts: dict[str, dict] = {}  # the PARTS as last gathered

    def note_controller_time(self, compute_time_s: float) -> None:
        """One sample's controller compute time, for the median `snapshot` reports."""
        self._ctrl_us_window.append(compute_time_s * 1e6)
        if len(self._ctrl_us_window) > _WINDOW_MAX:
            del self._ctrl_us_window[: _WINDOW_MAX // 2]

    def input_counters(self, loop: LoopFigures | None = None) -> dict[str, int]:
        """Every class of input, good and refused, as NAMED_VALUE_FLOAT names (10 characters at most)."""
        protocol, loop = self._protocol, self._loop() if loop is None else loop
        p, c, cmd = protocol.counters, protocol.codec.counters, protocol.commands.counters
        out = {
            "rx_dgrams": loop.rx_datagrams, "rx_msgs": c.messages, "rx_badcrc": c.bad_crc, "rx_badmag": c.bad_magic, "rx_trunc": c.truncated,
            "rx_unkid": c.unknown_id, "rx_badhdr": c.bad_header + c.other_errors, "rx_wrongtg": p.wrong_target,
            "rx_badval": p.bad_values + cmd.bad_params, "rx_rcsysid": p.rc_refused_sysid, "rx_flood": loop.rx_flood_dropped,
            "rx_blkout": loop.blackout_dropped, "cmd_refuse": cmd.refused, "sp_refuse": p.setpoints_refused,
            "par_refuse": protocol.param_protocol.counters.sets_refused, "rx_errors": p.handler_errors,
            "fs_errors": loop.failsafe_errors,
        }  # fmt: skip
        signing = protocol.codec.signing
        if signing is not None:
            s = signing.counters
            out.update(sig_ok=s.good, sig_bad=s.bad_signature, sig_replay=s.replay, sig_unsign=s.unsigned)
        return out

    def _counter_values(self, loop: LoopFigures) -> tuple[tuple[bytes, float], ...]:
        """``fs_flags`` and, in rotation, a few of `input_counters` (all of them every few emissions)."""
        items = list(self.input_counters(loop).items())
        k = int(loop.time_s * DEFAULT_NAMED_VALUE_HZ + 1e-6)  # consecutive emissions take the next slice
        n = COUNTERS_PER_EMISSION
        start = (k * n) % len(items)
        chosen = (items + items)[start : start + n]
        return ((b"fs_flags", float(self._failsafes.bits)),) + tuple(
            (name.encode(), float(v)) for name, v in chosen
        )

    def _controller_median_us(self, loop: LoopFigures) -> float:
        """Median controller time of the recent samples, recomputed every 50 samples (telemetry needs no more)."""
        window = self._ctrl_us_window
        if not window:
            return 0.0
        samples = loop.samples
        if samples - self._median_at >= _MEDIAN_EVERY:
            self._median_us = float(np.median(window))
            self._median_at = samples
        return self._median_us

    def _gps_report(self, loop: LoopFigures) -> GpsReport | None:
        if not self._options.position_sensor:
            return None
        fix, pos, gps_fix = self._latest.fix, self._vehicle.sensors.position, self._health.gps_fix
        return GpsReport(
            fix=gps_fix,
            time_s=loop.time_s if fix is None else fix.time_s,
            position_m=None if fix is None else fix.position_m,
            velocity_m_s=None if fix is None else fix.velocity_m_s,
            satellites=pos.satellites if gps_fix else 0,
            hdop=pos.hdop,
            vdop=pos.vdop,
            horizontal_accuracy_m=pos.noise_m,
            vertical_accuracy_m=pos.vertical_noise_m,
            velocity_accuracy_m_s=pos.velocity_noise_m_s,
        )

    def _parts(self, loop: LoopFigures, due) -> dict:
        """The `PARTS` the messages ``due`` read, gathered now; the others as last gathered (all: None)."""
        parts = self._last_parts
        for name, readers in PARTS.items():
            if due is None or name not in parts or not readers.isdisjoint(due):
                parts[name] = self._gather(name, loop)
        return parts

    def _gather(self, name: str, loop: LoopFigures) -> dict:
        if name == "health":
            present, health = self._health.sensors_present(), self._health.sensor_health()
            return dict(sensors_present=present, sensors_enabled=present, sensors_health=health)
        if name == "counters":
            nis = [v for v in self._onboard().estimator.estimate.nis.values() if math.isfinite(v)]
            return dict(controller_time_us=self._controller_median_us(loop), innovation_nis=max(nis) if nis else 0.0,
                        extra_values=self._counter_values(loop))  # fmt: skip
        if name == "gps":
            return dict(gps=self._gps_report(loop))
        truth = None if self._simulator_state is None else self._simulator_state()
        return dict(truth_quaternion=None if truth is None else truth.quaternion,
                    truth_position_m=None if truth is None else truth.position_m,
                    truth_velocity_m_s=None if truth is None else truth.velocity_m_s,
                    truth_omega_rad_s=None if truth is None else truth.omega_rad_s,
                    truth_specific_force_m_s2=None if truth is None else truth.specific_force_m_s2)  # fmt: skip

    def snapshot(self, due=None) -> VehicleSnapshot:
        """The autopilot's state now, as the telemetry streams report it.

        ``due``: the ids of the messages it is built for; the `PARTS` no one
        of them reads are those of the last snapshot that gathered them (None:
        every part gathered now).
        """
        loop, onboard, options = self._loop(), self._onboard(), self._options
        x = onboard.last_x_hat  # the estimate's x, as the last sample controlled on (the estimator has not moved)
        imu = self._latest.imu
        sonar = self._latest.sonar
        us = self._vehicle.sensors.ultrasonic
        modes, battery, protocol = self._modes, self._battery, self._protocol
        parts = self._parts(loop, due)
        return build_frozen(VehicleSnapshot, dict(  # (its fields at once: see autopilot.frozen_fields)
            time_s=loop.time_s,
            position_m=x[0:3],
            velocity_m_s=x[3:6],
            euler_rad=x[6:9],
            omega_rad_s=x[9:12],
            home_m=modes.home_m,
            local_origin_m=protocol.origin_m,
            origin_geodetic=options.home,
            custom_mode=px4_custom_mode(modes.mode),
            armed=modes.armed,
            # on the ground until it flies: disarmed, or spooling up after arming (PX4 reports ON_GROUND until lift-off)
            landed_state=int(modes.landed_state if modes.flying else _ON_GROUND),
            rotor_cmd_rad_s=loop.rotor_cmd_rad_s,
            rotor_speed_max_rad_s=self._vehicle.rotors.speed_max_rad_s,
            battery_voltage_v=battery.voltage_v,
            battery_current_a=battery.current_a,
            battery_soc=battery.soc,
            accel_m_s2=None if imu is None else imu.accel_m_s2,
            gyro_rad_s=None if imu is None else imu.gyro_rad_s,
            mag_t=None if imu is None else imu.mag_t,
            imu_time_s=self._latest.imu_s,
            ultrasonic_range_m=None if sonar is None else sonar.range_m,
            ultrasonic_min_m=us.range_min_m,
            ultrasonic_max_m=us.range_max_m,
            controller=onboard.label.upper(),
            controller_fallbacks=loop.fallbacks,
            deadline_miss_pct=100.0 * loop.deadline_misses / max(loop.samples, 1),
            schedule_slip_s=loop.schedule_slip_s,
            loop_compute_us=loop.loop_compute_s * 1e6,
            control_period_us=loop.dt_s * 1e6,
            rc_channels_us=protocol.sticks_us,
            radio=loop.radio,
            mission_seq=protocol.missions.current_seq,
            mission_total=len(protocol.missions.mission),
            failsafe_text=self._failsafes.text,
            failsafe_flags=self._failsafes.bits,
            errors_comm=protocol.codec.counters.errors & 0xFFFF,
            capabilities=protocol.capabilities,
            autopilot_type=M.MAV_AUTOPILOT_PX4 if options.identity == "px4" else M.MAV_AUTOPILOT_GENERIC,
            sysid=options.system_id,
            **parts["health"], **parts["counters"], **parts["gps"], **parts["truth"],
        ))  # fmt: skip
