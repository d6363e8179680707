"""``--log-format ulog``: the flight log as PX4's ULog, read back by pyulog (PX4's own reader) as the Parquet log."""

from __future__ import annotations

import numpy as np
import pyarrow.parquet as pq
import pytest

pyulog = pytest.importorskip("pyulog")

from autopilot.flight.mode_types import Mode  # noqa: E402
from autopilot.sitl.flight_log import ULOG_ENUMS, format_of  # noqa: E402
from autopilot.sitl.flight_log_store import FlightLogStore  # noqa: E402
from autopilot.sitl.headless import FlightCase, fly  # noqa: E402


def test_a_ulog_flight_log_reads_back_as_the_parquet_one(vehicle, tmp_path):
    case = FlightCase(controller="lqg", estimator="kalman", roll0_deg=20.0, duration_s=1.0)
    fly(case, vehicle, log_path=tmp_path / "flight.parquet")
    fly(case, vehicle, log_path=tmp_path / "flight.ulg")  # the same seeded flight
    table = pq.read_table(tmp_path / "flight.parquet")
    log = pyulog.ULog(str(tmp_path / "flight.ulg"))
    (topic,) = log.data_list
    assert topic.name == "quadpilot_flight_log" and log.msg_info_dict["sys_name"] == "quadpilot"
    data = topic.data
    assert len(data["timestamp"]) == table.num_rows > 400
    assert np.array_equal(data["timestamp"], np.round(table.column("time_s").to_numpy() * 1e6).astype(np.uint64))
    for name in ("true_down_m", "est_roll_rad", "imu_gyro_x_frd_rad_s", "rotor1_cmd_rad_s", "sp_thrust_n"):
        assert np.array_equal(data[name], table.column(name).to_numpy(zero_copy_only=False), equal_nan=True), name
    assert np.array_equal(data["armed"], table.column("armed").to_numpy(zero_copy_only=False).astype(np.uint8))
    for name in ("mode", "sp_mode", "controller"):  # the text columns as indices into their enum_ info lists
        names = ULOG_ENUMS[name]
        assert [names[i] for i in data[name]] == table.column(name).to_pylist(), name
        assert log.msg_info_dict[f"enum_{name}"].startswith(f"0 {names[0]}, 1 {names[1]}")
    assert ULOG_ENUMS["mode"] == (*(m.value for m in Mode), "headless")  # (quad-sim fly's rows say "headless")
    assert "NED" in log.msg_info_dict["frames"]


def test_the_log_store_lists_a_ulog_log_once_it_has_rows(tmp_path):
    assert format_of("x.ulg") == "ulog"
    with pytest.raises(ValueError, match=r"must end in \.parquet, \.csv or \.ulg"):
        format_of("x.ulog")
    (tmp_path / "quadpilot-20261221-100000.ulg").write_bytes(b"")  # a live log before its first rows
    store = FlightLogStore(tmp_path)
    assert store.entries() == []
    (tmp_path / "quadpilot-20261221-100000.ulg").write_bytes(b"ULog\x01\x12\x35\x01" + bytes(8))
    assert [e.size_bytes for e in store.entries()] == [16]


def test_quad_log_plot_points_a_ulog_log_to_the_tools_that_read_it(tmp_path):
    from autopilot.sitl.log_plot import LogError, read_log

    path = tmp_path / "quadpilot-1.ulg"
    path.write_bytes(b"ULog\x01\x12\x35\x01" + bytes(8))
    with pytest.raises(LogError, match="is a ULog log: open it with pyulog"):
        read_log(path)
