"""``quad-sim fly --log``: the flight log of quad-autopilot (autopilot/sitl/flight_log.py), NED, by the file's suffix."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pyarrow.csv as pa_csv
import pyarrow.parquet as pq
import pytest

from autopilot.sitl import flight_log

from autopilot.sitl import log_plot
from autopilot.sitl.headless import FlightCase, fly


@pytest.mark.parametrize("suffix", ["csv", "parquet"])
def test_fly_log_has_the_flight_log_columns_in_ned_and_quad_log_reads_it(vehicle, tmp_path, suffix):
    path = tmp_path / f"flight.{suffix}"
    case = FlightCase(controller="lqg", estimator="kalman", roll0_deg=10.0, alt0_m=1.5, duration_s=0.5)
    result = fly(case, vehicle, log_path=path)
    table = pa_csv.read_csv(path) if suffix == "csv" else pq.read_table(path)
    assert table.column_names == flight_log.columns()  # one definition of the log format
    log = log_plot.read_log(path)
    n = round(case.duration_s * case.control_rate_hz)
    assert len(log["time_s"]) == n
    # NED: the start altitude is 1.5 m *down* -1.5, the setpoint too; the start roll 10 deg right-wing-down in both
    assert log["true_down_m"][0] == pytest.approx(-1.5, abs=0.02) and np.all(log["sp_down_m"] == -1.5)
    assert log["true_roll_rad"][0] == pytest.approx(math.radians(10.0), abs=0.02)
    assert np.isfinite(log["est_north_m"]).all() and np.isfinite(log["estimator_us"]).all()
    assert np.isfinite(log["imu_gyro_x_frd_rad_s"][5:]).all()  # the held IMU reading, as quad-autopilot logs it
    assert max(0.0, 1.5 + log["true_down_m"].max()) == pytest.approx(result.worst_altitude_loss_m, abs=1e-4)


def test_fly_log_refuses_another_suffix_in_one_line(tmp_path):
    bad = tmp_path / "flight.txt"
    main = "import sys; from autopilot.sitl.cli import quad_sim_main; sys.exit(quad_sim_main())"
    p = subprocess.run([sys.executable, "-c", main, "fly", "--log", str(bad)], capture_output=True,
                       text=True, timeout=120)  # fmt: skip
    assert p.returncode == 2 and "--log" in p.stderr and ".parquet or .csv" in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1 and not bad.exists()
