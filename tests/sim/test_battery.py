"""The battery's scalar interpolation is NumPy's ``np.interp``, bit for bit."""

from __future__ import annotations

import numpy as np

from sim.battery import interp_scalar, open_circuit_voltage
from sim.params import load_vehicle


def test_interp_scalar_gives_numpys_bits_at_knots_ends_between_and_for_nan():
    rng = np.random.default_rng(3)
    battery = load_vehicle("default").battery
    tables = [(np.asarray(battery.soc_points, float), np.asarray(battery.ocv_per_cell_v, float))]
    for n in (2, 3, 7, 20):
        xp = np.cumsum(rng.uniform(0.01, 1.0, n))
        tables.append((xp, rng.normal(size=n) * 10.0**rng.integers(-3, 4)))
    tables.append((np.array([0.0, 1.0]), np.array([np.inf, np.inf])))  # the NaN-in-one-direction branch
    for xp, fp in tables:
        xs = np.concatenate([xp, rng.uniform(xp[0] - 1, xp[-1] + 1, 500), np.nextafter(xp, np.inf),
                             np.nextafter(xp, -np.inf), [np.nan, np.inf, -np.inf, xp[0] - 1e300]])  # fmt: skip
        for x in xs:
            want, got = np.interp(x, xp, fp), interp_scalar(x, xp, fp)
            assert (np.isnan(want) and np.isnan(got)) or want == got, (x, want, got)


def test_the_pack_voltage_is_the_vehicle_files_table():
    battery = load_vehicle("default").battery
    soc, ocv = np.asarray(battery.soc_points, float), np.asarray(battery.ocv_per_cell_v, float)
    for s in np.linspace(-0.1, 1.1, 121):
        assert open_circuit_voltage(s, soc, ocv, battery.cells) == battery.open_circuit_voltage_v(s)
