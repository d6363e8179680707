"""MAVSDK's log_files plugin (what MAVSDK-Python's ``logfile_download.py`` does) downloads our flight logs.

Two runs share a ``--log-dir``: the first ends (its Parquet flight log
merged), the second is live (a CSV log still being written).  MAVSDK lists
both; the finished one downloads byte for byte as it is on disk, the live one
as its first ``size`` bytes were when listed.  MAVProxy lists and downloads
a live Parquet log: the snapshot of its parts, a readable Parquet file.
"""

from __future__ import annotations

import socket
import threading
import time

import pytest

mavsdk = pytest.importorskip("mavsdk", minversion="4.0")

from mavsdk import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.plugins.log_files import LogFiles, LogFilesResult  # noqa: E402

from tests.processes import START_TIMEOUT_S, AutopilotSubprocess  # noqa: E402

pytestmark = pytest.mark.e2e


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for(predicate, what: str, timeout_s: float = 30.0) -> None:
    """Poll ``predicate`` until it holds (a wall-clock bound that catches a hang)."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, f"timed out after {timeout_s:g} s waiting for {what}"
        time.sleep(0.05)


def download(log_files: LogFiles, entry, path, timeout_s: float = 120.0) -> LogFilesResult:
    done = threading.Event()
    results = []

    def on_progress(result, progress, _user):
        if result != LogFilesResult.NEXT:
            results.append(result)
            done.set()

    log_files.download_log_file_async(entry, str(path), on_progress)
    assert done.wait(timeout_s), f"download of log {entry.id} not done within {timeout_s} s"
    return results[0]


def test_mavsdk_lists_and_downloads_the_flight_logs_byte_for_byte(tmp_path):
    first = AutopilotSubprocess(tmp_path, free_udp_port(), speedup="max", duration_s=3.0)
    assert first.proc.wait(START_TIMEOUT_S + 60) == 0, first.stderr()
    first.stop()
    (finished,) = sorted(first.log_dir.glob("quadpilot-*.parquet"))
    time.sleep(1.1)  # the next run's file name is stamped to the second

    port = free_udp_port()
    client = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    client.add_any_connection(f"udpin://127.0.0.1:{port}")
    live = AutopilotSubprocess(tmp_path, port, "--log-format", "csv", speedup=1)
    try:
        system = client.first_autopilot(START_TIMEOUT_S)
        assert system is not None, live.stderr()
        log_files = LogFiles(system)
        wait_for(lambda: any(csv.read_bytes().count(b"\n") >= 2 for csv in live.log_dir.glob("quadpilot-*.csv")),
                 "the live log's first rows on disk (written every wall second)")  # fmt: skip
        entries = log_files.get_entries()
        assert [e.id for e in entries] == [0, 1]
        assert entries[0].size_bytes == finished.stat().st_size > 0

        got = tmp_path / "downloaded-0.parquet"
        assert download(log_files, entries[0], got) == LogFilesResult.SUCCESS
        assert got.read_bytes() == finished.read_bytes()

        (live_csv,) = sorted(live.log_dir.glob("quadpilot-*.csv"))
        got = tmp_path / "downloaded-1.csv"
        assert download(log_files, entries[1], got) == LogFilesResult.SUCCESS
        data = got.read_bytes()
        assert len(data) == entries[1].size_bytes > 0
        assert live_csv.read_bytes()[: len(data)] == data  # the live log: as it was when listed, unchanged
        assert data.startswith(b"\"time_s\",")  # the CSV header first
        assert live.alive()
    finally:
        live.stop()
        client.destroy()


def test_mavproxy_log_list_and_download_of_a_live_parquet_log(tmp_path):
    """MAVProxy's ``log list`` and ``log download N FILE`` on the live Parquet flight log: a snapshot, readable."""
    import pyarrow.parquet as pq

    from autopilot.sitl.flight_log import columns
    from tests.autopilot.test_mavproxy import MavProxy

    port = free_udp_port()
    ap = AutopilotSubprocess(tmp_path / "autopilot", port, speedup=1)
    mp = MavProxy(tmp_path / "mavproxy", f"udpin:127.0.0.1:{port}")
    try:
        mp.expect(r"online system 1", timeout=START_TIMEOUT_S + 30)
        wait_for(lambda: any(ap.log_dir.glob("quadpilot-*.parquet.parts/part-*.parquet")),
                 "the live log's first part on disk")  # fmt: skip
        mp.send("log list")
        size = int(mp.expect(r"Log 0\s+numLogs 1 lastLog 0 size (\d+)").group(1))
        assert size > 0
        mp.send("log download 0 got.parquet")
        mp.expect(r"Finished downloading got\.parquet \(%d bytes" % size, timeout=60)
        table = pq.read_table(tmp_path / "mavproxy" / "got.parquet")
        assert table.num_rows > 0 and set(columns()) <= set(table.column_names)
        assert list(ap.log_dir.glob("quadpilot-*.parquet.parts"))  # still being written, untouched
        assert "Traceback" not in mp.output()
    finally:
        mp.stop()
        ap.stop()
