"""Stream timing on a drift-free grid; MESSAGE_INTERVAL semantics and handlers."""

from __future__ import annotations

import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from autopilot.wire._dialect import mavlink
from autopilot.mavlink.commands import CommandDispatcher
from autopilot.mavlink.streams import StreamScheduler

from .conftest import types

M = mavlink
HB = M.MAVLINK_MSG_ID_HEARTBEAT
ATT = M.MAVLINK_MSG_ID_ATTITUDE
POS = M.MAVLINK_MSG_ID_LOCAL_POSITION_NED
VERSION = M.MAVLINK_MSG_ID_AUTOPILOT_VERSION


def scheduler(**kw):
    return StreamScheduler({HB: 1.0, ATT: 50.0, POS: 10.0, VERSION: 0.0}, **kw)


def run(s: StreamScheduler, times) -> dict[int, list[float]]:
    emitted: dict[int, list[float]] = {}
    for t in times:
        for msg_id in s.due(t):
            emitted.setdefault(msg_id, []).append(t)
    return emitted


def test_rates_without_drift_under_loop_jitter():
    rng = random.Random(1)
    times, t = [], 0.0
    while t < 20.0:
        times.append(t)
        t += rng.uniform(0.001, 0.004)  # a jittery ~400 Hz loop
    out = run(scheduler(), times)
    assert len(out[HB]) == 20
    assert len(out[POS]) == 200
    assert 995 <= len(out[ATT]) <= 1000
    # emissions stay on the grid: the k-th heartbeat is within one loop step of k seconds
    assert all(abs(ts - k) < 0.005 for k, ts in enumerate(out[HB]))
    assert VERSION not in out


def test_missed_slots_are_skipped_not_bursted():
    s = scheduler()
    assert HB in s.due(0.0)
    assert HB not in s.due(0.5)
    # the loop stalls for 3.7 s: one heartbeat, then back on the grid at 4.0
    assert s.due(3.7).count(HB) == 1
    assert HB not in s.due(3.9)
    assert HB in s.due(4.0)


def test_set_interval_semantics():
    s = scheduler()
    assert s.get_interval(HB) == 1_000_000
    assert s.set_interval(HB, 250_000) and s.get_interval(HB) == 250_000
    assert s.set_interval(HB, -1) and s.get_interval(HB) == -1
    assert HB not in run(s, [0.0, 1.0, 2.0])
    assert s.set_interval(HB, 0) and s.get_interval(HB) == 1_000_000  # back to default
    assert s.get_interval(VERSION) == -1  # available, off by default
    assert s.set_interval(VERSION, 0) and s.get_interval(VERSION) == -1  # its default is off
    assert not s.set_interval(12345, 100_000) and s.get_interval(12345) == 0  # not available
    assert not s.set_interval(HB, -7)


def test_new_interval_starts_a_new_grid_at_the_next_call():
    s = scheduler()
    run(s, [0.0, 0.3])
    s.set_interval(HB, 200_000)
    assert HB in s.due(0.31)
    assert HB not in s.due(0.5)
    assert HB in s.due(0.51)


def test_max_rate_clamps_requests():
    s = scheduler(max_rate_hz=20.0)
    assert s.get_interval(ATT) == 50_000  # the 50 Hz default clamped too
    s.set_interval(POS, 1_000)
    assert s.get_interval(POS) == 50_000


def test_request_once_and_reset():
    s = scheduler()
    s.due(0.0)
    assert s.request_once(VERSION)
    assert s.request_once(HB)  # due anyway at 1.0: appears once
    assert s.due(1.0).count(HB) == 1
    assert VERSION not in s.due(1.001)
    assert not s.request_once(999)
    s.set_interval(HB, -1)
    s.reset()
    assert s.get_interval(HB) == 1_000_000


def test_bad_defaults_are_refused():
    with pytest.raises(ValueError):
        StreamScheduler({HB: -1.0})
    with pytest.raises(ValueError):
        StreamScheduler({HB: 1.0}, max_rate_hz=0)


@settings(max_examples=100, deadline=None)
@given(
    st.integers(1_000, 2_000_000),
    st.lists(st.integers(0, 3_000_000), min_size=1, max_size=200),
)
def test_grid_property_one_emission_per_slot_none_missed_none_early(interval_us, steps_us):
    s = StreamScheduler({HB: 1.0})
    s.set_interval(HB, interval_us)
    t_us, times = 0, []
    for step in steps_us:
        t_us += step
        times.append(t_us)
    emitted = [t for t in times if HB in s.due(t / 1e6)]
    assert emitted and emitted[0] == times[0]
    anchor = times[0]
    slots = [(t - anchor) // interval_us for t in emitted]
    assert slots == sorted(set(slots))  # at most one per grid slot, in order
    # never early: each emission is at or after its slot on the grid (no drift, so a late
    # emission may be followed by a punctual one less than an interval later)
    assert all(t >= anchor + k * interval_us for t, k in zip(emitted, slots, strict=True))
    # and none missed: every slot that a call landed in produced an emission
    assert set(slots) == {(t - anchor) // interval_us for t in times}


# ------------------------------------------------------------ command handlers
@pytest.fixture
def dispatcher_and_scheduler():
    s = scheduler()
    d = CommandDispatcher(1, 1)
    d.register(M.MAV_CMD_SET_MESSAGE_INTERVAL, s.handle_set_message_interval)
    d.register(M.MAV_CMD_GET_MESSAGE_INTERVAL, s.handle_get_message_interval)
    d.register(M.MAV_CMD_REQUEST_MESSAGE, s.handle_request_message)
    return d, s


def cmd(command, *params):
    p = list(params) + [0.0] * (7 - len(params))
    return M.MAVLink_command_long_message(1, 1, command, 0, *p)


def test_set_message_interval_command(wire, dispatcher_and_scheduler):
    d, s = dispatcher_and_scheduler
    (ack,) = wire.exchange(d.handle, cmd(M.MAV_CMD_SET_MESSAGE_INTERVAL, POS, 50_000))
    assert ack.result == M.MAV_RESULT_ACCEPTED and s.get_interval(POS) == 50_000
    (ack,) = wire.exchange(d.handle, cmd(M.MAV_CMD_SET_MESSAGE_INTERVAL, POS, -1))
    assert s.get_interval(POS) == -1
    out = wire.exchange(d.handle, cmd(M.MAV_CMD_SET_MESSAGE_INTERVAL, 4242, 50_000))
    assert out[0].result == M.MAV_RESULT_DENIED and types(out) == ["COMMAND_ACK", "STATUSTEXT"]
    out = wire.exchange(d.handle, cmd(M.MAV_CMD_SET_MESSAGE_INTERVAL, POS, 0.5))
    assert out[0].result == M.MAV_RESULT_DENIED


def test_get_message_interval_and_request_message_interval(wire, dispatcher_and_scheduler):
    d, s = dispatcher_and_scheduler
    ack, interval = wire.exchange(d.handle, cmd(M.MAV_CMD_GET_MESSAGE_INTERVAL, ATT))
    assert ack.result == M.MAV_RESULT_ACCEPTED
    assert (interval.message_id, interval.interval_us) == (ATT, 20_000)
    ack, interval = wire.exchange(d.handle, cmd(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_MESSAGE_INTERVAL, 4242))
    assert (interval.message_id, interval.interval_us) == (4242, 0)  # not available


def test_request_message_queues_a_one_shot(wire, dispatcher_and_scheduler):
    d, s = dispatcher_and_scheduler
    s.due(0.0)
    (ack,) = wire.exchange(d.handle, cmd(M.MAV_CMD_REQUEST_MESSAGE, VERSION))
    assert ack.result == M.MAV_RESULT_ACCEPTED
    assert VERSION in s.due(0.001)
    # probing for a message we cannot send: refused without a STATUSTEXT
    out = wire.exchange(d.handle, cmd(M.MAV_CMD_REQUEST_MESSAGE, 395))  # COMPONENT_INFORMATION, probed by QGC
    assert types(out) == ["COMMAND_ACK"] and out[0].result == M.MAV_RESULT_DENIED
