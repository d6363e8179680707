"""The ground station flying ``quad-autopilot`` run in-process over loopback: pilot tests with ``App.run_test()``.

One autopilot for the module (``--speedup 3``): ``quad-autopilot``'s own
code (`tests.inprocess`) on real loopback UDP, in a thread of the test
process (a process adds nothing to what these check); each test runs its
own app, listening on the port the autopilot sends to.  The tests run in
file order and build on each other's flight (a refused setpoint, a
parameter, a mission, arm and takeoff, then RC override in the air).  The
autopilot's own ``.tlog`` (every message in and out) is the witness of what
the ground station sent.  Live telemetry from a real process:
``test_tui_live``.
"""

from __future__ import annotations

import asyncio
import time

import pytest
from textual.widgets import OptionList

from groundstation.missions import read_mission
from groundstation.tui.mission_screen import MissionScreen
from groundstation.tui.param_screen import ParamScreen
from groundstation.tui.screens import ChoiceScreen, ConfirmScreen, SetpointScreen
from groundstation.tui.widgets import TelemetryPanel
from tests.groundstation.live_app import (MISSION, SIZE, WAIT_S, app_for, bound_pilot_idle, connected, log_text,
                                          start_autopilot, tlog_messages, until)  # fmt: skip
from tests.inprocess import InProcessAutopilot


@pytest.fixture(autouse=True)
def idle_waits(monkeypatch):
    """The pilot's idle waits judged by the app's thread, bounded (`tests.groundstation.live_app.bound_pilot_idle`)."""
    bound_pilot_idle(monkeypatch)


@pytest.fixture(scope="module")
def autopilot(tmp_path_factory):
    """quad-autopilot in this process, sending to a loopback port the tests' apps listen on."""
    ap = start_autopilot(InProcessAutopilot, tmp_path_factory.mktemp("tui-inprocess"))
    yield ap
    ap.stop()


async def test_a_bad_setpoint_is_an_inline_error_and_nothing_is_sent(autopilot):
    app = app_for(autopilot)
    async with app.run_test(size=SIZE) as pilot:
        await connected(pilot, app)
        await until(pilot, app.fence, "the fence parameters")  # read on connect
        await pilot.press("s")
        screen = await until(pilot, lambda: isinstance(app.screen, SetpointScreen) and app.screen, "the form")
        radius = app.fence().radius_m
        screen.query_one("#sp-x").value = "abc"
        await until(pilot, lambda: "not a number" in str(screen.query_one("#err-x").render()), "the number check")
        screen.query_one("#sp-x").value = f"{radius + 5:g}"
        await until(pilot, lambda: "outside the fence" in str(screen.query_one("#err-x").render()), "the fence check")
        assert screen.query_one("#send").disabled
        await pilot.press("enter")  # submitting anyway sends nothing
        await pilot.pause(0.3)
        assert isinstance(app.screen, SetpointScreen)
        await pilot.press("escape")
        # the good one goes out, which shows the witness would have seen the bad one
        await pilot.press("s")
        screen = await until(pilot, lambda: isinstance(app.screen, SetpointScreen) and app.screen, "the form")
        for name, value in {"x": "1.5", "y": "-0.5", "alt": "2", "yaw": "0"}.items():
            screen.query_one(f"#sp-{name}").value = value
        await until(pilot, lambda: not screen.query_one("#send").disabled, "the send button enabled")
        await pilot.press("enter")
        await until(pilot, lambda: "DO_REPOSITION" in log_text(app), "the reposition's ACK")
    # the autopilot's tlog flushes every second: wait for the good one, which went out after any bad one would have
    deadline = time.monotonic() + WAIT_S
    while not (repositions := [m for m in tlog_messages(autopilot, "COMMAND_INT") if m.command == 192]):
        assert time.monotonic() < deadline, "the good setpoint never reached the vehicle"
        await asyncio.sleep(0.2)
    # only the good one went out (re-sent if an ACK was late: the same command, the same point)
    assert {(m.x, m.y, m.z) for m in repositions} == {(repositions[0].x, repositions[0].y, repositions[0].z)}
    assert abs(repositions[0].z - (488.0 + 2.0)) < 0.5  # AMSL: --home altitude + 2 m


async def test_edits_a_parameter_and_the_vehicle_reports_it(autopilot):
    app = app_for(autopilot)
    async with app.run_test(size=SIZE) as pilot:
        await connected(pilot, app)
        await pilot.press("p")
        screen = await until(pilot, lambda: isinstance(app.screen, ParamScreen) and app.screen, "the screen")
        status = screen.query_one("#param-status")
        await until(pilot, lambda: str(status.render()).endswith(" parameters"), "the parameter download")
        assert len(app.param_entries()) > 30
        screen.query_one("#param-filter").value = "MPC_XY_CR"  # (MPC_XY_VEL_MAX matches MPC_XY too)
        await until(pilot, lambda: screen.query_one("#param-table").row_count == 1, "the filtered table")
        screen.select("MPC_XY_CRUISE")
        box = screen.query_one("#param-value")
        box.value = "99"  # outside 0.1..15: the vehicle refuses and keeps its value
        await pilot.press("enter")
        await until(pilot, lambda: "refused" in str(status.render()), "the refusal")
        assert "MPC_XY_CRUISE" in str(status.render())
        box.value = "3.5"
        await pilot.press("enter")
        await until(pilot, lambda: "confirmed" in str(status.render()), "the confirmation")
        assert app.core.params["MPC_XY_CRUISE"].value == pytest.approx(3.5)
        assert await app.client.get_param("MPC_XY_CRUISE") == pytest.approx(3.5)  # read back from the vehicle


async def test_loads_uploads_and_starts_a_mission_file(autopilot):
    app = app_for(autopilot)
    async with app.run_test(size=SIZE) as pilot:
        await connected(pilot, app)
        await pilot.press("n")
        screen = await until(pilot, lambda: isinstance(app.screen, MissionScreen) and app.screen, "the screen")
        screen.query_one("#mission-path").value = str(MISSION)
        await pilot.press("enter")
        status = screen.query_one("#mission-status")
        await until(pilot, lambda: "6 items loaded" in str(status.render()), "the file loaded")
        await pilot.click("#upload")
        await until(pilot, lambda: "uploaded 6 items" in str(status.render()), "the upload")
        on_board = await app.client.download_mission()  # what the vehicle now holds

        def where(mission):  # MISSION_ITEM_INT carries params as float32: compare what flies
            return [(it.command, it.frame, it.x, it.y, it.z) for it in mission.items]

        assert where(on_board) == where(read_mission(MISSION))
        await pilot.click("#start")  # asks first, then refused: a mission needs the position sensor
        await until(pilot, lambda: isinstance(app.screen, ConfirmScreen), "the question")
        await pilot.press("y")
        await until(pilot, lambda: "start refused" in str(status.render()), "the refusal")
        assert "position sensor" in str(status.render())


async def test_arms_takes_off_and_shows_the_altitude_rising(autopilot):
    app = app_for(autopilot)
    async with app.run_test(size=SIZE) as pilot:
        await connected(pilot, app)
        deadline = time.monotonic() + WAIT_S
        while not app.core.state.armed:  # the estimator may still be settling: the vehicle refuses until then
            assert time.monotonic() < deadline, log_text(app)
            await pilot.press("a")
            await until(pilot, lambda: isinstance(app.screen, ConfirmScreen), "the confirmation")
            await pilot.press("y")
            await pilot.pause(1.0)
        await until(pilot, lambda: "ARMED" in app.query_one("#statusbar").render().plain, "ARMED on the status bar")
        await pilot.press("t")
        # past 1.1 m (the panel rounds to cm: a state of 1.004 m is shown as 1.00, which is not above 1.0)
        await until(pilot, lambda: (app.core.state.altitude_m or 0) > 1.1, "the climb")
        app.refresh_views()
        panel = app.query_one(TelemetryPanel).render().plain
        shown = float(panel.split("alt ")[1].split(" m")[0])
        assert shown > 1.0, panel
        # the plot's series climbs (it keeps a sample every 0.1 s at most: its newest may trail the state by one)
        await until(pilot, lambda: (alts := app.history.series("alt")[1]) and alts[-1] - min(alts) > 0.9, "the plot")
        await until(pilot, lambda: (app.core.state.altitude_m or 0) > 2.0, "most of the climb")
        await pilot.press("c")  # the controller, switched in flight
        choices = await until(pilot, lambda: isinstance(app.screen, ChoiceScreen) and app.screen, "the menu")
        choices.query_one(OptionList).highlighted = choices.choices.index("SDRE")
        await pilot.press("enter")
        await until(pilot, lambda: app.core.state.controller.name == "SDRE", "SDRE")
        await until(pilot, lambda: "SDRE" in app.query_one("#statusbar").render().plain, "SDRE on the status bar")


async def test_rc_override_moves_a_stick_and_the_vehicle_sees_it(autopilot):
    app = app_for(autopilot)
    async with app.run_test(size=SIZE) as pilot:
        await connected(pilot, app)
        await until(pilot, lambda: app.core.state.rc is not None, "RC_CHANNELS")
        assert app.core.state.rc.channels_us[2] == 0  # nobody overrides yet
        await pilot.press("m")  # ALTCTL: the throttle stick commands the climb rate
        choices = await until(pilot, lambda: isinstance(app.screen, ChoiceScreen) and app.screen, "the mode menu")
        choices.query_one(OptionList).highlighted = choices.choices.index("ALTCTL")
        await pilot.press("enter")
        await until(pilot, lambda: app.core.state.mode == "ALTCTL", "ALTCTL")
        await pilot.press("o")
        await until(pilot, lambda: app.rc_on and app.screen.has_class("rc-on"), "RC override on")
        await until(pilot, lambda: "RC OVERRIDE ON" in app.query_one("#rcbar").render().plain, "the RC bar")
        # in the air the throttle starts at hover; w raises it one step and it stays (not sprung)
        await until(pilot, lambda: app.core.state.rc.channels_us[2] == 1500, "the hover throttle echoed")
        await pilot.press("w")
        await until(pilot, lambda: app.core.state.rc.channels_us[2] == 1600, "the raised throttle echoed")
        await until(pilot, lambda: app.core.state.local_position.vd_m_s < -0.1, "the climb the stick commands")
        await pilot.press("x")
        # a pitch stick springs back to centre by itself once let go (held "forever" first: no timing here)
        app.sticks.hold_s = 3600.0
        await pilot.press("up")
        await until(pilot, lambda: app.core.state.rc.channels_us[1] == 1400, "pitch forward echoed")
        app.sticks.hold_s = 0.0
        await until(pilot, lambda: app.core.state.rc.channels_us[1] == 1500, "the pitch stick centred")
        await pilot.press("o")
        await until(pilot, lambda: not app.rc_on and not app.screen.has_class("rc-on"), "RC override off")
        await until(pilot, lambda: app.core.state.rc.channels_us[:4] == (0, 0, 0, 0), "the channels released")
        # hold, return (refused without a position sensor: highlighted), land
        await pilot.press("h")
        await until(pilot, lambda: app.core.state.mode == "AUTO.LOITER", "hold")
        await pilot.press("r")
        await until(pilot, lambda: any(m.level == "refusal" and "RETURN_TO_LAUNCH" in m.text for m in app.messages),
                    "the refused RTL")  # fmt: skip
        await pilot.press("l")
        await until(pilot, lambda: app.core.state.mode == "AUTO.LAND", "land")
