"""The flight log (`autopilot.sitl.flight_log`): NED like the tlog, units in the names, Parquet or CSV, kill -9 safe."""

from __future__ import annotations

import re
import signal
import subprocess
import sys
from pathlib import Path

import pyarrow as pa
import pyarrow.csv as pa_csv
import pyarrow.parquet as pq
import pytest

from autopilot.sitl.flight_log import FlightLog, columns
from autopilot.autopilot import AutopilotOptions
from tests.autopilot.flight import Flight

ROOT = Path(__file__).resolve().parents[2]
CATEGORICAL = {"mode", "armed", "controller", "mission_seq", "sp_mode", "fallback", "deadline_misses"}
UNIT = re.compile(r"_(s|m|m_s|rad|rad_s|m_s2|t|n|v|a|us)$")


def test_every_measured_column_names_its_unit_and_the_frame_is_named():
    for name in columns():
        assert name in CATEGORICAL or UNIT.search(name), name
    assert {"true_north_m", "est_down_m", "sp_east_m", "imu_gyro_z_frd_rad_s", "possensor_north_m"} <= set(columns())
    assert not any(re.search(r"_(x|y|z)$", c) for c in columns())  # no frame-less x/y/z


@pytest.fixture(scope="module")
def flown(vehicle, tmp_path_factory):
    """A take-off to 2 m logged in both formats, and the flight (its tlog-side messages)."""
    work = tmp_path_factory.mktemp("flight-log")
    f = Flight(vehicle, AutopilotOptions(position_sensor=True))
    logs = [FlightLog(work / "f.parquet", "parquet", origin_m=f.ap.protocol.origin_m),
            FlightLog(work / "f.csv", "csv", origin_m=f.ap.protocol.origin_m)]  # fmt: skip
    step = f.sim.step

    def logged_step(link_now_s=None):
        out = step(link_now_s)
        for log in logs:
            log.write(f.sim)
            if f.ap.samples % 500 == 0:
                log.flush()
        return out

    f.sim.step = logged_step
    f.take_off()
    for log in logs:
        log.close()
    return f, work


def test_the_log_is_ned_like_local_position_ned(flown):
    f, work = flown
    table = pq.read_table(work / "f.parquet")
    assert not (work / "f.parquet.parts").exists()  # merged into one file on close
    last = table.slice(table.num_rows - 1).to_pylist()[0]
    lp = f.last("LOCAL_POSITION_NED")
    assert last["est_down_m"] == pytest.approx(lp.z, abs=0.05) and last["est_down_m"] < -1.5  # up is negative
    assert last["est_north_m"] == pytest.approx(lp.x, abs=0.05) and last["est_east_m"] == pytest.approx(lp.y, abs=0.05)
    assert last["true_down_m"] == pytest.approx(last["est_down_m"], abs=0.2)
    att = f.last("ATTITUDE")
    assert last["est_yaw_rad"] == pytest.approx(att.yaw, abs=0.02)
    assert last["mode"] == "LOITER" and last["armed"] and last["sp_mode"] == "position"
    assert last["sp_down_m"] == pytest.approx(-f.ap.params.get("MIS_TAKEOFF_ALT"), abs=0.05)  # NED: up is negative
    assert last["imu_accel_z_frd_m_s2"] == pytest.approx(-9.8, abs=1.0)  # FRD: the specific force points up
    assert abs(last["possensor_down_m"] - last["true_down_m"]) < 0.3
    times = table.column("time_s").to_pylist()
    assert times == sorted(times) and len(times) == f.ap.samples


def test_csv_and_parquet_hold_the_same_rows(flown):
    _, work = flown
    parquet = pq.read_table(work / "f.parquet")
    csv = pa_csv.read_csv(work / "f.csv")
    assert csv.column_names == parquet.column_names == columns()
    assert csv.num_rows == parquet.num_rows
    for name in ("time_s", "est_down_m", "rotor1_cmd_rad_s"):
        a, b = csv.column(name).to_pylist(), parquet.column(name).to_pylist()
        assert a == pytest.approx(b, rel=1e-6, abs=1e-9), name
    assert csv.column("mode").to_pylist() == parquet.column("mode").to_pylist()


_KILLED_WRITER = r"""
import sys, time
from pathlib import Path
from autopilot.sitl.flight_log import FlightLog
from autopilot.sitl.simulated_vehicle import SimulatedVehicle
from sim.params import load_vehicle
ap = SimulatedVehicle(load_vehicle("default"))
log = FlightLog(Path(sys.argv[1]), sys.argv[2], flush_interval_s=0.25)  # flushed every quarter wall second
while True:
    ap.step()
    log.write(ap)
    before = log._last_flush
    log.maybe_flush(time.monotonic())
    if log._last_flush != before and before is not None:
        print(f"handed {ap.time_s:.4f}", flush=True)
"""


@pytest.mark.e2e
@pytest.mark.parametrize("fmt", ["parquet", "csv"])
def test_kill_9_leaves_a_readable_log_missing_at_most_the_last_intervals(tmp_path, fmt):
    path = tmp_path / f"killed.{fmt}"
    proc = subprocess.Popen([sys.executable, "-c", _KILLED_WRITER, str(path), fmt], cwd=ROOT,
                            stdout=subprocess.PIPE, text=True)  # fmt: skip
    handed = []
    try:
        while len(handed) < 4:
            line = proc.stdout.readline()
            assert line, "the writer died"
            handed.append(float(line.split()[1]))
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    if fmt == "parquet":
        assert not path.exists()
        table = pq.read_table(path.with_name(path.name + ".parts"))  # the finished parts, one call
    else:
        data = path.read_bytes()
        complete = data[: data.rfind(b"\n") + 1]  # a kill in the middle of a write cuts at most the last line
        table = pa_csv.read_csv(pa.BufferReader(complete))
    times = table.column("time_s").to_pylist()
    assert times == sorted(times) and times[0] == pytest.approx(0.002)
    # the chunk handed over before the last one is on disk (the last may still have been writing)
    assert max(times) >= handed[-2] - 1e-9, (max(times), handed)
