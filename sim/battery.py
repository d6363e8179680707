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
def open_circuit_voltage(soc, soc_points, ocv_per_cell, cells):
    """Pack open-circuit voltage, V, at state of charge ``soc`` (clipped to 0..1)."""
    s = min(max(soc, 0.0), 1.0)
    return cells * np.interp(s, soc_points, ocv_per_cell)


@_jit
def terminal_voltage(soc, current, soc_points, ocv_per_cell, cells, r_internal):
    """Pack terminal voltage, V, while ``current`` A is drawn; never below 0."""
    v = open_circuit_voltage(soc, soc_points, ocv_per_cell, cells) - r_internal * current
    return max(v, 0.0)


@_jit
def soc_after(soc, current, dt, capacity_ah):
    """State of charge after drawing ``current`` A for ``dt`` s."""
    return max(soc - current * dt / (3600.0 * capacity_ah), 0.0)
