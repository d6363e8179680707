"""The fused LQG sample (:mod:`autopilot.onboard_sample`) against the estimator and controller called one by one.

Two onboards built alike, one inside :func:`unfused_samples`, fed the same
readings and setpoints: every sample's rotor commands, estimate, wrench
demand and applied wrench, integrator and saturation flag, and the filter's
state and covariance, are the same bits, through the usual samples and the
ones around which the fused path resyncs or hands to the reference path (a new
setpoint every sample or now and then, new weights, a replaced mixer, a controller switch and back, the idle case, a
non-finite estimate).  Simulated time only.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.control.interface import Setpoint
from autopilot.control.lqr import LqrWeights
from autopilot.control.mixer import Mixer
from autopilot.onboard import Onboard
from autopilot.onboard_sample import FusedSample, onboard_imu_sample_kernel, onboard_sample_kernel, unfused_samples
from sim.params import load_vehicle
from sim.plant import initial_state
from sim.world import World

VEHICLE = load_vehicle("default")
DT = 1.0 / 500.0


def _pair(estimator: str = "kalman", **kw):
    x0 = np.zeros(12)
    x0[2], x0[6], x0[8] = 2.0, math.radians(30.0), math.radians(40.0)
    fused = Onboard(VEHICLE, "lqg", estimator, 500.0, initial_state=x0, **kw)
    with unfused_samples():
        plain = Onboard(VEHICLE, "lqg", estimator, 500.0, initial_state=x0, **kw)
    return fused, plain


def _world() -> World:
    x = initial_state(VEHICLE, position_m=(0.0, 0.0, 2.0), euler_rad=(math.radians(30.0), 0.0, math.radians(40.0)))
    return World(VEHICLE, np.random.default_rng(3), 1000.0, state=x)


def _same_sample(a: Onboard, b: Onboard, cmd_a, cmd_b) -> None:
    np.testing.assert_array_equal(cmd_a, cmd_b)
    np.testing.assert_array_equal(a.last_x_hat, b.last_x_hat)
    np.testing.assert_array_equal(a.estimator.x, b.estimator.x)
    np.testing.assert_array_equal(a.estimator.covariance, b.estimator.covariance)
    assert a.controller.altitude_integral_m_s == b.controller.altitude_integral_m_s
    np.testing.assert_array_equal(a.controller.last_rotor_speed_rad_s, b.controller.last_rotor_speed_rad_s)
    thrust_a, thrust_b, time_a = a.last_thrust_n, b.last_thrust_n, a.last_compute_time_s  # before last_output is built
    oa, ob = a.last_output, b.last_output
    assert (oa is None) == (ob is None)
    if oa is None:
        assert thrust_a is None and thrust_b is None and time_a is None
    else:  # the fields the autopilot reads every sample without building the output
        assert thrust_a == float(oa.wrench_applied[0]) and thrust_b == float(ob.wrench_applied[0])
        assert time_a == oa.compute_time_s and b.last_compute_time_s == ob.compute_time_s
    assert a.last_saturated == b.last_saturated and a.last_fallback == b.last_fallback
    if oa is not None:
        np.testing.assert_array_equal(oa.rotor_speed_cmd_rad_s, ob.rotor_speed_cmd_rad_s)
        np.testing.assert_array_equal(oa.wrench_demand, ob.wrench_demand)
        np.testing.assert_array_equal(oa.wrench_applied, ob.wrench_applied)
        assert (oa.saturated, oa.fallback, oa.info) == (ob.saturated, ob.fallback, ob.info)
        assert oa.saturated == a.last_saturated
    mix_a, mix_b = a.controller.last_mix, b.controller.last_mix
    assert (mix_a is None) == (mix_b is None)
    if mix_a is not None:
        assert (mix_a.saturated, mix_a.collective_shift_n, mix_a.yaw_scale, mix_a.roll_pitch_scale) == (
            mix_b.saturated, mix_b.collective_shift_n, mix_b.yaw_scale, mix_b.roll_pitch_scale)  # fmt: skip


def _fly(a: Onboard, b: Onboard, world: World, n: int, setpoint, readings=None, before=None):
    """``n`` samples of both on the same readings (``world`` flown by ``a``'s commands); the last readings."""
    for k in range(n):
        if before is not None:
            before(k)
        sp = setpoint(k) if callable(setpoint) else setpoint
        cmd_a = a.step(k * DT, readings, sp)
        cmd_b = b.step(k * DT, readings, sp)
        _same_sample(a, b, cmd_a, cmd_b)
        readings = world.advance(cmd_a, DT) if sp is not None else world.advance(np.zeros(4), DT)
    return readings


def test_a_tossed_flight_is_the_same_bits_and_fused():
    """Readings every fifth sample, the heading rescheduled as it turns back from 40 deg."""
    a, b = _pair()
    _fly(a, b, _world(), 1500, Setpoint(position_m=(0.0, 0.0, 2.0)))
    assert isinstance(a._fused, FusedSample) and b._fused is None
    assert a.last_controller_s > 0.0 and a.last_estimator_s > 0.0  # measured inside the kernel


def test_the_paper_filter_and_position_hold_are_the_same_bits():
    for estimator, position in (("paper", False), ("ekf", True), ("default+accel_thrust", True)):
        a, b = _pair(estimator, position_sensor=position)
        mode = "position" if position else "altitude"
        world = _world()
        _fly(a, b, world, 600, Setpoint(mode=mode, position_m=(0.0, 0.0, 2.0)))
        assert isinstance(a._fused, FusedSample)


def test_the_samples_handed_to_the_reference_path_are_the_same_bits():
    a, b = _pair()
    world = _world()
    sps = [Setpoint(position_m=(0.0, 0.0, 2.0)), Setpoint(position_m=(0.0, 0.0, 2.5), yaw_rad=0.3),
           Setpoint(mode="attitude", roll_rad=0.05, thrust_n=7.0), Setpoint(mode="attitude", yaw_rate_rad_s=0.2)]
    state = {"sp": sps[0]}

    def events(k):
        if k % 97 == 0:  # a new setpoint
            state["sp"] = sps[(k // 97) % len(sps)]
        if 450 <= k < 470:  # a new setpoint object every sample
            state["sp"] = Setpoint(position_m=(0.0, 0.0, 2.0 + 1e-3 * k))
        if k == 150:
            for o in (a, b):
                o.retune_controllers(LqrWeights(altitude_m=0.3))  # new gains
        if k == 250:
            for o in (a, b):
                o.controller.mixer = Mixer(VEHICLE)  # a replaced mixer
        if k == 350:
            for o in (a, b):
                o.switch_controller("sdre")
        if k == 400:
            for o in (a, b):
                o.switch_controller("lqg")

    readings = _fly(a, b, world, 500, lambda k: state["sp"], before=events)
    readings = _fly(a, b, world, 20, None, readings)  # idle: rotors off, then flying again
    _fly(a, b, world, 100, sps[0], readings)
    assert isinstance(a._fused, FusedSample)


def test_a_non_finite_estimate_gets_the_reference_paths_safe_output():
    a, b = _pair()
    world = _world()
    readings = _fly(a, b, world, 50, Setpoint(position_m=(0.0, 0.0, 2.0)))
    for o in (a, b):
        o.estimator.x[6] = math.nan
    cmd_a = a.step(1.0, readings, Setpoint(position_m=(0.0, 0.0, 2.0)))
    cmd_b = b.step(1.0, readings, Setpoint(position_m=(0.0, 0.0, 2.0)))
    np.testing.assert_array_equal(cmd_a, cmd_b)
    assert a.last_output.info.get("bad_estimate") and a.last_output.info == b.last_output.info
    np.testing.assert_array_equal(a.last_output.wrench_applied, b.last_output.wrench_applied)


def test_a_non_finite_applied_wrench_raises_as_the_reference_path_does():
    a, _ = _pair()
    sp = Setpoint()
    a.step(0.0, None, sp)  # fused
    assert a._wrench_applied is None
    a._fused.load_wrench(np.array([math.nan, 0.0, 0.0, 0.0]))
    x, p = a.estimator.x.copy(), a.estimator.covariance.copy()
    with pytest.raises(ValueError, match="wrench_applied"):
        a.step(DT, None, sp)
    np.testing.assert_array_equal(a.estimator.x, x)  # nothing changed
    np.testing.assert_array_equal(a.estimator.covariance, p)


def test_warm_up_compiles_the_kernel_and_changes_nothing():
    a, b = _pair()
    a.warm_up()
    b.warm_up()
    np.testing.assert_array_equal(a.estimator.x, b.estimator.x)
    np.testing.assert_array_equal(a.estimator.covariance, b.estimator.covariance)
    assert onboard_sample_kernel.signatures  # compiled (or loaded) before the first sample
    assert onboard_imu_sample_kernel.signatures
    _fly(a, b, _world(), 20, Setpoint(position_m=(0.0, 0.0, 2.0)))


def test_the_truth_estimator_and_the_sdre_are_not_fused():
    for controller, estimator in (("lqr", "truth"), ("sdre", "kalman")):
        o = Onboard(VEHICLE, controller, estimator, 500.0, initial_state=np.r_[0.0, 0.0, 2.0, np.zeros(9)])
        o.step(0.0, None, Setpoint())
        assert o._fused is None and o.last_output is not None


def test_imu_readings_the_gate_refuses_resets_and_non_finite_ones_are_the_same_bits(monkeypatch):
    """An IMU reading alone is tested and fused inside the sample's kernel (``onboard_imu_sample_kernel``); one
    the gate refuses (and, refused long enough, the reset to it) or a non-finite one has its bookkeeping before
    the control, as the estimator's own update does."""
    from dataclasses import replace

    import autopilot.onboard_sample as onboard_sample

    calls = []
    kernel = onboard_sample.onboard_imu_sample_kernel
    monkeypatch.setattr(onboard_sample, "onboard_imu_sample_kernel", lambda *args: calls.append(1) or kernel(*args))
    a, b = _pair()
    world = _world()
    sp = Setpoint(position_m=(0.0, 0.0, 2.0))
    readings = None
    for k in range(1500):
        r = readings
        if r is not None and r.imu is not None and (300 <= k < 900 or 1000 <= k < 1020):
            euler, gyro = r.imu.euler_rad.copy(), r.imu.gyro_rad_s.copy()
            if k < 900:
                euler[0] += math.radians(25.0)  # the attitude off: refused by the gate, then a reset to it
            else:
                gyro[1] = math.nan
            r = replace(r, imu=replace(r.imu, euler_rad=euler, gyro_rad_s=gyro))
        cmd_a, cmd_b = a.step(k * DT, r, sp), b.step(k * DT, r, sp)
        _same_sample(a, b, cmd_a, cmd_b)
        readings = world.advance(cmd_a, DT)
    counts_a, counts_b = a.estimator.estimate.counters, b.estimator.estimate.counters
    assert dict(counts_a["imu"]) == dict(counts_b["imu"])
    assert counts_a.rejected("imu", "gate") > 0 and counts_a.rejected("imu", "reset") > 0
    assert counts_a.rejected("imu", "non_finite") > 0 and counts_a.accepted("imu") > 0
    assert len(calls) > 200  # the IMU's samples took the one-call path


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_a_copied_onboard_and_world_fly_on_the_same_bits(how):
    """The fused sample's and the IMU's blocks of output rows (views handed out a sample) start anew in a copy:
    the copy flies on as the original does."""
    import copy
    import pickle

    a, _ = _pair()
    world = _world()
    sp = Setpoint(position_m=(0.0, 0.0, 2.0))
    readings = None
    for k in range(333):  # into the middle of a block of rows
        readings = world.advance(a.step(k * DT, readings, sp), DT)
    dup = (lambda o: copy.deepcopy(o)) if how == "deepcopy" else (lambda o: pickle.loads(pickle.dumps(o)))
    b, world_b, readings_b = dup(a), dup(world), dup(readings)
    for k in range(333, 700):
        cmd_a, cmd_b = a.step(k * DT, readings, sp), b.step(k * DT, readings_b, sp)
        _same_sample(a, b, cmd_a, cmd_b)
        readings, readings_b = world.advance(cmd_a, DT), world_b.advance(cmd_b, DT)
        np.testing.assert_array_equal(world.plant.state_buffer, world_b.plant.state_buffer)
    assert isinstance(b._fused, FusedSample)
