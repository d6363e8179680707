"""``quad-sim fly --json``'s estimator fields: reading counts per sensor group, the filter's extra states at the start.

The counts are checked against the readings the filter was handed (counted
independently, around the world's ``advance``), against each other
(accepted + rejected = readings = the sum by reason), against the filter's
own counters after a ground start's carry, and against what the gate does
(refusals and resets with it, none without it).
"""

from __future__ import annotations

import json
import math

import pytest

from autopilot.estimation.gating import EstimatorCounters
from autopilot.estimation.model import GROUPS
from autopilot.sitl.cli import quad_sim_main
from autopilot.sitl.estimator_report import counts_between, estimate_extras
from autopilot.sitl.headless import FlightCase, fly, fly_prepared, prepare


def _consistent(counts: dict) -> None:
    assert set(counts) == set(GROUPS)
    for group, c in counts.items():
        assert c["accepted"] + c["rejected"] == c["readings"] == sum(c["by_reason"].values()), group
        assert all(n > 0 for n in c["by_reason"].values()), group
        assert c["accepted"] == c["by_reason"].get("ok", 0) + c["by_reason"].get("saturated", 0), group


def _fly_counting(case, vehicle):
    """The flight, and how many readings of each group the filter was handed (the last period's never is)."""
    world, onboard, setpoint = prepare(case, vehicle, vehicle)
    before = onboard.estimator.estimate
    handed = {g: 0 for g in GROUPS}
    produced = []

    def advance(cmd, dt):
        readings = world.advance(cmd, dt)
        produced.append(readings)
        return readings

    result, _ = fly_prepared(case, world, onboard, setpoint, advance=advance)
    for readings in produced[:-1]:  # the loop hands each period's readings to the next sample's update
        for g in GROUPS:
            handed[g] += getattr(readings, g, None) is not None
    return result, before, handed


@pytest.mark.parametrize("estimator", ["kalman", "paper", "truth"])
def test_a_flights_counts_add_up_to_the_readings_the_filter_was_handed(vehicle, estimator):
    case = FlightCase(controller="lqr" if estimator == "truth" else "lqg", estimator=estimator, roll0_deg=30.0,
                      duration_s=1.0, seed=3)  # fmt: skip
    result, before, handed = _fly_counting(case, vehicle)
    counts = result.estimator_reading_counts
    _consistent(counts)
    assert {g: c["readings"] for g, c in counts.items()} == handed
    assert handed["imu"] > 0 and handed["ultrasonic"] > 0
    _consistent(result.estimator_reading_counts_at_start)
    assert all(c["readings"] == 0 for c in result.estimator_reading_counts_at_start.values())  # nothing before it
    extras = result.estimate_at_start
    if estimator == "kalman":  # the default has the dz and gyro-bias states; a truth start hands it the true bias
        assert extras["vertical_disturbance_m_s2"] == before.vertical_disturbance_m_s2 == 0.0
        assert extras["gyro_bias_rad_s"] == [float(v) for v in before.gyro_bias_rad_s]
        assert any(extras["gyro_bias_rad_s"])
    else:  # the paper's filter has neither state, the true state neither
        assert extras == {"vertical_disturbance_m_s2": None, "gyro_bias_rad_s": None}


def test_a_ground_starts_carry_counts_are_the_filters_own_and_the_flights_come_after(vehicle):
    case = FlightCase(controller="lqg", roll0_deg=40.0, duration_s=1.0, seed=1, estimator_start="ground:turn_s=2")
    world, onboard, setpoint = prepare(case, vehicle, vehicle)
    carried = onboard.estimator.estimate
    result, _ = fly_prepared(case, world, onboard, setpoint)
    at_start = result.estimator_reading_counts_at_start
    _consistent(at_start)
    for g in GROUPS:
        assert at_start[g]["by_reason"] == {r: n for r, n in carried.counters[g].items() if n}
    assert at_start["ultrasonic"]["by_reason"]["beyond_cone"] > 0  # the slow turn tilts it past the cone
    final = onboard.estimator.estimate.counters
    for g in GROUPS:  # the flight's counts are the end's less the carry's
        assert result.estimator_reading_counts[g]["readings"] + at_start[g]["readings"] == sum(final[g].values())
    assert result.estimate_at_start["vertical_disturbance_m_s2"] == carried.vertical_disturbance_m_s2 != 0.0


def test_the_gate_refuses_and_resets_the_range_finder_when_the_plant_is_lighter_than_the_model(vehicle):
    kw = dict(controller="lqg", roll0_deg=60.0, plant_error="mass=-0.2", seed=2635072618980576772, duration_s=5.0)
    gated = fly(FlightCase(estimator="kalman", **kw), vehicle).estimator_reading_counts["ultrasonic"]
    open_ = fly(FlightCase(estimator="default-gate", **kw), vehicle).estimator_reading_counts["ultrasonic"]
    _consistent({**{g: {"readings": 0, "accepted": 0, "rejected": 0, "by_reason": {}} for g in GROUPS},
                 "ultrasonic": gated})  # fmt: skip
    assert gated["by_reason"].get("gate", 0) > 0 and gated["by_reason"].get("reset", 0) > 0
    assert "gate" not in open_["by_reason"] and "reset" not in open_["by_reason"]
    assert gated["readings"] == open_["readings"]  # the same rangings, the same missing echoes
    for reason in ("beyond_cone", "dropout", "out_of_range"):
        assert gated["by_reason"].get(reason, 0) == open_["by_reason"].get(reason, 0)
    assert open_["accepted"] > gated["accepted"]


def test_quad_sim_fly_json_carries_them_as_strict_json(capsys):
    code = quad_sim_main(["fly", "--controller", "lqg", "--estimator", "paper", "--roll0", "10", "--duration",
                          "0.2", "--json"])  # fmt: skip
    text = capsys.readouterr().out
    out = json.loads(text, parse_constant=lambda c: pytest.fail(f"not strict JSON: {c}"))
    assert code in (0, 1)
    assert out["estimate_at_start"] == {"vertical_disturbance_m_s2": None, "gyro_bias_rad_s": None}
    assert out["estimator_reading_counts"]["imu"]["readings"] > 0
    assert out["estimator_reading_counts_at_start"]["imu"] == {"readings": 0, "accepted": 0, "rejected": 0,
                                                               "by_reason": {}}  # fmt: skip


def test_counts_between_refuses_a_later_snapshot_smaller_than_the_earlier_by_name():
    a = EstimatorCounters({"imu": {"ok": 3}})
    assert counts_between(EstimatorCounters({}), a)["imu"] == {"readings": 3, "accepted": 3, "rejected": 0,
                                                               "by_reason": {"ok": 3}}  # fmt: skip
    with pytest.raises(ValueError, match="before: counts"):
        counts_between(a, EstimatorCounters({"imu": {"ok": 1}}))


def test_estimate_extras_gives_none_for_a_state_the_filter_lacks():
    class _E:
        vertical_disturbance_m_s2 = math.nan
        gyro_bias_rad_s = (0.1, 0.2, 0.3)

    assert estimate_extras(_E()) == {"vertical_disturbance_m_s2": None, "gyro_bias_rad_s": [0.1, 0.2, 0.3]}
