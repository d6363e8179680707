"""``quad-gcs``: the terminal ground station (Textual), keyboard first.

All MAVLink goes through `groundstation.client.VehicleClient` (its sans-IO
`groundstation.core.ClientCore` underneath); the app only reads the client's
latest-value state, listens to its messages and events, and calls its
commands from workers, so the UI never waits for the link:

* a 10 Hz timer turns the state into the widgets' views (each widget redraws
  only when its view changed);
* the plots are rebuilt on a 2 Hz timer from a `History` that the core's
  message listener fills (cheap appends, in the vehicle's clock);
* events (STATUSTEXT, COMMAND_ACK, link found/lost/restarted) go to the log
  as they arrive, refusals highlighted;
* commands run as workers; a refusal shows in the log (the ACK and the
  vehicle's reason), a timeout too.

``GcsApp(core=...)`` without a client shows a core that someone else feeds
(the snapshot tests replay a recorded ``.tlog`` into it): the screen is the
same, commands report that there is no link.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import signal
import sys
import time
from collections import deque
from collections.abc import Callable

from textual import work
from textual.app import App, ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal

from autopilot.wire._dialect import mavlink
from autopilot.wire.urls import GROUND_STATION_URL, parse_url
from groundstation.core import ClientCore, Event
from groundstation.tui.cli import build_parser, load_key_or_exit, main  # noqa: F401  (quad-gcs, importable here)
from groundstation.tui.history import History
from groundstation.tui.keybar import KeyBar
from groundstation.tui.param_mission_actions import ParamMissionActions
from groundstation.tui.rc import RcSticks
from groundstation.tui.rc_override import RC_RATE_HZ, RcOverride
from groundstation.tui.screens import HelpScreen
from groundstation.tui.vehicle_actions import VehicleActions
from groundstation.tui.views import link_view, status_view, telemetry_view
from groundstation.tui.widgets import (
    AttitudePanel,
    HistoryPlot,
    LinkBar,
    LogLine,
    MessageLog,
    RcBar,
    StatusBar,
    TelemetryPanel,
)

__all__ = ["DEFAULT_URL", "RC_RATE_HZ", "GcsApp", "build_parser", "load_key_or_exit", "main"]

DEFAULT_URL = GROUND_STATION_URL
#: How often the views are rebuilt from the client's state, and the plots redrawn.
VIEW_PERIOD_S = 0.1
PLOT_PERIOD_S = 0.5
_STICK_KEYS = {  # key: (axis, direction)
    "w": ("throttle", 1), "x": ("throttle", -1), "q": ("yaw", -1), "e": ("yaw", 1),
    "up": ("pitch", 1), "down": ("pitch", -1), "left": ("roll", -1), "right": ("roll", 1),
}  # fmt: skip


#: Actions that only the main screen takes (a key in a dialog must not arm or fly).
_MAIN_ACTIONS = frozenset({"arm", "takeoff", "land", "hold", "rtl", "mode", "controller", "setpoint", "rc_toggle",
                           "params", "mission", "help", "stick", "centre_sticks"})  # fmt: skip


class GcsApp(VehicleActions, ParamMissionActions, RcOverride, App):
    """The ground station.

    Parameters
    ----------
    url : str
        Where to listen or send (``udpin:HOST:PORT`` or ``udpout:HOST:PORT``).
    sysid : int, optional
        Only adopt the vehicle with this system id (default: the first heard).
    signing_key : bytes, optional
        Sign what we send (MAVLink 2 signing, 32 bytes).
    core : ClientCore, optional
        Show this core, fed by someone else, instead of connecting (replay).
    companion : object, optional
        A `groundstation.sitl.Sitl` whose autopilot this app watches (its
        exit is logged with the end of its log).
    wall_clock : callable
        ``wall_clock(event_time_s) -> Unix seconds`` for the log's time
        stamps (default: now; a replay passes the recorded time through).
    """

    CSS_PATH = "app.tcss"
    TITLE = "quadpilot GCS"
    ENABLE_COMMAND_PALETTE = False

    BINDINGS = [
        Binding("a", "arm", "arm"),
        Binding("t", "takeoff", "takeoff"),
        Binding("l", "land", "land"),
        Binding("h", "hold", "hold"),
        Binding("r", "rtl", "RTL"),
        Binding("m", "mode", "mode"),
        Binding("c", "controller", "ctrl"),
        Binding("s", "setpoint", "goto"),
        Binding("o", "rc_toggle", "RC"),
        Binding("p", "params", "param"),
        Binding("n", "mission", "mission"),
        Binding("question_mark", "help", "help", show=False),  # named in the log's title: the footer is full at 80
        Binding("ctrl+q", "quit", "quit", show=False, priority=True),
        *(
            Binding(
                key,
                f"stick('{axis}', {direction})",
                f"{axis}{'+' if direction > 0 else '-'}",
                show=False,
                priority=True,
            )
            for key, (axis, direction) in _STICK_KEYS.items()
        ),  # fmt: skip
        Binding("space", "centre_sticks", "centre", show=False, priority=True),
    ]

    def __init__(self, url: str = DEFAULT_URL, sysid: int | None = None, signing_key: bytes | None = None, *,
                 core: ClientCore | None = None, companion=None,
                 wall_clock: Callable[[float], float] | None = None):  # fmt: skip
        super().__init__()
        self.url = url
        self.sysid = sysid
        self.signing_key = signing_key
        self.companion = companion
        self.client = None  # the VehicleClient, once the link worker made it
        self.replay = core is not None
        self.core: ClientCore | None = None
        self.history = History(window_s=30.0, max_rate_hz=10.0)
        self.sticks = RcSticks()
        self.rc_on = False
        self._rc_channels: tuple[int, ...] | None = None  # what the client repeats
        self._wall_clock = wall_clock or (lambda _t: time.time())
        self._pending_log: list[LogLine] = []
        self.messages: deque[LogLine] = deque(maxlen=500)  # what the log shows, untruncated
        self._companion_reported = False
        self.link_opened = asyncio.Event()  # set once the socket is bound (tests read client.local_address)
        if core is not None:
            self.attach(core)

    # ------------------------------------------------------------ the core's feed
    def attach(self, core: ClientCore) -> None:
        """Listen to a core: its messages fill the plot history, its events the log."""
        self.core = core
        core.listeners.append(self._core_message)
        core.event_listeners.append(self._core_event)
        for event in core.events:
            self._core_event(event)

    def _core_message(self, msg, _now_s: float) -> None:
        kind = msg.get_type()
        if kind == "LOCAL_POSITION_NED":
            self.history.add("alt", msg.time_boot_ms / 1000.0, -msg.z)
        elif kind == "ATTITUDE":
            t = msg.time_boot_ms / 1000.0
            self.history.add("roll", t, math.degrees(msg.roll))
            self.history.add("pitch", t, math.degrees(msg.pitch))
        elif kind == "DISTANCE_SENSOR":
            if msg.min_distance <= msg.current_distance <= msg.max_distance:
                self.history.add("sonar", msg.time_boot_ms / 1000.0, msg.current_distance / 100.0)

    def _core_event(self, event: Event) -> None:
        if event.refused:
            level = "refusal"
        elif event.severity <= mavlink.MAV_SEVERITY_ERROR:
            level = "refusal"
        elif event.severity <= mavlink.MAV_SEVERITY_WARNING:
            level = "warning"
        else:
            level = "info"
        self.log_line(event.text, level, self._wall_clock(event.time_s))

    def log_line(self, text: str, level: str = "info", when: float | None = None) -> None:
        """Add a line to the message log (kept until the log is mounted)."""
        if when is None:  # our own lines: now (a replay's "now" is its last recorded time)
            when = self._wall_clock(self.core.now_s if self.core is not None else 0.0)
        line = LogLine(when, text, level)
        self.messages.append(line)
        try:
            log = self.main.query_one("#log", MessageLog)
        except Exception:  # noqa: BLE001 - no screen yet, or not composed yet
            self._pending_log.append(line)
            return
        log.add(line)

    # ------------------------------------------------------------ layout
    @property
    def main(self):
        """The main screen (the bottom of the stack: dialogs come and go above it)."""
        return self.screen_stack[0]

    def compose(self) -> ComposeResult:
        yield LinkBar(id="linkbar")
        yield StatusBar(id="statusbar")
        yield RcBar(id="rcbar")
        with Horizontal(id="top"):
            yield AttitudePanel(id="attitude")
            yield TelemetryPanel(id="telemetry")
        with Horizontal(id="plots"):
            yield HistoryPlot(self.history, {"alt": "estimate", "sonar": "sonar"}, id="alt-plot")
            yield HistoryPlot(self.history, {"roll": "roll", "pitch": "pitch"}, id="att-plot")
        yield MessageLog(id="log")
        yield KeyBar(id="keybar")

    def on_mount(self) -> None:
        self.main.query_one("#attitude").border_title = "attitude"
        self.main.query_one("#telemetry").border_title = "position (local NED)"
        self.main.query_one("#alt-plot").border_title = "altitude m, last 30 s"
        self.main.query_one("#att-plot").border_title = "roll / pitch deg, last 30 s"
        self.main.query_one("#log").border_title = "messages ── ? help ── ctrl+q quit"
        log = self.main.query_one("#log", MessageLog)
        for line in self._pending_log:
            log.add(line)
        self._pending_log.clear()
        self.refresh_views()
        self.call_after_refresh(self.refresh_views)  # (the screen may not count as mounted yet: the first frame too)
        self.set_interval(VIEW_PERIOD_S, self.refresh_views)
        self.set_interval(PLOT_PERIOD_S, self.redraw_plots)
        if not self.replay:
            self.link_worker()
        with contextlib.suppress(NotImplementedError, RuntimeError, ValueError):
            # SIGTERM (quad-sitl stopped, the terminal closed) ends the app cleanly, so the RC sticks are released
            asyncio.get_running_loop().add_signal_handler(signal.SIGTERM, self.exit)

    def on_resize(self) -> None:
        self.main.set_class(self.size.height >= 32, "-tall")
        self.main.set_class(self.size.width >= 110, "-wide")

    # ------------------------------------------------------------ timers
    def refresh_views(self) -> None:
        """Rebuild the views from the client's state (10 Hz; widgets redraw only on change)."""
        if not self.screen_stack or not self.main.is_mounted or not self.main.query(LinkBar):
            return  # shutting down: the screens and widgets are gone before the timers
        state = None if self.core is None else self.core.state
        if self.rc_on:
            self.sticks.tick(time.monotonic())  # the springs bring the sticks back
            self._send_sticks()
        self.main.query_one(LinkBar).view = link_view(state, self.url)
        self.main.query_one(StatusBar).view = status_view(state)
        view = telemetry_view(state)
        self.main.query_one(TelemetryPanel).view = view
        self.main.query_one(AttitudePanel).show(view)
        bar = self.main.query_one(RcBar)
        bar.sending = self.rc_on
        bar.channels_us = self.sticks.state.channels_us()
        self._check_companion()

    def redraw_plots(self) -> None:
        if not self.screen_stack:
            return  # shutting down
        for plot in self.main.query(HistoryPlot):
            plot.redraw()

    def _check_companion(self) -> None:
        c = self.companion
        if c is None or self._companion_reported or c.proc is None or c.proc.poll() is None:
            return
        self._companion_reported = True
        rc = c.proc.returncode
        how = f"killed by signal {-rc}" if rc < 0 else f"status {rc}"
        self.log_line(f"the autopilot exited ({how}); its log: {c.log_path}", "refusal")
        tail = c.log_tail(300).strip().splitlines()
        if tail:
            self.log_line(f"  {tail[-1]}", "warning")

    # ------------------------------------------------------------ the link
    @work(exclusive=True, group="link")
    async def link_worker(self) -> None:
        """Open the link and keep it: the client reconnects by itself when the autopilot restarts."""
        from groundstation.client import VehicleClient

        try:
            client = VehicleClient(url=self.url)
        except ValueError as exc:
            self.log_line(str(exc), "refusal")
            return
        self.attach(client.core)
        self.client = client
        while not client.closed:
            try:
                await client.connect(self.url, target_system=self.sysid, timeout_s=5.0, signing_key=self.signing_key)
            except TimeoutError:
                self._link_is_open(client)
                continue  # still no heartbeat: keep listening (the link bar says so)
            except (OSError, ValueError) as exc:
                self.log_line(f"cannot open {self.url}: {exc}", "refusal")
                return
            self._link_is_open(client)
            break
        self.fetch_fence()

    def _link_is_open(self, client) -> None:
        if client.local_address is None or self.link_opened.is_set():
            return
        self.link_opened.set()
        host, port = client.local_address[:2]
        where = "listening on" if parse_url(self.url).is_server else "sending to"
        self.log_line(f"{where} {self.url} (local {host}:{port})")

    # ------------------------------------------------------------ keys
    def action_help(self) -> None:
        self.push_screen(HelpScreen())

    def check_action(self, action: str, parameters: tuple[object, ...]) -> bool | None:
        if action not in _MAIN_ACTIONS:
            return True
        on_main = self.screen is self.screen_stack[0]  # a dialog has the keys: no flying by accident
        if action in ("stick", "centre_sticks"):
            return self.rc_on and on_main
        return on_main

    async def action_quit(self) -> None:
        if self.rc_on:
            self.rc_off()
        self.exit()

    async def on_unmount(self) -> None:
        if self.client is not None:
            with contextlib.suppress(Exception):
                await self.client.close()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
