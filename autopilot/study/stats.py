"""Confidence intervals on the studies' success shares (recovered, survived, held).

A share of ``k`` successes in ``n`` trials is reported with its Wilson score
interval: unlike the normal approximation it stays inside [0, 1] and is not
empty at 0/n or n/n, which is where the studies' limits are read off (10/10
recovered is a share of at least 0.72 at 95 %, not 1).  One function serves
every study's table, summary JSON and plot.
"""

from __future__ import annotations

import math
import operator

from scipy.stats import norm

__all__ = ["CONFIDENCE", "format_share", "share", "wilson_interval"]

CONFIDENCE = 0.95


def wilson_interval(successes: int, trials: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """The Wilson score interval ``(low, high)`` of the share ``successes / trials``.

    Parameters
    ----------
    successes : int
        Trials that succeeded, 0 <= successes <= trials.
    trials : int
        Trials, >= 1.
    confidence : float
        Two-sided confidence level, in (0, 1).
    """
    for name, v in (("successes", successes), ("trials", trials)):
        if isinstance(v, bool) or not hasattr(v, "__index__"):
            raise ValueError(f"{name}: must be an integer, got {v!r}")
    successes, trials = operator.index(successes), operator.index(trials)
    if trials < 1:
        raise ValueError(f"trials: must be >= 1, got {trials}")
    if not 0 <= successes <= trials:
        raise ValueError(f"successes: must be within [0, trials={trials}], got {successes}")
    if not (isinstance(confidence, (int, float)) and 0.0 < confidence < 1.0):
        raise ValueError(f"confidence: must be within (0, 1), got {confidence!r}")
    z = float(norm.ppf(0.5 + confidence / 2.0))
    p = successes / trials
    z2n = z * z / trials
    centre = (p + z2n / 2.0) / (1.0 + z2n)
    half = z * math.sqrt(p * (1.0 - p) / trials + z2n / (4.0 * trials)) / (1.0 + z2n)
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == trials else min(1.0, centre + half)
    return low, high


def share(successes: int, trials: int, confidence: float = CONFIDENCE) -> dict:
    """``{"success_rate", "ci95_low", "ci95_high"}`` of a share (the keys of the summaries' JSON)."""
    low, high = wilson_interval(successes, trials, confidence)
    return {"success_rate": successes / trials, "ci95_low": low, "ci95_high": high}


def format_share(successes: int, trials: int, confidence: float = CONFIDENCE) -> str:
    """A table cell: ``7/10 [0.40, 0.89]`` (the share and its Wilson interval)."""
    low, high = wilson_interval(successes, trials, confidence)
    return f"{successes}/{trials} [{low:.2f}, {high:.2f}]"
