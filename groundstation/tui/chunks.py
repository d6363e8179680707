"""One-line bars that wrap between their pieces instead of being cut at the terminal's edge.

A bar (link, status, RC banner, keys) is a list of pieces ("chunks") of
styled text, most important first.  `wrap_chunks` lays them out on as many
lines as the width needs, breaking only between pieces; a piece wider than a
whole line is cut with an ellipsis.  Nothing falls off the right edge
unannounced.
"""

from __future__ import annotations

from rich.text import Text

__all__ = ["SEPARATOR", "join_chunks", "wrap_chunks"]

SEPARATOR = "  "


def join_chunks(chunks: list[Text], separator: str = SEPARATOR) -> Text:
    """All pieces on one line (what the tests read, and the bar at any width that fits it)."""
    return Text(separator, no_wrap=True).join(chunks)


def wrap_chunks(chunks: list[Text], width: int, separator: str = SEPARATOR) -> list[Text]:
    """The pieces laid out in lines of at most ``width`` cells, breaking only between pieces.

    Parameters
    ----------
    chunks : list of Text
    width : int
        Cells per line (>= 1).
    separator : str
        Between two pieces on one line.

    Returns
    -------
    list of Text
        At least one line.
    """
    if width < 1:
        raise ValueError(f"width must be >= 1, got {width}")
    lines: list[Text] = []
    line: Text | None = None
    for chunk in chunks:
        if chunk.cell_len == 0:
            continue
        if chunk.cell_len > width:
            chunk = chunk.copy()
            chunk.truncate(width, overflow="ellipsis")
        if line is not None and line.cell_len + len(separator) + chunk.cell_len <= width:
            line.append(separator)
            line.append_text(chunk)
            continue
        if line is not None:
            lines.append(line)
        line = Text(no_wrap=True)
        line.append_text(chunk)
    lines.append(line if line is not None else Text())
    return lines
