"""Battery: open-circuit voltage against state of charge, internal resistance.

Terminal voltage ``V = OCV(soc) - R_int I``; the charge drawn is the
integral of the pack current, ``dsoc/dt = -I / (3600 C_Ah)``.  The pack
current is what the power stages draw: for a PWM stage, duty times motor
current.
"""

from __future__ import annotations

import numpy as np
from sim.kernel_cache import njit

_jit = njit()


@_jit
def interp_scalar(x, xp, fp):
    """``np.interp(x, xp, fp)`` for a scalar ``x`` and strictly increasing ``xp`` (2 points or more).

    NumPy's arithmetic and edge cases, step for step (so the same bits), without the arrays numba's
    ``np.interp`` allocates for a scalar: it runs at every plant step.
    """
    n = xp.size
    if np.isnan(x):
        return x
    if x < xp[0]:
        return fp[0]
    if x > xp[n - 1]:
        return fp[n - 1]
    j = 0
    while j + 1 < n and xp[j + 1] <= x:  # the last j with xp[j] <= x
        j += 1
    if j == n - 1 or xp[j] == x:
        return fp[j]
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
    y = slope * (x - xp[j]) + fp[j]
    if np.isnan(y):  # as NumPy: if we get nan in one direction, try the other
        y = slope * (x - xp[j + 1]) + fp[j + 1]
        if np.isnan(y) and fp[j] == fp[j + 1]:
            y = fp[j]
    return y


@_jit
def open_circuit_voltage(soc, soc_points, ocv_per_cell, cells):
    """Pack open-circuit voltage, V, at state of charge ``soc`` (clipped to 0..1)."""
    s = min(max(soc, 0.0), 1.0)
    return cells * interp_scalar(s, soc_points, ocv_per_cell)


@_jit
def terminal_voltage(soc, current, soc_points, ocv_per_cell, cells, r_internal):
    """Pack terminal voltage, V, while ``current`` A is drawn; never below 0."""
    v = open_circuit_voltage(soc, soc_points, ocv_per_cell, cells) - r_internal * current
    return max(v, 0.0)


@_jit
def soc_after(soc, current, dt, capacity_ah):
    """State of charge after drawing ``current`` A for ``dt`` s."""
    return max(soc - current * dt / (3600.0 * capacity_ah), 0.0)
