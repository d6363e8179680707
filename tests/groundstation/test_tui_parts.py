"""The ground station's pure parts: sticks, setpoint rules, horizon, plot history, views."""

from __future__ import annotations

import math

import pytest

from groundstation.tui.attitude import AttitudeIndicator, horizon_cells
from groundstation.tui.history import History
from groundstation.tui.rc import RcSticks, StickState
from groundstation.tui.setpoint import Fence, parse_setpoint
from groundstation.tui.views import LinkView, StatusView, format_link, format_status

# ------------------------------------------------------------------ sticks


def test_centred_sticks_are_the_autopilots_hover_channels():
    assert StickState().channels_us() == (1500, 1500, 1500, 1500)  # roll, pitch, throttle (hover), yaw


def test_pitch_forward_is_1000_as_the_autopilot_reads_it():
    ch = StickState(roll=1.0, pitch=1.0, yaw=-1.0, throttle=1.0).channels_us()
    assert ch == (2000, 1000, 2000, 1000)


def test_sprung_sticks_hold_then_centre_and_throttle_stays():
    s = RcSticks(step=0.25, hold_s=0.5, return_per_s=1.0, throttle_step=0.25)
    s.tick(0.0)
    s.nudge("pitch", +1, 0.0)
    s.nudge("pitch", +1, 0.1)
    s.nudge("throttle", +1, 0.1)
    assert s.state.pitch == pytest.approx(0.5)
    assert s.state.throttle == pytest.approx(0.75)
    assert s.tick(0.5).pitch == pytest.approx(0.5)  # held for hold_s after the last press
    assert s.tick(0.8).pitch == pytest.approx(0.3)  # then back at 1 full deflection per second
    assert s.tick(5.0).pitch == 0.0  # and stays centred, never overshoots
    assert s.state.throttle == pytest.approx(0.75)  # throttle is not sprung


def test_sticks_clip_and_centre_on_demand():
    s = RcSticks(step=0.5, throttle_step=0.5)
    for _ in range(5):
        s.nudge("roll", -1, 0.0)
        s.nudge("throttle", -1, 0.0)
    assert s.state.roll == -1.0 and s.state.throttle == 0.0
    s.centre()  # issue 13: `space` centres the throttle too (mid stick: hover, or hold the altitude)
    assert s.state.roll == 0.0 and s.state.throttle == 0.5


@pytest.mark.parametrize("axis, direction", [("elevator", 1), ("roll", 0), ("roll", 2)])
def test_bad_nudges_are_refused(axis, direction):
    with pytest.raises(ValueError, match="axis|direction"):
        RcSticks().nudge(axis, direction, 0.0)


# ------------------------------------------------------------------ setpoint form


FENCE = Fence(radius_m=10.0, height_m=5.0, home_ned_m=(1.0, 0.0, 0.0))


def test_a_good_setpoint_becomes_a_local_ned_target():
    target, errors = parse_setpoint({"x": "2", "y": "-3.5", "alt": "2.5", "yaw": "90"}, FENCE)
    assert errors == {}
    assert (target.north_m, target.east_m, target.down_m) == (2.0, -3.5, -2.5)
    assert target.yaw_rad == pytest.approx(math.pi / 2)


@pytest.mark.parametrize(
    "values, field, words",
    [
        ({"x": "abc", "y": "0", "alt": "1", "yaw": "0"}, "x", "not a number"),
        ({"x": "0", "y": "nan", "alt": "1", "yaw": "0"}, "y", "finite"),
        ({"x": "0", "y": "0", "alt": "", "yaw": "0"}, "alt", "required"),
        ({"x": "0", "y": "0", "alt": "-1", "yaw": "0"}, "alt", "below the ground"),
        ({"x": "0", "y": "0", "alt": "1", "yaw": "720"}, "yaw", "-360..360"),
        ({"x": "12", "y": "0", "alt": "1", "yaw": "0"}, "x", "GF_MAX_HOR_DIST"),
        ({"x": "1", "y": "-11", "alt": "1", "yaw": "0"}, "y", "GF_MAX_HOR_DIST"),
        ({"x": "0", "y": "0", "alt": "6", "yaw": "0"}, "alt", "GF_MAX_VER_DIST"),
    ],
)
def test_bad_setpoints_name_the_field(values, field, words):
    target, errors = parse_setpoint(values, FENCE)
    assert target is None
    assert words in errors[field]


def test_the_fence_is_judged_even_when_the_yaw_is_bad():
    target, errors = parse_setpoint({"x": "60", "y": "0", "alt": "1", "yaw": "north"}, FENCE)
    assert target is None and "not a number" in errors["yaw"] and "GF_MAX_HOR_DIST" in errors["x"]


def test_a_fence_of_zero_is_off():
    target, errors = parse_setpoint({"x": "500", "y": "0", "alt": "100", "yaw": "0"}, Fence(0.0, 0.0))
    assert errors == {} and target.north_m == 500.0


def test_no_target_while_the_fence_is_unknown():
    target, errors = parse_setpoint({"x": "0", "y": "0", "alt": "1", "yaw": "0"}, None)
    assert target is None and "fence unknown" in errors["form"]


# ------------------------------------------------------------------ horizon


def _sky_rows(cells):
    """Per column, how many half-rows of sky from the top."""
    cols = len(cells[0])
    out = []
    for c in range(cols):
        column = [half for row in cells for half in row[c]]
        out.append(column.index(False) if False in column else len(column))
    return out


def test_level_horizon_splits_the_picture_in_half():
    sky = _sky_rows(horizon_cells(20, 6, 0.0, 0.0))
    assert set(sky) == {6}  # 6 of the 12 half-rows


def test_pitch_up_moves_the_horizon_down_and_roll_right_raises_it_on_the_right():
    up = _sky_rows(horizon_cells(20, 6, 0.0, math.radians(20)))
    assert min(up) > 6
    right = _sky_rows(horizon_cells(21, 6, math.radians(20), 0.0))
    assert right[0] > right[10] > right[-1]  # less sky on the right: the right wing is down


def test_inverted_shows_the_ground_on_top():
    cells = horizon_cells(10, 4, math.pi, 0.0)
    assert cells[0][5] == (False, False) and cells[-1][5] == (True, True)


def test_non_finite_attitude_draws_level():
    assert horizon_cells(8, 4, math.nan, math.inf) == horizon_cells(8, 4, 0.0, 0.0)


async def test_the_horizon_repaints_when_its_picture_moves_and_not_for_an_attitude_that_moves_no_half_cell():
    from textual.app import App

    class One(App):
        def compose(self):
            yield AttitudeIndicator()

    app = One()
    async with app.run_test(size=(30, 8)) as pilot:
        indicator = app.query_one(AttitudeIndicator)
        indicator.roll_rad, indicator.pitch_rad = 0.0, 0.0
        await pilot.pause()
        width, height = indicator.size
        level = [indicator.render_line(y) for y in range(height)]
        refreshes = []
        indicator.refresh = lambda *a, **k: refreshes.append(1)  # what a repaint would be asked with
        indicator.roll_rad = 1e-6  # sensor noise on the ground: the same half-cells
        assert refreshes == [] and [indicator.render_line(y) for y in range(height)] == level
        indicator.roll_rad = math.radians(20)
        assert refreshes == [1]
        rolled = [indicator.render_line(y) for y in range(height)]
        expected = AttitudeIndicator._draw(width, height, True, horizon_cells(width, height, math.radians(20), 0.0))
        assert rolled == expected and rolled != level


# ------------------------------------------------------------------ plot history


def test_history_keeps_the_window_and_decimates():
    h = History(window_s=30.0, max_rate_hz=10.0)
    for i in range(0, 1000):
        h.add("alt", i * 0.05, float(i))  # 20 Hz for 50 s
    t, v = h.series("alt")
    assert t[0] >= -30.0 and t[-1] == 0.0
    assert 290 <= len(t) <= 301  # 10 Hz over 30 s
    h.add("alt", 1.0, 5.0)  # the vehicle's clock went back: it restarted
    assert h.series("alt") == ([0.0], [5.0])


def test_history_ignores_non_finite_samples():
    h = History()
    h.add("x", 0.0, math.nan)
    h.add("x", math.inf, 1.0)
    assert h.series("x") == ([], [])


# ------------------------------------------------------------------ wording


def test_link_bar_says_when_the_link_is_lost():
    text = format_link(LinkView(url="udpin:0.0.0.0:14550", sysid=1, connected=False, heartbeat_age_s=7.0)).plain
    assert "LINK LOST" in text and "7 s ago" in text
    text = format_link(LinkView(url="u", connected=True, heartbeat_age_s=0.3, received=990, lost=10)).plain
    assert "LINK ●" in text and "lost 10 (1.0%)" in text


def test_status_bar_shows_armed_and_the_rc_banner_shows_the_override():
    from groundstation.tui.views import format_rc

    assert "ARMED" in format_status(StatusView(mode="ALTCTL", armed=True)).plain
    assert "RC OVERRIDE ON" in format_rc((1500, 1400, 1600, 1500), sending=True).plain
    assert format_rc((1500, 1500, 1500, 1500), sending=False).plain == ""


def test_refused_acks_and_warnings_are_highlighted_in_the_log():
    from groundstation.core import ClientCore, Event
    from groundstation.tui.app import GcsApp

    app = GcsApp(core=ClientCore())
    app._core_event(Event(0.0, "ack", 4, "NAV_TAKEOFF: DENIED", 22, 2))
    app._core_event(Event(0.0, "text", 4, "Takeoff denied: not armed"))
    app._core_event(Event(0.0, "ack", 6, "NAV_TAKEOFF: ACCEPTED", 22, 0))
    app._core_event(Event(0.0, "text", 2, "Battery critical"))
    assert [line.level for line in app.messages] == ["refusal", "warning", "info", "refusal"]


# ------------------------------------------------------------------ quad-gcs command line


@pytest.mark.parametrize(
    "argv, words",
    [
        (["--connect", "tcp:127.0.0.1:0"], "tcpout needs a destination port"),
        (["--connect", "udpin:0.0.0.0:99999"], "out of range"),
        (["--sysid", "0"], "argument --sysid: must be in 1..255"),
        (["--sysid", "one"], "argument --sysid: not an integer"),
    ],
)
def test_quad_gcs_refuses_bad_options(argv, words, capsys):
    from groundstation.tui.app import main

    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2 and words in capsys.readouterr().err


def test_quad_gcs_refuses_a_bad_signing_key(tmp_path, capsys):
    from groundstation.tui.app import main

    key = tmp_path / "key"
    key.write_text("not a key")
    key.chmod(0o600)
    assert main(["--signing-key", str(key)]) == 2
    assert "--signing-key" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:  # a missing file is argparse's to refuse
        main(["--signing-key", str(tmp_path / "missing")])
    assert exc.value.code == 2 and "--signing-key" in capsys.readouterr().err


# ------------------------------------------------------------------ failsafes and signing on screen
def _state_after(*msgs):
    """A client core's state after the vehicle (system 1) sent ``msgs``, framed by the autopilot's codec."""
    from autopilot.wire.codec import Codec
    from groundstation.core import ClientCore

    vehicle, core = Codec(1, 1), ClientCore()
    for i, msg in enumerate(msgs):
        core.receive(vehicle.encode(msg), 0.1 * i)
    return core.state


def _heartbeat(system_status):
    from autopilot.wire._dialect import mavlink as M

    return M.MAVLink_heartbeat_message(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                                       3 << 16, system_status, 3)  # fmt: skip


def _value(name, value):
    from autopilot.wire._dialect import mavlink as M

    return M.MAVLink_named_value_float_message(1000, name.encode(), value)


def test_the_failsafe_bits_are_the_autopilots():
    from autopilot.flight.failsafes import Failsafe
    from groundstation.tui.views import FAILSAFE_BITS

    assert [bit for bit, _ in FAILSAFE_BITS] == [int(f) for f in Failsafe]


def test_the_status_bar_names_the_active_failsafes():
    from autopilot.wire._dialect import mavlink as M
    from groundstation.tui.views import status_view

    state = _state_after(_heartbeat(M.MAV_STATE_CRITICAL), _value("fs_flags", 1 | 64))
    text = format_status(status_view(state)).plain
    assert "FAILSAFE GCS LINK+SONAR" in text
    state = _state_after(_heartbeat(M.MAV_STATE_ACTIVE), _value("fs_flags", 0))
    assert "FAILSAFE" not in format_status(status_view(state)).plain


def test_the_link_bar_shows_the_vehicles_signature_counters():
    from autopilot.wire._dialect import mavlink as M
    from groundstation.tui.views import link_view

    unsigned = _state_after(_heartbeat(M.MAV_STATE_ACTIVE))
    assert "SIGNED" not in format_link(link_view(unsigned, "u")).plain
    signed = _state_after(_heartbeat(M.MAV_STATE_ACTIVE), _value("sig_ok", 812), _value("sig_bad", 3),
                          _value("sig_replay", 0), _value("sig_unsign", 41))  # fmt: skip
    text = format_link(link_view(signed, "u")).plain
    assert "SIGNED ok 812 bad 3 replay 0 unsigned 41" in text


# ------------------------------------------------------------------ bars that wrap instead of being cut
def test_bars_wrap_between_their_pieces_and_cut_only_a_piece_wider_than_the_line():
    from rich.text import Text

    from groundstation.tui.chunks import wrap_chunks

    pieces = [Text("AUTO.LOITER"), Text("ARMED"), Text("IN AIR"), Text("12.5 V 99%")]
    assert [line.plain for line in wrap_chunks(pieces, 80)] == ["AUTO.LOITER  ARMED  IN AIR  12.5 V 99%"]
    assert [line.plain for line in wrap_chunks(pieces, 20)] == ["AUTO.LOITER  ARMED", "IN AIR  12.5 V 99%"]
    lines = wrap_chunks([Text("x" * 30), Text("ok")], 10)
    assert [line.plain for line in lines] == ["x" * 9 + "…", "ok"]
    assert all(line.cell_len <= 10 for line in lines)
    assert wrap_chunks([], 10)[0].plain == ""
    with pytest.raises(ValueError, match="width"):
        wrap_chunks(pieces, 0)


def test_the_status_bar_puts_safety_first_and_the_pace_last():
    text = format_status(StatusView(mode="ALTCTL", armed=True, landed="IN AIR", controller="LQG", controller_us=80.0,
                                    deadline_miss_pct=0.0, real_time_factor=2.97, battery_v=12.1, battery_pct=70.0,
                                    failsafe="FAILSAFE RC")).plain  # fmt: skip
    assert text.index("FAILSAFE RC") < text.index("12.1 V") < text.index("LQG 80 µs") < text.index("rt 2.97×")
    assert "too slow" not in text
    assert "rt 0.40× host too slow" in format_status(StatusView(real_time_factor=0.4, slipping=True)).plain


# ------------------------------------------------------------------ the real-time factor
def test_the_pace_is_the_vehicles_seconds_per_receiver_second():
    from groundstation.realtime import PaceMeter

    meter = PaceMeter(window_s=5.0, min_span_s=1.0)
    for i in range(5):
        meter.add_clock(100.0 + 0.3 * i, 10.0 + 0.1 * i)
    assert meter.pace() is None  # 0.4 s of samples: the link's jitter would dominate
    for i in range(5, 200):  # --speedup 3: 0.3 s simulated per 0.1 s
        meter.add_clock(100.0 + 0.3 * i, 10.0 + 0.1 * i)
    pace = meter.pace()
    assert pace.real_time_factor == pytest.approx(3.0) and 4.8 <= pace.window_s <= 5.0
    assert pace.slip_s is None and not pace.slipping
    meter.add_clock(0.5, 30.0)  # the vehicle restarted: measure again
    assert meter.pace() is None
    with pytest.raises(ValueError, match="window_s"):
        PaceMeter(window_s=0.0)


def test_slip_growth_within_the_window_says_the_host_is_too_slow():
    from groundstation.realtime import PaceMeter

    meter = PaceMeter(window_s=2.0)
    for i in range(50):
        meter.add_clock(0.05 * i, 0.1 * i)
        meter.add_slip(3.0 if i < 10 else 3.0 + 0.01 * (i - 10), 0.1 * i)  # slipped long ago, and again lately
    pace = meter.pace()
    assert pace.real_time_factor == pytest.approx(0.5) and pace.slipping and pace.slip_s == pytest.approx(0.2)
    for i in range(50, 80):
        meter.add_clock(0.05 * i, 0.1 * i)
        meter.add_slip(3.39, 0.1 * i)
    assert not meter.pace().slipping  # it caught up: the old slip is outside the window


def test_the_client_state_measures_the_pace_from_attitude_stamps():
    from autopilot.wire._dialect import mavlink as M
    from autopilot.wire.codec import Codec
    from groundstation.core import ClientCore

    vehicle, core = Codec(1, 1), ClientCore()
    core.receive(vehicle.encode(_heartbeat(M.MAV_STATE_ACTIVE)), 0.0)
    for i in range(30):
        core.receive(vehicle.encode(M.MAVLink_attitude_message(5000 + 200 * i, 0, 0, 0, 0, 0, 0)), 0.1 * i)
    assert core.state.pace.real_time_factor == pytest.approx(2.0)


# ------------------------------------------------------------------ sensors, mission progress
def test_sensors_from_the_sys_status_bits():
    from autopilot.wire._dialect import mavlink as M
    from groundstation.tui.sensors import SensorsView, format_sensors, sensors_view

    imu = M.MAV_SYS_STATUS_SENSOR_3D_GYRO | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    sonar, gps = M.MAV_SYS_STATUS_SENSOR_LASER_POSITION, M.MAV_SYS_STATUS_SENSOR_GPS

    def view(present, health):
        return sensors_view(_state_after(_heartbeat(M.MAV_STATE_ACTIVE), M.MAVLink_sys_status_message(
            present, present, health, 0, 12000, 0, 100, 0, 0, 0, 0, 0, 0)))  # fmt: skip

    paper = view(imu | sonar, imu)
    assert paper.sensors == (("IMU", "ok"), ("sonar", "FAIL"), ("position", "none"))
    assert paper.position_observed is False
    sitl = view(imu | sonar | gps, imu | sonar | gps)
    assert sitl.sensors[-1] == ("GPS", "ok") and sitl.position_observed is True
    assert view(imu | sonar | gps, imu | sonar).position_observed is False
    assert sensors_view(_state_after(_heartbeat(M.MAV_STATE_ACTIVE))) == SensorsView()  # no SYS_STATUS yet: unknown
    assert format_sensors(paper).plain == "sensors  IMU ok  sonar FAIL  position none"


@pytest.mark.parametrize("autopilot, first_item_seq", [("px4", 0), ("ardupilot", 1)])
def test_mission_items_are_numbered_from_1_as_the_list_numbers_them(autopilot, first_item_seq):
    from autopilot.wire._dialect import mavlink as M
    from groundstation.tui.progress import format_mission, mission_view

    total = 4 + first_item_seq  # ArduPilot counts home (seq 0) among the items
    state = _state_after(_heartbeat(M.MAV_STATE_ACTIVE),
                         M.MAVLink_mission_item_reached_message(first_item_seq),
                         M.MAVLink_mission_current_message(first_item_seq + 1, total, M.MISSION_STATE_ACTIVE))  # fmt: skip
    view = mission_view(state, ardupilot=autopilot == "ardupilot")
    assert (view.current, view.total, view.reached, view.state) == (2, 4, (1,), "active")
    assert format_mission(view).plain == "mission item 2/4, 1 reached, active"
    none = mission_view(_state_after(_heartbeat(M.MAV_STATE_ACTIVE),
                                     M.MAVLink_mission_current_message(0, 0, M.MISSION_STATE_NO_MISSION)))  # fmt: skip
    assert format_mission(none).plain == "mission none"


# ------------------------------------------------------------------ parameter metadata
def test_parameter_metadata_is_the_autopilots_one_table():
    from autopilot import parameters as P
    from autopilot.wire.param_meta import PARAM_META, param_meta

    assert [s.name for s in P.SPECS] == list(PARAM_META)  # every parameter, no other, in the table's order
    for spec in P.SPECS:
        assert (spec.unit, spec.description) == (PARAM_META[spec.name].unit, PARAM_META[spec.name].description)
        assert spec.description, spec.name
    assert param_meta("MPC_XY_CRUISE").unit == "m/s" and param_meta("SYSID_THISMAV") is None


@pytest.mark.parametrize(("value", "fmt", "text"), [
    (-0.001, ".2f", "0.00"), (-0.001, "+.2f", "+0.00"), (-0.01, "+.2f", "-0.01"),
    (-0.4, ".0f", "0"), (1.5, ".1f", "1.5"), (None, ".1f", "—"), (float("nan"), ".1f", "—"),
])
def test_numbers_that_round_to_zero_read_without_a_minus_sign(value, fmt, text):
    from groundstation.tui.views import _num

    assert _num(value, fmt) == text
