"""benchmarks/controller_design.py: the stiff LQR weights' limit, the SDRE's certified gains, the handover jump."""

from __future__ import annotations

import math

import pytest

from benchmarks import controller_design as cd
from benchmarks import recovery_limits as rl
from autopilot.control import LqrController, LqrWeights


@pytest.fixture(scope="module")
def default_vehicle():
    from sim.params import load_vehicle

    return load_vehicle("default")


def test_the_stiff_weights_lose_a_20_deg_roll_in_position_mode_that_the_defaults_recover(default_vehicle):
    v = default_vehicle
    assert rl.fly_roll(LqrController(v, weights=LqrWeights()), "position", 20.0, v, 5.0)["recovered"]
    assert not rl.fly_roll(LqrController(v, weights=cd.STIFF), "position", 20.0, v, 5.0)["recovered"]


def test_every_certified_gain_along_two_recoveries_is_hurwitz_and_every_sample_is_counted(default_vehicle):
    out = cd.certified(default_vehicle, [30, 150], 0.2)
    assert out["samples"] == 2 * 2 * 100  # two modes, two starts, 0.2 s at 500 Hz
    assert 0 <= out["samples_without_a_gain"] < out["samples"]
    assert out["largest_closed_loop_real_part_rad_s"] < 0.0
    assert out["eigenvalue_check_median_us"] > 0.0


def test_the_handover_is_exact_at_hover_and_grows_with_the_roll(default_vehicle):
    out = cd.handover(default_vehicle, 2.0)
    j = out["jump_rad_s"]
    assert j["roll_0_deg"] < 1e-9  # the same gain at hover, the integrator handed over
    assert 0.0 < j["roll_5_deg"] < j["roll_20_deg"]
    assert out["altitude_integral_m_s"] < 0.0 and math.isfinite(out["hover_rotor_speed_rad_s"])


def test_the_continuous_discrete_part_shrinks_with_the_interval_and_gives_13_stable_hover_poles(default_vehicle):
    out = cd.continuous_discrete(default_vehicle)
    diffs = [r["gain_rel_diff_fro"] for r in out["rates"]]
    assert [r["rate_hz"] for r in out["rates"]] == [100.0, 250.0, 500.0, 1000.0]
    assert diffs == sorted(diffs, reverse=True) and diffs[0] / diffs[-1] == pytest.approx(10.0, rel=0.1)  # linear
    poles = out["hover_poles_rad_s"]
    assert len(poles) == 13 and all(re < 0.0 for re, _ in poles)
