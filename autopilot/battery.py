"""The remaining charge, estimated onboard from what the battery monitor measures (voltage and current).

Flight software never knows the true charge; PX4's battery status estimates
it from the monitor's voltage, compensated for the load with the pack's
internal resistance (``BAT_R_INTERNAL``), read off a voltage curve.  PX4's
curve is a line from ``BAT_V_EMPTY`` to ``BAT_V_CHARGED``; this one is the
pack's rest curve in the vehicle file (the onboard model, as the controller's
model is), so with a resistance known exactly the estimate is the charge
before the last plant step.
"""

from __future__ import annotations

import math
from bisect import bisect_right

import numpy as np

from sim.params import Battery
from sim.readings import BatteryReading


class BatteryEstimator:
    """State of charge from load-compensated voltage.

    Parameters
    ----------
    battery : sim.params.Battery
        Cells, internal resistance and rest curve of the pack (the model onboard).
    reading : BatteryReading or None
        The monitor's first reading (at power-up); None: full until the first.

    Attributes
    ----------
    voltage_v, current_a : float
        The last reading (NaN before the first).
    soc : float
        The estimated state of charge, 0..1.
    """

    def __init__(self, battery: Battery, reading: BatteryReading | None = None) -> None:
        self._cells = float(battery.cells)
        self._r_internal_ohm = float(battery.internal_resistance_ohm)
        # read backwards; where the curve is flat, the lowest charge on it (the cautious reading)
        self._ocv_per_cell_v, first = np.unique(np.asarray(battery.ocv_per_cell_v, dtype=float), return_index=True)
        self._soc_points = np.asarray(battery.soc_points, dtype=float)[first]
        self._xp, self._fp = self._ocv_per_cell_v.tolist(), self._soc_points.tolist()  # for `interp`
        self.voltage_v = math.nan
        self.current_a = math.nan
        self.soc = 1.0
        if reading is not None:
            self.update(reading)

    def update(self, reading: BatteryReading) -> float:
        """Take one monitor reading; the new estimate."""
        v, i = float(reading.voltage_v), float(reading.current_a)
        if not (math.isfinite(v) and math.isfinite(i)):
            return self.soc  # a bad sample: keep the last estimate
        self.voltage_v, self.current_a = v, i
        cell_v = (v + self._r_internal_ohm * i) / self._cells
        self.soc = interp(cell_v, self._xp, self._fp)
        return self.soc


def interp(x: float, xp: list[float], fp: list[float]) -> float:
    """``np.interp(x, xp, fp)`` for one float on increasing ``xp`` (two points or more), bit for bit.

    NumPy's own algorithm (``arr_interp``: the segment by bisection, a knot's value at a knot, the
    slope times the offset plus the left value, the right end's form when that is NaN) on Python
    floats: the battery is read every control sample, and the array call costs ten times more.
    """
    if x != x:
        return x
    n = len(xp)
    if x > xp[-1]:
        return fp[-1]
    j = bisect_right(xp, x) - 1
    if j < 0:
        return fp[0]
    if j == n - 1 or xp[j] == x:
        return fp[j]
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
    out = slope * (x - xp[j]) + fp[j]
    if out != out:
        out = slope * (x - xp[j + 1]) + fp[j + 1]
        if out != out and fp[j] == fp[j + 1]:
            out = fp[j]
    return out
