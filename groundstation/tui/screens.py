"""The ground station's pop-up screens: help, confirmation, choices, setpoint, parameters, mission.

Each screen is handed the callables it needs (reading the parameter cache,
setting a parameter, uploading a mission...) instead of reaching into the
app: they are tested on their own, and none of them speaks MAVLink.  Long
operations run in workers, so the screen stays live while the link works.
"""

from __future__ import annotations

import math
from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from pathlib import Path

from rich.text import Text
from textual import on, work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Grid, Horizontal, Vertical, VerticalScroll
from textual.screen import ModalScreen
from textual.widgets import Button, DataTable, Input, Label, OptionList, Static

from groundstation.missions import COMMAND_NAMES, FRAME_NAMES, Mission, MissionFileError, read_mission
from groundstation.tui.setpoint import FIELDS, Fence, LocalTarget, parse_setpoint

__all__ = [
    "ChoiceScreen",
    "ConfirmScreen",
    "HelpScreen",
    "MissionScreen",
    "ParamEntry",
    "ParamScreen",
    "ParamSetOutcome",
    "SetpointScreen",
]


class HelpScreen(ModalScreen[None]):
    """Every key binding, and what the screen shows."""

    BINDINGS = [Binding("escape,question_mark,q", "dismiss", "close")]

    TEXT = """\
[b]Flying[/b]
 a  arm / disarm (asks first)        t  take off to MIS_TAKEOFF_ALT
 l  land                             h  hold (AUTO.LOITER)
 r  return to launch                 m  flight mode...
 c  controller LQG / SDRE (QP_CTRL)  s  go to x, y, altitude, yaw (local)
 n  mission: load, upload, start     p  parameters: filter, edit
[b]RC override[/b]: o toggles it; the screen's border turns red while on
 w / x  throttle up / down (stays)   q / e  yaw left / right
 ↑ / ↓  pitch forward / back         ← / →  roll left / right
 space  centre the sticks now        (roll, pitch, yaw spring back)
 RC_CHANNELS_OVERRIDE at 20 Hz; off releases channels 1-8 to the radio.
[b]Screen[/b]
 link: heartbeat age, packets lost (sequence numbers), radio RSSI
 state: mode, armed, landed, controller time, deadline misses, battery
 plots: last 30 s of altitude and attitude; log: STATUSTEXT and acks,
 refusals highlighted.         ?  this help         ctrl+q  quit
"""

    def compose(self) -> ComposeResult:
        with Vertical(id="help-box", classes="dialog"):
            yield Static(Text.from_markup(self.TEXT), id="help-text")
            yield Label("escape closes", classes="hint")


class ConfirmScreen(ModalScreen[bool]):
    """A yes/no question; y or enter confirms, n or escape cancels."""

    BINDINGS = [
        Binding("y", "answer(True)", "yes"),
        Binding("n,escape", "answer(False)", "no"),
    ]

    def __init__(self, question: str) -> None:
        super().__init__()
        self.question = question

    def compose(self) -> ComposeResult:
        with Vertical(classes="dialog"):
            yield Label(self.question, id="question")
            with Horizontal(classes="buttons"):
                yield Button("Yes (y)", id="yes", variant="error")
                yield Button("No (n)", id="no", variant="primary")

    def on_mount(self) -> None:
        self.query_one("#no", Button).focus()

    def action_answer(self, answer: bool) -> None:
        self.dismiss(answer)

    @on(Button.Pressed)
    def _pressed(self, event: Button.Pressed) -> None:
        self.dismiss(event.button.id == "yes")


class ChoiceScreen(ModalScreen[str | None]):
    """Pick one of a few names (flight mode, controller); escape cancels."""

    BINDINGS = [Binding("escape", "dismiss(None)", "cancel")]

    def __init__(self, title: str, choices: list[str], current: str | None = None) -> None:
        super().__init__()
        self.title_text = title
        self.choices = list(choices)
        self.current = current

    def compose(self) -> ComposeResult:
        with Vertical(classes="dialog"):
            yield Label(self.title_text)
            yield OptionList(*self.choices, id="choices")

    def on_mount(self) -> None:
        options = self.query_one(OptionList)
        if self.current in self.choices:
            options.highlighted = self.choices.index(self.current)
        options.focus()

    @on(OptionList.OptionSelected)
    def _selected(self, event: OptionList.OptionSelected) -> None:
        self.dismiss(self.choices[event.option_index])


class SetpointScreen(ModalScreen[LocalTarget | None]):
    """x north, y east, altitude, yaw in the local frame, checked as you type.

    A bad number or a point outside the autopilot's fence shows an inline
    error under its field and the target is not returned: nothing is sent.

    Parameters
    ----------
    fence : callable
        Returns the current :class:`Fence` (None while GF_MAX_* are unknown).
    defaults : dict
        Initial text per field (the vehicle's current position, say).
    """

    BINDINGS = [Binding("escape", "dismiss(None)", "cancel")]

    def __init__(self, fence: Callable[[], Fence | None], defaults: dict[str, str] | None = None) -> None:
        super().__init__()
        self.fence = fence
        self.defaults = defaults or {}

    def compose(self) -> ComposeResult:
        with Vertical(classes="dialog", id="setpoint-box"):
            yield Label("Go to (local frame, origin where the vehicle started)")
            for name, label in FIELDS.items():
                with Horizontal(classes="field"):
                    yield Label(label, classes="field-label")
                    yield Input(self.defaults.get(name, ""), id=f"sp-{name}", select_on_focus=True)
                yield Label("", id=f"err-{name}", classes="field-error")
            yield Label("", id="err-form", classes="field-error")
            yield Label(self._fence_text(), id="fence", classes="hint")
            with Horizontal(classes="buttons"):
                yield Button("Send (enter)", id="send", variant="primary")
                yield Button("Cancel (esc)", id="cancel")

    def _fence_text(self) -> str:
        f = self.fence()
        if f is None:
            return "fence: unknown (parameters not read yet)"
        radius = f"{f.radius_m:g} m" if f.radius_m > 0 else "off"
        height = f"{f.height_m:g} m" if f.height_m > 0 else "off"
        return f"fence around home: radius {radius}, height {height}"

    def values(self) -> dict[str, str]:
        return {name: self.query_one(f"#sp-{name}", Input).value for name in FIELDS}

    def check(self) -> LocalTarget | None:
        """Validate, show the errors inline; the target when there are none."""
        target, errors = parse_setpoint(self.values(), self.fence())
        for name in (*FIELDS, "form"):
            self.query_one(f"#err-{name}", Label).update(errors.get(name, ""))
        for name in FIELDS:
            self.query_one(f"#sp-{name}", Input).set_class(name in errors, "-invalid")
        self.query_one("#send", Button).disabled = target is None
        return target

    def on_mount(self) -> None:
        self.check()
        self.query_one("#sp-x", Input).focus()

    @on(Input.Changed)
    def _changed(self, _event: Input.Changed) -> None:
        self.check()

    @on(Input.Submitted)
    def _submitted(self, _event: Input.Submitted) -> None:
        self._send()

    @on(Button.Pressed, "#send")
    def _send(self) -> None:
        target = self.check()
        if target is not None:
            self.dismiss(target)

    @on(Button.Pressed, "#cancel")
    def _cancel(self) -> None:
        self.dismiss(None)


@dataclass(frozen=True)
class ParamEntry:
    """A parameter as the vehicle last reported it."""

    name: str
    value: float
    is_integer: bool


@dataclass(frozen=True)
class ParamSetOutcome:
    """What the vehicle did with a PARAM_SET: the value it now holds, and why it refused, if it did."""

    accepted: bool
    value: float | None
    reason: str = ""


def _format_param(value: float, is_integer: bool) -> str:
    if is_integer and math.isfinite(value):
        return str(int(value))
    return f"{value:.6g}"


class ParamScreen(ModalScreen[None]):
    """All parameters: filter by name, select one, type a value, enter sends it.

    Parameters
    ----------
    entries : callable
        The current cache, name to :class:`ParamEntry`.
    refresh : async callable
        Download the list again (PARAM_REQUEST_LIST).
    set_param : async callable
        ``set_param(name, value) -> ParamSetOutcome``.
    """

    BINDINGS = [
        Binding("escape", "dismiss(None)", "close"),
        Binding("ctrl+r", "refresh", "reload"),
        Binding("slash", "focus_filter", "filter"),
    ]

    def __init__(
        self,
        entries: Callable[[], dict[str, ParamEntry]],
        refresh: Callable[[], Awaitable[object]],
        set_param: Callable[[str, float], Awaitable[ParamSetOutcome]],
    ) -> None:
        super().__init__()
        self.entries = entries
        self._refresh = refresh
        self._set_param = set_param
        self.selected: str | None = None

    def compose(self) -> ComposeResult:
        with Vertical(classes="dialog wide", id="param-box"):
            yield Input(placeholder="filter by name (e.g. GF_, LQR)", id="param-filter")
            yield DataTable(id="param-table", cursor_type="row", zebra_stripes=True)
            with Horizontal(classes="field"):
                yield Label("—", id="param-name", classes="field-label")
                yield Input(placeholder="new value, enter sends", id="param-value")
            yield Label("", id="param-status")
            yield Label("/ filter   enter edit / send   ctrl+r reload   esc close", classes="hint")

    def on_mount(self) -> None:
        table = self.query_one(DataTable)
        table.add_columns("name", "value", "type")
        self.fill()
        self.action_refresh()  # the cache may hold a few values read one by one: get them all (milliseconds)
        self.query_one("#param-filter", Input).focus()

    def fill(self) -> None:
        table = self.query_one(DataTable)
        wanted = self.query_one("#param-filter", Input).value.strip().upper()
        table.clear()
        for name, entry in sorted(self.entries().items()):
            if wanted in name:
                table.add_row(name, _format_param(entry.value, entry.is_integer),
                              "int" if entry.is_integer else "float", key=name)  # fmt: skip
        if self.selected is not None and self.selected in table.rows:
            table.move_cursor(row=table.get_row_index(self.selected))

    def _status(self, text: str, error: bool = False) -> None:
        label = self.query_one("#param-status", Label)
        label.update(text)
        label.set_class(error, "field-error")

    @on(Input.Changed, "#param-filter")
    def _filter(self) -> None:
        self.fill()

    @on(Input.Submitted, "#param-filter")
    def _to_table(self) -> None:
        self.query_one(DataTable).focus()

    def action_focus_filter(self) -> None:
        self.query_one("#param-filter", Input).focus()

    @on(DataTable.RowHighlighted)
    def _highlighted(self, event: DataTable.RowHighlighted) -> None:
        # moving through the table previews a parameter; a refill must not replace what is being typed
        if event.row_key.value is not None and not self.query_one("#param-value", Input).has_focus:
            self.select(event.row_key.value, focus=False)

    @on(DataTable.RowSelected)
    def _selected(self, event: DataTable.RowSelected) -> None:
        self.select(event.row_key.value)

    def select(self, name: str, focus: bool = True) -> None:
        """Make ``name`` the parameter being edited."""
        entry = self.entries().get(name)
        if entry is None:
            return
        self.selected = name
        self.query_one("#param-name", Label).update(name)
        box = self.query_one("#param-value", Input)
        box.value = _format_param(entry.value, entry.is_integer)
        if focus:
            box.focus()

    def parse_value(self, text: str) -> tuple[float | None, str]:
        """The value to send for the selected parameter, or an error."""
        entry = self.entries().get(self.selected or "")
        if entry is None:
            return None, "select a parameter first"
        try:
            value = float(text.strip())
        except ValueError:
            return None, f"{entry.name}: not a number: {text.strip()!r}"
        if not math.isfinite(value):
            return None, f"{entry.name}: must be finite"
        if entry.is_integer and value != int(value):
            return None, f"{entry.name}: an integer parameter, got {text.strip()}"
        return value, ""

    @on(Input.Submitted, "#param-value")
    def _send(self, event: Input.Submitted) -> None:
        value, error = self.parse_value(event.value)
        if value is None:
            self._status(error, error=True)
            return
        self._status(f"sending {self.selected} = {event.value.strip()}...")
        self.send(self.selected, value)

    @work(exclusive=True, group="param-set")
    async def send(self, name: str, value: float) -> None:
        try:
            outcome = await self._set_param(name, value)
        except Exception as exc:  # noqa: BLE001 - a link error is shown, the screen stays
            self._status(f"{name}: {exc}", error=True)
            return
        if outcome.accepted:
            shown = _format_param(outcome.value, self.entries()[name].is_integer) if outcome.value is not None else "?"
            self._status(f"{name} = {shown} (the vehicle confirmed)")
        else:
            kept = f"; it keeps {outcome.value:.6g}" if outcome.value is not None else ""
            self._status(f"refused: {outcome.reason or 'out of range'}{kept}", error=True)
        self.fill()

    @work(exclusive=True, group="param-refresh")
    async def action_refresh(self) -> None:
        self._status("downloading parameters...")
        try:
            await self._refresh()
        except Exception as exc:  # noqa: BLE001
            self._status(f"download failed: {exc}", error=True)
            return
        self._status(f"{len(self.entries())} parameters")
        self.fill()


def describe_mission(mission: Mission) -> list[str]:
    """One line per item, as a pilot checks a mission before flying it."""
    lines = []
    for i, it in enumerate(mission.items, start=1):
        cmd = COMMAND_NAMES.get(it.command, str(it.command)).removeprefix("MAV_CMD_")
        frame = FRAME_NAMES.get(it.frame, str(it.frame)).removeprefix("MAV_FRAME_")
        where = f"{it.x:.6g}, {it.y:.6g}, {it.z:.6g}" if it.is_positional else ""
        lines.append(f"{i:3d} {cmd:<16} {frame:<20} {where}")
    return lines


class MissionScreen(ModalScreen[None]):
    """Load a mission file (QGC WPL 110 or .plan), upload it, start it.

    Parameters
    ----------
    upload : async callable
        ``upload(mission)``; raises on failure.
    start : async callable
        ``start()``: switch to the mission (and fly it).
    path : str
        Initial file name.
    """

    BINDINGS = [Binding("escape", "dismiss(None)", "close")]

    def __init__(
        self,
        upload: Callable[[Mission], Awaitable[object]],
        start: Callable[[], Awaitable[object]],
        path: str = "",
    ) -> None:
        super().__init__()
        self._upload = upload
        self._start = start
        self.initial_path = path
        self.mission: Mission | None = None

    def compose(self) -> ComposeResult:
        with Vertical(classes="dialog wide", id="mission-box"):
            with Horizontal(classes="field"):
                yield Label("file", classes="field-label")
                yield Input(self.initial_path, placeholder="mission.plan or mission.waypoints", id="mission-path")
            with VerticalScroll(id="mission-items"):
                yield Static("", id="mission-list")
            yield Label("", id="mission-status")
            with Grid(classes="buttons", id="mission-buttons"):
                yield Button("Load (enter)", id="load")
                yield Button("Upload", id="upload", disabled=True)
                yield Button("Start", id="start", variant="warning")
                yield Button("Close (esc)", id="close")

    def on_mount(self) -> None:
        self.query_one("#mission-path", Input).focus()

    def _status(self, text: str, error: bool = False) -> None:
        label = self.query_one("#mission-status", Label)
        label.update(text)
        label.set_class(error, "field-error")

    @on(Input.Submitted, "#mission-path")
    @on(Button.Pressed, "#load")
    def load(self) -> None:
        """Read the file; a bad one names the line/field and keeps the previous mission."""
        path = self.query_one("#mission-path", Input).value.strip()
        if not path:
            self._status("give a file name", error=True)
            return
        try:
            mission = read_mission(Path(path).expanduser())
        except (MissionFileError, OSError, UnicodeDecodeError) as exc:
            self._status(str(exc), error=True)
            return
        self.mission = mission
        self.query_one("#mission-list", Static).update("\n".join(describe_mission(mission)) or "(no items)")
        self.query_one("#upload", Button).disabled = False
        self._status(f"{len(mission.items)} items loaded; upload sends them to the vehicle")

    @on(Button.Pressed, "#upload")
    @work(exclusive=True, group="mission")
    async def upload(self) -> None:
        if self.mission is None:
            self._status("load a mission first", error=True)
            return
        self._status(f"uploading {len(self.mission.items)} items...")
        try:
            await self._upload(self.mission)
        except Exception as exc:  # noqa: BLE001
            self._status(f"upload failed: {exc}", error=True)
            return
        self._status(f"uploaded {len(self.mission.items)} items; Start flies them")

    @on(Button.Pressed, "#start")
    @work(exclusive=True, group="mission")
    async def start(self) -> None:
        self._status("starting the mission...")
        try:
            await self._start()
        except Exception as exc:  # noqa: BLE001
            self._status(f"start refused: {exc}", error=True)
            return
        self._status("mission started")

    @on(Button.Pressed, "#close")
    def _close(self) -> None:
        self.dismiss(None)
