"""The batched world (one compiled loop between sensor samples) against step-by-step stepping, bit for bit."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sim import plant as plant_module
from sim.environment import Toss
from sim.motors import rotor_acceleration_dc, rotor_acceleration_lag
from sim.plant import Plant, Truth, initial_state
from sim.rigid_body import rigid_body_derivative, rotor_wrench
from sim.bench import CalibrationBench
from sim.sensors import SensorReadings, SensorSuite
from sim.world import World, with_overrides


def _merge(a, b):
    if a is None:
        return b
    return SensorReadings(*(nb if nb is not None else na for na, nb in ((a.imu, b.imu),
                          (a.ultrasonic, b.ultrasonic), (a.position, b.position),
                          (a.barometer, b.barometer))))  # fmt: skip


class _SampledEveryStep:
    """An environment without ``calm_until_s``: :meth:`Plant.advance` samples it before every single step."""

    def __init__(self, environment):
        self.sample = environment.sample


def _step_by_step(world: World, cmd, duration_s: float):
    """One period the way World.advance ran before batching: environment sampled, a Truth
    built and the sensors sampled after every single plant step."""
    p = world.plant
    c = np.asarray(cmd, dtype=float)
    readings, truth = None, None
    environment, p.environment = p.environment, _SampledEveryStep(p.environment)
    try:
        for _ in range(max(1, round(duration_s / p.dt_s))):
            truth = p.step(c)  # one plant step, the environment sampled before it even when calm
            readings = _merge(readings, world.sensors.sample(truth if world.bench is None else world.bench.held(truth)))
    finally:
        p.environment = environment
    return readings, truth


def _same(a, b) -> bool:
    if a is None or b is None:
        return a is b
    if isinstance(a, np.ndarray):
        return np.array_equal(a, b, equal_nan=True)
    if dataclasses.is_dataclass(a):
        return type(a) is type(b) and all(_same(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(a))
    return a == b


def _worlds(vehicle, tosses=()):
    state = initial_state(vehicle, position_m=(0.0, 0.0, 2.0), euler_rad=(0.3, -0.1, 0.5))
    return [World(vehicle, np.random.default_rng(11), state=state, tosses=tosses) for _ in range(2)]


CASES = {
    "calm": dict(),
    "scheduled toss": dict(tosses=(Toss(0.1234, force_n=(0.5, 0.0, 0.2), torque_n_m=(0.01, -0.02, 0.0)),
                                   Toss(0.3, torque_n_m=(0.0, 0.03, 0.0), duration_s=0.004))),
    "gusty, random tosses": dict(wind_m_s=3.0, toss_rate_per_s=4.0),
    "position sensor": dict(position_sensor=True),
}


@pytest.mark.parametrize("case", list(CASES))
def test_batched_world_is_bit_identical_to_stepping_one_step_at_a_time(vehicle, case):
    opts = dict(CASES[case])
    tosses = opts.pop("tosses", ())
    v = with_overrides(vehicle, **opts)
    batched, stepwise = _worlds(v, tosses)
    hover = v.hover_rotor_speed_rad_s
    reported = 0
    for k in range(400):  # 0.8 s; periods of 2 and 3 plant steps, so sensor times fall anywhere in them
        cmd = hover * (1.0 + 0.02 * np.sin(0.05 * k + np.arange(4)))
        period = 0.003 if k % 5 == 0 else 0.002
        got = batched.advance(cmd, period)
        want, truth = _step_by_step(stepwise, cmd, period)
        assert _same(got, want), f"readings differ at period {k}"
        assert np.array_equal(batched.plant.state_vector, stepwise.plant.state_vector), f"state differs at {k}"
        assert batched.plant.time_s == stepwise.plant.time_s
        assert _same(batched.truth, truth)
        reported += got.imu is not None
    assert reported > 50  # the IMU reported about every fifth period
    assert batched.environment.tosses_applied == stepwise.environment.tosses_applied
    if case != "calm" and case != "position sensor":
        assert batched.environment.tosses_applied > 0


def test_plant_advance_stops_at_the_time_asked_and_counts_its_steps(vehicle):
    a = Plant(vehicle, state=initial_state(vehicle, position_m=(0.0, 0.0, 2.0)))
    b = Plant(vehicle, state=initial_state(vehicle, position_m=(0.0, 0.0, 2.0)))
    cmd = [vehicle.hover_rotor_speed_rad_s] * 4
    assert a.advance(cmd, 10, until_s=0.0035) == 4  # stops after the step that reaches 3.5 ms
    for _ in range(4):
        b.step(cmd)
    assert a.time_s == b.time_s and np.array_equal(a.state_vector, b.state_vector)
    assert a.advance(cmd, 3) == 3
    with pytest.raises(ValueError, match="rotor_speed_cmd_rad_s"):
        a.advance([np.inf, 0.0, 0.0, 0.0], 5)
    assert a.time_s == pytest.approx(0.007)  # nothing ran


def test_truth_arrays_are_views_of_one_copy(vehicle):
    plant = Plant(vehicle, state=initial_state(vehicle, position_m=(0.0, 0.0, 2.0)))
    truth = plant.step([vehicle.hover_rotor_speed_rad_s] * 4)
    assert isinstance(truth, Truth)
    before = truth.position_m.copy()
    plant.step([vehicle.hover_rotor_speed_rad_s * 1.1] * 4)
    assert np.array_equal(truth.position_m, before)  # the plant moving on does not change it
    assert truth.position_m.base is not None and truth.position_m.base is truth.velocity_m_s.base


@pytest.mark.parametrize("model", ["dc", "first_order"])
def test_the_plant_kernels_derivative_is_the_reference_models(vehicle, model):
    """The kernel writes out rotor_wrench + rigid_body_derivative + the rotor models on scalars."""
    v = vehicle.replace(motors=dataclasses.replace(vehicle.motors, model=model))
    v = v.replace(airframe=dataclasses.replace(v.airframe, inertia_kg_m2=(
        (7.5e-3, 4.0e-4, -2.0e-4), (4.0e-4, 8.0e-3, 3.0e-4), (-2.0e-4, 3.0e-4, 1.3e-2))))  # fmt: skip
    plant = Plant(v)
    p, j, ji = plant._p, plant._inertia, plant._inertia_inv
    rng = np.random.default_rng(3)
    for _ in range(20):
        y = np.concatenate((rng.normal(size=3), rng.normal(size=3), rng.normal(size=4), rng.normal(size=3),
                            rng.uniform(100.0, 400.0, size=4)))  # fmt: skip
        y[6:10] /= np.linalg.norm(y[6:10])
        current, cmd = rng.uniform(0.0, 3.0, size=4), rng.uniform(100.0, 400.0, size=4)
        f_ext, tau_ext, wind = rng.normal(size=3), 0.01 * rng.normal(size=3), rng.normal(size=3)
        out = np.empty(17)
        plant_module._derivative(y, current, cmd, f_ext, tau_ext, wind, p, j.ravel(), ji.ravel(), out)
        if model == "dc":
            acc = rotor_acceleration_dc(y[13:17], current, p[plant_module.P_KT], p[plant_module.P_ETA],
                                        p[plant_module.P_GEAR], p[plant_module.P_BEQ], p[plant_module.P_CR],
                                        p[plant_module.P_JEQ])  # fmt: skip
        else:
            acc = rotor_acceleration_lag(y[13:17], cmd, p[plant_module.P_TAU])
        thrust, torque = rotor_wrench(y[13:17], y[10:13], acc, p[plant_module.P_CF], p[plant_module.P_CR],
                                      p[plant_module.P_ARM], p[plant_module.P_JR])  # fmt: skip
        force = f_ext - np.array([p[plant_module.P_DX], p[plant_module.P_DY], p[plant_module.P_DZ]]) * (y[3:6] - wind)
        ref = rigid_body_derivative(y[0:13], thrust, torque + tau_ext, force, p[plant_module.P_MASS], j, ji,
                                    p[plant_module.P_G])  # fmt: skip
        np.testing.assert_allclose(out[0:13], ref, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(out[13:17], acc, rtol=1e-14)


def test_battery_soc_is_the_truths():
    from sim.params import load_vehicle
    from sim.world import World

    world = World(load_vehicle("default"), np.random.default_rng(0), 1000.0)
    for _ in range(3):
        world.advance(np.full(4, 300.0), 0.002)
        assert world.battery_soc == world.truth.battery_soc


def _lossy(vehicle):
    """Every sensor fitted, the ultrasonic losing half its echoes; rates off the IMU's grid (30 and 37 Hz),
    so another sensor is due between two IMU samples."""
    v = with_overrides(vehicle, position_sensor=True, barometer=True)
    us = dataclasses.replace(v.sensors.ultrasonic, dropout_probability=0.5, rate_hz=30.0)
    baro = dataclasses.replace(v.sensors.barometer, rate_hz=37.0)
    return v.replace(sensors=dataclasses.replace(v.sensors, ultrasonic=us, barometer=baro))


@pytest.mark.parametrize("bench", [False, True])
def test_long_periods_with_every_sensor_faults_and_dropouts_are_bit_identical(vehicle, bench):
    """Periods of 1 to 47 plant steps (one spans several IMU, ultrasonic, position and barometer due
    times), dropouts, a stuck accelerometer, a failed fix, a gyro step and a bench holding the vehicle
    (the Truth path): World.advance (the IMU read from the plant's buffer) against stepping one step
    at a time with a Truth and SensorSuite.sample after each."""
    v = _lossy(vehicle)
    batched, stepwise = _worlds(v)
    if bench:
        for w in (batched, stepwise):
            w.bench = CalibrationBench(v.environment.gravity_m_s2)
            w.bench.hear("[cal] pending: back front", 0.0)
    hover = v.hover_rotor_speed_rad_s
    seen = {"imu": 0, "ultrasonic": 0, "position": 0, "barometer": 0, "dropout": 0, "several": 0}
    periods = [0.001, 0.002, 0.047, 0.003, 0.013, 0.002, 0.021]
    for k in range(120):
        if k == 30:
            for w in (batched, stepwise):
                w.sensors.imu.stick_accelerometer(True)
                w.sensors.position.force_failure(True)
        if k == 60:
            for w in (batched, stepwise):
                w.sensors.imu.stick_accelerometer(False)
                w.sensors.position.force_failure(False)
                w.sensors.imu.inject_gyro_bias_step((0.01, 0.0, -0.02))
                w.sensors.ultrasonic.force_dropout(True)
        if k == 90:
            for w in (batched, stepwise):
                w.sensors.ultrasonic.force_dropout(False)
        cmd = hover * (1.0 + 0.01 * np.sin(0.1 * k + np.arange(4)))
        period = periods[k % len(periods)]
        got = batched.advance(cmd, period)
        want, truth = _step_by_step(stepwise, cmd, period)
        assert _same(got, want), f"readings differ at period {k}"
        assert np.array_equal(batched.plant.state_vector, stepwise.plant.state_vector), f"state differs at {k}"
        assert _same(batched.truth, truth)
        assert batched.sensors.next_due_s == stepwise.sensors.next_due_s
        present = [name for name in ("imu", "ultrasonic", "position", "barometer") if getattr(got, name) is not None]
        for name in present:
            seen[name] += 1
        seen["several"] += len(present) > 1
        seen["dropout"] += got.ultrasonic is not None and got.ultrasonic.reason == "dropout"
    if bench:  # (turned on its side, the range finder mostly looks beyond its cone)
        seen.pop("dropout")
    assert all(count > 5 for count in seen.values()), seen


def test_imu_sample_state_is_sample_of_the_truth(vehicle):
    """Imu.sample_state on the plant's buffer gives Imu.sample(plant.truth())'s readings, on the same seed."""
    plants = [Plant(vehicle, state=initial_state(vehicle, position_m=(0.0, 0.0, 1.0), euler_rad=(0.2, 0.1, -0.4)))
              for _ in range(2)]  # fmt: skip
    imus = [SensorSuite(vehicle.sensors, vehicle.environment.gravity_m_s2, np.random.default_rng(5)).imu
            for _ in range(2)]  # fmt: skip
    imus[0].calibrate_gyro(0.05)
    imus[1].calibrate_gyro(0.05)
    for imu in imus:
        imu.set_output_errors(accel_scale=(1.01, 0.99, 1.0), mag_offset_t=(1e-6, 0.0, -2e-6))
    cmd = vehicle.hover_rotor_speed_rad_s * np.array([1.01, 0.99, 1.0, 1.0])
    readings = 0
    for _ in range(3000):  # 3 s at 1 kHz: 300 samples, more than a noise block
        for p in plants:
            p.advance(cmd, 1)
        a = imus[0].sample_state(plants[0].time_s, plants[0].state_buffer)
        b = imus[1].sample(plants[1].truth())
        assert _same(a, b)
        readings += a is not None
    assert readings == 300
    assert np.array_equal(imus[0].fusion_gyro_bias_estimate_rad_s, imus[1].fusion_gyro_bias_estimate_rad_s)
