"""The log protocol for a vehicle without onboard logs: LOG_REQUEST_LIST answered at once with num_logs 0."""

from __future__ import annotations

from autopilot.mavlink.log_list import LogServer
from autopilot.wire._dialect import mavlink


def test_log_request_list_gets_one_empty_log_entry(wire):
    server = LogServer(1, 1)
    (reply,) = wire.exchange(server.handle, mavlink.MAVLink_log_request_list_message(1, 1, 0, 0xFFFF))
    assert reply.get_type() == "LOG_ENTRY"
    assert (reply.id, reply.num_logs, reply.last_log_num, reply.size) == (0, 0, 0, 0)  # MAVSDK: NO_LOGFILES
    assert server.counters.lists == 1


def test_other_log_requests_and_other_targets_get_nothing(wire):
    server = LogServer(1, 1)
    assert wire.exchange(server.handle, mavlink.MAVLink_log_request_data_message(1, 1, 0, 0, 90)) == []
    assert wire.exchange(server.handle, mavlink.MAVLink_log_erase_message(1, 1)) == []
    assert wire.exchange(server.handle, mavlink.MAVLink_log_request_list_message(2, 1, 0, 0xFFFF)) == []
    assert (server.counters.other, server.counters.ignored) == (2, 1)


def test_the_vehicle_answers_log_request_list(vehicle):
    from tests.autopilot.flight import Flight

    f = Flight(vehicle)
    replies = f.send(mavlink.MAVLink_log_request_list_message(1, 1, 0, 0xFFFF))
    assert [m.num_logs for m in replies if m.get_type() == "LOG_ENTRY"] == [0]
