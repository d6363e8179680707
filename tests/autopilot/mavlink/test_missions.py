"""Mission protocol server: upload, download, retries, validation, current item."""

from __future__ import annotations

import math

import pytest

from autopilot.wire._dialect import mavlink
from autopilot.mavlink.commands import Command, CommandDispatcher
from autopilot.mavlink.missions import MissionItem, MissionServer, basic_item_validator, land_start_seq
from autopilot.mavlink.util import join_statustext

from .conftest import GCS, Wire, types

M = mavlink
REL_ALT_INT = M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT


def item(seq, command=M.MAV_CMD_NAV_WAYPOINT, frame=REL_ALT_INT, **kw) -> MissionItem:
    base = dict(x=473977420 + seq, y=85455940, z=10.0 + seq)
    base.update(kw)
    return MissionItem(seq=seq, frame=frame, command=command, **base)


def plan(n=4) -> list[MissionItem]:
    items = [item(0, M.MAV_CMD_NAV_TAKEOFF, param1=math.nan, param4=math.nan)]
    items += [item(i) for i in range(1, n - 1)]
    items += [item(n - 1, M.MAV_CMD_NAV_LAND, param4=math.nan)]
    return items


def as_msg(it: MissionItem, target=(1, 1)):
    return it.to_message(*target)


def count_msg(n, mission_type=M.MAV_MISSION_TYPE_MISSION, target=(1, 1)):
    return M.MAVLink_mission_count_message(target[0], target[1], n, mission_type)


@pytest.fixture
def new_missions():
    return []


@pytest.fixture
def server(new_missions):
    return MissionServer(1, 1, item_validator=basic_item_validator, on_new_mission=new_missions.append)


def upload(wire: Wire, server: MissionServer, items, now_s=0.0):
    """A well-behaved client: answer every request; return the final ACK."""
    out = wire.exchange(server.handle, count_msg(len(items)), now_s)
    while out and out[0].get_type() == "MISSION_REQUEST_INT":
        (req,) = out
        assert (req.target_system, req.target_component) == GCS
        out = wire.exchange(server.handle, as_msg(items[req.seq]), now_s)
    (ack,) = [m for m in out if m.get_type() == "MISSION_ACK"]
    return ack


# ==================================================================== upload
def test_upload_happy_path(wire, server, new_missions):
    items = plan(5)
    ack = upload(wire, server, items)
    assert ack.type == M.MAV_MISSION_ACCEPTED and ack.mission_type == M.MAV_MISSION_TYPE_MISSION
    assert (ack.target_system, ack.target_component) == GCS
    assert server.mission == tuple(items)  # NaN params kept, NaN == NaN for items
    assert math.isnan(server.mission[0].param1)
    assert new_missions == [tuple(items)]
    assert server.counters.uploads_completed == 1 and not server.uploading


def test_old_mission_stays_active_until_the_new_one_is_complete(wire, server):
    old = plan(3)
    upload(wire, server, old)
    (req,) = wire.exchange(server.handle, count_msg(4))
    assert req.seq == 0 and server.uploading
    wire.exchange(server.handle, as_msg(item(0, M.MAV_CMD_NAV_TAKEOFF)))
    assert server.mission == tuple(old)


def test_legacy_mission_item_float_coordinates_are_scaled(wire, server):
    (req,) = wire.exchange(server.handle, count_msg(2))
    legacy = M.MAVLink_mission_item_message(
        1,
        1,
        0,
        M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        M.MAV_CMD_NAV_TAKEOFF,
        0,
        1,
        0,
        0,
        0,
        math.nan,
        47.397742,
        8.545594,
        10.0,
        0,
    )
    (req,) = wire.exchange(server.handle, legacy)
    local = M.MAVLink_mission_item_message(
        1, 1, 1, M.MAV_FRAME_LOCAL_NED, M.MAV_CMD_NAV_LAND, 0, 1, 0, 0, 0, 0, 5.0, -2.5, 0.0, 0
    )
    (ack,) = wire.exchange(server.handle, local)
    assert ack.type == M.MAV_MISSION_ACCEPTED
    takeoff, land = server.mission
    # float32 degrees resolve ~4e-6 deg at 47 deg: the reason MISSION_ITEM is deprecated
    assert abs(takeoff.x - 473977420) <= 40 and abs(takeoff.y - 85455940) <= 10
    assert takeoff.coordinates()[0] == pytest.approx(47.397742, abs=5e-6)
    assert (land.x, land.y) == (50000, -25000)  # local metres * 1e4
    assert land.coordinates()[:2] == (5.0, -2.5)


def test_legacy_mission_item_with_nan_position_is_refused(wire, server):
    wire.exchange(server.handle, count_msg(1))
    bad = M.MAVLink_mission_item_message(
        1, 1, 0, M.MAV_FRAME_LOCAL_NED, M.MAV_CMD_NAV_LAND, 0, 1, 0, 0, 0, 0, math.nan, 0, 0, 0
    )
    out = wire.exchange(server.handle, bad)
    assert types(out)[0] == "MISSION_ACK" and out[0].type == M.MAV_MISSION_INVALID_PARAM5_X


def test_lost_request_is_sent_again_after_the_item_timeout(wire, server):
    (req,) = wire.exchange(server.handle, count_msg(2), 10.0)
    assert server.tick(10.2) == []  # within 250 ms: wait
    (again,) = wire.down(server.tick(10.25))
    assert again.get_type() == "MISSION_REQUEST_INT" and again.seq == 0
    (req,) = wire.exchange(server.handle, as_msg(item(0)), 10.3)
    assert req.seq == 1
    assert server.tick(10.5) == []  # the timer restarted with the new request
    (again,) = wire.down(server.tick(10.56))
    assert again.seq == 1
    (ack,) = wire.exchange(server.handle, as_msg(item(1)), 10.6)
    assert ack.type == M.MAV_MISSION_ACCEPTED
    assert server.counters.retries == 2


def test_upload_gives_up_after_max_retries_and_keeps_old_mission(wire, server):
    old = plan(3)
    upload(wire, server, old)
    wire.exchange(server.handle, count_msg(3), 0.0)
    t = 0.0
    resent = 0
    for _ in range(server.max_retries):
        t += server.item_timeout_s
        out = wire.down(server.tick(t))
        assert types(out) == ["MISSION_REQUEST_INT"]
        resent += 1
    t += server.item_timeout_s
    out = wire.down(server.tick(t))
    assert types(out)[0] == "MISSION_ACK" and out[0].type == M.MAV_MISSION_OPERATION_CANCELLED
    assert "STATUSTEXT" in types(out)
    assert resent == server.max_retries == 20 and not server.uploading
    assert t == pytest.approx(5.25)  # 5 s of silence after the last request, as on PX4
    assert server.mission == tuple(old)
    assert server.tick(t + 10) == []


def test_duplicated_items_are_dropped(wire, server):
    items = plan(3)
    wire.exchange(server.handle, count_msg(3))
    (req,) = wire.exchange(server.handle, as_msg(items[0]))
    assert req.seq == 1
    assert wire.exchange(server.handle, as_msg(items[0])) == []  # repeat of the item just taken
    (req,) = wire.exchange(server.handle, as_msg(items[1]))
    assert req.seq == 2
    (ack,) = wire.exchange(server.handle, as_msg(items[2]))
    assert ack.type == M.MAV_MISSION_ACCEPTED and server.mission == tuple(items)
    assert server.counters.out_of_sequence == 1


def test_out_of_sequence_item_re_requests_the_expected_one(wire, server):
    items = plan(4)
    wire.exchange(server.handle, count_msg(4))
    (req,) = wire.exchange(server.handle, as_msg(items[0]))
    (req,) = wire.exchange(server.handle, as_msg(items[3]))  # jumped ahead
    assert req.get_type() == "MISSION_REQUEST_INT" and req.seq == 1
    assert server.counters.out_of_sequence == 1


def test_client_resending_mission_count_restarts_the_upload(wire, server):
    items = plan(3)
    (req,) = wire.exchange(server.handle, count_msg(3))
    assert req.seq == 0
    (req,) = wire.exchange(server.handle, count_msg(3))  # our request was lost, client re-sent COUNT
    assert req.seq == 0
    (req,) = wire.exchange(server.handle, as_msg(items[0]))
    assert req.seq == 1
    # starting over in the middle: restart from 0 with the new count
    (req,) = wire.exchange(server.handle, count_msg(2))
    assert req.seq == 0
    assert upload(wire, server, items[:1] + [items[2].replace(seq=1)]).type == M.MAV_MISSION_ACCEPTED
    assert len(server.mission) == 2


def test_another_client_cannot_interrupt_an_upload(server):
    a, b = Wire(gcs=(255, 190)), Wire(gcs=(254, 1))
    a.exchange(server.handle, count_msg(3))
    (ack,) = [m for m in b.exchange(server.handle, count_msg(1)) if m.get_type() == "MISSION_ACK"]
    assert ack.type == M.MAV_MISSION_DENIED and (ack.target_system, ack.target_component) == (254, 1)
    (ack,) = b.exchange(server.handle, as_msg(item(0)))
    assert ack.type == M.MAV_MISSION_DENIED
    assert server.uploading  # a's upload goes on
    (req,) = a.exchange(server.handle, as_msg(item(0, M.MAV_CMD_NAV_TAKEOFF)))
    assert req.seq == 1


def test_lost_final_ack_is_repeated_when_the_last_item_comes_again(wire, server):
    items = plan(3)
    upload(wire, server, items)
    (ack,) = wire.exchange(server.handle, as_msg(items[2]))
    assert ack.type == M.MAV_MISSION_ACCEPTED
    (ack,) = wire.exchange(server.handle, as_msg(items[0]))  # a stray item: no transfer
    assert ack.type == M.MAV_MISSION_ERROR


def test_validator_error_ends_upload_with_that_result(wire, server, new_missions):
    old = plan(3)
    upload(wire, server, old)
    wire.exchange(server.handle, count_msg(2))
    wire.exchange(server.handle, as_msg(item(0, M.MAV_CMD_NAV_TAKEOFF)))
    bad = item(1, M.MAV_CMD_DO_GRIPPER, frame=M.MAV_FRAME_MISSION)  # no gripper fitted
    out = wire.exchange(server.handle, as_msg(bad))
    assert types(out) == ["MISSION_ACK", "STATUSTEXT"]
    assert out[0].type == M.MAV_MISSION_UNSUPPORTED
    assert "DO_GRIPPER" in join_statustext(out[1:])
    assert server.mission == tuple(old) and len(new_missions) == 1
    assert server.counters.uploads_failed == 1


def test_mission_validator_runs_on_the_complete_mission(wire, new_missions):
    def first_must_take_off(items):
        if items[0].command != M.MAV_CMD_NAV_TAKEOFF:
            return M.MAV_MISSION_INVALID, "first item must be a takeoff"
        return M.MAV_MISSION_ACCEPTED

    server = MissionServer(1, 1, mission_validator=first_must_take_off, on_new_mission=new_missions.append)
    ack = upload(wire, server, [item(0), item(1)])
    assert ack.type == M.MAV_MISSION_INVALID and server.mission == ()
    assert upload(wire, server, plan(3)).type == M.MAV_MISSION_ACCEPTED


def test_raising_validator_refuses_with_error(wire):
    def broken(it):
        raise KeyError("oops")

    server = MissionServer(1, 1, item_validator=broken)
    assert upload(wire, server, plan(2)).type == M.MAV_MISSION_ERROR


def test_too_many_items_is_no_space(wire):
    server = MissionServer(1, 1, max_items=3)
    out = wire.exchange(server.handle, count_msg(4))
    assert out[0].type == M.MAV_MISSION_NO_SPACE


def test_count_zero_clears_the_mission(wire, server, new_missions):
    upload(wire, server, plan(3))
    (ack,) = wire.exchange(server.handle, count_msg(0))
    assert ack.type == M.MAV_MISSION_ACCEPTED and server.mission == ()
    assert new_missions[-1] == ()


def test_client_cancel_ack_ends_upload(wire, server):
    wire.exchange(server.handle, count_msg(3))
    cancel = M.MAVLink_mission_ack_message(1, 1, M.MAV_MISSION_OPERATION_CANCELLED, 0)
    assert wire.exchange(server.handle, cancel) == []
    assert not server.uploading


def test_client_without_request_int_support_gets_legacy_requests(wire, server):
    wire.exchange(server.handle, count_msg(2))
    unsupported = M.MAVLink_mission_ack_message(1, 1, M.MAV_MISSION_UNSUPPORTED, 0)
    (req,) = wire.exchange(server.handle, unsupported)
    assert req.get_type() == "MISSION_REQUEST" and req.seq == 0


# ==================================================================== download
def test_download_serves_count_then_items_and_ends_on_ack(wire, server):
    items = plan(4)
    upload(wire, server, items)
    server.set_current(2)
    (count,) = wire.exchange(server.handle, M.MAVLink_mission_request_list_message(1, 1, 0))
    assert count.get_type() == "MISSION_COUNT" and count.count == 4
    assert (count.target_system, count.target_component) == GCS
    got = []
    for seq in (0, 2, 1, 3):  # any order (MAVProxy asks for several at once)
        (it,) = wire.exchange(server.handle, M.MAVLink_mission_request_int_message(1, 1, seq, 0))
        assert it.get_type() == "MISSION_ITEM_INT" and it.seq == seq
        got.append(it)
    assert [g.current for g in got] == [0, 1, 0, 0]
    back = sorted((MissionItem.from_message(g).replace(current=0) for g in got), key=lambda i: i.seq)
    assert back == items
    assert wire.exchange(server.handle, M.MAVLink_mission_ack_message(1, 1, 0, 0)) == []
    assert server.counters.items_sent == 4


def test_download_answers_legacy_mission_request_with_item_int(wire, server):
    upload(wire, server, plan(2))
    wire.exchange(server.handle, M.MAVLink_mission_request_list_message(1, 1, 0))
    (it,) = wire.exchange(server.handle, M.MAVLink_mission_request_message(1, 1, 1, 0))
    assert it.get_type() == "MISSION_ITEM_INT" and it.seq == 1


def test_download_request_out_of_range_is_invalid_sequence(wire, server):
    upload(wire, server, plan(2))
    wire.exchange(server.handle, M.MAVLink_mission_request_list_message(1, 1, 0))
    (ack,) = wire.exchange(server.handle, M.MAVLink_mission_request_int_message(1, 1, 5, 0))
    assert ack.get_type() == "MISSION_ACK" and ack.type == M.MAV_MISSION_INVALID_SEQUENCE


def test_download_snapshot_survives_an_upload_by_another_client(server):
    a, b = Wire(gcs=(255, 190)), Wire(gcs=(254, 1))
    old = plan(3)
    upload(a, server, old)
    (count,) = b.exchange(server.handle, M.MAVLink_mission_request_list_message(1, 1, 0), 0.0)
    new = plan(5)
    upload(a, server, new, now_s=0.5)
    (it,) = b.exchange(server.handle, M.MAVLink_mission_request_int_message(1, 1, 2, 0), 1.0)
    assert MissionItem.from_message(it) == old[2]
    server.tick(1.0 + server.protocol_timeout_s)  # session expires
    (it,) = b.exchange(server.handle, M.MAVLink_mission_request_int_message(1, 1, 2, 0), 7.0)
    assert MissionItem.from_message(it) == new[2]


def test_empty_mission_download(wire, server):
    (count,) = wire.exchange(server.handle, M.MAVLink_mission_request_list_message(1, 1, 0))
    assert count.count == 0


# ==================================================================== mission types
@pytest.mark.parametrize("mission_type", [M.MAV_MISSION_TYPE_FENCE, M.MAV_MISSION_TYPE_RALLY])
def test_fence_and_rally_are_empty_and_cannot_be_uploaded(wire, server, mission_type):
    (count,) = wire.exchange(server.handle, M.MAVLink_mission_request_list_message(1, 1, mission_type))
    assert count.count == 0 and count.mission_type == mission_type
    (ack,) = wire.exchange(server.handle, count_msg(0, mission_type))
    assert ack.type == M.MAV_MISSION_ACCEPTED and ack.mission_type == mission_type
    out = wire.exchange(server.handle, count_msg(2, mission_type))
    assert out[0].type == M.MAV_MISSION_UNSUPPORTED and out[0].mission_type == mission_type
    (ack,) = wire.exchange(server.handle, M.MAVLink_mission_clear_all_message(1, 1, mission_type))
    assert ack.type == M.MAV_MISSION_ACCEPTED


def test_clear_all_clears_mission_for_mission_and_all_types(wire, server, new_missions):
    for mission_type in (M.MAV_MISSION_TYPE_MISSION, M.MAV_MISSION_TYPE_ALL):
        upload(wire, server, plan(3))
        (ack,) = wire.exchange(server.handle, M.MAVLink_mission_clear_all_message(1, 1, mission_type))
        assert ack.type == M.MAV_MISSION_ACCEPTED and ack.mission_type == mission_type
        assert server.mission == () and new_missions[-1] == ()


def test_clear_all_during_someone_elses_upload_is_denied(server):
    a, b = Wire(gcs=(255, 190)), Wire(gcs=(254, 1))
    upload(a, server, plan(3))
    a.exchange(server.handle, count_msg(3))
    out = b.exchange(server.handle, M.MAVLink_mission_clear_all_message(1, 1, 0))
    assert out[0].type == M.MAV_MISSION_DENIED and len(server.mission) == 3


# ==================================================================== current item
def test_mission_set_current_broadcasts_mission_current(wire, server):
    upload(wire, server, plan(4))
    (cur,) = wire.exchange(server.handle, M.MAVLink_mission_set_current_message(1, 1, 2))
    assert cur.get_type() == "MISSION_CURRENT" and cur.seq == 2 and cur.total == 4
    assert cur.mission_state == M.MISSION_STATE_NOT_STARTED
    assert server.current_seq == 2
    out = wire.exchange(server.handle, M.MAVLink_mission_set_current_message(1, 1, 9))
    assert types(out) == ["STATUSTEXT"] and server.current_seq == 2


def test_current_flag_of_uploaded_item_sets_current_seq(wire, server):
    items = plan(3)
    items[1] = items[1].replace(current=1)
    upload(wire, server, items)
    assert server.current_seq == 1


def test_autopilot_api_item_reached_and_mission_current(server):
    assert server.mission_current_msg().total == 0xFFFF
    assert server.mission_current_msg().mission_state == M.MISSION_STATE_NO_MISSION
    server.replace_mission(plan(3))
    (reached,) = server.item_reached(1)
    assert reached.get_type() == "MISSION_ITEM_REACHED" and reached.seq == 1
    server.mission_state = M.MISSION_STATE_ACTIVE
    server.mission_mode = 1
    (cur,) = server.set_current(2)
    assert (cur.seq, cur.total, cur.mission_state, cur.mission_mode) == (2, 3, M.MISSION_STATE_ACTIVE, 1)
    with pytest.raises(ValueError):
        server.set_current(3)
    with pytest.raises(ValueError):
        server.item_reached(7)


def test_replace_mission_validates_and_renumbers(server, new_missions):
    server.replace_mission([item(5, M.MAV_CMD_NAV_TAKEOFF), item(9)])
    assert [i.seq for i in server.mission] == [0, 1] and len(new_missions) == 1
    with pytest.raises(ValueError, match="not supported"):
        server.replace_mission([item(0, M.MAV_CMD_DO_SET_SERVO, frame=M.MAV_FRAME_MISSION)])


def test_do_set_mission_current_command_via_dispatcher(wire, server):
    server.replace_mission(plan(4))
    dispatcher = CommandDispatcher(1, 1)
    dispatcher.register(M.MAV_CMD_DO_SET_MISSION_CURRENT, server.handle_set_mission_current)
    cmd = M.MAVLink_command_long_message(1, 1, M.MAV_CMD_DO_SET_MISSION_CURRENT, 0, 3, 0, 0, 0, 0, 0, 0)
    ack, cur = wire.exchange(dispatcher.handle, cmd)
    assert ack.result == M.MAV_RESULT_ACCEPTED and cur.get_type() == "MISSION_CURRENT" and cur.seq == 3
    bad = M.MAVLink_command_long_message(1, 1, M.MAV_CMD_DO_SET_MISSION_CURRENT, 0, 8, 0, 0, 0, 0, 0, 0)
    out = wire.exchange(dispatcher.handle, bad)
    assert out[0].result == M.MAV_RESULT_DENIED and server.current_seq == 3


def test_messages_for_other_targets_are_ignored(wire, server):
    assert server.handle(wire.up(count_msg(2, target=(7, 1))), 0.0) == []
    assert server.handle(wire.up(count_msg(2, target=(1, 99))), 0.0) == []
    assert server.counters.ignored == 2 and not server.uploading
    assert server.handle(wire.up(count_msg(2, target=(0, 0))), 0.0) != []


# ==================================================================== items and validator
def test_mission_item_equality_treats_nan_as_equal():
    a = item(0, param1=math.nan)
    assert a == item(0, param1=math.nan) and hash(a) == hash(item(0, param1=math.nan))
    assert a != item(0, param1=1.0)


@pytest.mark.parametrize(
    "it, expected",
    [
        (item(0, M.MAV_CMD_NAV_TAKEOFF), M.MAV_MISSION_ACCEPTED),
        (item(0, frame=M.MAV_FRAME_LOCAL_NED, x=10000, y=0, z=-5.0), M.MAV_MISSION_ACCEPTED),
        (item(0, frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT), M.MAV_MISSION_ACCEPTED),
        (item(0, M.MAV_CMD_NAV_RETURN_TO_LAUNCH, frame=M.MAV_FRAME_MISSION, x=0, y=0, z=0), M.MAV_MISSION_ACCEPTED),
        (item(0, M.MAV_CMD_DO_CHANGE_SPEED, frame=M.MAV_FRAME_MISSION, param1=1, param2=5.0), M.MAV_MISSION_ACCEPTED),
        (item(0, M.MAV_CMD_DO_CHANGE_SPEED, frame=M.MAV_FRAME_MISSION, param2=-1.0), M.MAV_MISSION_ACCEPTED),
        (item(0, M.MAV_CMD_NAV_LOITER_TIME, param1=5.0), M.MAV_MISSION_ACCEPTED),
        (item(0, M.MAV_CMD_DO_SET_SERVO, frame=M.MAV_FRAME_MISSION), M.MAV_MISSION_UNSUPPORTED),
        # AMSL frames: MAVProxy's / Mission Planner's home row and any item written with absolute altitude
        (item(0, frame=M.MAV_FRAME_GLOBAL, z=488.0), M.MAV_MISSION_ACCEPTED),
        (item(0, frame=M.MAV_FRAME_GLOBAL_INT, z=488.0), M.MAV_MISSION_ACCEPTED),
        (item(0, M.MAV_CMD_NAV_LAND, frame=M.MAV_FRAME_GLOBAL, z=488.0), M.MAV_MISSION_ACCEPTED),
        (item(0, frame=M.MAV_FRAME_GLOBAL, x=910000000), M.MAV_MISSION_INVALID_PARAM5_X),
        (item(0, M.MAV_CMD_DO_LAND_START, frame=M.MAV_FRAME_MISSION, x=0, y=0, z=0), M.MAV_MISSION_ACCEPTED),
        (item(0, M.MAV_CMD_DO_LAND_START, frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT), M.MAV_MISSION_ACCEPTED),
        (item(0, frame=M.MAV_FRAME_BODY_FRD), M.MAV_MISSION_UNSUPPORTED_FRAME),
        (item(0, frame=M.MAV_FRAME_MISSION), M.MAV_MISSION_UNSUPPORTED_FRAME),
        (item(0, x=910000000), M.MAV_MISSION_INVALID_PARAM5_X),
        (item(0, y=-1810000000), M.MAV_MISSION_INVALID_PARAM6_Y),
        (item(0, z=math.nan), M.MAV_MISSION_INVALID_PARAM7),
        (item(0, M.MAV_CMD_NAV_LOITER_TIME, param1=-1.0), M.MAV_MISSION_INVALID_PARAM1),
        (item(0, M.MAV_CMD_DO_CHANGE_SPEED, frame=M.MAV_FRAME_MISSION, param2=0.0), M.MAV_MISSION_INVALID_PARAM2),
    ],
)
def test_basic_item_validator(it, expected):
    result, reason = basic_item_validator(it)
    assert result == expected
    assert bool(reason) == (expected != M.MAV_MISSION_ACCEPTED)


def test_mavproxy_home_row_in_frame_0_is_accepted_and_served_back(wire, server):
    """MAVProxy's ``wp load`` sends the file's home row as item 0 in MAV_FRAME_GLOBAL (was UNSUPPORTED_FRAME)."""
    items = [item(0, frame=M.MAV_FRAME_GLOBAL, z=488.0, current=1), item(1), item(2, M.MAV_CMD_NAV_LAND, z=0.0)]
    ack = upload(wire, server, items)
    assert ack.type == M.MAV_MISSION_ACCEPTED
    assert server.mission == tuple(items)  # stored as sent: `wp list` / `wp save` give the same file back


@pytest.mark.parametrize(
    "commands, expected",
    [
        ([M.MAV_CMD_NAV_WAYPOINT, M.MAV_CMD_DO_LAND_START, M.MAV_CMD_NAV_WAYPOINT, M.MAV_CMD_NAV_LAND], 1),
        ([M.MAV_CMD_NAV_WAYPOINT, M.MAV_CMD_NAV_WAYPOINT, M.MAV_CMD_NAV_LAND], 2),  # no marker: the landing itself
        ([M.MAV_CMD_NAV_LAND, M.MAV_CMD_DO_LAND_START, M.MAV_CMD_NAV_LAND], 1),  # the marker wins
        ([M.MAV_CMD_NAV_WAYPOINT, M.MAV_CMD_NAV_RETURN_TO_LAUNCH], None),
        ([], None),
    ],
)
def test_land_start_seq_as_px4(commands, expected):
    assert land_start_seq([item(i, c) for i, c in enumerate(commands)]) == expected


def test_commands_module_command_is_reexported_for_handlers():
    # handle_set_mission_current takes the dispatcher's Command
    assert Command(M.MAV_CMD_DO_SET_MISSION_CURRENT, param1=-1).name == "DO_SET_MISSION_CURRENT"
