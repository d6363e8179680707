"""The battery estimate's curve lookup on floats is NumPy's ``interp`` bit for bit (it runs every control sample)."""

from __future__ import annotations

import numpy as np
import pytest

from autopilot.battery import BatteryEstimator, interp
from sim.params import load_vehicle


def _points(xp, rng):
    xp = np.asarray(xp, dtype=float)
    span = xp[-1] - xp[0]
    return np.concatenate([rng.uniform(xp[0] - 0.2 * span, xp[-1] + 0.2 * span, 20000), xp,
                           np.nextafter(xp, np.inf), np.nextafter(xp, -np.inf),
                           [np.inf, -np.inf, np.nan, 0.0, -0.0]])  # fmt: skip


@pytest.mark.parametrize("curve", ["vehicle", "flat and steep"])
def test_interp_is_numpys_bit_for_bit(curve):
    rng = np.random.default_rng(3)
    if curve == "vehicle":
        est = BatteryEstimator(load_vehicle("default").battery)
        xp, fp = est._ocv_per_cell_v, est._soc_points
    else:
        xp, fp = np.array([3.0, 3.3, 3.3000001, 3.7, 4.2]), np.array([0.0, 0.1, 0.1, 0.9, 1e300])
    for x in _points(xp, rng).tolist():
        want = np.float64(np.interp(x, xp, fp)).tobytes()
        assert np.float64(interp(x, xp.tolist(), fp.tolist())).tobytes() == want, x
