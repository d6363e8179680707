"""The log protocol as PX4's MavlinkLogHandler answers it: LOG_ENTRY per log, LOG_DATA in 90-byte chunks, paced."""

from __future__ import annotations

import pytest

from autopilot.mavlink.log_list import CHUNK_BYTES, LogServer
from autopilot.mavlink.log_store import LogEntry
from autopilot.wire._dialect import mavlink


class MemoryLogs:
    """Logs in memory; ``grow`` appends to one after it was listed (a log being written)."""

    def __init__(self, *blobs: bytes):
        self.blobs = {f"log{i}": bytearray(b) for i, b in enumerate(blobs)}
        self.erased = 0

    def entries(self):
        return [LogEntry(k, 1_700_000_000 + i, len(b)) for i, (k, b) in enumerate(self.blobs.items())]

    def read(self, entry, offset, count):
        return bytes(self.blobs.get(entry.key, b"")[offset : offset + count])

    def erase(self):
        self.erased += 1
        self.blobs.clear()


def listed(wire, server, start=0, end=0xFFFF):
    return wire.exchange(server.handle, mavlink.MAVLink_log_request_list_message(1, 1, start, end))


def download(wire, server, log_id, ofs=0, count=0xFFFFFFFF, now_s=0.0):
    """LOG_REQUEST_DATA, then ticks until the stream ends: the LOG_DATA received."""
    assert wire.exchange(server.handle, mavlink.MAVLink_log_request_data_message(1, 1, log_id, ofs, count)) == []
    got = []
    for i in range(10_000):
        got += wire.down(server.tick(now_s + i * 0.01))
        if not server.streaming:
            return got
    raise AssertionError("the stream never ended")


def test_no_logs_gets_one_empty_log_entry(wire):
    server = LogServer(1, 1)
    (reply,) = listed(wire, server)
    assert reply.get_type() == "LOG_ENTRY"
    assert (reply.id, reply.num_logs, reply.last_log_num, reply.size) == (0, 0, 0, 0)  # MAVSDK: NO_LOGFILES
    assert server.counters.lists == 1


def test_one_entry_per_log_with_its_id_count_last_time_and_size(wire):
    server = LogServer(1, 1, store=MemoryLogs(b"a" * 10, b"b" * 200, b"c"))
    entries = listed(wire, server)
    assert [(e.id, e.num_logs, e.last_log_num, e.time_utc, e.size) for e in entries] == [
        (0, 3, 2, 1_700_000_000, 10), (1, 3, 2, 1_700_000_001, 200), (2, 3, 2, 1_700_000_002, 1)]  # fmt: skip
    # a range is clamped to the logs there are, as PX4 does
    assert [(e.id, e.last_log_num) for e in listed(wire, server, 1, 1)] == [(1, 1)]
    assert [e.id for e in listed(wire, server, 5, 9)] == [2]


def test_a_log_arrives_in_90_byte_chunks_with_their_offsets_and_a_short_last_one(wire):
    blob = bytes(range(256)) * 3 + b"tail"  # 772 bytes: 8 whole chunks and 52
    server = LogServer(1, 1, store=MemoryLogs(blob))
    listed(wire, server)
    chunks = download(wire, server, 0)
    assert [c.ofs for c in chunks] == [i * CHUNK_BYTES for i in range(9)]
    assert [c.count for c in chunks] == [90] * 8 + [52]
    assert all(c.id == 0 for c in chunks)
    assert b"".join(bytes(c.data[: c.count]) for c in chunks) == blob


def test_a_whole_number_of_chunks_ends_without_an_empty_one(wire):
    server = LogServer(1, 1, store=MemoryLogs(b"x" * 180))
    listed(wire, server)
    assert [c.count for c in download(wire, server, 0)] == [90, 90]


def test_offset_and_count_select_a_range(wire):
    blob = bytes(range(200))
    server = LogServer(1, 1, store=MemoryLogs(blob))
    listed(wire, server)
    chunks = download(wire, server, 0, ofs=45, count=100)  # what MAVSDK asks for a missing range
    assert [(c.ofs, c.count) for c in chunks] == [(45, 90), (135, 10)]
    assert b"".join(bytes(c.data[: c.count]) for c in chunks) == blob[45:145]


@pytest.mark.parametrize("ofs", [200, 201, 0xFFFFFFFF])
def test_an_offset_at_or_past_the_end_gets_one_empty_log_data(wire, ofs):
    server = LogServer(1, 1, store=MemoryLogs(bytes(200)))
    listed(wire, server)
    (chunk,) = download(wire, server, 0, ofs=ofs)
    assert (chunk.id, chunk.ofs, chunk.count) == (0, ofs, 0)  # PX4: count 0 at the offset asked


def test_a_bad_id_or_a_request_before_any_list_gets_nothing(wire):
    server = LogServer(1, 1, store=MemoryLogs(bytes(50)))
    assert download(wire, server, 0) == []  # no list yet (PX4: "Log request with no list requested")
    listed(wire, server)
    assert download(wire, server, 1) == [] and download(wire, server, 0xFFFF) == []
    assert server.counters.refused == 3


def test_a_log_growing_after_the_list_is_read_as_listed(wire):
    store = MemoryLogs(b"x" * 100)
    server = LogServer(1, 1, store=store)
    (entry,) = listed(wire, server)
    store.blobs["log0"] += b"y" * 500  # the writer carries on
    chunks = download(wire, server, 0)
    assert sum(c.count for c in chunks) == entry.size == 100
    (entry,) = listed(wire, server)  # a new list: its size now
    assert entry.size == 600


def test_request_end_stops_the_stream_and_forgets_the_list(wire):
    server = LogServer(1, 1, store=MemoryLogs(bytes(9000)))
    listed(wire, server)
    wire.exchange(server.handle, mavlink.MAVLink_log_request_data_message(1, 1, 0, 0, 0xFFFFFFFF))
    assert server.tick(0.0)
    assert wire.exchange(server.handle, mavlink.MAVLink_log_request_end_message(1, 1)) == []
    assert server.tick(1.0) == [] and not server.streaming
    assert download(wire, server, 0) == []  # a list again first


def test_erase_erases_the_store_and_stops(wire):
    store = MemoryLogs(bytes(9000))
    server = LogServer(1, 1, store=store)
    listed(wire, server)
    wire.exchange(server.handle, mavlink.MAVLink_log_request_data_message(1, 1, 0, 0, 0xFFFFFFFF))
    assert wire.exchange(server.handle, mavlink.MAVLink_log_erase_message(1, 1)) == []
    assert store.erased == 1 and not server.streaming
    assert listed(wire, server)[0].num_logs == 0


def test_log_data_is_paced_on_the_link_clock():
    server = LogServer(1, 1, store=MemoryLogs(bytes(90 * 1000)), rate_msgs_per_s=1000.0, burst=10)
    server.handle(mavlink.MAVLink_log_request_list_message(1, 1, 0, 0xFFFF))
    server.handle(mavlink.MAVLink_log_request_data_message(1, 1, 0, 0, 0xFFFFFFFF))
    assert len(server.tick(0.0)) == 10  # the burst
    assert len(server.tick(0.0)) == 0
    assert len(server.tick(0.005)) == 5  # 1000 per second
    assert len(server.tick(10.0)) == 10  # never more than the burst


def test_a_store_not_ready_yet_is_answered_from_tick(wire):
    """A log being written may need a snapshot first: the LOG_ENTRYs follow when the store has it."""
    store = MemoryLogs(b"z" * 30)
    ready = [None, None]
    entries = store.entries
    store.entries = lambda: ready.pop() if ready else entries()
    server = LogServer(1, 1, store=store)
    assert listed(wire, server) == []
    assert wire.down(server.tick(0.0)) == []  # still not ready
    (entry,) = wire.down(server.tick(0.1))
    assert (entry.id, entry.num_logs, entry.size) == (0, 1, 30)
    assert wire.down(server.tick(0.2)) == []
    assert sum(c.count for c in download(wire, server, 0, now_s=1.0)) == 30


def test_other_targets_are_ignored(wire):
    server = LogServer(1, 1)
    assert wire.exchange(server.handle, mavlink.MAVLink_log_request_list_message(2, 1, 0, 0xFFFF)) == []
    assert server.counters.ignored == 1


def test_the_vehicle_answers_log_request_list(vehicle):
    from tests.autopilot.flight import Flight

    f = Flight(vehicle)
    replies = f.send(mavlink.MAVLink_log_request_list_message(1, 1, 0, 0xFFFF))
    assert [m.num_logs for m in replies if m.get_type() == "LOG_ENTRY"] == [0]


def test_the_vehicle_streams_log_data_from_its_store(vehicle):
    """LOG_DATA leaves with the vehicle's periodic output (VehicleProtocol.tick), not in one burst."""
    from tests.autopilot.flight import Flight

    blob = bytes(range(256)) * 4
    f = Flight(vehicle)
    f.ap.protocol.logs.store = MemoryLogs(blob)
    (entry,) = [m for m in f.send(mavlink.MAVLink_log_request_list_message(1, 1, 0, 0xFFFF)) if m.get_type() == "LOG_ENTRY"]
    assert entry.size == len(blob)
    f.send(mavlink.MAVLink_log_request_data_message(1, 1, 0, 0, 0xFFFFFFFF))
    got = {}
    for _ in range(50):
        for m in f.run(0.01):
            if m.get_type() == "LOG_DATA":
                got[m.ofs] = bytes(m.data[: m.count])
    assert b"".join(got[k] for k in sorted(got)) == blob
