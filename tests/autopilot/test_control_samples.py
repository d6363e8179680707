"""The compiled control samples (autopilot.control.sample) against the reference path, sample by sample.

The reference path (``compiled=False``) is the oracle: on the same random
state sequences both must give the same numbers, bit for bit (they are made
of the same kernels), and leave the controllers in the same state.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.control import sample
from autopilot.control.interface import Setpoint
from autopilot.control.lqr import LqrController
from autopilot.control.mixer import Mixer
from autopilot.control.sdre import SdreController, tilt_scheduled_q
from sim.params import load_vehicle

VEHICLE = load_vehicle("default")
DT = 0.002
SETPOINTS = (
    Setpoint(),
    Setpoint(roll_rad=0.2, pitch_rad=-0.1),  # ALTCTL sticks: the tilt feed-forward
    Setpoint(mode="position", position_m=(1.0, -2.0, 3.0), velocity_m_s=(0.1, 0.0, 0.0), yaw_rad=2.5),
    Setpoint(mode="attitude", roll_rad=0.1, pitch_rad=0.05, yaw_rad=-1.0),
    Setpoint(mode="attitude", yaw_rate_rad_s=0.3, thrust_n=7.5),
)


def walk(rng: np.random.Generator, n: int, scale: float = 0.04, tilt_max: float = 1.3) -> np.ndarray:
    """A random walk of states (smooth enough for the SDRE's warm starts), attitude within +-tilt_max."""
    x = np.zeros((n, 12))
    x[0, 2] = 1.0
    for k in range(1, n):
        x[k] = x[k - 1] + rng.normal(scale=scale, size=12)
        x[k, 6:8] = np.clip(x[k, 6:8], -tilt_max, tilt_max)
    return x


def assert_same_sample(a, b):
    for field in ("rotor_speed_cmd_rad_s", "wrench_demand", "wrench_applied"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)
    assert (a.saturated, a.fallback, a.info) == (b.saturated, b.fallback, b.info)


def assert_same_state(c, r):
    assert c.altitude_integral_m_s == r.altitude_integral_m_s
    np.testing.assert_array_equal(c.last_rotor_speed_rad_s, r.last_rotor_speed_rad_s)
    m, n = c.last_mix, r.last_mix
    assert (m.saturated, m.collective_shift_n, m.yaw_scale, m.roll_pitch_scale) == (
        n.saturated, n.collective_shift_n, n.yaw_scale, n.roll_pitch_scale)  # fmt: skip


def fly_both(compiled, reference, states, setpoint):
    for k, x in enumerate(states):
        assert_same_sample(compiled.compute(k * DT, x, setpoint, DT), reference.compute(k * DT, x, setpoint, DT))
        assert_same_state(compiled, reference)


@pytest.mark.parametrize("tilt_compensation", [False, True])
def test_lqr_compiled_sample_is_the_reference_bit_for_bit(tilt_compensation):
    rng = np.random.default_rng(16)
    c = LqrController(VEHICLE, tilt_compensation=tilt_compensation)
    r = LqrController(VEHICLE, tilt_compensation=tilt_compensation, compiled=False)
    assert c.compiled and c._sample is not None and not r.compiled and r._sample is None
    for sp in SETPOINTS:
        fly_both(c, r, walk(rng, 150, scale=0.08), sp)


@pytest.mark.parametrize("factorization", ["vertical_thrust", "wrench"])
def test_sdre_compiled_sample_is_the_reference_bit_for_bit(factorization):
    rng = np.random.default_rng(17)
    c = SdreController(VEHICLE, factorization=factorization)
    r = SdreController(VEHICLE, factorization=factorization, compiled=False)
    for sp in SETPOINTS:
        fly_both(c, r, walk(rng, 120), sp)
    for mode, solver in c._solvers.items():
        assert solver.stats == r._solvers[mode].stats
        assert solver._n_hist == r._solvers[mode]._n_hist
        np.testing.assert_array_equal(solver._hist, r._solvers[mode]._hist)
    assert c._solvers["altitude"].stats.newton > 100  # the compiled path did the solves
    for mode in r._last_good:
        np.testing.assert_array_equal(c._last_good[mode], r._last_good[mode])


def test_sdre_unusual_samples_take_the_reference_path_with_the_same_results():
    """Gimbal lock, a non-finite estimate, a cold solver: the compiled sample declines and changes nothing."""
    c, r = SdreController(VEHICLE), SdreController(VEHICLE, compiled=False)
    x = np.zeros(12)
    x[2] = 1.0
    sp = Setpoint()
    assert sample.sdre_sample(c, x, DT, 0.0) is None  # no warm start yet: the Schur method (reference path)
    odd = [x, x + 0.01, np.where(np.arange(12) == 7, math.pi / 2, x), np.full(12, np.nan), x + 0.02]
    for k, xk in enumerate(odd):
        assert_same_sample(c.compute(k * DT, xk, sp, DT), r.compute(k * DT, xk, sp, DT))
    assert c.fallback_counts == r.fallback_counts and c.failure_counts == r.failure_counts
    assert c.failure_counts["singular"] == 1
    assert sample.sdre_sample(c, x + 0.02, DT, 0.0) is not None  # warm again: compiled


def test_hooks_and_foreign_mixers_run_the_reference_path():
    rng = np.random.default_rng(18)
    states = walk(rng, 60)
    q = tilt_scheduled_q(LqrController(VEHICLE).weights)
    c, r = SdreController(VEHICLE, q_of_x=q), SdreController(VEHICLE, q_of_x=q, compiled=False)
    fly_both(c, r, states, Setpoint())
    assert sample.sdre_sample(c, states[-1], DT, 0.0) is None

    class LoggingMixer(Mixer):
        def mix(self, wrench):
            self.calls = getattr(self, "calls", 0) + 1
            return super().mix(wrench)

    lqr = LqrController(VEHICLE)
    lqr.mixer = LoggingMixer(VEHICLE)
    lqr.compute(0.0, states[0], Setpoint(), DT)
    assert lqr.mixer.calls == 1  # its mix ran: the kernels do not know it
    lqr.mixer = Mixer(VEHICLE)  # a plain one again: reconfigured, compiled
    assert sample.lqr_sample(lqr, states[1], DT, 0.0) is not None


def test_handover_and_new_weights_keep_the_paths_equal():
    rng = np.random.default_rng(19)
    states = walk(rng, 80)
    lc, lr = LqrController(VEHICLE), LqrController(VEHICLE, compiled=False)
    sc, sr = SdreController(VEHICLE), SdreController(VEHICLE, compiled=False)
    fly_both(lc, lr, states[:40], Setpoint())
    sc.handover(lc)
    sr.handover(lr)
    fly_both(sc, sr, states[40:], Setpoint())
    w = type(lc.weights)(altitude_m=0.5, roll_pitch_torque_n_m=0.2)
    for ctrl in (lc, lr, sc, sr):
        ctrl.set_weights(w)
    fly_both(lc, lr, states[::-1][:30], Setpoint())
    fly_both(sc, sr, states[::-1][:30], Setpoint())


def test_reference_samples_builds_reference_controllers():
    with sample.reference_samples():
        inside = LqrController(VEHICLE), SdreController(VEHICLE)
    outside = LqrController(VEHICLE)
    assert [c.compiled for c in inside] == [False, False]
    assert outside.compiled


def test_compiled_must_be_a_bool():
    with pytest.raises(TypeError, match="compiled"):
        LqrController(VEHICLE, compiled="yes")


def test_a_subclass_overriding_a_step_of_the_sample_gets_the_reference_path():
    seen = []

    class Checked(SdreController):
        def _gain_reduced(self, mode, x_hat, e):
            k, info = super()._gain_reduced(mode, x_hat, e)
            seen.append(k is not None)
            return k, info

    ctrl = Checked(VEHICLE)
    assert not ctrl.compiled and ctrl._sample is None
    for k, x in enumerate(walk(np.random.default_rng(20), 20)):
        ctrl.compute(k * DT, x, Setpoint(), DT)
    assert len(seen) == 20  # every sample went through the override
    assert SdreController(VEHICLE).compiled
