"""The parameter screen: filter by name, read what a parameter means, type a value, send it.

Handed the callables it needs (the cache, a download, a set), it never
speaks MAVLink.  Each parameter's unit and description come from
`autopilot.wire.param_meta`, quadpilot's one table of them; another
autopilot's parameters have none and show none.
"""

from __future__ import annotations

import math
from collections.abc import Awaitable, Callable
from dataclasses import dataclass

from rich.text import Text
from textual import on, work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.screen import ModalScreen
from textual.widgets import DataTable, Input, Label

from autopilot.wire.param_meta import param_meta

__all__ = ["FILTER_CHARACTERS", "ParamEntry", "ParamScreen", "ParamSetOutcome", "format_param"]

#: What a parameter name can hold (MAVLink: 16 printable characters; every autopilot uses these): the filter
#: takes nothing else, so a stray key cannot empty the table.
FILTER_CHARACTERS = r"[A-Za-z0-9_]*"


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


def format_param(value: float, is_integer: bool) -> str:
    """A value as the table shows it (integers whole, floats to 6 significant digits)."""
    if is_integer and math.isfinite(value):
        return str(int(value))
    return f"{value:.6g}"


def describe_param(name: str) -> str:
    """``"MPC_XY_CRUISE (m/s): horizontal cruise speed"``, or the bare name when quadpilot does not know it."""
    meta = param_meta(name)
    if meta is None:
        return f"{name}: no description (not one of quadpilot's parameters)"
    unit = f" ({meta.unit})" if meta.unit else ""
    return f"{name}{unit}: {meta.description}"


class ParamScreen(ModalScreen[None]):
    """All parameters: filter by name, select one, type a value, enter sends it.

    ``/`` always goes back to the filter (and selects it, so typing replaces it); the filter takes only
    the characters of parameter names, and says how many match, or that none does.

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
        Binding("slash", "focus_filter", "filter", priority=True),  # before the focused input takes it as text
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
            yield Input(placeholder="filter by name (e.g. GF_, LQR)", id="param-filter", restrict=FILTER_CHARACTERS)
            yield Label("", id="param-count", classes="hint")
            yield DataTable(id="param-table", cursor_type="row", zebra_stripes=True)
            yield Label("", id="param-help")
            with Horizontal(classes="field"):
                yield Label("—", id="param-name", classes="field-label")
                yield Input(placeholder="new value, enter sends", id="param-value")
            yield Label("", id="param-status")
            yield Label("/ filter   enter edit / send   ctrl+r reload   esc close", classes="hint")

    def on_mount(self) -> None:
        table = self.query_one(DataTable)
        table.add_column("name", key="name")
        table.add_column("value", key="value")
        table.add_column("unit", key="unit")
        table.add_column("description", key="description")
        self.fill()
        self.action_refresh()  # the cache may hold a few values read one by one: get them all (milliseconds)
        self.query_one("#param-filter", Input).focus()

    def fill(self) -> None:
        """The table from the cache, filtered; the count line says what the filter kept."""
        table = self.query_one(DataTable)
        typed = self.query_one("#param-filter", Input).value.strip()
        wanted = typed.upper()
        table.clear()
        entries = self.entries()
        for name, entry in sorted(entries.items()):
            if wanted in name.upper():
                meta = param_meta(name)
                table.add_row(name, format_param(entry.value, entry.is_integer),
                              meta.unit if meta else "", meta.description if meta else "", key=name)  # fmt: skip
        count = self.query_one("#param-count", Label)
        if not typed:
            count.update(f"{len(entries)} parameters")
        elif table.row_count:
            count.update(f"{table.row_count} of {len(entries)} match {typed!r}")
        else:
            count.update(Text(f"no parameter matches {typed!r} (of {len(entries)}); / to change the filter",
                              style="bold yellow"))  # fmt: skip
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
        box = self.query_one("#param-filter", Input)
        box.focus()
        box.select_all()  # a new search replaces the old one; arrows keep it

    @on(DataTable.RowHighlighted)
    def _highlighted(self, event: DataTable.RowHighlighted) -> None:
        # moving through the table previews a parameter; a refill must not replace what is being typed
        if event.row_key.value is not None and not self.query_one("#param-value", Input).has_focus:
            self.select(event.row_key.value, focus=False)

    @on(DataTable.RowSelected)
    def _selected(self, event: DataTable.RowSelected) -> None:
        self.select(event.row_key.value)

    def select(self, name: str, focus: bool = True) -> None:
        """Make ``name`` the parameter being edited (its description shown in full)."""
        entry = self.entries().get(name)
        if entry is None:
            return
        self.selected = name
        self.query_one("#param-name", Label).update(name)
        self.query_one("#param-help", Label).update(describe_param(name))
        box = self.query_one("#param-value", Input)
        box.value = format_param(entry.value, entry.is_integer)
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
            shown = format_param(outcome.value, self.entries()[name].is_integer) if outcome.value is not None else "?"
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
