"""Codec: round trips, sequence numbers, and robust parsing of hostile bytes."""

from __future__ import annotations

import struct

from hypothesis import given, settings
from hypothesis import strategies as st

from autopilot.wire._dialect import mavlink
from autopilot.wire.codec import Codec, ParseCounters


def heartbeat():
    return mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, 0, 0, mavlink.MAV_STATE_STANDBY, 3
    )


def statustext_msg(text: bytes = b"hello"):
    return mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_INFO, text, 0, 0)


def test_round_trip_between_two_codecs_keeps_fields_and_source():
    vehicle, gcs = Codec(1, 1), Codec(255, 190)
    (msg,) = gcs.decode(vehicle.encode(heartbeat()))
    assert msg.get_type() == "HEARTBEAT"
    assert (msg.type, msg.autopilot, msg.system_status) == (
        mavlink.MAV_TYPE_QUADROTOR,
        mavlink.MAV_AUTOPILOT_PX4,
        mavlink.MAV_STATE_STANDBY,
    )
    assert (msg.get_srcSystem(), msg.get_srcComponent()) == (1, 1)
    assert gcs.counters.messages == 1 and gcs.counters.errors == 0
    assert msg.get_msgbuf()[0] == mavlink.PROTOCOL_MARKER_V2


def test_encode_increments_sequence_like_send_and_wraps():
    vehicle, gcs = Codec(1, 1), Codec(255, 190)
    seqs = [gcs.decode(vehicle.encode(heartbeat()))[0].get_seq() for _ in range(300)]
    assert seqs[:3] == [0, 1, 2]
    assert seqs[256] == 0
    assert vehicle.mav.total_packets_sent == 300


def test_several_frames_in_one_datagram_all_decode():
    vehicle, gcs = Codec(1, 1), Codec(255, 190)
    data = b"".join(vehicle.encode_many([heartbeat(), statustext_msg(), heartbeat()]))
    assert [m.get_type() for m in gcs.decode(data)] == ["HEARTBEAT", "STATUSTEXT", "HEARTBEAT"]


def test_bad_crc_is_counted_and_dropped_and_next_frame_still_decodes():
    vehicle, gcs = Codec(1, 1), Codec(255, 190)
    frame = bytearray(vehicle.encode(heartbeat()))
    frame[12] ^= 0xFF  # corrupt the payload
    good = vehicle.encode(statustext_msg())
    msgs = gcs.decode(bytes(frame) + good)
    assert [m.get_type() for m in msgs] == ["STATUSTEXT"]
    assert gcs.counters.bad_crc == 1


def test_bad_magic_run_is_counted_once():
    vehicle, gcs = Codec(1, 1), Codec(255, 190)
    msgs = gcs.decode(b"\x00\x01garbage" + vehicle.encode(heartbeat()))
    assert [m.get_type() for m in msgs] == ["HEARTBEAT"]
    assert gcs.counters.bad_magic == 1


def test_truncated_frame_at_end_of_datagram_is_counted_and_does_not_poison_the_next():
    vehicle, gcs = Codec(1, 1), Codec(255, 190)
    frame = vehicle.encode(heartbeat())
    assert gcs.decode(frame[:-3]) == []
    assert gcs.counters.truncated == 1
    # the next datagram starts clean
    assert [m.get_type() for m in gcs.decode(vehicle.encode(heartbeat()))] == ["HEARTBEAT"]


def test_frame_after_a_corrupted_length_byte_in_the_same_datagram_is_recovered():
    vehicle, gcs = Codec(1, 1), Codec(255, 190)
    broken = bytearray(vehicle.encode(heartbeat()))
    broken[1] = 200  # claims 200 payload bytes: swallows the next frame, never completes
    msgs = gcs.decode(bytes(broken) + vehicle.encode(statustext_msg(b"after")))
    assert [m.get_type() for m in msgs] == ["STATUSTEXT"] and msgs[0].text == "after"
    assert gcs.counters.truncated == 1 and gcs.counters.messages == 1


def test_stream_mode_reassembles_a_frame_split_across_reads():
    vehicle, gcs = Codec(1, 1), Codec(255, 190, datagram=False)
    frame = vehicle.encode(heartbeat())
    assert gcs.decode(frame[:7]) == []
    assert [m.get_type() for m in gcs.decode(frame[7:])] == ["HEARTBEAT"]
    assert gcs.counters.truncated == 0


def test_unknown_message_id_is_counted():
    # a syntactically valid MAVLink 2 frame with a message id no dialect defines
    payload = b"\x01\x02\x03"
    msgid = 0xABCDE
    header = struct.pack("<BBBBBBB", 0xFD, len(payload), 0, 0, 0, 42, 1) + struct.pack("<I", msgid)[:3]
    frame = header + payload + b"\x00\x00"
    gcs = Codec(255, 190)
    assert gcs.decode(frame) == []
    assert gcs.counters.unknown_id == 1


def test_mavlink1_frames_are_accepted_and_counted():
    sender = mavlink.MAVLink(None, 7, 1)
    frame = heartbeat().pack(sender, force_mavlink1=True)
    gcs = Codec(255, 190)
    (msg,) = gcs.decode(frame)
    assert msg.get_srcSystem() == 7
    assert gcs.counters.mavlink1 == 1


def test_signing_hooks_reachable_and_bad_signature_counted():
    key = bytes(range(32))
    vehicle, gcs = Codec(1, 1), Codec(255, 190)
    vehicle.mav.signing.secret_key = key
    vehicle.mav.signing.sign_outgoing = True
    vehicle.mav.signing.timestamp = 1_000_000
    gcs.mav.signing.secret_key = key
    assert [m.get_type() for m in gcs.decode(vehicle.encode(heartbeat()))] == ["HEARTBEAT"]
    stranger = Codec(255, 191)
    stranger.mav.signing.secret_key = b"\x55" * 32
    assert stranger.decode(vehicle.encode(heartbeat())) == []
    assert stranger.counters.bad_signature == 1


def test_counters_as_dict_and_errors_total():
    c = ParseCounters(bad_crc=2, truncated=1, messages=5)
    assert c.errors == 3
    assert c.as_dict()["messages"] == 5


# ------------------------------------------------------------ fuzzing
@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=600))
def test_decode_never_raises_on_random_bytes(data):
    codec = Codec(1, 1)
    msgs = codec.decode(data)
    assert codec.counters.bytes_received == len(data)
    assert codec.counters.messages == len(msgs)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.binary(max_size=80), max_size=8), st.booleans())
def test_decode_never_raises_on_random_bytes_across_calls(chunks, datagram):
    codec = Codec(1, 1, datagram=datagram)
    for chunk in chunks:
        codec.decode(chunk)


_ENCODER = Codec(9, 1)
_FRAMES = [
    _ENCODER.encode(heartbeat()),
    _ENCODER.encode(statustext_msg(b"x" * 50)),
    _ENCODER.encode(mavlink.MAVLink_param_value_message(b"PARAM", 1.5, 9, 3, 1)),
    _ENCODER.encode(mavlink.MAVLink_mission_item_int_message(1, 1, 0, 6, 16, 0, 1, 0, 0, 0, 0, 1, 2, 3.0, 0)),
]


@settings(max_examples=300, deadline=None)
@given(
    st.lists(st.sampled_from(range(len(_FRAMES))), min_size=1, max_size=6),
    st.data(),
)
def test_corrupted_valid_frames_never_raise_and_are_accounted(indices, data):
    stream = bytearray(b"".join(_FRAMES[i] for i in indices))
    n_flips = data.draw(st.integers(0, 4))
    for _ in range(n_flips):
        pos = data.draw(st.integers(0, len(stream) - 1))
        stream[pos] = data.draw(st.integers(0, 255))
    cut = data.draw(st.integers(0, len(stream)))
    codec = Codec(1, 1)
    msgs = codec.decode(bytes(stream[:cut]))
    assert len(msgs) <= len(indices)
    if n_flips == 0 and cut == len(stream):
        assert len(msgs) == len(indices) and codec.counters.errors == 0


def _pymavlink_frames(msgs, system_id=1, component_id=1):
    """What pymavlink's own ``MAVLink.send`` writes for ``msgs``, in order (the reference framing)."""
    frames = []

    class Sink:
        def write(self, data):
            frames.append(bytes(data))

    mav = mavlink.MAVLink(Sink(), system_id, component_id)
    for m in msgs:
        mav.send(m)
    return frames, mav


def _messages():
    """One of every kind the vehicle streams, and payload edge cases: all zero, trailing zeros, arrays, text."""
    return [
        heartbeat(),
        mavlink.MAVLink_heartbeat_message(0, 0, 0, 0, 0, 0),  # an all-zero payload keeps one byte
        mavlink.MAVLink_attitude_message(123456, 0.1, -0.2, 0.3, 0.0, 0.0, 0.0),  # trailing zeros cut
        mavlink.MAVLink_attitude_quaternion_message(5, 1.0, 0.0, -0.0, float("nan"), 0.1, 0.2, 0.3, [0.0] * 4),
        mavlink.MAVLink_global_position_int_message(1, 473977420, 85455940, 488000, 2500, -3, 4, 0, 35999),
        mavlink.MAVLink_actuator_output_status_message(2**40, 0b1111, [1.0, 2.0, 3.0, 4.0] + [0.0] * 28),
        mavlink.MAVLink_named_value_float_message(7, b"ctrl_us", 12.5),
        statustext_msg(b"x" * 50),
        mavlink.MAVLink_sim_state_message(*[0.5] * 21, 473977420, 85455940),  # a 24-bit message id above 255
        mavlink.MAVLink_autopilot_version_message(0xFF, 1, 1, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 1, [0] * 18),
    ]


def test_encode_frames_every_message_as_pymavlink_send_does_byte_for_byte():
    msgs = _messages() * 30  # past a sequence wrap
    expected, mav = _pymavlink_frames(_messages() * 30)
    codec = Codec(1, 1)
    got = [codec.encode(m) for m in msgs]
    assert got == expected
    assert (codec.mav.seq, codec.mav.total_packets_sent, codec.mav.total_bytes_sent) == (
        mav.seq, mav.total_packets_sent, mav.total_bytes_sent)  # fmt: skip
    for m, reference in zip(_messages(), _messages(), strict=True):  # the message keeps its frame, as after send()
        (frame,), _ = _pymavlink_frames([reference])
        Codec(1, 1).encode(m)
        assert bytes(m.get_msgbuf()) == frame and m.get_seq() == 0 and m.get_srcSystem() == 1
        assert m.get_crc() == struct.unpack("<H", frame[-2:])[0] and "_pack" not in vars(m)


def test_encode_signed_frames_still_take_pymavlink_path():
    codec = Codec(1, 1)
    codec.mav.signing.secret_key = b"k" * 32
    codec.mav.signing.sign_outgoing = True
    frame = codec.encode(heartbeat())
    assert frame[2] & mavlink.MAVLINK_IFLAG_SIGNED and len(frame) == 12 + 9 + 13
