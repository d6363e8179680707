"""The onboard `Autopilot` flies a plant it did not build, through ``step(t, readings, battery)``.

Twice, through the same driver: against a `World` built here (not by the
autopilot), and against a tiny scripted plant written in this file (a level
vehicle moving only up and down, with a battery whose charge follows a
script).  Either way the autopilot gets only readings and the battery
monitor's voltage and current: the charge it reports and acts on is its own
estimate.  Simulated time only.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.autopilot import Autopilot, AutopilotOptions
from autopilot.battery import BatteryEstimator
from autopilot.flight.failsafes import Failsafe
from autopilot.flight.modes import Mode
from sim.readings import BatteryReading, ImuReading, SensorReadings, UltrasonicReading
from sim.world import World
from tests.autopilot.flight import VEHICLE, M, ground_mav, texts_of

PAPER_SENSORS = AutopilotOptions(position_sensor=False, barometer=False)


class Ground:
    """A pymavlink ground station: heartbeats every second, commands, and the messages it decoded."""

    def __init__(self) -> None:
        self.mav = ground_mav()
        self.parser = M.MAVLink(None)
        self.parser.robust_parsing = True
        self.log: list = []
        self.next_heartbeat_s = 0.0

    def frame(self, msg) -> bytes:
        self.mav.send(msg)
        return self.mav.file.frames.pop()

    def decode(self, datagrams) -> None:
        for data in datagrams:
            self.log += [m for m in self.parser.parse_buffer(data) or () if m.get_type() != "BAD_DATA"]

    def command(self, ap: Autopilot, command: int, *params: float) -> int:
        """COMMAND_LONG to the vehicle; the ACK's result."""
        p = list(params) + [math.nan] * (7 - len(params))
        before = len(self.log)
        self.decode(ap.receive(self.frame(M.MAVLink_command_long_message(*VEHICLE, command, 0, *p))))
        return next(m.result for m in self.log[before:] if m.get_type() == "COMMAND_ACK")

    def texts(self) -> list[str]:
        return texts_of(self.log)


def fly(ap: Autopilot, advance, readings, battery, gcs: Ground, seconds: float, until=None):
    """Step ``ap`` on ``advance(rotor_cmd, dt) -> (readings, battery)``; (readings, battery) at the end."""
    for _ in range(int(round(seconds * ap.rate_hz))):
        if ap.time_s >= gcs.next_heartbeat_s:
            gcs.decode(ap.receive(gcs.frame(M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID,
                                                                        0, 0, 0, 3))))  # fmt: skip
            gcs.next_heartbeat_s = ap.time_s + 1.0
        t = ap.time_s + (ap.dt_s if ap.samples else 0.0)
        cmd, frames = ap.step(t, readings, battery)
        gcs.decode(frames)
        readings, battery = advance(cmd, ap.dt_s)
        if until is not None and until():
            break
    return readings, battery


def take_off(ap: Autopilot, advance, gcs: Ground, readings=None, battery=None):
    readings, battery = fly(ap, advance, readings, battery, gcs, 2.1)  # the estimator's start-up
    assert gcs.command(ap, M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED, gcs.texts()
    assert gcs.command(ap, M.MAV_CMD_NAV_TAKEOFF) == M.MAV_RESULT_ACCEPTED, gcs.texts()
    readings, battery = fly(ap, advance, readings, battery, gcs, 15.0, until=lambda: ap.modes.mode == Mode.LOITER)
    return fly(ap, advance, readings, battery, gcs, 1.0)


# ---------------------------------------------------------------------- a World built elsewhere
def test_the_autopilot_flies_a_world_it_did_not_build(vehicle):
    world = World(vehicle, np.random.default_rng(5), 1000.0, position_sensor=False, barometer=False)
    world.sensors.imu.calibrate_gyro(1.0)
    ap = Autopilot(vehicle, PAPER_SENSORS, initial_state=world.truth.euler_state(), battery=world.battery_reading(),
                   gyro=world.sensors.imu)  # fmt: skip
    gcs = Ground()

    def advance(cmd, dt_s):
        return world.advance(cmd, dt_s), world.battery_reading()

    readings, battery = take_off(ap, advance, gcs)
    assert "Takeoff complete" in " ".join(gcs.texts())
    fly(ap, advance, readings, battery, gcs, 3.0)
    target = ap.params.get("MIS_TAKEOFF_ALT")
    assert world.truth.position_m[2] == pytest.approx(target + ap.ground_z_m, abs=0.3)  # the world climbed
    assert ap.onboard.estimator.estimate.x[2] == pytest.approx(world.truth.position_m[2], abs=0.1)
    # the charge it reports is its estimate from the monitor, within a hair of the world's (1.7e-4 measured, after
    # the 1 s spool-up and the 3 s take-off ramp)
    assert ap.battery.soc == pytest.approx(world.truth.battery_soc, abs=3e-4)
    types = {m.get_type() for m in gcs.log}
    assert "ATTITUDE" in types and "SIM_STATE" not in types  # no simulator state handed: none relayed


# ---------------------------------------------------------------------- a scripted plant
class VerticalPlant:
    """A level quad-rotor that moves only up and down, with a battery whose charge follows a script.

    Thrust ``C_f sum(Omega^2)`` against gravity, resting on its gear; the
    IMU reads level and still (100 Hz), the ultrasonic the height (20 Hz);
    the battery monitor reads the script's rest voltage minus the sag of a
    current proportional to the thrust.
    """

    def __init__(self, vehicle, soc_of_t) -> None:
        self.v = vehicle
        self.soc_of_t = soc_of_t
        self.z_ground = vehicle.airframe.landing_gear_height_m
        self.z, self.vz, self.t = self.z_ground, 0.0, 0.0
        self.thrust_n = 0.0

    def _battery(self) -> BatteryReading:
        b = self.v.battery
        current_a = 0.5 * self.thrust_n  # about what the default vehicle draws per newton
        return BatteryReading(b.open_circuit_voltage_v(self.soc_of_t(self.t)) - b.internal_resistance_ohm * current_a,
                              current_a)  # fmt: skip

    def advance(self, cmd, dt_s: float):
        a, env = self.v.airframe, self.v.environment
        self.thrust_n = self.v.rotors.thrust_coeff_n_s2 * float(np.sum(np.square(cmd)))
        n = 10
        for _ in range(n):
            acc = self.thrust_n / a.mass_kg - env.gravity_m_s2
            self.vz += acc * dt_s / n
            self.z += self.vz * dt_s / n
            if self.z <= self.z_ground:
                self.z, self.vz = self.z_ground, max(self.vz, 0.0)
        before, self.t = self.t, self.t + dt_s
        imu = sonar = None
        if math.floor(self.t * 100 + 1e-9) > math.floor(before * 100 + 1e-9):
            f = self.thrust_n / a.mass_kg if self.z > self.z_ground else env.gravity_m_s2
            imu = ImuReading(self.t, np.array([0.0, 0.0, f]), np.zeros(3), np.zeros(3), np.array([1.0, 0, 0, 0]),
                             np.zeros(3))  # fmt: skip
        if math.floor(self.t * 20 + 1e-9) > math.floor(before * 20 + 1e-9):
            sonar = UltrasonicReading(self.t, self.z - self.v.sensors.ultrasonic.offset_below_cg_m, "ok")
        return SensorReadings(imu, sonar, None), self._battery()


def test_the_autopilot_flies_a_scripted_plant_and_acts_on_the_measured_charge(vehicle):
    def soc(t: float) -> float:  # 30 % at power-up, then 1 % a second from 2 s on
        return 0.30 - 0.01 * max(0.0, t - 2.0)

    plant = VerticalPlant(vehicle, soc)
    ap = Autopilot(vehicle, PAPER_SENSORS, battery=plant._battery())
    gcs = Ground()
    readings, battery = take_off(ap, plant.advance, gcs)
    assert "Takeoff complete" in " ".join(gcs.texts())
    assert plant.z == pytest.approx(ap.params.get("MIS_TAKEOFF_ALT") + plant.z_ground, abs=0.3)
    low = ap.params.get("BAT_LOW_THR")
    readings, battery = fly(ap, plant.advance, readings, battery, gcs, 20.0,
                            until=lambda: Failsafe.BATTERY_LOW in ap.failsafes.active)  # fmt: skip
    assert Failsafe.BATTERY_LOW in ap.failsafes.active  # from the monitor's voltage and current alone
    handed = plant.t - ap.dt_s  # the plant ran one period past the last reading handed over
    assert ap.battery.soc == pytest.approx(soc(handed), abs=1e-9)
    assert soc(handed) < low <= soc(handed - ap.dt_s)  # raised as the scripted charge crossed the threshold
    fly(ap, plant.advance, readings, battery, gcs, 1.0)  # the warning goes out with the next telemetry
    assert any("battery low" in t for t in gcs.texts()), gcs.texts()
    status = [m for m in gcs.log if m.get_type() == "BATTERY_STATUS"][-1]
    assert abs(status.battery_remaining - 100 * soc(plant.t)) <= 2  # telemetered (1 Hz) from the same estimate


# ---------------------------------------------------------------------- the battery estimate
def test_the_charge_is_read_off_the_load_compensated_voltage(vehicle):
    b = vehicle.battery
    for soc in (1.0, 0.8, 0.35, 0.12, 0.0):
        for current_a in (0.0, 12.0):
            v = b.open_circuit_voltage_v(soc) - b.internal_resistance_ohm * current_a
            assert BatteryEstimator(b, BatteryReading(v, current_a)).soc == pytest.approx(soc, abs=1e-12)
    est = BatteryEstimator(b, BatteryReading(11.0, 5.0))
    assert est.update(BatteryReading(math.nan, 5.0)) == est.soc  # a bad sample keeps the last estimate
    assert est.voltage_v == 11.0


# ---------------------------------------------------------------------- what the simulator keeps
def test_the_simulator_keeps_its_own_rules_and_a_scheduled_change_is_judged_when_due(vehicle):
    from autopilot.sitl.simulated_vehicle import SimulatedVehicle, SimulatorOptions
    from tests.autopilot.flight import Flight

    f = Flight(vehicle, AutopilotOptions(), simulator=SimulatorOptions(faults=((0.1, "QP_CTRL_RATE", 300.0),)))  # in range: taken at start
    f.run(0.2)
    assert f.ap.params.get("QP_CTRL_RATE") == 500.0  # 1000 Hz / 300 Hz is no whole number of plant steps
    assert any("Scheduled QP_CTRL_RATE = 300 refused: QP_CTRL_RATE must divide the plant rate (1000 Hz)" in t
               for t in f.texts()), f.texts()  # fmt: skip
    assert not f.ap.params.set("QP_CTRL_RATE", 300.0).accepted
    with pytest.raises(ValueError, match="QP_CTRL_RATE=5000@1"):
        SimulatedVehicle(vehicle, AutopilotOptions(), simulator=SimulatorOptions(faults=((1.0, "QP_CTRL_RATE", 5000.0),)))  # out of range
    # the onboard autopilot alone knows nothing of a plant rate
    assert Autopilot(vehicle, PAPER_SENSORS).params.set("QP_CTRL_RATE", 300.0).accepted
