"""Command dispatch: one ACK per command, refusals announced, handler errors contained."""

from __future__ import annotations

import math

import pytest

from autopilot.wire._dialect import mavlink
from autopilot.mavlink.commands import Command, CommandDispatcher, CommandResult

from .conftest import GCS, types

M = mavlink
ARM = M.MAV_CMD_COMPONENT_ARM_DISARM
TAKEOFF = M.MAV_CMD_NAV_TAKEOFF


def long_msg(command, *params, target=(1, 1), confirmation=0):
    p = list(params) + [0.0] * (7 - len(params))
    return M.MAVLink_command_long_message(target[0], target[1], command, confirmation, *p)


def int_msg(command, frame, x, y, z, *params, target=(1, 1)):
    p = list(params) + [0.0] * (4 - len(params))
    return M.MAVLink_command_int_message(target[0], target[1], frame, command, 0, 0, *p, x, y, z)


@pytest.fixture
def dispatcher():
    d = CommandDispatcher(1, 1)
    d.register(ARM, lambda cmd, now_s: CommandResult.accepted())
    return d


def test_accepted_command_gets_exactly_one_ack_to_the_sender(wire, dispatcher):
    (ack,) = wire.exchange(dispatcher.handle, long_msg(ARM, 1))
    assert ack.get_type() == "COMMAND_ACK"
    assert (ack.command, ack.result) == (ARM, M.MAV_RESULT_ACCEPTED)
    assert (ack.target_system, ack.target_component) == GCS
    assert dispatcher.counters.received == dispatcher.counters.accepted == 1


def test_unknown_command_is_unsupported_with_statustext(wire, dispatcher):
    out = wire.exchange(dispatcher.handle, long_msg(M.MAV_CMD_DO_SET_SERVO, 1, 1500))
    assert types(out) == ["COMMAND_ACK", "STATUSTEXT"]
    assert out[0].result == M.MAV_RESULT_UNSUPPORTED
    assert "DO_SET_SERVO" in out[1].text and out[1].severity == M.MAV_SEVERITY_WARNING
    assert dispatcher.counters.unsupported == dispatcher.counters.refused == 1


def test_unknown_command_quietly_when_not_announced(wire):
    d = CommandDispatcher(1, 1, announce_unsupported=False)
    out = wire.exchange(d.handle, long_msg(M.MAV_CMD_DO_SET_SERVO))
    assert types(out) == ["COMMAND_ACK"] and out[0].result == M.MAV_RESULT_UNSUPPORTED


@pytest.mark.parametrize(
    "result, severity",
    [
        (CommandResult.denied("not landed"), M.MAV_SEVERITY_WARNING),
        (CommandResult.temporarily_rejected("estimator not ready"), M.MAV_SEVERITY_WARNING),
        (CommandResult.failed("motor test failed"), M.MAV_SEVERITY_ERROR),
        (CommandResult.unsupported("param2 must be 0"), M.MAV_SEVERITY_WARNING),
    ],
)
def test_refusal_is_announced_with_reason(wire, dispatcher, result, severity):
    dispatcher.register(ARM, lambda cmd, now_s: result, replace=True)
    out = wire.exchange(dispatcher.handle, long_msg(ARM, 1))
    assert types(out) == ["COMMAND_ACK", "STATUSTEXT"]
    assert out[0].result == result.result
    assert out[1].text == f"COMPONENT_ARM_DISARM: {result.reason}" and out[1].severity == severity


def test_handler_exception_is_failed_counted_and_not_propagated(wire, dispatcher):
    def broken(cmd, now_s):
        raise ZeroDivisionError("division by zero")

    dispatcher.register(TAKEOFF, broken)
    out = wire.exchange(dispatcher.handle, long_msg(TAKEOFF))
    assert types(out) == ["COMMAND_ACK", "STATUSTEXT"]
    assert out[0].result == M.MAV_RESULT_FAILED and "ZeroDivisionError" in out[1].text
    assert dispatcher.counters.handler_errors == 1


def test_handler_returning_garbage_is_failed(wire, dispatcher):
    dispatcher.register(TAKEOFF, lambda cmd, now_s: True)
    out = wire.exchange(dispatcher.handle, long_msg(TAKEOFF))
    assert out[0].result == M.MAV_RESULT_FAILED and dispatcher.counters.handler_errors == 1


def test_commands_for_other_systems_are_ignored_broadcast_accepted(wire, dispatcher):
    assert dispatcher.handle(wire.up(long_msg(ARM, 1, target=(2, 1))), 0.0) == []
    assert dispatcher.handle(wire.up(long_msg(ARM, 1, target=(1, 2))), 0.0) == []
    assert dispatcher.counters.ignored == 2 and dispatcher.counters.received == 0
    assert types(wire.exchange(dispatcher.handle, long_msg(ARM, 1, target=(0, 0)))) == ["COMMAND_ACK"]
    assert dispatcher.handle(wire.up(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)), 0.0) == []


def test_resent_command_is_executed_and_answered_again(wire, dispatcher):
    calls = []
    dispatcher.register(
        ARM, lambda cmd, now_s: calls.append(cmd.confirmation) or CommandResult.accepted(), replace=True
    )
    first = wire.exchange(dispatcher.handle, long_msg(ARM, 1), 1.0)
    again = wire.exchange(dispatcher.handle, long_msg(ARM, 1, confirmation=1), 1.5)
    assert types(first) == types(again) == ["COMMAND_ACK"]
    assert calls == [0, 1]


def test_command_long_and_command_int_normalise_to_command(wire, dispatcher):
    seen: list[Command] = []
    dispatcher.register(TAKEOFF, lambda cmd, now_s: seen.append(cmd) or CommandResult.accepted())
    wire.exchange(dispatcher.handle, long_msg(TAKEOFF, math.nan, 0, 0, math.nan, 47.5, 8.5, 12.0))
    wire.exchange(dispatcher.handle, int_msg(TAKEOFF, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 475000000, 85000000, 12.0))
    via_long, via_int = seen
    assert not via_long.is_int and via_long.frame is None and via_long.x is None
    assert math.isnan(via_long.param1) and via_long.param5 == 47.5 and via_long.param7 == 12.0
    assert via_int.is_int and via_int.frame == M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    assert (via_int.x, via_int.y) == (475000000, 85000000) and via_int.param5 == 475000000.0
    assert via_int.params[6] == 12.0
    assert (via_long.source_system, via_long.source_component) == GCS
    assert via_long.name == "NAV_TAKEOFF"


def test_in_progress_then_final_ack(wire, dispatcher):
    pending: list[Command] = []
    dispatcher.register(TAKEOFF, lambda cmd, now_s: pending.append(cmd) or CommandResult.in_progress())
    (ack,) = wire.exchange(dispatcher.handle, long_msg(TAKEOFF))
    assert ack.result == M.MAV_RESULT_IN_PROGRESS and ack.progress == 255
    (ack,) = wire.down(dispatcher.ack(pending[0], CommandResult.in_progress(50)))
    assert ack.progress == 50
    (final,) = wire.down(dispatcher.ack(pending[0], CommandResult.accepted()))
    assert final.result == M.MAV_RESULT_ACCEPTED and (final.target_system, final.target_component) == GCS
    assert dispatcher.counters.in_progress == 2 and dispatcher.counters.accepted == 1


def test_followups_come_after_the_ack(wire, dispatcher):
    version = M.MAVLink_autopilot_version_message(0, 0, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0)
    dispatcher.register(M.MAV_CMD_REQUEST_MESSAGE, lambda cmd, now_s: CommandResult.accepted(followups=[version]))
    out = wire.exchange(dispatcher.handle, long_msg(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION))
    assert types(out) == ["COMMAND_ACK", "AUTOPILOT_VERSION"]


def test_result_param2_and_progress_on_refusal(wire, dispatcher):
    dispatcher.register(
        ARM, lambda c, t: CommandResult(M.MAV_RESULT_DENIED, "no", progress=7, result_param2=-3), replace=True
    )
    ack = wire.exchange(dispatcher.handle, long_msg(ARM, 1))[0]
    assert (ack.progress, ack.result_param2) == (7, -3)


def test_register_twice_needs_replace(dispatcher):
    with pytest.raises(ValueError):
        dispatcher.register(ARM, lambda c, t: CommandResult.accepted())
    dispatcher.unregister(ARM)
    assert ARM not in dispatcher.registered


def test_long_reason_is_chunked_into_several_statustexts(wire, dispatcher):
    reason = "pre-arm check failed: " + "x" * 80
    dispatcher.register(ARM, lambda c, t: CommandResult.denied(reason), replace=True)
    out = wire.exchange(dispatcher.handle, long_msg(ARM, 1))
    assert types(out) == ["COMMAND_ACK", "STATUSTEXT", "STATUSTEXT", "STATUSTEXT"]
    assert len({m.id for m in out[1:]}) == 1 and out[1].id != 0
