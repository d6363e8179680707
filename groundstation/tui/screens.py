"""The ground station's small pop-up screens: help, confirmation, choices, setpoint.

The parameter and mission screens have their own modules
(`groundstation.tui.param_screen`, `groundstation.tui.mission_screen`).

Each screen is handed the callables it needs (reading the parameter cache,
setting a parameter, uploading a mission...) instead of reaching into the
app: they are tested on their own, and none of them speaks MAVLink.  Long
operations run in workers, so the screen stays live while the link works.
"""

from __future__ import annotations

from collections.abc import Callable

from rich.text import Text
from textual import on
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.screen import ModalScreen
from textual.widgets import Button, Input, Label, OptionList, Static

from groundstation.tui.setpoint import FIELDS, Fence, LocalTarget, parse_setpoint

__all__ = ["ChoiceScreen", "ConfirmScreen", "HelpScreen", "SetpointScreen"]


class HelpScreen(ModalScreen[None]):
    """Every key binding, and what the screen shows."""

    BINDINGS = [Binding("escape,question_mark,q", "dismiss", "close")]

    TEXT = """\
[b]Flying[/b]
 a  arm / disarm (asks first)        t  take off to MIS_TAKEOFF_ALT
 l  land                             h  hold (AUTO.LOITER)
 r  return to launch                 m  flight mode...
 c  controller LQG / SDRE (QP_CTRL)  s  go to x, y, altitude, yaw (local)
 n  mission: enter load, u upload, g start (asks first), f file name
 p  parameters: / filter, enter edit and send, ctrl+r reload
[b]RC override[/b]: o toggles it; the screen's border turns red while on
 w / x  throttle up / down (stays)   q / e  yaw left / right
 ↑ / ↓  pitch forward / back         ← / →  roll left / right
 space  centre the sticks now        (roll, pitch, yaw spring back)
 RC_CHANNELS_OVERRIDE at 20 Hz; off releases channels 1-8 to the radio.
[b]Screen[/b]
 link: heartbeat age, packets lost (sequence numbers), radio RSSI
 state: mode, armed, landed, failsafes, battery, controller time, deadline
 misses, rt: simulated s per wall s (yellow "host too slow": it skips)
 position: x/y dimmed, "not observed", without a working position sensor;
 the sensors fitted; the mission item flown and the items reached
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
