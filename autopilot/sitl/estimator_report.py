"""What a flight's result says about its estimator: reading counts per sensor group, and its extra states.

``quad-sim fly --json`` prints them so that the filter's bookkeeping (the
chi-square gate's refusals, its resets, the range finder's missing echoes) and
its vertical-disturbance and gyro-bias states at the throw can be read from a
command, not from a script around :func:`autopilot.sitl.headless.prepare`.
"""

from __future__ import annotations

import math

from autopilot.estimation.gating import FUSED, EstimatorCounters
from autopilot.estimation.model import GROUPS

__all__ = ["counts_between", "estimate_extras"]


def counts_between(before: EstimatorCounters, after: EstimatorCounters) -> dict:
    """The readings each group counted from ``before`` to ``after`` (snapshots of one filter's counters).

    Returns
    -------
    dict
        ``{group: {"readings": n, "accepted": n, "rejected": n, "by_reason": {reason: n}}}`` for every
        group in :data:`autopilot.estimation.model.GROUPS`; ``accepted`` counts the fused readings
        (``"ok"`` and ``"saturated"``), ``rejected`` the others (``"gate"``, ``"reset"``,
        ``"beyond_cone"``, ...), so ``accepted + rejected == readings``.
    """
    out = {}
    for group in GROUPS:
        b, a = before[group], after[group]
        by_reason = {r: a.get(r, 0) - b.get(r, 0) for r in sorted(set(a) | set(b))}
        by_reason = {r: n for r, n in by_reason.items() if n}
        if any(n < 0 for n in by_reason.values()):
            raise ValueError(f"before: counts {dict(b)} of {group!r} exceed the later {dict(a)} (a reset between?)")
        accepted = sum(n for r, n in by_reason.items() if r in FUSED)
        readings = sum(by_reason.values())
        out[group] = {"readings": readings, "accepted": accepted, "rejected": readings - accepted,
                      "by_reason": by_reason}  # fmt: skip
    return out


def estimate_extras(estimate) -> dict:
    """The filter's states beyond the 12 of the vehicle (None where it has no such state, e.g. ``paper``)."""
    dz = estimate.vertical_disturbance_m_s2
    bias = [float(v) for v in estimate.gyro_bias_rad_s]
    return {
        "vertical_disturbance_m_s2": None if math.isnan(dz) else float(dz),
        "gyro_bias_rad_s": None if any(math.isnan(v) for v in bias) else bias,
    }
