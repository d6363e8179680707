"""The main screen's widgets: small, each with one reactive view, no MAVLink inside."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

from rich.text import Text
from textual.app import ComposeResult
from textual.containers import Vertical
from textual.reactive import reactive
from textual.widget import Widget
from textual.widgets import RichLog
from textual_plotext import PlotextPlot

from groundstation.tui.attitude import AttitudeIndicator
from groundstation.tui.history import History
from groundstation.tui.views import (
    LinkView,
    StatusView,
    TelemetryView,
    format_attitude,
    format_link,
    format_rc,
    format_status,
    format_telemetry,
)

__all__ = [
    "AttitudePanel",
    "HistoryPlot",
    "LinkBar",
    "LogLine",
    "MessageLog",
    "RcBar",
    "StatusBar",
    "TelemetryPanel",
]


class LinkBar(Widget):
    """One line: where we listen, the vehicle, heartbeat age, packet loss, radio."""

    view: reactive[LinkView] = reactive(LinkView)

    def render(self) -> Text:
        return format_link(self.view)


class StatusBar(Widget):
    """One line: mode, armed, landed, controller, battery, failsafe, RC override."""

    view: reactive[StatusView] = reactive(StatusView)

    def render(self) -> Text:
        return format_status(self.view)


class RcBar(Widget):
    """The RC override banner, shown only while we override (the screen's border turns red too)."""

    channels_us: reactive[tuple[int, ...]] = reactive((1500, 1500, 1500, 1500))
    sending: reactive[bool] = reactive(False)

    def render(self) -> Text:
        return format_rc(self.channels_us, self.sending)

    def watch_sending(self, sending: bool) -> None:
        self.display = sending


class TelemetryPanel(Widget):
    """Position, velocity, sonar, estimate against truth, rotors."""

    view: reactive[TelemetryView] = reactive(TelemetryView)

    def render(self) -> Text:
        return format_telemetry(self.view)


class AttitudeNumbers(Widget):
    view: reactive[TelemetryView] = reactive(TelemetryView)

    def render(self) -> Text:
        return format_attitude(self.view)


class AttitudePanel(Vertical):
    """The artificial horizon with roll, pitch and yaw below it."""

    def compose(self) -> ComposeResult:
        yield AttitudeIndicator()
        yield AttitudeNumbers()

    def show(self, view: TelemetryView) -> None:
        indicator = self.query_one(AttitudeIndicator)
        indicator.roll_rad = math.radians(view.roll_deg) if view.roll_deg is not None else math.nan
        indicator.pitch_rad = math.radians(view.pitch_deg) if view.pitch_deg is not None else math.nan
        self.query_one(AttitudeNumbers).view = view


class HistoryPlot(PlotextPlot):
    """A plotext plot of some :class:`History` series over its window.

    ``redraw`` rebuilds the figure; the app calls it on a timer (plotext
    rebuilds the whole plot in ``render``, so never per message).

    Parameters
    ----------
    history : History
    series : dict
        Series name to legend label (the unit goes in the border title).
    """

    def __init__(self, history: History, series: dict[str, str], *, id: str | None = None) -> None:
        super().__init__(id=id)
        self.history = history
        self.series_labels = series
        self._drawn_version = -1

    def on_mount(self) -> None:
        super().on_mount()
        self.redraw(force=True)

    def redraw(self, force: bool = False) -> None:
        if not force and self.history.version == self._drawn_version:
            return
        self._drawn_version = self.history.version
        plt = self.plt
        plt.clear_data()
        plt.clear_figure()
        window = self.history.window_s
        plt.xlim(-window, 0)
        ticks = [-window, -2 * window / 3, -window / 3, 0.0]  # seconds before now; the unit on the first
        plt.xticks(ticks, [f"{ticks[0]:g} s"] + [f"{t:g}" for t in ticks[1:]])
        plotted = False
        markers = ("braille", "dot", "fhd")
        for i, (name, label) in enumerate(self.series_labels.items()):
            xs, ys = self.history.series(name)
            if xs:
                plt.plot(xs, ys, label=label, marker=markers[i % len(markers)])
                plotted = True
        if not plotted:
            plt.title("no data yet")
        self.refresh()


@dataclass(frozen=True)
class LogLine:
    """One line of the message log.

    Attributes
    ----------
    time_s : float
        Wall-clock time (Unix seconds) when it arrived.
    text : str
    level : str
        ``"info"``, ``"warning"`` (STATUSTEXT warnings, timeouts) or
        ``"refusal"`` (a COMMAND_ACK that is not ACCEPTED, a STATUSTEXT error).
    """

    time_s: float
    text: str
    level: str = "info"


_LEVEL_STYLES = {"info": "", "warning": "bold yellow", "refusal": "bold white on dark_red"}


class MessageLog(RichLog):
    """STATUSTEXT and COMMAND_ACK lines, newest last, refusals highlighted."""

    can_focus = False  # arrow keys belong to the sticks, not to scrolling

    def __init__(self, *, id: str | None = None) -> None:
        super().__init__(max_lines=500, min_width=20, wrap=False, markup=False, id=id)

    def add(self, line: LogLine) -> None:
        stamp = time.strftime("%H:%M:%S", time.localtime(line.time_s))
        text = Text(no_wrap=True, overflow="ellipsis")
        text.append(f"{stamp}  ", style="dim")
        text.append(line.text, style=_LEVEL_STYLES.get(line.level, ""))
        self.write(text)
