"""benchmarks/riccati_scaling.py (issue 15 item 7): its slopes and where the 75 n^3 count starts to predict."""

from __future__ import annotations

import pytest

from benchmarks import riccati_scaling as rs


def _rows(times_of_n):
    return [{"n": n, **{m: {"median_us": times_of_n(n, m)} for m in rs.METHODS}} for n in (4, 8, 16, 32, 64)]


def test_a_cubic_time_has_slope_three_and_is_predicted_from_the_first_size():
    out = rs.scaling(_rows(lambda n, m: 1e-3 * n**3), flop_rate=75.0 * 1e9)  # 75 n^3 flops at 75 GFlop/s: n^3 ns
    for m in rs.METHODS:
        assert out[m]["slope_n_ge_24"] == pytest.approx(3.0) and out[m]["slope_n_le_12"] == pytest.approx(3.0)
        assert out[m]["cubic_from_n"] == 4
        assert set(out[m]["time_over_75n3_prediction"].values()) == {1.0}


def test_an_overhead_then_cubic_time_is_predicted_only_where_the_cube_dominates():
    out = rs.scaling(_rows(lambda n, m: 500.0 + 1e-3 * n**3), flop_rate=1e9)  # 500 us of overhead
    s = out["scipy"]
    assert s["slope_n_le_12"] < 0.1 and s["cubic_from_n"] is None  # 500 us + 262 us at n = 64: never cubic here
    later = rs.scaling(_rows(lambda n, m: 5.0 + 1e-3 * n**3), flop_rate=1e9)["scipy"]  # 5 us: slopes 0.1 0.7 2.1 2.8
    assert later["cubic_from_n"] == 32 and later["local_slopes"]["32-64"] == pytest.approx(2.82, abs=0.01)


def test_one_size_is_solved_by_every_method_to_scipy_s_solution():
    row = rs.time_size(6, min_time_s=0.001)
    assert row["m"] == 2
    assert row["ours_cold"]["max_rel_diff_from_scipy"] < 1e-8 and row["ours_warm"]["max_rel_diff_from_scipy"] < 1e-8
    assert row["ours_warm"]["stats"]["failures"] == 0
