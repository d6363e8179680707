"""STATUSTEXT chunking and addressing helpers."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from autopilot.wire._dialect import mavlink
from autopilot.mavlink.util import StatusTextChunker, addressed_to, command_name, join_statustext

M = mavlink


def test_short_text_is_one_message_with_id_zero(wire):
    chunker = StatusTextChunker()
    (msg,) = wire.down(chunker("Takeoff detected", M.MAV_SEVERITY_INFO))
    assert (msg.text, msg.id, msg.chunk_seq, msg.severity) == ("Takeoff detected", 0, 0, M.MAV_SEVERITY_INFO)


def test_exactly_50_bytes_fit_one_message(wire):
    (msg,) = wire.down(StatusTextChunker()("a" * 50))
    assert msg.text == "a" * 50 and msg.id == 0


def test_long_text_is_chunked_with_shared_id_and_sequence(wire):
    chunker = StatusTextChunker()
    text = "".join(chr(ord("a") + i % 26) for i in range(120))
    msgs = wire.down(chunker(text))
    assert [m.chunk_seq for m in msgs] == [0, 1, 2]
    assert len({m.id for m in msgs}) == 1 and msgs[0].id != 0
    assert join_statustext(msgs) == text
    assert chunker("b" * 60)[0].id == msgs[0].id + 1  # each long text gets its own id


def test_multiple_of_50_gets_a_terminating_empty_chunk(wire):
    msgs = wire.down(StatusTextChunker()("z" * 100))
    assert [m.chunk_seq for m in msgs] == [0, 1, 2]
    assert msgs[2].text == ""


def test_utf8_is_never_split_inside_a_character():
    text = "Höhe überschritten: " + "ä" * 40
    msgs = StatusTextChunker()(text)
    for m in msgs:
        m._text_raw.split(b"\x00", 1)[0].decode("utf-8")  # each chunk decodes on its own
    assert join_statustext(msgs) == text


@given(st.text(max_size=400))
def test_any_text_round_trips(text):
    msgs = StatusTextChunker()(text)
    assert all(len(m._text_raw) <= 50 for m in msgs)
    assert join_statustext(msgs) == text.split("\x00", 1)[0]


def test_addressed_to():
    assert addressed_to(M.MAVLink_param_request_list_message(1, 1), 1, 1)
    assert addressed_to(M.MAVLink_param_request_list_message(0, 0), 1, 1)
    assert addressed_to(M.MAVLink_param_request_list_message(1, 0), 1, 1)
    assert not addressed_to(M.MAVLink_param_request_list_message(2, 1), 1, 1)
    assert not addressed_to(M.MAVLink_param_request_list_message(1, 2), 1, 1)
    assert addressed_to(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3), 1, 1)  # no target fields


def test_command_name():
    assert command_name(M.MAV_CMD_NAV_TAKEOFF) == "NAV_TAKEOFF"
    assert command_name(54321) == "command 54321"
