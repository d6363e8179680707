"""The main screen's widgets: small, each with one reactive view, no MAVLink inside."""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass

from rich.text import Text
from textual.app import ComposeResult
from textual.containers import Vertical
from textual.reactive import reactive
from textual.widget import Widget
from textual.widgets import RichLog
from textual_plotext import PlotextPlot

from groundstation.tui.attitude import AttitudeIndicator
from groundstation.tui.chunks import SEPARATOR, wrap_chunks
from groundstation.tui.history import History
from groundstation.tui.views import (
    LinkView,
    StatusView,
    TelemetryView,
    format_attitude,
    format_telemetry,
    link_chunks,
    rc_chunks,
    status_chunks,
)

__all__ = [
    "AttitudePanel",
    "ChunkBar",
    "HistoryPlot",
    "LinkBar",
    "LogLine",
    "MessageLog",
    "RcBar",
    "StatusBar",
    "TelemetryPanel",
]


class ChunkBar(Widget):
    """A bar of pieces that wraps between them when the terminal is narrow (`groundstation.tui.chunks`).

    Subclasses give `chunks`; the bar is as many lines high as its width needs, and asks for a new
    layout only when that number changes (the views change ten times a second, the height rarely).
    """

    DEFAULT_CSS = "ChunkBar { height: auto; }"
    SEPARATOR = SEPARATOR

    def __init__(self, *, id: str | None = None, classes: str | None = None) -> None:
        super().__init__(id=id, classes=classes)
        self._line_count = 1
        self._shown: list[Text] | None = None  # the chunks last drawn

    def chunks(self) -> list[Text]:
        raise NotImplementedError

    def lines(self, width: int, chunks: list[Text] | None = None) -> list[Text]:
        return wrap_chunks(self.chunks() if chunks is None else chunks, max(1, width), self.SEPARATOR)

    def render(self) -> Text:
        return Text("\n", no_wrap=True).join(self.lines(self.content_region.width or self.size.width))

    def get_content_height(self, container, viewport, width: int) -> int:
        self._line_count = len(self.lines(width))
        return self._line_count

    def changed(self) -> None:
        """Redraw after a change of what it shows (a new view that reads the same draws nothing); re-layout
        if it now needs more or fewer lines."""
        chunks = self.chunks()
        if chunks == self._shown:
            return
        self._shown = chunks
        width = self.content_region.width
        if width and len(self.lines(width, chunks)) != self._line_count:
            self.refresh(layout=True)
        else:
            self.refresh()


class LinkBar(ChunkBar):
    """Where we listen, the vehicle, heartbeat age, packet loss, radio."""

    view: reactive[LinkView] = reactive(LinkView, repaint=False)

    def chunks(self) -> list[Text]:
        return link_chunks(self.view)

    def watch_view(self) -> None:
        self.changed()


class StatusBar(ChunkBar):
    """Mode, armed, landed, failsafe, battery, RC override, then the controller and the pace."""

    view: reactive[StatusView] = reactive(StatusView, repaint=False)

    def chunks(self) -> list[Text]:
        return status_chunks(self.view)

    def watch_view(self) -> None:
        self.changed()


class RcBar(ChunkBar):
    """The RC override banner, shown only while we override (the screen's border turns red too)."""

    channels_us: reactive[tuple[int, ...]] = reactive((1500, 1500, 1500, 1500), repaint=False)
    sending: reactive[bool] = reactive(False, repaint=False)

    def chunks(self) -> list[Text]:
        return rc_chunks(self.channels_us, self.sending)

    def watch_channels_us(self) -> None:
        self.changed()

    def watch_sending(self, sending: bool) -> None:
        self.display = sending
        self.changed()


class _TextView(Widget):
    """A widget showing ``format(view)``: it repaints only when that text changes, not at every new view."""

    view: reactive[TelemetryView] = reactive(TelemetryView, repaint=False)

    def __init__(self, *, id: str | None = None, classes: str | None = None) -> None:
        super().__init__(id=id, classes=classes)
        self._text: Text | None = None

    def format(self, view: TelemetryView) -> Text:
        raise NotImplementedError

    def watch_view(self, view: TelemetryView) -> None:
        text = self.format(view)
        if text != self._text:
            self._text = text
            self.refresh()

    def render(self) -> Text:
        if self._text is None:
            self._text = self.format(self.view)
        return self._text


class TelemetryPanel(_TextView):
    """Position, velocity, sonar, estimate against truth, rotors."""

    def format(self, view: TelemetryView) -> Text:
        return format_telemetry(view)


class AttitudeNumbers(_TextView):
    """Roll, pitch and yaw under the horizon."""

    def format(self, view: TelemetryView) -> Text:
        return format_attitude(view)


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
    """STATUSTEXT and COMMAND_ACK lines, newest last, refusals highlighted.

    A long line wraps under its text (the reason a vehicle gives is at the end), and the log wraps its
    lines again when the terminal is resized.
    """

    can_focus = False  # arrow keys belong to the sticks, not to scrolling
    STAMP_WIDTH = 10  # "12:03:14  "

    def __init__(self, *, id: str | None = None, max_lines: int = 500) -> None:
        super().__init__(max_lines=max_lines, min_width=20, wrap=False, markup=False, id=id)
        self.entries: deque[LogLine] = deque(maxlen=max_lines)
        self._wrapped_at = 0

    def add(self, line: LogLine) -> None:
        self.entries.append(line)
        if self._wrapped_at:
            self._write_line(line, self._wrapped_at)

    def _write_line(self, line: LogLine, width: int) -> None:
        stamp = time.strftime("%H:%M:%S", time.localtime(line.time_s))
        body = Text(line.text, style=_LEVEL_STYLES.get(line.level, ""))
        rows = body.wrap(self.app.console, max(8, width - self.STAMP_WIDTH), overflow="fold") or [Text()]
        for i, row in enumerate(rows):
            text = Text(no_wrap=True)
            text.append(f"{stamp}  " if i == 0 else " " * self.STAMP_WIDTH, style="dim")
            text.append_text(row)
            self.write(text)

    def on_resize(self, event) -> None:
        super().on_resize(event)
        width = self.scrollable_content_region.width
        if width and width != self._wrapped_at:
            self._wrapped_at = width
            self.clear()
            for line in self.entries:
                self._write_line(line, width)
