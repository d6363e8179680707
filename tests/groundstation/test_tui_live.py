"""The ground station on a real ``quad-autopilot`` process over loopback: live telemetry with ``App.run_test()``.

What a process adds here is the pace: the real-time factor the ground station
measures comes from another process's clock.  The flights (setpoints,
parameters, missions, arming, RC override) fly an in-process autopilot in
``test_tui_inprocess``.
"""

from __future__ import annotations

import pytest

from autopilot.wire._dialect import mavlink
from groundstation.tui.widgets import TelemetryPanel
from tests.groundstation.live_app import SIZE, app_for, connected, log_text, start_autopilot, until
from tests.processes import AutopilotSubprocess

pytestmark = pytest.mark.e2e  # real processes (see pyproject's markers)


@pytest.fixture(scope="module")
def autopilot(tmp_path_factory):
    """A real quad-autopilot sending to a loopback port the tests' apps listen on."""
    ap = start_autopilot(AutopilotSubprocess, tmp_path_factory.mktemp("tui-live"))
    yield ap
    ap.stop()


async def test_shows_live_telemetry(autopilot):
    app = app_for(autopilot)
    async with app.run_test(size=SIZE) as pilot:
        await connected(pilot, app)
        await until(pilot, lambda: "LINK ●" in app.query_one("#linkbar").render().plain, "the link bar")
        bar = app.query_one("#statusbar")
        await until(pilot, lambda: " V " in bar.render().plain and "LQG" in bar.render().plain, "the status bar")
        status = bar.render().plain
        assert "ALTCTL" in status and "DISARMED" in status and "ON GROUND" in status
        panel = app.query_one(TelemetryPanel).render().plain
        assert "alt 0.00 m" in panel and "rotors" in panel  # never -0.00
        assert "Vehicle 1/1 found" in log_text(app)
        # the sensors the vehicle reports, and the real-time factor this ground station measures (--speedup 3)
        await until(pilot, lambda: app.core.state.sys_status is not None and app.core.state.pace is not None,
                    "SYS_STATUS and a pace")  # fmt: skip
        await until(pilot, lambda: "IMU ok" in app.query_one(TelemetryPanel).render().plain, "the IMU reported")
        panel = app.query_one(TelemetryPanel).render().plain
        assert "sonar" in panel  # ok, or FAIL until its first echo: the vehicle's word
        if app.core.state.sys_status.sensors_present & mavlink.MAV_SYS_STATUS_SENSOR_GPS:
            assert "GPS ok" in panel and "not observed" not in panel
        else:  # the paper's electronics: no position sensor
            assert "position none" in panel and "not observed" in panel
        app.refresh_views()
        shown = app.query_one("#statusbar").view.real_time_factor
        assert 0.0 < shown < 3.3  # at most the speedup asked for (a loaded machine gives less)
        assert f"rt {shown:.2f}×" in app.query_one("#statusbar").render().plain
        await until(pilot, lambda: app.history.series("roll")[0], "plot samples")
