"""Our SE(3) law equals RotorPy's ``SE3Control`` on one fixed state, with the same gains (needs ``.[compare]``).

The state (45 deg of pitch, body rates on all three axes, a position
offset, a heading away from the setpoint's) keeps the desired force inside
our law's bounds (``F_z`` above 0.1 m g, its tilt under 35 deg), where the
two implementations compute the same formulas in float64 and differ only
in rounding (the benchmark measures at most 9e-16 N and 2e-16 N m): a
tolerance of 1e-12 N and 1e-12 N m is a thousand times that, and a
wrong sign, axis, frame or gain conversion moves the result by more than
1e-3.  Gains and frames are converted by ``benchmarks/se3_vs_rotorpy.py``,
the code the benchmark uses.
"""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rotorpy")

from autopilot.control.interface import Setpoint  # noqa: E402
from autopilot.control.se3 import Se3Controller, Se3Gains  # noqa: E402

_PATH = Path(__file__).resolve().parents[2] / "benchmarks" / "se3_vs_rotorpy.py"
_spec = importlib.util.spec_from_file_location("se3_vs_rotorpy", _PATH)
bench = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench)


def test_one_fixed_state_gives_rotorpy_s_thrust_and_moment(vehicle):
    setpoint = Setpoint(mode="position", position_m=(0.0, 0.0, 2.0), yaw_rad=0.3)
    x = bench.case_state((10.0, 45.0, -20.0), (2.0, -1.0, 0.5), (0.3, -0.2, 0.1), setpoint)
    ours = Se3Controller(vehicle)
    force = ours.desired_force_n(x, setpoint)
    assert force[2] > 0.1 * ours.hover_thrust_n and math.hypot(*force[:2]) < force[2] * math.tan(math.radians(35))
    f, moment, _ = bench.our_control(ours, x, setpoint)
    ref = bench.rotorpy_controller(vehicle, Se3Gains.from_lqr(vehicle))
    out = ref.update(0.0, bench.rotorpy_state(x), bench.rotorpy_flat_output(setpoint))
    assert f == pytest.approx(float(out["cmd_thrust"]), abs=1e-12) and f > 1.0
    np.testing.assert_allclose(moment, out["cmd_moment"], rtol=0, atol=1e-12)
    assert np.max(np.abs(moment)) > 0.05  # a state that asks for a real moment
    # the same controller's output through compute() (the flown path) carries that demand
    demand = ours.compute(0.0, x, setpoint, 0.002).wrench_demand
    np.testing.assert_allclose(demand, [f, *moment], rtol=0, atol=1e-12)
