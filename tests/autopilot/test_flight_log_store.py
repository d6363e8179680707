"""The flight logs of --log-dir served to the log protocol (`autopilot.sitl.flight_log_store`): finished and live."""

from __future__ import annotations

import os
import time

import numpy as np
import pyarrow.parquet as pq

from autopilot.sitl.flight_log import FlightLog
from autopilot.sitl.flight_log_store import FlightLogStore


def rows(log: FlightLog, n: int, t0: float = 0.0) -> None:
    x = np.zeros(12)
    for i in range(n):
        log.write_row(t0 + i * 0.002, x, x, None, np.zeros(4), mode="LOITER", armed=False, controller="lqr")
    log.flush()
    log._pool.submit(lambda: None).result()  # the writer thread done (the test reads right after)


def listing(store: FlightLogStore):
    """``store.entries()``, waiting out a snapshot being built (None: not ready)."""
    for _ in range(600):
        entries = store.entries()
        if entries is not None:
            return entries
        time.sleep(0.05)
    raise AssertionError("the store never got ready")


def read_all(store: FlightLogStore, entry) -> bytes:
    out, ofs = b"", 0
    while chunk := store.read(entry, ofs, 90):
        out += chunk
        ofs += len(chunk)
    return out


def test_finished_logs_one_entry_per_run_oldest_first_byte_for_byte(tmp_path):
    for stamp, fmt in (("20260101-000000", "csv"), ("20260101-000100", "parquet")):
        log = FlightLog(tmp_path / f"quadpilot-{stamp}.{fmt}", fmt)
        rows(log, 100)
        log.close()
    (tmp_path / "quadpilot-20260101-000000.tlog").write_bytes(b"radio")  # the tlog is not a flight log
    (tmp_path / "notes.csv").write_text("mine")
    store = FlightLogStore(tmp_path)
    entries = listing(store)
    names = [os.path.basename(e.key) for e in entries]
    assert names == ["quadpilot-20260101-000000.csv", "quadpilot-20260101-000100.parquet"]
    for e in entries:
        on_disk = (tmp_path / os.path.basename(e.key)).read_bytes()
        assert e.size_bytes == len(on_disk) and read_all(store, e) == on_disk
        assert abs(e.time_utc_s - (tmp_path / os.path.basename(e.key)).stat().st_mtime) < 1
    store.close()


def test_a_live_csv_log_is_listed_at_its_current_size_and_read_without_change(tmp_path):
    log = FlightLog(tmp_path / "quadpilot-20260101-000000.csv", "csv")
    rows(log, 50)
    store = FlightLogStore(tmp_path, live=log)
    (entry,) = listing(store)
    before = log.path.read_bytes()
    assert entry.size_bytes == len(before) > 0
    rows(log, 50, t0=1.0)  # the writer carries on
    assert read_all(store, entry)[: entry.size_bytes] == before
    assert listing(store)[0].size_bytes == log.path.stat().st_size > entry.size_bytes
    log.close()
    assert log.path.read_bytes().startswith(before)
    store.close()


def test_a_live_parquet_log_is_served_as_a_snapshot_of_its_rows_so_far(tmp_path):
    log = FlightLog(tmp_path / "quadpilot-20260101-000000.parquet", "parquet")
    rows(log, 40)
    rows(log, 60, t0=1.0)
    store = FlightLogStore(tmp_path, live=log)
    parts = sorted(p.name for p in log.parts_dir.iterdir())
    assert store.entries() is None  # the snapshot is built on a thread of its own: not ready at once
    (entry,) = listing(store)
    data = read_all(store, entry)
    assert len(data) == entry.size_bytes
    snap = tmp_path / "snapshot.parquet"
    snap.write_bytes(data)
    assert pq.read_table(snap).num_rows == 100  # a whole Parquet file of the rows written so far
    assert sorted(p.name for p in log.parts_dir.iterdir()) == parts  # the writer's files untouched
    old_entry = entry
    rows(log, 10, t0=2.0)
    (entry,) = listing(store)  # at once: the last snapshot (a newer one is being built for the next list)
    assert entry == old_entry
    for _ in range(600):
        (entry,) = listing(store)
        if entry != old_entry:
            break
        time.sleep(0.05)
    (tmp_path / "snapshot.parquet").write_bytes(read_all(store, entry))
    assert pq.read_table(snap).num_rows == 110
    assert read_all(store, old_entry) == data  # a download of the older list still reads what it listed
    log.close()  # still merges as before
    assert pq.read_table(log.path).num_rows == 110
    (entry,) = listing(store)
    assert read_all(store, entry) == log.path.read_bytes()
    store.close()


def test_a_live_parquet_log_without_rows_yet_is_not_listed_until_its_first_part(tmp_path):
    # a 0-byte entry is nothing to download: MAVSDK asked for "missing chunk 0/0" until it timed out
    done = FlightLog(tmp_path / "quadpilot-20260101-000000.parquet", "parquet")
    rows(done, 20)
    done.close()
    log = FlightLog(tmp_path / "quadpilot-20260101-000100.parquet", "parquet")
    store = FlightLogStore(tmp_path, live=log)
    assert [e.key for e in listing(store)] == [done.path]
    rows(log, 30, t0=1.0)
    entries = listing(store)
    for _ in range(600):
        if len(entries) == 2:
            break
        time.sleep(0.05)
        entries = listing(store)
    assert len(entries) == 2 and all(e.size_bytes > 0 for e in entries)
    snap = tmp_path / "snapshot.parquet"
    snap.write_bytes(read_all(store, entries[1]))
    assert pq.read_table(snap).num_rows == 30
    log.close()
    store.close()


def test_erase_deletes_the_finished_logs_but_not_the_live_one(tmp_path):
    old = FlightLog(tmp_path / "quadpilot-20260101-000000.csv", "csv")
    rows(old, 10)
    old.close()
    live = FlightLog(tmp_path / "quadpilot-20260101-000100.parquet", "parquet")
    rows(live, 10)
    store = FlightLogStore(tmp_path, live=live)
    listing(store)
    store.erase()
    assert not old.path.exists() and live.parts_dir.exists()
    live.close()
    assert pq.read_table(live.path).num_rows == 10
    store.close()


def test_a_missing_log_reads_empty(tmp_path):
    log = FlightLog(tmp_path / "quadpilot-20260101-000000.csv", "csv")
    rows(log, 10)
    log.close()
    store = FlightLogStore(tmp_path)
    (entry,) = listing(store)
    log.path.unlink()
    assert store.read(entry, 0, 90) == b""
    store.close()
