"""Snapshot tests of the ground station's screens, fed by a recorded link (no sockets, no clocks).

``tui_data/flight.tlog`` is what a ground station heard from a real
``quad-autopilot`` (``tui_data/record.py`` made it): the geofence read, an arm
refused while the estimator settled, arm, takeoff to 2.5 m, POSCTL refused,
SDRE selected, hold.  Each test replays it into the client's sans-IO core
with the recorded times as the clock, up to a point, and shows that core in
the app: the same bytes give the same screen on every run.

What is pinned: the data (the recording), the clock (recorded times), the
time zone of the log's time stamps (UTC), the terminal size, animations off
(``tests/conftest.py``) and Textual's minor version (pyproject).  Update
after an intended change with ``pytest --snapshot-update`` and look at the
SVGs.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest
from textual.widgets import Input
from pymavlink import mavutil

from groundstation.client import VehicleClient
from groundstation.core import ClientCore
from groundstation.tui.app import GcsApp

TLOG = Path(__file__).parent / "tui_data" / "flight.tlog"
MISSION = Path(__file__).parent / "tui_data" / "square.waypoints"


@pytest.fixture(autouse=True)
def utc(monkeypatch):
    """Log time stamps are local time: pin the zone, and restore it for the tests after us."""
    monkeypatch.setenv("TZ", "UTC")
    time.tzset()
    yield
    monkeypatch.undo()
    time.tzset()


def replay(core: ClientCore, until_s: float | None = None) -> ClientCore:
    """Feed the recording into ``core`` up to ``until_s`` seconds after its first record."""
    conn = mavutil.mavlink_connection(str(TLOG), robust_parsing=True)
    start = None
    while (msg := conn.recv_match()) is not None:
        t = msg._timestamp
        start = t if start is None else start
        if until_s is not None and t - start > until_s:
            break
        core.receive(msg, t)
        core.tick(t)
    conn.close()
    return core


def replayed_app(until_s: float | None = None) -> GcsApp:
    """The app showing a core that the recording fed (attached first, so the plots get every sample)."""
    core = ClientCore()
    app = GcsApp("udpin:0.0.0.0:14550", core=core, wall_clock=lambda t: t)
    replay(core, until_s)
    return app


def test_the_recording_is_what_the_snapshots_claim():
    core = replay(ClientCore())
    state = core.state
    assert state.mode == "AUTO.LOITER" and state.armed and state.controller.name == "SDRE"
    assert 2.3 < state.altitude_m < 2.7
    assert state.link.packets_lost == 0
    texts = [e.text for e in core.events]
    assert any("Arming denied" in t for t in texts) and any("POSCTL mode needs a position sensor" in t for t in texts)
    assert [e.result_name for e in core.events if e.kind == "ack"] == ["DENIED", "ACCEPTED", "ACCEPTED", "DENIED",
                                                                       "ACCEPTED"]  # fmt: skip


def test_main_screen_in_flight(snap_compare):
    assert snap_compare(replayed_app(), terminal_size=(100, 32))


def test_main_screen_at_80x24(snap_compare):
    assert snap_compare(replayed_app(), terminal_size=(80, 24))


def test_main_screen_climbing_after_a_refused_arm(snap_compare):
    assert snap_compare(replayed_app(until_s=5.5), terminal_size=(100, 32))


def test_setpoint_outside_the_fence_is_an_inline_error(snap_compare):
    async def outside(pilot):
        await pilot.press("s")
        screen = pilot.app.screen
        for field in screen.query(Input):
            field.cursor_blink = False  # a blinking cursor is drawn or not by the wall clock: the picture flaked
        screen.query_one("#sp-x").value = "60"  # GF_MAX_HOR_DIST is 50 m in the recording
        screen.query_one("#sp-yaw").value = "north"
        await pilot.pause()

    assert snap_compare(replayed_app(), terminal_size=(80, 24), run_before=outside)


def test_mission_screen_lists_a_loaded_file(snap_compare):
    async def load(pilot):
        await pilot.press("n")
        # relative to the repository (pytest's working directory), so the picture is the same in any clone
        pilot.app.screen.query_one("#mission-path").value = os.path.relpath(MISSION)
        await pilot.press("enter")
        await pilot.pause()

    assert snap_compare(replayed_app(), terminal_size=(80, 24), run_before=load)


def test_rc_override_is_unmistakable(snap_compare):
    app = replayed_app()
    app.client = VehicleClient(app.core)  # no socket: the client's RC repeat runs, nothing goes out

    async def sticks(pilot):
        pilot.app.sticks.hold_s = 3600.0  # no spring-back while the picture is taken
        await pilot.press("o", "w", "right", "right", "up")
        assert pilot.app.client.rc_override_active

    assert snap_compare(app, terminal_size=(80, 24), run_before=sticks)


def test_help_fits_80x24(snap_compare):
    assert snap_compare(replayed_app(), press=["question_mark"], terminal_size=(80, 24))
