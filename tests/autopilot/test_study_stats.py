"""The Wilson interval on the studies' success shares."""

from __future__ import annotations

import pytest

from autopilot.study.stats import format_share, share, wilson_interval


@pytest.mark.parametrize(
    ("k", "n", "low", "high"),
    [
        (0, 10, 0.0, 0.27753),  # the rule of three's neighbour: 0/10 is not 0
        (10, 10, 0.72247, 1.0),
        (5, 10, 0.23659, 0.76341),
        (7, 10, 0.39678, 0.89221),
        (1, 1, 0.20654, 1.0),
    ],
)
def test_known_values(k, n, low, high):
    lo, hi = wilson_interval(k, n)
    assert lo == pytest.approx(low, abs=1e-5) and hi == pytest.approx(high, abs=1e-5)


@pytest.mark.parametrize("n", [1, 3, 10, 37])
@pytest.mark.parametrize("confidence", [0.9, 0.95, 0.99])
def test_equals_scipy(n, confidence):
    from scipy.stats import binomtest  # (here: scipy.stats costs every xdist worker half a second at collection)

    for k in range(n + 1):
        ci = binomtest(k, n).proportion_ci(confidence_level=confidence, method="wilson")
        assert wilson_interval(k, n, confidence) == pytest.approx((ci.low, ci.high), abs=1e-12)


def test_share_and_cell():
    assert share(5, 10) == {"success_rate": 0.5, **dict(zip(("ci95_low", "ci95_high"), wilson_interval(5, 10), strict=True))}
    assert format_share(7, 10) == "7/10 [0.40, 0.89]"


@pytest.mark.parametrize(
    ("args", "match"),
    [((1, 0), "trials: must be >= 1"), ((11, 10), r"successes: must be within \[0, trials=10\]"),
     ((-1, 10), "successes"), ((1, 10, 1.0), "confidence"), ((0.5, 10), "successes: must be an integer")],
)  # fmt: skip
def test_bad_arguments_are_named(args, match):
    with pytest.raises(ValueError, match=match):
        wilson_interval(*args)
