"""MAVSDK's calibration plugin doing what MAVSDK-Python's ``calibration.py`` does, over real UDP.

The gyro, then the accelerometer, magnetometer and level-horizon
calibrations, each through MAVSDK's own progress callbacks, against one
autopilot on the ground at ``--speedup 8``: the simulated calibration bench
(sim/bench.py) turns the vehicle to the sides the ``[cal]`` texts ask for,
at PX4's still times, so a calibration takes 20-40 simulated seconds and no
flight shares the process (its own module, so the flights elsewhere keep
their slower pace).  Every wait is bounded in wall-clock seconds.
"""

from __future__ import annotations

import pytest

mavsdk = pytest.importorskip("mavsdk", minversion="4.0")

from mavsdk.plugins.calibration import Calibration, CalibrationResult  # noqa: E402

from tests.autopilot.test_mavsdk import Drone  # noqa: E402

pytestmark = pytest.mark.e2e  # real processes (see pyproject's markers): quad-autopilot and MAVSDK

SPEEDUP = 8  # on the ground, no offboard stream or link timeout to outpace: as fast as a busy core allows


@pytest.fixture(scope="module")
def drone(tmp_path_factory):
    d = Drone(tmp_path_factory.mktemp("mavsdk_cal"), speedup=SPEEDUP)
    d.calibration = Calibration(d.system)
    try:
        yield d
    finally:
        d.close()


def test_gyro_calibration_reports_progress_and_success(drone):
    results = []
    drone.calibration.calibrate_gyro_async(lambda result, data, _ud: results.append((result, data)))
    drone.wait(lambda: any(r == CalibrationResult.SUCCESS for r, _ in results) or any(
        r not in (CalibrationResult.NEXT, CalibrationResult.SUCCESS) for r, _ in results), 20.0, "calibration end")
    assert results[-1][0] == CalibrationResult.SUCCESS, results
    progress = [d.progress for r, d in results if r == CalibrationResult.NEXT and d.has_progress]
    assert progress and progress[0] == 0.0 and max(progress) >= 0.5  # MAVSDK gives "[cal] progress <N>" as N / 100


def run_calibration(drone, start, timeout_s: float):
    """One calibration through MAVSDK's plugin, as ``calibration.py`` iterates it; (results, progress texts)."""
    results = []
    start(lambda result, data, _ud: results.append((result, data)))
    drone.wait(lambda: results and results[-1][0] != CalibrationResult.NEXT, timeout_s, "calibration end")
    return results


@pytest.mark.parametrize("kind", ["accelerometer", "magnetometer", "level_horizon"])
def test_accelerometer_magnetometer_and_level_calibrations_succeed(drone, kind):
    """``calibration.py`` after its gyro: each ends in SUCCESS (the simulated bench turns the vehicle)."""
    results = run_calibration(drone, getattr(drone.calibration, f"calibrate_{kind}_async"), 90.0)
    assert results[-1][0] == CalibrationResult.SUCCESS, results[-3:]
    progress = [d.progress for r, d in results if r == CalibrationResult.NEXT and d.has_progress]
    assert progress and max(progress) >= 0.8
    if kind != "level_horizon":  # the bench's sides, as MAVSDK hands PX4's instructions on
        texts = [d.status_text for r, d in results if d.has_status_text]
        assert any("orientation detected" in t for t in texts), texts
