"""Every parameter of `autopilot.parameters` does something: a change reaches the part that uses it.

For each parameter a probe reads, from the running `Autopilot` (never from the
parameter store), what that parameter should change: a controller's gains,
the Kalman filter's noise matrices and gate, the mode machine's or the
failsafes' configuration, the simulated world (wind, tosses, noise, faults),
or behaviour (which system may send RC override).  The test sets a new valid
value, probes, sets the old value back, probes again, and requires the two
probes to differ; the table must name every parameter.  What the
configurations then do in flight is the business of ``test_modes`` and
``test_failsafes``.  A parameter file applies them all at start, too.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

from autopilot import parameters as P
from autopilot.control.linearize import hover_wrench
from autopilot.estimation.options import parse_estimator
from autopilot.mavlink.failure_injection import handle_inject_failure
from autopilot.wire._dialect import mavlink as M
from autopilot.mavlink.commands import Command
from autopilot.autopilot import AutopilotOptions
from autopilot.sitl.simulated_vehicle import SimulatedVehicle, SimulatorOptions
from sim.euler_model import EulerModelParams
from sim.sensors import ImuReading, SensorReadings, UltrasonicReading
from tests.autopilot.flight import ground_mav, rc_override


def _gains(ap):
    lqr, sdre = ap.onboard.controller_of("lqr"), ap.onboard.controller_of("sdre")
    return [k.copy() for c in (lqr, sdre) for k in c.lqr_gains.values()] + [
        q.copy() for q, _ in sdre._reduced_qr.values()
    ]


def _estimator(ap):
    """The filter after one prediction and one update on fixed readings: covariance and gate thresholds."""
    est = copy.deepcopy(ap.onboard.estimator)
    est.reset(np.r_[0, 0, 1.0, np.zeros(9)])
    em = EulerModelParams.from_vehicle(ap.vehicle)
    est.predict(hover_wrench(em), ap.dt_s)
    p_pred = est.covariance.copy()
    imu = ImuReading(0.0, np.array([0, 0, 9.81]), np.full(3, 0.01), np.zeros(3), np.array([1.0, 0, 0, 0]),
                     np.full(3, 0.02))  # fmt: skip
    est.update(SensorReadings(imu, UltrasonicReading(0.0, 1.05, "ok"), None))
    return [p_pred, est.covariance.copy(), np.array(sorted(est._gate_threshold.values()))]


def _sdre(ap):
    s = ap.onboard.controller_of("sdre")
    return (s.factorization, s.q_of_x is None)


def _gcs_may_send_rc(sim) -> bool:
    """Behaviour: an RC override from system 42 is taken (True) or refused."""
    mav = ground_mav(42)
    mav.send(rc_override(1500, 1500, 1500, 1500))
    ap = sim.autopilot
    before = ap.protocol.counters.rc_override
    sim.step()  # a fresh receive budget
    sim.receive(mav.file.frames.pop())
    return ap.protocol.counters.rc_override > before


def _world(sim):
    """What the simulator made of the SIM_* parameters: the world's settings and the link's blackout."""
    w = sim.world
    imu, us = w.sensors.imu, w.sensors.ultrasonic
    return (w.environment.params, imu.noise_scale, us.noise_scale, tuple(imu.gyro_bias_rad_s.round(9)),
            imu.accelerometer_stuck, tuple(np.concatenate(imu.output_errors).round(12)), us.dropout_forced,
            w.sensors.position.failed, tuple(w.motor_thrust_fraction), sim.blackout_until_s)  # fmt: skip


def _failure_injection_answer(ap):
    """The answer to an INJECT_FAILURE that clears the GPS failure (harmless either way)."""
    cmd = Command(M.MAV_CMD_INJECT_FAILURE, M.FAILURE_UNIT_SENSOR_GPS, M.FAILURE_TYPE_OK, 0)
    return handle_inject_failure(ap.params, cmd).result


def _onboard(probe):
    """A probe of the autopilot, given the simulated vehicle."""
    return lambda sim: probe(sim.autopilot)


PROBES = {
    "QP_CTRL": _onboard(lambda ap: ap.onboard.controller_name),
    "SYS_FAILURE_EN": _onboard(_failure_injection_answer),
    "QP_CTRL_RATE": _onboard(lambda ap: (ap.rate_hz, ap.onboard.rate_hz, ap.dt_s)),
    "SDRE_FACTOR": _onboard(_sdre),
    "SDRE_TILT_Q": _onboard(_sdre),
    "MAV_GCS_SYSID": _gcs_may_send_rc,
}
def _imu_correction(ap):
    """What the stored calibration makes of one IMU reading (tilted, so the board offsets show)."""
    from sim.sensors import ImuReading

    q = np.array([0.999, 0.03, -0.02, 0.01]) / np.linalg.norm([0.999, 0.03, -0.02, 0.01])
    r = ap.imu_corrections.imu(ImuReading(0.0, np.array([0.1, 0.2, 9.8]), np.zeros(3), np.array([2e-5, 0, -4e-5]), q,
                                          np.zeros(3)))  # fmt: skip
    return tuple(np.concatenate((r.accel_m_s2, r.mag_t * 1e4, r.quaternion)).round(9))


for _name in P.make_store().names:
    if _name.startswith(("CAL_", "SENS_BOARD_")):
        PROBES[_name] = _onboard(_imu_correction)
    elif _name.startswith("LQR_"):
        PROBES[_name] = _onboard(_gains)
    elif _name.startswith("KF_"):
        PROBES[_name] = _onboard(_estimator)
    elif _name.startswith("SIM_"):
        PROBES[_name] = _world
    elif _name not in PROBES:
        # flight and failsafe parameters: the mode machine's and the failsafe monitor's configuration
        PROBES[_name] = _onboard(lambda ap: (ap.modes.config, ap.failsafes.config, ap.motion_limits))

#: a parameter that only acts together with another
CONTEXT = {"SIM_ENGINE_MUL": {"SIM_ENGINE_FAIL": 1}, "SIM_ENGINE_FAIL": {"SIM_ENGINE_MUL": 0.5},
           "SIM_WIND_DIR": {"SIM_WIND_SPD": 5.0}}  # fmt: skip
#: values chosen by hand where "halfway to the limit" would be refused (the rate must divide the plant rate)
VALUES = {"QP_CTRL_RATE": 250.0, "GF_ACTION": 5, "MAV_GCS_SYSID": 254,
          "KF_SWITCHES": parse_estimator("default-dz").bits()}  # (fixed gains cannot fuse the barometer fitted)


def _new_value(spec):
    if spec.name in VALUES:
        return VALUES[spec.name]
    if spec.is_integer:
        return spec.default + 1 if spec.default < spec.max else spec.default - 1
    return (spec.default + spec.max) / 2 if spec.default < spec.max else (spec.default + spec.min) / 2


def _equal(a, b) -> bool:
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_equal(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.array_equal(a, b)
    return a == b


@pytest.fixture(scope="module")
def sim(vehicle) -> SimulatedVehicle:
    a = SimulatedVehicle(vehicle, AutopilotOptions(position_sensor=True))
    for _ in range(10):
        a.step()
    return a


def test_the_table_names_every_parameter():
    assert set(PROBES) == set(P.make_store().names)


@pytest.mark.parametrize("name", P.make_store().names)
def test_every_parameter_changes_what_it_should(sim, name):
    store = sim.autopilot.params
    for other, value in CONTEXT.get(name, {}).items():
        assert store.set(other, value).accepted
    spec = store.spec(name)
    old, new = store.get(name), _new_value(spec)
    result = store.set(name, new)
    assert result.accepted and result.changed, (name, new, result.reason)
    changed = PROBES[name](sim)
    assert store.set(name, old).accepted
    restored = PROBES[name](sim)
    for other in CONTEXT.get(name, {}):
        store.reset(other)
    assert not _equal(changed, restored), f"{name}: {new} and {old} look the same to the part that uses it"


def test_a_parameter_file_applies_everything_at_start(vehicle, tmp_path):
    path = tmp_path / "params.toml"
    path.write_text("SIM_WIND_SPD = 3.0\nSIM_NOISE_SCALE = 2.0\nSIM_SONAR_FAIL = 1\nGF_ACTION = 5\nLQR_MAX_Z = 0.5\n"
                    "COM_DL_LOSS_T = 4.0\nCOM_OBL_RC_ACT = 4\n")  # fmt: skip
    sim = SimulatedVehicle(vehicle, AutopilotOptions(params_file=path))
    ap = sim.autopilot
    assert np.hypot(*sim.world.environment.params.wind_mean_m_s[:2]) == pytest.approx(3.0)
    assert sim.world.sensors.imu.noise_scale == 2.0 and sim.world.sensors.ultrasonic.dropout_forced
    assert ap.failsafes.config.geofence_action == 5 and ap.failsafes.config.gcs_timeout_s == 4.0
    assert ap.modes.config.offboard_loss_action == 4
    assert ap.onboard.controller_of("lqr").weights.altitude_m == pytest.approx(0.5)


def test_values_in_range_that_mean_nothing_are_refused(sim):
    for name, value in (("GF_ACTION", 4), ("COM_OBL_RC_ACT", 2)):
        result = sim.autopilot.params.set(name, value)
        assert not result.accepted and "not supported" in result.reason


def test_noise_scale_scales_the_sensor_noise(vehicle):
    def gyro_std(scale: float) -> float:
        a = SimulatedVehicle(vehicle, AutopilotOptions(), simulator=SimulatorOptions(seed=3))
        a.autopilot.params.set("SIM_NOISE_SCALE", scale)
        samples, last = [], None
        for _ in range(1000):
            a.step()
            imu = a.autopilot.latest.imu
            if imu is not None and imu is not last:  # a new sample
                samples.append(imu.gyro_rad_s.copy())
                last = imu
        return float(np.std(np.array(samples)[:, 0]))

    assert gyro_std(4.0) / gyro_std(1.0) == pytest.approx(4.0, rel=0.1)
