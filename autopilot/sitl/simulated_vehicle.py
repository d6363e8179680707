"""The simulated vehicle: the onboard :class:`Autopilot` joined to a simulated :class:`~sim.world.World`.

The one place where the flight software meets the simulator, as ArduPilot's
``AP_HAL_SITL`` joins the flight code to ``libraries/SITL``.  Each control
sample: the scheduled parameter changes (``--fault``) are made, the
autopilot computes the rotor commands, the world advances one period on
them, and the autopilot takes the readings and the battery monitor's
measurement and emits its telemetry.  The ``SIM_*`` parameters (wind,
tosses, noise, sensor and motor faults) are applied to the world by
:mod:`sim.faults` whenever they change; the radio blackout
(``SIM_LINK_BLK``) drops datagrams here, both ways; the radio's status
(RADIO_STATUS) is relayed from the link.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from autopilot import parameters as P
from autopilot.autopilot import Autopilot, AutopilotOptions
from autopilot.control.interface import Setpoint
from autopilot.wire._dialect import mavlink
from sim.bench import CalibrationBench
from sim.faults import WorldFaults, is_fault
from sim.params import Vehicle
from sim.readings import ImuReading, UltrasonicReading
from sim.world import World

M = mavlink
GYRO_CALIBRATION_S = 1.0  # the IMU's own gyro calibration at power-up, at rest


@dataclass(frozen=True)
class SampleRecord:
    """What one control sample did, for the flight log: the truth beside what the autopilot knew and did.

    States are the Euler 12-state (K0 z-up, body FLU).
    """

    time_s: float
    true_x: np.ndarray
    est_x: np.ndarray
    setpoint: Setpoint | None
    rotor_cmd_rad_s: np.ndarray
    mode: str
    armed: bool
    controller: str
    mission_seq: int
    deadline_misses: int
    imu: ImuReading | None
    sonar: UltrasonicReading | None
    fix_position_m: np.ndarray | None
    battery_v_a: tuple[float, float]
    controller_s: float
    estimator_s: float
    loop_s: float
    fallback: str



def check_fault_schedule(faults) -> None:
    """Each scheduled ``(t, NAME, value)``'s name, type and range (the cross-parameter rules judge it when due).

    Raises ValueError naming ``NAME=VALUE@T``.
    """
    spec_only = P.make_store()
    for t, name, value in faults:
        if (reason := spec_only.check(name, value)) is not None:
            raise ValueError(f"{name}={value:g}@{t:g}: {reason}")

@dataclass(frozen=True)
class SimulatorOptions:
    """The simulated world's settings (``quad-autopilot --seed``, ``--plant-rate``, ``--fault``), not the onboard software's."""

    seed: int = 0
    plant_rate_hz: float = 1000.0
    faults: tuple[tuple[float, str, float], ...] = ()  # (simulated s, parameter, value): set at that time


class SimulatedVehicle:
    """An :class:`Autopilot` flying a simulated world, with the simulator's faults and the radio.

    Parameters
    ----------
    vehicle : Vehicle
        Both the world's vehicle and the onboard model.
    options : AutopilotOptions or None
        The onboard software's settings; None: the defaults.
    clock : callable
        Unix seconds, for the signing timestamps.
    simulator : SimulatorOptions or None
        The world's seed and rate and the scheduled faults; None: the defaults.

    Attributes
    ----------
    autopilot : Autopilot
    world : World
    """

    def __init__(self, vehicle: Vehicle, options: AutopilotOptions | None = None,
                 clock: Callable[[], float] = time.time, simulator: SimulatorOptions | None = None):  # fmt: skip
        options = AutopilotOptions() if options is None else options
        simulator = SimulatorOptions() if simulator is None else simulator
        self.world = World(vehicle, np.random.default_rng(simulator.seed), simulator.plant_rate_hz,
                           position_sensor=options.position_sensor, barometer=options.barometer)  # fmt: skip
        imu = self.world.sensors.imu
        imu.calibrate_gyro(GYRO_CALIBRATION_S)  # at power-up, at rest on the ground, as PX4 and ArduPilot do at boot
        world = self.world
        self.autopilot = ap = Autopilot(vehicle, options, clock, initial_state=world.truth.euler_state(),
                                        battery=world.battery_reading(), gyro=imu,
                                        simulator_state=lambda: world.truth)  # fmt: skip
        check_fault_schedule(simulator.faults)
        self._faults = sorted(simulator.faults)
        self._plant_rate_hz = simulator.plant_rate_hz
        ap.params.add_validator(self._validate_param)
        self.faults = WorldFaults(self.world)
        # the hands that turn the vehicle on the bench for a calibration, reading its texts as a person would
        self.world.bench = CalibrationBench(vehicle.environment.gravity_m_s2)
        ap.text_listeners.append(self.world.bench.hear)
        self.blackout_until_s = -math.inf
        self._apply_sim(None)  # a parameter file may have set wind, tosses, faults
        ap.params.subscribe(self._param_changed)

    # ------------------------------------------------------------ the simulator's parameters
    def _validate_param(self, name: str, value) -> str | None:
        if name == "QP_CTRL_RATE":
            ratio = self._plant_rate_hz / float(value)
            if abs(ratio - round(ratio)) > 1e-6:
                return f"QP_CTRL_RATE must divide the plant rate ({self._plant_rate_hz:g} Hz)"
        return None

    def _param_changed(self, name: str, value) -> None:
        if name.startswith("SIM_"):
            self._apply_sim(name)

    def _apply_sim(self, changed: str | None) -> None:
        """The ``SIM_*`` parameters on the world, and the blackout of the link."""
        get = self.autopilot.params.get
        self.faults.apply(get)
        if changed == "SIM_LINK_BLK" or changed is None:
            blackout = float(get("SIM_LINK_BLK"))
            self.blackout_until_s = self.autopilot.time_s + blackout if blackout > 0 else -math.inf
        if changed is not None and is_fault(changed):
            self.autopilot.announce(f"Fault injection: {changed} = {get(changed):g}", M.MAV_SEVERITY_WARNING)

    def _run_fault_schedule(self) -> None:
        """Parameter changes scheduled by ``SimulatorOptions.faults`` that are due."""
        ap = self.autopilot
        while self._faults and self._faults[0][0] <= ap.time_s + 1e-9:
            _, name, value = self._faults.pop(0)
            ap.set_scheduled(name, value)

    # ------------------------------------------------------------ the sample and the link
    @property
    def time_s(self) -> float:
        return self.autopilot.time_s

    @property
    def radio_fields(self) -> dict:
        """The radio's RADIO_STATUS fields (rssi, txbuf, rxerrors...), relayed by the autopilot."""
        return self.autopilot.radio_fields

    @radio_fields.setter
    def radio_fields(self, fields: dict) -> None:
        self.autopilot.radio_fields = fields

    def receive(self, data: bytes, link_now_s: float | None = None) -> list[bytes]:
        """A datagram from a ground station; the replies.  Lost unread during a radio blackout."""
        if self.autopilot.time_s < self.blackout_until_s:
            self.autopilot.count_link_loss(received=1)
            return []
        return self.autopilot.receive(data, link_now_s)

    def step(self, link_now_s: float | None = None) -> list[bytes]:
        """One control sample: commands, the world's period on them, the readings; the datagrams to send."""
        ap, world = self.autopilot, self.world
        self._run_fault_schedule()
        cmd = ap.control(link_now_s)
        readings = world.advance(cmd, ap.dt_s)
        frames_out = ap.sense(ap.time_s + ap.dt_s, readings, world.battery_reading(), link_now_s)
        if ap.time_s < self.blackout_until_s:
            ap.count_link_loss(sent=len(frames_out))
            return []
        if self.blackout_until_s > -math.inf and ap.params.get("SIM_LINK_BLK") > 0:
            ap.params.set("SIM_LINK_BLK", 0.0)  # the blackout is over (announced, PARAM_VALUE next tick)
        return frames_out

    # ------------------------------------------------------------ records
    def record(self) -> SampleRecord:
        """The last sample, for the flight log (public state only)."""
        ap = self.autopilot
        out, stats = ap.onboard.last_output, ap.onboard.last_stats
        fix = ap.latest.fix
        return SampleRecord(
            time_s=ap.time_s, true_x=self.world.truth.euler_state(), est_x=ap.onboard.last_x_hat,
            setpoint=ap.setpoint, rotor_cmd_rad_s=ap.rotor_cmd_rad_s, mode=ap.modes.mode.value,
            armed=ap.modes.armed, controller=ap.onboard.label, mission_seq=ap.protocol.missions.current_seq,
            deadline_misses=ap.deadline_misses, imu=ap.latest.imu, sonar=ap.latest.sonar,
            fix_position_m=None if fix is None else fix.position_m,
            battery_v_a=(ap.battery.voltage_v, ap.battery.current_a),
            controller_s=0.0 if out is None else out.compute_time_s, estimator_s=stats.estimator_s,
            loop_s=ap.loop_compute_s, fallback="" if out is None else out.fallback or "",
        )  # fmt: skip
