"""Parameters: specs, store, files, wire encoding, and the parameter protocol."""

from __future__ import annotations

import math
import os
import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from autopilot.wire._dialect import mavlink
from autopilot.mavlink.params import (
    BYTEWISE,
    C_CAST,
    ParamFileError,
    ParamProtocol,
    ParamSpec,
    ParamStore,
    decode_param_bytes,
    decode_param_value,
    encode_param_bytes,
    encode_param_value,
    param_value_bytes,
)
from autopilot.mavlink.util import join_statustext

from .conftest import Wire, types

REAL32 = mavlink.MAV_PARAM_TYPE_REAL32
INT32 = mavlink.MAV_PARAM_TYPE_INT32
UINT8 = mavlink.MAV_PARAM_TYPE_UINT8


def specs():
    return [
        ParamSpec("MPC_XY_P", REAL32, 0.95, 0.0, 2.0, "Horizontal position gain", "1/s"),
        ParamSpec("COM_RC_LOSS_T", REAL32, 0.5, 0.0, 35.0, "RC loss timeout", "s"),
        ParamSpec("NAV_DLL_ACT", INT32, 0, 0, 6, "Data link loss action"),
        ParamSpec("SYS_ID_OFFSET", INT32, -1, -10_000_000, 2_000_000_000, "An int with a wide range"),
        ParamSpec("COM_ARM_CHK", UINT8, True, description="Pre-arm checks on"),
    ]


@pytest.fixture
def store():
    return ParamStore(specs())


def set_msg(name: str, value: float, param_type: int, target=(1, 1)):
    return mavlink.MAVLink_param_set_message(target[0], target[1], name.encode(), value, param_type)


def set_msg_raw(name: str, raw: bytes, param_type: int, target=(1, 1)):
    """A PARAM_SET whose value field carries exactly ``raw`` (as a C client sends it)."""

    class _Raw(mavlink.MAVLink_param_set_message):
        def pack(self, mav, force_mavlink1=False):
            payload = self.unpacker.pack(
                0.0, self.target_system, self.target_component, self._param_id_raw, self.param_type
            )
            return self._pack(mav, self.crc_extra, raw + payload[4:], force_mavlink1=force_mavlink1)

    return _Raw(target[0], target[1], name.encode(), 0.0, param_type)


# ==================================================================== specs
@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(name="THIS_NAME_IS_TOO_LONG", param_type=REAL32, default=0.0), "1-16"),
        (dict(name="HAS SPACE", param_type=REAL32, default=0.0), "1-16"),
        (dict(name="", param_type=REAL32, default=0.0), "1-16"),
        (dict(name="X", param_type=mavlink.MAV_PARAM_TYPE_REAL64, default=0.0), "param_type"),
        (dict(name="X", param_type=REAL32, default=3.0, min=0.0, max=2.0), "default"),
        (dict(name="X", param_type=REAL32, default=math.nan), "finite"),
        (dict(name="X", param_type=INT32, default=1.5), "integer"),
        (dict(name="X", param_type=UINT8, default=300), "UINT8"),
        (dict(name="X", param_type=INT32, default=0, min=5, max=1), "min"),
    ],
)
def test_spec_rejects_bad_definitions(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ParamSpec(**kwargs)


def test_spec_accepts_exactly_16_chars_and_rounds_real32_to_float32():
    spec = ParamSpec("A" * 16, REAL32, 0.1, 0.0, 0.1)
    assert spec.default == struct.unpack("<f", struct.pack("<f", 0.1))[0]
    assert spec.max == spec.default  # bounds rounded the same way, so the default is in range


def test_store_rejects_duplicates():
    with pytest.raises(ValueError, match="duplicate"):
        ParamStore([ParamSpec("A", REAL32, 0.0), ParamSpec("A", INT32, 0)])


# ==================================================================== store
def test_store_order_and_indices_are_stable(store):
    assert store.names == ("MPC_XY_P", "COM_RC_LOSS_T", "NAV_DLL_ACT", "SYS_ID_OFFSET", "COM_ARM_CHK")
    assert [store.index(n) for n in store.names] == [0, 1, 2, 3, 4]
    assert store.name_at(2) == "NAV_DLL_ACT"
    with pytest.raises(IndexError):
        store.name_at(5)
    assert store.get("COM_ARM_CHK") == 1 and isinstance(store.get("COM_ARM_CHK"), int)


def test_set_checks_range_and_type_and_reports_reason(store):
    ok = store.set("MPC_XY_P", 1.25)
    assert ok.accepted and ok.changed and store.get("MPC_XY_P") == 1.25
    out = store.set("MPC_XY_P", 2.5)
    assert not out.accepted and "outside [0, 2]" in out.reason and out.value == 1.25
    assert not store.set("MPC_XY_P", math.nan).accepted
    assert not store.set("MPC_XY_P", "1.0").accepted
    assert not store.set("NAV_DLL_ACT", 2.5).accepted
    assert store.set("NAV_DLL_ACT", 3.0).value == 3  # integral floats are fine
    assert not store.set("NAV_DLL_ACT", True).accepted  # a bool is not an INT32
    assert store.set("COM_ARM_CHK", False).value == 0  # ...but fine for a UINT8 flag
    unknown = store.set("NOPE", 1)
    assert not unknown.accepted and unknown.value is None and "unknown" in unknown.reason


def test_listeners_run_on_change_only_and_can_unsubscribe(store):
    seen = []
    unsubscribe = store.subscribe(lambda n, v: seen.append((n, v)))
    store.set("NAV_DLL_ACT", 2)
    store.set("NAV_DLL_ACT", 2)  # unchanged: no call
    store.set("NAV_DLL_ACT", 99)  # refused: no call
    assert seen == [("NAV_DLL_ACT", 2)]
    unsubscribe()
    store.set("NAV_DLL_ACT", 3)
    assert seen == [("NAV_DLL_ACT", 2)]


def test_listener_exception_is_counted_not_propagated(store):
    def broken(name, value):
        raise RuntimeError("gain design failed")

    store.subscribe(broken)
    assert store.set("MPC_XY_P", 1.0).accepted
    assert store.listener_errors == 1


def test_validators_can_refuse_and_a_raising_validator_refuses(store):
    store.add_validator(lambda n, v: "not while flying" if n == "NAV_DLL_ACT" else None)
    out = store.set("NAV_DLL_ACT", 1)
    assert not out.accepted and out.reason == "not while flying"

    def boom(name, value):
        raise ZeroDivisionError

    store.add_validator(boom)
    assert not store.set("MPC_XY_P", 1.0).accepted
    assert store.get("MPC_XY_P") == pytest.approx(0.95)


def test_reset_restores_defaults(store):
    store.set("NAV_DLL_ACT", 4)
    store.reset()
    assert store.get("NAV_DLL_ACT") == 0


# ==================================================================== files
def test_save_load_round_trip(tmp_path, store):
    store.set("MPC_XY_P", 0.1)
    store.set("SYS_ID_OFFSET", -8_388_607)
    store.set("COM_ARM_CHK", 0)
    path = tmp_path / "params.toml"
    store.save(path)
    text = path.read_text()
    assert "MPC_XY_P = 0.1\n" in text  # shortest float32 text, not 0.10000000149011612
    assert "# Horizontal position gain [1/s]" in text

    fresh = ParamStore(specs())
    changed = fresh.load(path)
    assert fresh.values() == store.values()
    assert set(changed) == {"MPC_XY_P", "SYS_ID_OFFSET", "COM_ARM_CHK"}


def test_load_missing_entries_keep_current_values(tmp_path, store):
    path = tmp_path / "p.toml"
    path.write_text("NAV_DLL_ACT = 2\n")
    assert store.load(path) == ["NAV_DLL_ACT"]
    assert store.get("MPC_XY_P") == pytest.approx(0.95)


@pytest.mark.parametrize(
    "content, entry, words",
    [
        ("NAV_DLL_ACT = 2\nBOGUS_PARAM = 1\n", "BOGUS_PARAM", "unknown"),
        ("NAV_DLL_ACT = 9\n", "NAV_DLL_ACT", "outside"),
        ("NAV_DLL_ACT = 1.5\n", "NAV_DLL_ACT", "integer"),
        ('MPC_XY_P = "fast"\n', "MPC_XY_P", "number"),
        ("[MPC_XY_P]\nx = 1\n", "MPC_XY_P", "number"),
        ("MPC_XY_P = nan\n", "MPC_XY_P", "finite"),
    ],
)
def test_load_bad_entry_names_file_and_entry_and_changes_nothing(tmp_path, store, content, entry, words):
    path = tmp_path / "bad.toml"
    path.write_text(content)
    with pytest.raises(ParamFileError) as info:
        store.load(path)
    err = info.value
    assert err.entry == entry and err.path == path
    assert str(path) in str(err) and entry in str(err) and words in str(err)
    assert store.get("NAV_DLL_ACT") == 0  # the good line before the bad one was not applied


def test_load_unparsable_or_missing_file(tmp_path, store):
    path = tmp_path / "broken.toml"
    path.write_text("MPC_XY_P = = 1\n")
    with pytest.raises(ParamFileError, match="not valid TOML") as info:
        store.load(path)
    assert info.value.entry is None
    with pytest.raises(ParamFileError, match="cannot read"):
        store.load(tmp_path / "absent.toml")


def test_interrupted_save_leaves_old_file_intact_and_no_temp_file(tmp_path, store, monkeypatch):
    path = tmp_path / "params.toml"
    store.save(path)
    before = path.read_bytes()
    store.set("NAV_DLL_ACT", 5)

    def failing_fsync(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", failing_fsync)
    with pytest.raises(OSError, match="No space"):
        store.save(path)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["params.toml"]


def test_save_failing_at_rename_leaves_old_file(tmp_path, store, monkeypatch):
    path = tmp_path / "params.toml"
    store.save(path)
    before = path.read_bytes()
    store.set("NAV_DLL_ACT", 5)
    monkeypatch.setattr(os, "replace", lambda a, b: (_ for _ in ()).throw(OSError("rename failed")))
    with pytest.raises(OSError, match="rename failed"):
        store.save(path)
    assert path.read_bytes() == before
    assert len(list(tmp_path.iterdir())) == 1


def test_save_keeps_existing_file_mode(tmp_path, store):
    path = tmp_path / "params.toml"
    store.save(path)
    os.chmod(path, 0o600)
    store.save(path)
    assert os.stat(path).st_mode & 0o777 == 0o600


# ==================================================================== encoding
def test_bytewise_int_is_the_integers_bytes():
    assert encode_param_bytes(5, INT32) == b"\x05\x00\x00\x00"
    assert encode_param_bytes(-1, INT32) == b"\xff\xff\xff\xff"
    assert math.isnan(encode_param_value(-1, INT32))  # -1 reads as NaN, as FIELD-NOTES warn
    assert decode_param_value(encode_param_value(-1, INT32), INT32) == -1
    assert encode_param_value(5, INT32, C_CAST) == 5.0
    assert decode_param_value(5.0, INT32, C_CAST) == 5
    assert encode_param_bytes(200, UINT8) == b"\xc8\x00\x00\x00"


def test_bytewise_small_types_ignore_garbage_in_unused_bytes():
    assert decode_param_bytes(b"\x07\xde\xad\xbe", UINT8) == 7
    assert decode_param_bytes(b"\xff\xde\xad\xbe", mavlink.MAV_PARAM_TYPE_INT8) == -1
    assert decode_param_bytes(b"\x01\x02\xad\xbe", mavlink.MAV_PARAM_TYPE_UINT16) == 0x0201


def test_encoding_refuses_what_does_not_fit():
    with pytest.raises(ValueError):
        encode_param_bytes(2**31, INT32)
    with pytest.raises(ValueError):
        encode_param_bytes(1, mavlink.MAV_PARAM_TYPE_INT64)
    with pytest.raises(ValueError):
        encode_param_bytes(1.5, INT32)
    with pytest.raises(ValueError):
        encode_param_bytes(1, INT32, "union")


@given(st.integers(-(2**31), 2**31 - 1))
def test_bytewise_int32_bytes_round_trip_exactly(value):
    assert decode_param_bytes(encode_param_bytes(value, INT32), INT32) == value


@given(st.integers(-(2**31), 2**31 - 1))
def test_bytewise_int32_float_round_trip_except_signalling_nan_patterns(value):
    bits = value & 0xFFFFFFFF
    signalling_nan = (bits & 0x7F800000) == 0x7F800000 and (bits & 0x007FFFFF) != 0 and not bits & 0x00400000
    if not signalling_nan:
        assert decode_param_value(encode_param_value(value, INT32), INT32) == value


@given(st.floats(width=32, allow_nan=False))
def test_real32_round_trip(value):
    assert decode_param_value(encode_param_value(value, REAL32), REAL32) == value


# ==================================================================== protocol
@pytest.fixture
def proto(store):
    return ParamProtocol(store, 1, 1)


def test_capability_flag_matches_encoding(store):
    assert ParamProtocol(store, 1, 1).capability_flags == mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    assert (
        ParamProtocol(store, 1, 1, encoding=C_CAST).capability_flags
        == mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
    )
    with pytest.raises(ValueError):
        ParamProtocol(store, 1, 1, encoding="union")


def test_request_list_answers_all_at_once_with_count_and_index(wire, proto, store):
    out = wire.exchange(proto.handle, mavlink.MAVLink_param_request_list_message(1, 0))
    assert types(out) == ["PARAM_VALUE"] * len(store)
    assert [m.param_id for m in out] == list(store.names)
    assert [m.param_index for m in out] == list(range(len(store)))
    assert {m.param_count for m in out} == {len(store)}
    by_name = {m.param_id: m for m in out}
    assert by_name["MPC_XY_P"].param_type == REAL32
    assert by_name["MPC_XY_P"].param_value == pytest.approx(0.95)
    # INT32 -1 under bytewise: the float is NaN, the bytes are the integer's
    offset = by_name["SYS_ID_OFFSET"]
    assert offset.param_type == INT32 and math.isnan(offset.param_value)
    assert decode_param_bytes(param_value_bytes(offset), INT32) == -1
    assert decode_param_bytes(param_value_bytes(by_name["COM_ARM_CHK"]), UINT8) == 1


def test_request_read_by_name_and_by_index(wire, proto):
    (by_name,) = wire.exchange(proto.handle, mavlink.MAVLink_param_request_read_message(1, 1, b"NAV_DLL_ACT", -1))
    assert by_name.param_id == "NAV_DLL_ACT" and by_name.param_index == 2
    # by index the name is ignored, per spec
    (by_index,) = wire.exchange(proto.handle, mavlink.MAVLink_param_request_read_message(1, 1, b"IGNORED", 1))
    assert by_index.param_id == "COM_RC_LOSS_T"


def test_request_read_unknown_gets_param_error_and_statustext(wire, proto):
    out = wire.exchange(proto.handle, mavlink.MAVLink_param_request_read_message(1, 1, b"NOT_A_PARAM", -1))
    assert types(out) == ["PARAM_ERROR", "STATUSTEXT"] and "NOT_A_PARAM" in out[1].text
    assert out[0].param_id == "NOT_A_PARAM" and out[0].param_index == -1
    assert out[0].error == mavlink.MAV_PARAM_ERROR_DOES_NOT_EXIST
    out = wire.exchange(proto.handle, mavlink.MAVLink_param_request_read_message(1, 1, b"", 99))
    assert types(out) == ["PARAM_ERROR", "STATUSTEXT"] and "99" in out[1].text and out[0].param_index == 99
    assert proto.counters.unknown == 2


def test_param_set_accepted_echoes_new_value_and_notifies(wire, proto, store):
    seen = []
    store.subscribe(lambda n, v: seen.append((n, v)))
    (echo,) = wire.exchange(proto.handle, set_msg("MPC_XY_P", 1.5, REAL32))
    assert echo.param_id == "MPC_XY_P" and echo.param_value == 1.5 and echo.param_index == 0
    assert seen == [("MPC_XY_P", 1.5)]
    assert proto.counters.sets_accepted == 1


def test_param_set_out_of_range_echoes_old_value_and_reason(wire, proto, store):
    out = wire.exchange(proto.handle, set_msg("MPC_XY_P", 7.0, REAL32))
    assert types(out) == ["PARAM_VALUE", "STATUSTEXT"]
    assert out[0].param_value == pytest.approx(0.95)
    assert "outside" in join_statustext(out[1:]) and out[1].severity == mavlink.MAV_SEVERITY_WARNING
    assert store.get("MPC_XY_P") == pytest.approx(0.95)
    assert proto.counters.sets_refused == 1


def test_param_set_wrong_type_is_refused(wire, proto, store):
    out = wire.exchange(proto.handle, set_msg("MPC_XY_P", encode_param_value(1, INT32), INT32))
    assert types(out) == ["PARAM_VALUE", "STATUSTEXT"] and "REAL32" in out[1].text
    out = wire.exchange(proto.handle, set_msg("NAV_DLL_ACT", 2.0, REAL32))
    assert types(out) == ["PARAM_VALUE", "STATUSTEXT"]
    assert store.get("NAV_DLL_ACT") == 0


def test_param_set_unknown_name_gets_param_error_at_once(wire, proto):
    """PX4 answers an unknown PARAM_SET with PARAM_ERROR DOES_NOT_EXIST, addressed to the sender."""
    out = wire.exchange(proto.handle, set_msg("NO_SUCH", 1.0, REAL32))
    assert types(out) == ["PARAM_ERROR", "STATUSTEXT"] and "NO_SUCH" in out[1].text
    err = out[0]
    assert err.param_id == "NO_SUCH" and err.param_index == -1 and err.error == mavlink.MAV_PARAM_ERROR_DOES_NOT_EXIST
    assert (err.target_system, err.target_component) == (wire.gcs.srcSystem, wire.gcs.srcComponent)
    assert proto.counters.unknown == 1 and proto.counters.sets_refused == 1


def test_param_set_retry_gets_the_same_param_value(wire, proto):
    first = wire.exchange(proto.handle, set_msg("NAV_DLL_ACT", encode_param_value(3, INT32), INT32))
    again = wire.exchange(proto.handle, set_msg("NAV_DLL_ACT", encode_param_value(3, INT32), INT32))
    assert types(first) == types(again) == ["PARAM_VALUE"]
    assert param_value_bytes(first[0]) == param_value_bytes(again[0]) == b"\x03\x00\x00\x00"
    assert proto.counters.sets_accepted == 2


def test_int_param_set_bytewise_including_signalling_nan_pattern(wire, proto, store):
    """-8388607 is 0xFF800001: a signalling NaN as float32, which Python floats cannot carry."""
    raw = struct.pack("<i", -8_388_607)
    (echo,) = wire.exchange(proto.handle, set_msg_raw("SYS_ID_OFFSET", raw, INT32))
    assert store.get("SYS_ID_OFFSET") == -8_388_607
    assert param_value_bytes(echo) == raw  # exact bytes on the wire both ways
    assert decode_param_bytes(param_value_bytes(echo), INT32) == -8_388_607


def test_int_param_set_with_smaller_declared_int_type(wire, proto, store):
    # QGC may send a UINT8 with garbage in the upper bytes of the union
    wire.exchange(proto.handle, set_msg_raw("NAV_DLL_ACT", b"\x04\xaa\xbb\xcc", UINT8))
    assert store.get("NAV_DLL_ACT") == 4


def test_c_cast_encoding(wire, store):
    proto = ParamProtocol(store, 1, 1, encoding=C_CAST)
    (echo,) = wire.exchange(proto.handle, set_msg("NAV_DLL_ACT", 5.0, INT32))
    assert store.get("NAV_DLL_ACT") == 5 and echo.param_value == 5.0


def test_messages_for_other_targets_are_ignored_broadcast_is_accepted(wire, proto):
    assert proto.handle(wire.up(mavlink.MAVLink_param_request_list_message(2, 1)), 0.0) == []
    assert proto.handle(wire.up(mavlink.MAVLink_param_request_list_message(1, 50)), 0.0) == []
    assert proto.counters.ignored == 2
    assert len(proto.handle(wire.up(mavlink.MAVLink_param_request_list_message(0, 0)), 0.0)) == 5
    assert proto.handle(wire.up(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)), 0.0) == []


def test_pending_messages_report_changes_made_outside_the_protocol(wire, proto, store, tmp_path):
    wire.exchange(proto.handle, set_msg("MPC_XY_P", 1.5, REAL32))
    assert proto.pending_messages() == []  # already answered
    store.set("NAV_DLL_ACT", 2)
    path = tmp_path / "p.toml"
    path.write_text("COM_RC_LOSS_T = 3.0\nNAV_DLL_ACT = 2\n")
    store.load(path)
    out = wire.down(proto.pending_messages())
    assert [m.param_id for m in out] == ["NAV_DLL_ACT", "COM_RC_LOSS_T"]
    assert proto.pending_messages() == []


@settings(max_examples=50, deadline=None)
@given(st.integers(-10_000_000, 2_000_000_000))
def test_any_int_value_survives_set_and_report_over_the_wire(value):
    store = ParamStore(specs())
    proto = ParamProtocol(store, 1, 1)
    w = Wire()
    (echo,) = w.exchange(proto.handle, set_msg_raw("SYS_ID_OFFSET", struct.pack("<i", value), INT32))
    assert store.get("SYS_ID_OFFSET") == value
    assert decode_param_bytes(param_value_bytes(echo), INT32, BYTEWISE) == value
