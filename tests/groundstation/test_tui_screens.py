"""The ground station's screens with ``App.run_test()``, fed in process (no sockets): what a pilot reads on them.

A client core is fed MAVLink frames from the autopilot's own codec, with the
receiver clock given explicitly; the app shows that core.  What is checked is
the text on the terminal (`screen_text`), at 80x24 and 100x32.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from autopilot.wire._dialect import mavlink as M
from autopilot.wire.codec import Codec
from groundstation.core import ClientCore
from groundstation.tui.app import GcsApp
from groundstation.tui.mission_screen import MissionScreen
from groundstation.tui.param_screen import ParamEntry, ParamScreen
from groundstation.tui.screens import ConfirmScreen

MISSION = Path(__file__).parent / "tui_data" / "square.waypoints"
SIZES = [(80, 24), (100, 32)]
IMU = M.MAV_SYS_STATUS_SENSOR_3D_GYRO | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL | M.MAV_SYS_STATUS_SENSOR_3D_MAG
SONAR = M.MAV_SYS_STATUS_SENSOR_LASER_POSITION
GPS = M.MAV_SYS_STATUS_SENSOR_GPS


def screen_text(app) -> str:
    """What the terminal shows now, one line per row."""
    update = app.screen._compositor.render_update(full=True)
    return "\n".join("".join(segment.text for segment in row).rstrip() for row in update.strips)


def flat(text: str) -> str:
    """The screen's words with the line breaks and runs of blanks of wrapped lines collapsed."""
    return " ".join(text.split())


class Vehicle:
    """Frames from a vehicle (system 1) into a client core, on a receiver clock that the test moves."""

    def __init__(self, core: ClientCore | None = None) -> None:
        self.codec, self.core, self.now_s = Codec(1, 1), core or ClientCore(), 0.0

    def send(self, *msgs, dt_s: float = 0.0) -> None:
        for msg in msgs:
            self.core.receive(self.codec.encode(msg), self.now_s)
        self.now_s += dt_s
        self.core.tick(self.now_s)


def heartbeat():
    return M.MAVLink_heartbeat_message(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
                                       | M.MAV_MODE_FLAG_SAFETY_ARMED, 4 << 16 | 3 << 24, M.MAV_STATE_ACTIVE, 3)  # fmt: skip


def attitude(time_s: float, yaw_deg: float = 0.0):
    return M.MAVLink_attitude_message(int(time_s * 1000), 0.02, -0.01, math.radians(yaw_deg), 0.0, 0.0, 0.0)


def sys_status(present: int, health: int | None = None):
    health = present if health is None else health
    return M.MAVLink_sys_status_message(present, present, health, 100, 12500, 100, 90, 0, 0, 0, 0, 0, 0)


def local_position(north_m: float, east_m: float, down_m: float):
    return M.MAVLink_local_position_ned_message(1000, north_m, east_m, down_m, 0.0, 0.0, 0.0)


def flying(yaw_deg: float = 123.0, sensors: int = IMU | SONAR, health: int | None = None) -> Vehicle:
    v = Vehicle()
    v.send(heartbeat(), sys_status(sensors, health), local_position(3.25, -1.5, -2.5))
    for i in range(30):  # 3 s of attitude at 10 Hz, in real time
        v.send(attitude(10.0 + 0.1 * i, yaw_deg), dt_s=0.1)
    return v


# ------------------------------------------------------------------ the heading, at every size


@pytest.mark.parametrize("size", SIZES)
async def test_the_heading_shows_under_the_horizon(size):
    app = GcsApp(core=flying(yaw_deg=123.0).core)
    async with app.run_test(size=size) as pilot:
        app.refresh_views()  # the views rebuild on a 10 Hz timer: not left to its timing on a loaded machine
        await pilot.pause()
        text = screen_text(app)
    assert "yaw 123°" in text and "roll +1.1°" in text and "pitch -0.6°" in text, text


# ------------------------------------------------------------------ sensors and the position's trust


@pytest.mark.parametrize("size", SIZES)
async def test_without_a_position_sensor_x_y_are_flagged_not_observed(size):
    app = GcsApp(core=flying(sensors=IMU | SONAR).core)
    async with app.run_test(size=size) as pilot:
        app.refresh_views()  # the views rebuild on a 10 Hz timer: not left to its timing on a loaded machine
        await pilot.pause()
        text = screen_text(app)
    assert "sensors  IMU ok  sonar ok  position none" in text, text
    assert "x +3.25  y -1.50 m  (not observed, drifts)" in text, text


async def test_with_a_working_gps_x_y_are_plain_and_a_failed_one_is_flagged():
    app = GcsApp(core=flying(sensors=IMU | SONAR | GPS).core)
    async with app.run_test(size=(80, 24)) as pilot:
        app.refresh_views()  # the views rebuild on a 10 Hz timer: not left to its timing on a loaded machine
        await pilot.pause()
        text = screen_text(app)
        assert "GPS ok" in text and "not observed" not in text and "x +3.25  y -1.50 m  home" in text, text
        vehicle = Vehicle(app.core)
        vehicle.send(sys_status(IMU | SONAR | GPS, health=IMU | SONAR))  # the fix lost
        app.refresh_views()
        app.refresh_views()  # the views rebuild on a 10 Hz timer: not left to its timing on a loaded machine
        await pilot.pause()
        text = screen_text(app)
    assert "GPS FAIL" in text and "(not observed, drifts)" in text, text


# ------------------------------------------------------------------ mission progress


@pytest.mark.parametrize("size", SIZES)
async def test_the_main_screen_shows_the_mission_item_flown_and_the_items_reached(size):
    v = flying()
    v.send(M.MAVLink_mission_item_reached_message(0), M.MAVLink_mission_item_reached_message(1),
           M.MAVLink_mission_current_message(2, 6, M.MISSION_STATE_ACTIVE))  # fmt: skip
    app = GcsApp(core=v.core)
    async with app.run_test(size=size) as pilot:
        app.refresh_views()  # the views rebuild on a 10 Hz timer: not left to its timing on a loaded machine
        await pilot.pause()
        text = screen_text(app)
    assert "mission item 3/6, 2 reached, active" in text, text


async def test_the_mission_screen_marks_the_progress_and_prints_centimetres(tmp_path):
    v = flying()
    v.send(M.MAVLink_mission_item_reached_message(0), M.MAVLink_mission_current_message(1, 6, M.MISSION_STATE_ACTIVE))
    app = GcsApp(core=v.core)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("n")
        screen = app.screen
        assert isinstance(screen, MissionScreen)
        screen.query_one("#mission-path").value = str(MISSION)
        await pilot.press("enter")
        await pilot.pause(0.6)  # the progress redraws twice a second
        text = screen_text(app)
    assert "✓  1 NAV_TAKEOFF      lat 47.3977420 lon 8.5455940 alt 3.00 m rel" in text, text
    assert "▶  2 NAV_WAYPOINT     N +5.00 E +0.00 D -3.00 m" in text, text
    assert "mission item 2/6, 1 reached, active" in text, text


def test_points_3_m_apart_print_differently():
    from groundstation.missions import FRAME_GLOBAL_RELATIVE_ALT, NAV_WAYPOINT, Mission, MissionItem
    from groundstation.tui.mission_screen import describe_mission

    lat = 47.3977420
    step = 3.0 / 111_320.0  # 3 m of latitude, in degrees
    items = tuple(MissionItem(NAV_WAYPOINT, FRAME_GLOBAL_RELATIVE_ALT, 0, 0, 0, math.nan, lat + k * step, 8.5455940, 3.0)
                  for k in range(3))  # fmt: skip
    lines = describe_mission(Mission(items))
    assert len({line.split("lat ")[1] for line in lines}) == 3
    assert "lat 47.3977689" in lines[1]  # 1e-7 degree: a centimetre


async def test_upload_and_start_have_keys_and_start_asks_first():
    uploaded, started = [], []

    async def upload(mission):
        uploaded.append(mission)

    async def start():
        started.append(True)

    screen = MissionScreen(upload, start, path=str(MISSION))
    app = GcsApp(core=ClientCore())
    async with app.run_test(size=(80, 24)) as pilot:
        app.push_screen(screen)
        await pilot.pause()
        await pilot.press("enter")  # load: the list takes the focus, so the letters are keys again
        await pilot.press("u")
        await pilot.pause()
        assert len(uploaded) == 1 and len(uploaded[0].items) == 6
        assert "uploaded 6 items" in str(screen.query_one("#mission-status").render())
        await pilot.press("g")
        assert isinstance(app.screen, ConfirmScreen) and not started
        await pilot.press("y")
        await pilot.pause()
        assert started == [True]
        assert "mission started" in str(screen.query_one("#mission-status").render())
        await pilot.press("f", "x")  # back to the file name: letters type again
        assert screen.query_one("#mission-path").value.endswith("waypointsx")


# ------------------------------------------------------------------ the parameter screen


def _param_screen(entries):
    async def refresh():
        return None

    async def set_param(name, value):
        raise AssertionError("nothing is sent")

    return ParamScreen(lambda: entries, refresh, set_param)


async def test_the_filter_keeps_slash_as_its_key_and_says_when_nothing_matches():
    entries = {n: ParamEntry(n, v, i) for n, v, i in [("GF_MAX_HOR_DIST", 50.0, False), ("MPC_XY_CRUISE", 3.0, False),
                                                       ("QP_CTRL", 0.0, True), ("FOO_BAR", 1.0, True)]}  # fmt: skip
    screen = _param_screen(entries)
    app = GcsApp(core=ClientCore())
    async with app.run_test(size=(80, 24)) as pilot:
        app.push_screen(screen)
        await pilot.pause()
        box, table, count = screen.query_one("#param-filter"), screen.query_one("#param-table"), screen.query_one(
            "#param-count")
        await pilot.press("g", "f", "slash")  # "/" is the filter's key, never its text
        assert box.value == "gf" and table.row_count == 1
        await pilot.press("m", "p", "c")  # "/" selected the old filter: typing replaces it
        assert box.value == "mpc" and table.row_count == 1 and "1 of 4 match 'mpc'" in str(count.render())
        await pilot.press("x", "q")
        await pilot.pause()
        assert table.row_count == 0
        assert "no parameter matches 'mpcxq' (of 4)" in str(count.render())
        await pilot.press("slash", "minus", "space", "period")  # not in any parameter name: refused
        assert box.value == "mpcxq"
        await pilot.press("backspace")  # the selected filter goes: everything again
        assert box.value == "" and table.row_count == 4 and "4 parameters" in str(count.render())


async def test_parameters_show_their_unit_and_description_and_others_none():
    entries = {"MPC_XY_CRUISE": ParamEntry("MPC_XY_CRUISE", 3.0, False), "FOO_BAR": ParamEntry("FOO_BAR", 1.0, True)}
    screen = _param_screen(entries)
    app = GcsApp(core=ClientCore())
    async with app.run_test(size=(100, 32)) as pilot:
        app.push_screen(screen)
        await pilot.pause()
        table = screen.query_one("#param-table")
        assert table.get_row("MPC_XY_CRUISE")[2:] == ["m/s", "horizontal cruise speed"]
        assert table.get_row("FOO_BAR")[2:] == ["", ""]
        screen.select("MPC_XY_CRUISE", focus=False)
        await pilot.pause()
        assert "MPC_XY_CRUISE (m/s): horizontal cruise speed" in screen_text(app)
        screen.select("FOO_BAR", focus=False)
        await pilot.pause()
        assert "FOO_BAR: no description" in screen_text(app)


# ------------------------------------------------------------------ 80x24: nothing cut without saying so


async def test_at_80x24_a_long_message_wraps_whole():
    reason = "DO_SET_MODE: POSCTL mode needs a position sensor (start with --position-sensor), said the vehicle"
    app = GcsApp(core=flying().core)
    async with app.run_test(size=(80, 24)) as pilot:
        app.log_line(reason, "refusal")
        await pilot.pause()
        assert reason in flat(screen_text(app))
        await pilot.resize_terminal(100, 32)  # wrapped again for the new width
        await pilot.pause()
        assert reason in flat(screen_text(app))


async def test_at_80x24_with_rc_override_the_banner_and_every_key_show():
    from groundstation.client import VehicleClient

    app = GcsApp(core=flying().core)
    app.client = VehicleClient(app.core)  # no socket: the RC repeat runs, nothing goes out
    async with app.run_test(size=(80, 24)) as pilot:
        app.sticks.hold_s = 3600.0
        await pilot.press("o", "w", "up")
        await pilot.pause()
        text = flat(screen_text(app))
        assert app.rc_on
    for words in ("RC OVERRIDE ON", "thr 1100 yaw 1500 pitch 1400 roll 1500 µs",
                  "w/x throttle q/e yaw ↑↓ pitch ←→ roll", "space centre o off",
                  "a arm", "t takeoff", "l land", "h hold", "r RTL", "m mode", "c ctrl", "s goto", "o RC", "p param",
                  "n mission", "lost 0 (0.0%)", "rt 1.00×", "12.5 V 90%", "yaw 123° (heading)"):  # fmt: skip
        assert words in text, f"{words!r} not on the screen:\n{text}"
    assert "…" not in text


# ------------------------------------------------------------------ the real-time factor


async def test_the_status_bar_shows_the_real_time_factor_and_a_slow_host():
    v = Vehicle()
    v.send(heartbeat(), sys_status(IMU | SONAR))
    for i in range(40):  # the vehicle's clock advances 0.05 s per 0.1 s of ours: half real time, and it slips
        v.send(attitude(20.0 + 0.05 * i), M.MAVLink_named_value_float_message(0, b"slip_s", 0.02 * i), dt_s=0.1)
    app = GcsApp(core=v.core)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.pause()
        app.refresh_views()  # the views of this state now, whatever the 10 Hz timer has done yet (a loaded machine)
        await pilot.pause()
        text = flat(screen_text(app))
    assert "rt 0.50× host too slow" in text, text
