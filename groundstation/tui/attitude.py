"""An artificial horizon drawn with half-block characters.

Each terminal cell holds two square-ish "pixels" (upper and lower half of
``▀``), so the horizon moves in half-row steps.  The picture is the view from
the cockpit: rolling right tilts the horizon left-up, pitching up moves it
down.  Angles are MAVLink's (NED/FRD): roll positive right wing down, pitch
positive nose up.
"""

from __future__ import annotations

import math

from rich.segment import Segment
from rich.style import Style
from textual.reactive import reactive
from textual.strip import Strip
from textual.widget import Widget

__all__ = ["AttitudeIndicator", "horizon_cells"]

SKY = "#2f6fae"
GROUND = "#7b4a22"
MARK = "#ffd75f"
#: Pitch seen between the centre and the top edge of the picture, deg.
HALF_VIEW_DEG = 40.0


def horizon_cells(width: int, height: int, roll_rad: float, pitch_rad: float) -> list[list[tuple[bool, bool]]]:
    """Which half-cells show sky: ``cells[row][col] = (upper is sky, lower is sky)``.

    Parameters
    ----------
    width, height : int
        Size in terminal cells (>= 1).
    roll_rad, pitch_rad : float
        Attitude, rad (NED/FRD: roll right positive, pitch up positive).
        Non-finite angles draw as level.
    """
    if width < 1 or height < 1:
        raise ValueError(f"width and height must be >= 1, got {width}x{height}")
    if not (math.isfinite(roll_rad) and math.isfinite(pitch_rad)):
        roll_rad = pitch_rad = 0.0
    px_per_rad = height / math.radians(HALF_VIEW_DEG)  # `height` half-cells from centre to top
    offset = pitch_rad * px_per_rad  # pitch up: horizon below centre
    s, c = math.sin(roll_rad), math.cos(roll_rad)
    cx, cy = (width - 1) / 2.0, height  # centre in (column, half-row) units, half-rows counted downward

    def sky(col: int, half_row: int) -> bool:
        x = col - cx
        y = cy - (half_row + 0.5)  # upward
        return (y + offset) * c - x * s > 0

    return [[(sky(col, 2 * row), sky(col, 2 * row + 1)) for col in range(width)] for row in range(height)]


class AttitudeIndicator(Widget):
    """Artificial horizon with the aircraft symbol fixed in the middle.

    Repaints only when the picture changes (a new attitude that moves no
    half-cell, as on the ground, draws nothing), from one strip per row built
    once per picture.

    Attributes
    ----------
    roll_rad, pitch_rad : float
        Reactive; NaN (no attitude yet) draws level and dimmed.
    """

    DEFAULT_CSS = """
    AttitudeIndicator { height: 1fr; min-height: 3; }
    """

    roll_rad: reactive[float] = reactive(math.nan, repaint=False)
    pitch_rad: reactive[float] = reactive(math.nan, repaint=False)

    def __init__(self, *, id: str | None = None, classes: str | None = None) -> None:
        super().__init__(id=id, classes=classes)
        self._picture: tuple | None = None  # (width, height, known, cells) the strips show
        self._strips: list[Strip] = []

    def _picture_now(self) -> tuple:
        width, height = self.size
        known = math.isfinite(self.roll_rad) and math.isfinite(self.pitch_rad)
        cells = horizon_cells(width, height, self.roll_rad, self.pitch_rad) if width >= 1 and height >= 1 else []
        return width, height, known, cells

    def _show(self, picture: tuple) -> None:
        self._picture, self._strips = picture, self._draw(*picture)

    def _attitude_changed(self) -> None:
        picture = self._picture_now()
        if picture != self._picture:
            self._show(picture)
            self.refresh()

    watch_roll_rad = watch_pitch_rad = _attitude_changed

    def render_line(self, y: int) -> Strip:
        width, height = self.size
        if width < 1 or height < 1:
            return Strip.blank(width)
        if self._picture is None or self._picture[:2] != (width, height):  # first frame, or resized
            self._show(self._picture_now())
        return self._strips[y] if 0 <= y < len(self._strips) else Strip.blank(width)

    @staticmethod
    def _draw(width: int, height: int, known: bool, cells: list) -> list[Strip]:
        sky, ground = (SKY, GROUND) if known else ("#3a3a3a", "#262626")
        styles = {(up, down): Style(color=sky if up else ground, bgcolor=sky if down else ground)
                  for up in (False, True) for down in (False, True)}  # fmt: skip
        marks = {up: Style(color=MARK, bgcolor=sky if up else ground, bold=True) for up in (False, True)}
        strips = []
        for y, row in enumerate(cells):
            segments = [Segment("▀", styles[cell]) for cell in row]
            if y == (height - 1) // 2 and width >= 9:
                # the aircraft: wings and centre dot, drawn over the picture
                mid = (width - 1) // 2
                symbol = "━━━ ◆ ━━━" if width >= 15 else "━━◆━━"
                start = mid - len(symbol) // 2
                for i, ch in enumerate(symbol):
                    if ch != " " and 0 <= start + i < width:
                        segments[start + i] = Segment(ch, marks[row[start + i][0]])
            strips.append(Strip(segments, width))
        return strips
