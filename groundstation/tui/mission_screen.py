"""The mission screen: load a file, check its items, upload them, start them, follow the progress.

Handed the callables it needs (upload, start, the vehicle's progress), it
never speaks MAVLink.  Positions are printed finely enough to tell apart
points a few metres apart: latitude and longitude to 1e-7 degree (about
1 cm, the resolution of MISSION_ITEM_INT), local metres to the centimetre.
"""

from __future__ import annotations

from collections.abc import Awaitable, Callable
from pathlib import Path

from textual import on, work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Grid, Horizontal, Vertical, VerticalScroll
from textual.screen import ModalScreen
from textual.widgets import Button, Input, Label, Static

from groundstation.missions import (
    COMMAND_NAMES,
    FRAME_GLOBAL,
    GLOBAL_FRAMES,
    LOCAL_FRAMES,
    Mission,
    MissionFileError,
    MissionItem,
    read_mission,
)
from groundstation.tui.progress import MissionView, format_mission
from groundstation.tui.screens import ConfirmScreen

__all__ = ["MissionScreen", "describe_item", "describe_mission"]

#: How often the screen redraws the vehicle's progress, s.
PROGRESS_PERIOD_S = 0.5


def describe_item(it: MissionItem) -> str:
    """Where an item flies to: ``lat 47.3977419 lon 8.5455941 alt 3.00 m rel`` or ``N +5.00 E +0.00 D -3.00 m``."""
    if not it.is_positional:
        return ""
    if it.frame in GLOBAL_FRAMES:
        ref = "AMSL" if it.frame == FRAME_GLOBAL else "rel"  # above sea level, or above home
        return f"lat {it.x:.7f} lon {it.y:.7f} alt {it.z:.2f} m {ref}"
    if it.frame in LOCAL_FRAMES:
        return f"N {it.x:+.2f} E {it.y:+.2f} D {it.z:+.2f} m"
    return f"{it.x:.7g}, {it.y:.7g}, {it.z:.7g} (frame {it.frame})"


def describe_mission(mission: Mission, progress: MissionView | None = None) -> list[str]:
    """One line per item (numbered from 1), as a pilot checks a mission; ``▶`` flying, ``✓`` reached."""
    current = None if progress is None else progress.current
    reached = set() if progress is None else set(progress.reached)
    lines = []
    for i, it in enumerate(mission.items, start=1):
        cmd = COMMAND_NAMES.get(it.command, str(it.command)).removeprefix("MAV_CMD_")
        mark = "▶" if i == current else ("✓" if i in reached else " ")
        lines.append(f"{mark}{i:3d} {cmd:<16} {describe_item(it)}".rstrip())
    return lines


class MissionScreen(ModalScreen[None]):
    """Load a mission file (QGC WPL 110 or .plan), upload it, start it, follow it.

    Keys: enter loads the file named; then ``u`` uploads, ``g`` starts (after a yes), ``f`` goes back to
    the file name. The buttons do the same.

    Parameters
    ----------
    upload : async callable
        ``upload(mission)``; raises on failure.
    start : async callable
        ``start()``: switch to the mission (and fly it).
    path : str
        Initial file name.
    progress : callable, optional
        The vehicle's `MissionView` now (the list marks the item flown and those reached).
    """

    BINDINGS = [
        Binding("escape", "dismiss(None)", "close"),
        Binding("u", "upload", "upload"),
        Binding("g", "start", "start"),
        Binding("f", "focus_path", "file"),
    ]

    def __init__(
        self,
        upload: Callable[[Mission], Awaitable[object]],
        start: Callable[[], Awaitable[object]],
        path: str = "",
        progress: Callable[[], MissionView] | None = None,
    ) -> None:
        super().__init__()
        self._upload = upload
        self._start = start
        self._progress = progress
        self.initial_path = path
        self.mission: Mission | None = None

    def compose(self) -> ComposeResult:
        with Vertical(classes="dialog wide", id="mission-box"):
            with Horizontal(classes="field"):
                yield Label("file", classes="field-label")
                yield Input(self.initial_path, placeholder="mission.plan or mission.waypoints", id="mission-path",
                            select_on_focus=False)  # fmt: skip
            with VerticalScroll(id="mission-items"):
                yield Static("", id="mission-list")
            yield Label("", id="mission-progress")
            yield Label("", id="mission-status")
            with Grid(classes="buttons", id="mission-buttons"):
                yield Button("Load (enter)", id="load")
                yield Button("Upload (u)", id="upload", disabled=True)
                yield Button("Start (g)", id="start", variant="warning")
                yield Button("Close (esc)", id="close")
            yield Label("enter load   u upload   g start   f file name   esc close", classes="hint")

    def on_mount(self) -> None:
        self.query_one("#mission-path", Input).focus()
        self.show_progress()
        if self._progress is not None:
            self.set_interval(PROGRESS_PERIOD_S, self.show_progress)

    def progress(self) -> MissionView | None:
        return None if self._progress is None else self._progress()

    def show_progress(self) -> None:
        """The vehicle's item and the items reached, in the list and under it."""
        view = self.progress()
        self.query_one("#mission-progress", Label).update(format_mission(view) if view is not None else "")
        if self.mission is not None:
            self.query_one("#mission-list", Static).update("\n".join(describe_mission(self.mission, view))
                                                           or "(no items)")  # fmt: skip

    def _status(self, text: str, error: bool = False) -> None:
        label = self.query_one("#mission-status", Label)
        label.update(text)
        label.set_class(error, "field-error")

    def action_focus_path(self) -> None:
        box = self.query_one("#mission-path", Input)
        box.focus()
        box.cursor_position = len(box.value)  # to edit the name, not to retype it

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
        self.show_progress()
        self.query_one("#upload", Button).disabled = False
        self.query_one("#mission-items").focus()  # u, g, f are keys again, not text
        n = len(mission.items)
        self._status(f"{n} item{'s' if n != 1 else ''} loaded; u uploads them to the vehicle")

    def action_upload(self) -> None:
        self.upload()

    def action_start(self) -> None:
        def answered(yes: bool | None) -> None:
            if yes:
                self.start()

        self.app.push_screen(ConfirmScreen("Start the mission? The vehicle flies it from the first item."),
                             answered)  # fmt: skip

    @on(Button.Pressed, "#upload")
    @work(exclusive=True, group="mission")
    async def upload(self) -> None:
        if self.mission is None:
            self._status("load a mission first", error=True)
            return
        n = len(self.mission.items)
        self._status(f"uploading {n} items...")
        try:
            await self._upload(self.mission)
        except Exception as exc:  # noqa: BLE001
            self._status(f"upload failed: {exc}", error=True)
            return
        self._status(f"uploaded {n} items; g starts them")

    @on(Button.Pressed, "#start")
    def _start_pressed(self) -> None:
        self.action_start()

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
