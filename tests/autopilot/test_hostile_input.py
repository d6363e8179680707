"""Hostile and broken input against a flying `Autopilot`, sans IO: counted, telemetered, never acted on.

The classes of `tests.autopilot.hostile` (random bytes, truncated frames, bad
CRC, unknown ids, wrong targets, NaN/inf/out-of-range fields, floods) go into
a hovering vehicle between control samples; it must not raise, must keep its
mode and its altitude, count each class and show the counters in its
telemetry.  Malformed or unsafe commands get the right MAV_RESULT and a
reason.  A hypothesis test mutates valid traffic (bytes and fields) and checks
the protocol's promises on whatever still decodes.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from autopilot.wire.codec import Codec
from autopilot.flight.modes import Mode
from autopilot.autopilot import RX_ALWAYS, AutopilotOptions
from tests.autopilot.flight import VEHICLE, Flight, M, ground_mav, texts_of
from tests.autopilot.hostile import CLASSES, HostileTraffic

#: telemetered counter (NAMED_VALUE_FLOAT) that each class must move
COUNTER_OF = {"random": "rx_badmag", "truncated": "rx_trunc", "bad_crc": "rx_badcrc", "unknown_id": "rx_unkid",
              "wrong_target": "rx_wrongtg", "bad_fields": "rx_badval", "flood": "rx_flood"}  # fmt: skip


@pytest.fixture(scope="module")
def hovering(vehicle) -> Flight:
    f = Flight(vehicle, AutopilotOptions(position_sensor=True))
    f.take_off()
    f.run(1.0)
    return f


def test_every_hostile_class_is_survived_counted_and_telemetered_and_the_mode_kept(hovering):
    f = hovering
    f.set_param("GF_MAX_HOR_DIST", 50.0)  # the reposition class flies outside it (off by default, as on PX4)
    hostile = HostileTraffic(np.random.default_rng(7))
    mode, sp = f.ap.modes.mode, f.ap.modes._carrot.position.copy()
    t0 = f.ap.time_s
    for kind in CLASSES:
        if kind == "unsigned":
            continue  # hostile only with signing (test_signing)
        before = f.ap.input_counters()[COUNTER_OF[kind]]
        for _ in range(40):
            for data in hostile.flood() if kind == "flood" else [hostile.datagram(kind)]:
                f.decode(f.sim.receive(data))
            f.step()
        assert f.ap.input_counters()[COUNTER_OF[kind]] > before, kind
    f.run(3.0)  # every counter comes round in the NAMED_VALUE_FLOAT rotation
    counters = f.ap.input_counters()
    for name in COUNTER_OF.values():
        assert f.named(name) == counters[name] > 0, name
    assert counters["rx_errors"] == 0 and f.ap.protocol.commands.counters.handler_errors == 0
    assert f.ap.modes.mode == mode and f.ap.modes.armed
    assert np.allclose(f.ap.modes._carrot.position, sp)  # nothing moved the setpoint
    lo, hi = f.altitude_range(t0)
    assert max(abs(lo - sp[2]), abs(hi - sp[2])) < 0.3
    assert f.last("SYS_STATUS").errors_comm == f.ap.protocol.codec.counters.errors & 0xFFFF > 0


def test_flood_is_cut_at_the_receive_budget_and_the_next_period_serves_commands(hovering):
    f = hovering
    f.step()
    before = f.ap.rx_flood_dropped
    for data in HostileTraffic(np.random.default_rng(1)).flood(2000):
        f.sim.receive(data)
    dropped = f.ap.rx_flood_dropped - before
    assert dropped > 0 and f.ap._rx_count >= RX_ALWAYS  # the first ones were decoded, the rest cut
    f.step()
    acks, _ = f.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)  # armed already: ACCEPTED, idempotent
    assert acks[0].result == M.MAV_RESULT_ACCEPTED


def test_refusal_texts_are_rate_limited_acks_never(hovering):
    f = hovering
    bad = M.MAVLink_set_position_target_local_ned_message(0, *VEHICLE, M.MAV_FRAME_LOCAL_NED, 0b110111111000,
                                                          math.nan, 0, -2, 0, 0, 0, 0, 0, 0, 0, 0)  # fmt: skip
    f.run(2.0)  # a full allowance (REFUSAL_TEXT_BURST)
    suppressed = f.ap.protocol.counters.texts_suppressed
    texts = 0
    for _ in range(100):  # 200 refusals in 0.2 s
        texts += len(f.send(bad)) + len(f.send(bad))
        f.step()
    assert texts <= 20 + 0.2 * 10 + 1 and f.ap.protocol.counters.texts_suppressed - suppressed >= 177
    acks = 0
    for _ in range(50):
        acks += len(f.command(M.MAV_CMD_DO_SET_MODE, math.nan, 0, 0)[0])
        f.step()
    assert acks == 50  # every command is answered, even when its STATUSTEXT is not
    f.run(1.0)


def test_malformed_and_unsafe_commands_are_refused_with_the_right_result_and_reason(hovering, vehicle):
    f = hovering
    f.set_param("GF_MAX_HOR_DIST", 50.0)  # off by default, as on PX4
    cases = [
        ((M.MAV_CMD_DO_SET_MODE, math.nan, 4, 6), M.MAV_RESULT_DENIED, "non-finite"),
        ((M.MAV_CMD_DO_SET_MODE, 129, 99, 0), M.MAV_RESULT_DENIED, "unknown PX4 mode"),
        ((M.MAV_CMD_DO_SET_MODE, 0, 4, 6), M.MAV_RESULT_UNSUPPORTED, "only custom"),
        ((M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, math.inf), M.MAV_RESULT_DENIED, "infinite parameter"),
        ((M.MAV_CMD_DO_REPOSITION, -1, 0, 0, math.nan, 47.397742 + 0.01, 8.545594, math.nan), M.MAV_RESULT_DENIED,
         "outside the geofence"),
        ((M.MAV_CMD_DO_REPOSITION, -1, 0, 0, math.nan, 95.0, 8.5, math.nan), M.MAV_RESULT_DENIED, "out of range"),
        ((M.MAV_CMD_DO_CHANGE_SPEED, 1, 1e9, -1), M.MAV_RESULT_DENIED, "outside"),
        ((M.MAV_CMD_COMPONENT_ARM_DISARM, 0), M.MAV_RESULT_DENIED, "flying"),
        ((M.MAV_CMD_COMPONENT_ARM_DISARM, 0.5), M.MAV_RESULT_DENIED, "param1 must be 0 or 1"),
    ]  # fmt: skip
    f.run(2.0)  # a fresh allowance of refusal texts
    for params, result, words in cases:
        f.step()
        acks, texts = f.command(*params)
        assert len(acks) == 1 and acks[0].result == result, (params, acks, texts)
        assert any(words in t for t in texts), (params, texts)
    acks, _ = f.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert acks[0].result == M.MAV_RESULT_ACCEPTED  # arm when armed: accepted (idempotent)
    far = M.MAVLink_set_position_target_local_ned_message(0, *VEHICLE, M.MAV_FRAME_LOCAL_NED, 0b110111111000,
                                                          500.0, 0, -2, 0, 0, 0, 0, 0, 0, 0, 0)  # fmt: skip
    deep = M.MAVLink_set_position_target_local_ned_message(0, *VEHICLE, M.MAV_FRAME_LOCAL_NED, 0b110111111000,
                                                           0.0, 0, 1e6, 0, 0, 0, 0, 0, 0, 0, 0)  # fmt: skip
    f.run(2.0)  # a fresh allowance of refusal texts
    assert any("outside the geofence" in t for t in texts_of(f.send(far)))
    assert any("out of range" in t for t in texts_of(f.send(deep)))
    assert f.ap.modes.mode == Mode.LOITER
    ground = Flight(vehicle, AutopilotOptions(position_sensor=False))
    acks, texts = ground.command(M.MAV_CMD_DO_SET_MODE, 129, 3, 0)  # POSCTL without a position sensor
    assert acks[0].result == M.MAV_RESULT_DENIED and any("position sensor" in t for t in texts)


# ---------------------------------------------------------------------- fuzzing
_CORPUS = HostileTraffic(np.random.default_rng(0)).valid_frames()
_FUZZ_GCS = ground_mav()


def _commands_for_us(data: bytes) -> list:
    """The commands a fresh decoder finds in ``data`` that the vehicle must answer (for it, not its own echo)."""
    return [m for m in Codec(255, 190).decode(data) if m.get_type() in ("COMMAND_LONG", "COMMAND_INT")
            and m.target_system in (0, 1) and m.target_component in (0, 1)
            and (m.get_srcSystem(), m.get_srcComponent()) != VEHICLE]  # fmt: skip


def _mutate(frame: bytes, ops, splice: bytes) -> bytes:
    buf = bytearray(frame)
    for op, pos, value in ops:
        if not buf:
            break
        i = pos % len(buf)
        if op == "flip":
            buf[i] ^= value or 1
        elif op == "set":
            buf[i] = value
        elif op == "cut":
            del buf[i:]
        elif op == "insert":
            buf[i:i] = bytes([value])
        elif op == "dup":
            buf = buf + buf
        elif op == "splice":
            buf = buf[:i] + bytearray(splice)
    return bytes(buf)


_op = st.tuples(st.sampled_from(["flip", "set", "cut", "insert", "dup", "splice"]), st.integers(0, 400),
                st.integers(0, 255))  # fmt: skip
_field_values = st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -1.0, 1e30, 65535, 2**31 - 1])


def _field_mutant(index: int, field_i: int, value) -> bytes | None:
    """A valid frame (good CRC) of corpus message ``index`` with field ``field_i`` set to ``value``."""
    msg = HostileTraffic(np.random.default_rng(0)).valid_messages()[index]
    names = [n for n in msg.get_fieldnames() if not n.startswith("target")]
    name = names[field_i % len(names)]
    old = getattr(msg, name)
    if isinstance(old, list):
        old = list(old)
        old[0] = value
        value = old
    elif isinstance(old, int) and not isinstance(value, int):
        return None  # an integer field cannot hold NaN
    elif isinstance(old, bytes):
        return None
    setattr(msg, name, value)
    try:
        _FUZZ_GCS.send(msg)
    except Exception:  # noqa: BLE001 - struct cannot pack the value into this field: not a frame
        return None
    return _FUZZ_GCS.file.frames.pop()


@pytest.fixture(scope="module")
def fuzz_target(vehicle) -> Flight:
    f = Flight(vehicle, AutopilotOptions(position_sensor=True))
    f.take_off()
    return f


@settings(max_examples=500, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    picks=st.lists(st.tuples(st.integers(0, len(_CORPUS) - 1), st.lists(_op, max_size=4)), min_size=1, max_size=5),
    field=st.tuples(st.integers(0, len(_CORPUS) - 1), st.integers(0, 20), _field_values),
    steps=st.integers(0, 25),
)
def test_fuzz_mutated_valid_traffic_never_breaks_the_core(fuzz_target, picks, field, steps):
    f = fuzz_target
    ap = f.ap
    datagrams = [_mutate(_CORPUS[i], ops, _CORPUS[(i + 1) % len(_CORPUS)]) for i, ops in picks]
    mutant = _field_mutant(*field)
    if mutant is not None:
        datagrams.append(mutant)
    f.step()  # a new control period: fewer datagrams than RX_ALWAYS, so none is cut by the receive budget
    for data in datagrams:
        commands = _commands_for_us(data)
        errors_before = ap.protocol.counters.handler_errors + ap.protocol.commands.counters.handler_errors
        replies = f.decode(ap.receive(data))  # must not raise
        acks = [m for m in replies if m.get_type() == "COMMAND_ACK"]
        assert len(acks) == len(commands), (data.hex(), commands, replies)  # exactly one ACK per command
        assert ap.protocol.counters.handler_errors + ap.protocol.commands.counters.handler_errors == errors_before
    f.step(steps)
    assert np.all(np.isfinite(ap.rotor_cmd_rad_s)) and np.all(np.isfinite(ap.onboard.estimator.estimate.x))
