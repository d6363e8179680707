"""``QGC WPL 110`` waypoint files (``.waypoints``, ``.txt``), as QGroundControl, Mission Planner and MAVProxy write them.

First line ``QGC WPL 110``; then one row per item with twelve tab-separated
columns ``INDEX CURRENT_WP COORD_FRAME COMMAND PARAM1 PARAM2 PARAM3 PARAM4
PARAM5/X/LATITUDE PARAM6/Y/LONGITUDE PARAM7/Z/ALTITUDE AUTOCONTINUE``
(mavlink.io, "File Formats").  By the convention Mission Planner and
ArduPilot follow, **row 0 is the home position**, not a place to fly: it is
read into `Mission.home` and written from it; a home row at latitude 0,
longitude 0 reads as "no home", and a mission without home is written with
such a row.  Blank lines and ``#`` comments are skipped, columns may be
separated by any whitespace (as pymavlink's reader accepts); floats are
written with the shortest digits that round-trip exactly, NaN as ``NaN``.
"""

from __future__ import annotations

import math
import re
from decimal import Decimal
from typing import Any

from groundstation.missions.errors import MissionFileError
from groundstation.missions.model import (
    DO_JUMP,
    FRAME_GLOBAL,
    GLOBAL_FRAMES,
    NAV_WAYPOINT,
    Home,
    Mission,
    MissionItem,
    home_or_none,
    jump_from_file,
    jump_to_file,
)
from groundstation.missions.validation import item_problems

__all__ = ["WPL_HEADER", "format_wpl", "parse_wpl"]


WPL_HEADER = "QGC WPL 110"


_WPL_COLUMNS = (
    ("index", int),
    ("current", int),
    ("frame", int),
    ("command", int),
    ("param1", float),
    ("param2", float),
    ("param3", float),
    ("param4", float),
    ("x", float),
    ("y", float),
    ("z", float),
    ("autocontinue", int),
)
_INT_RE = re.compile(r"[+-]?\d+\Z")
_FLOAT_RE = re.compile(r"[+-]?(\d+\.?\d*([eE][+-]?\d+)?|\.\d+([eE][+-]?\d+)?|nan|inf|infinity)\Z", re.IGNORECASE)


def _fmt_float(v: float) -> str:
    """Shortest exact decimal in positional notation; NaN as ``NaN``."""
    if math.isnan(v):
        return "NaN"
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return format(Decimal(repr(v)), "f")


def parse_wpl(text: str, path: str = "<string>") -> Mission:
    """Parse a ``QGC WPL 110`` waypoint file.

    Parameters
    ----------
    text : str
        The file's content.
    path : str, optional
        Name used in error messages.

    Returns
    -------
    Mission
        Row 0 becomes :attr:`Mission.home` (None if it is at latitude 0,
        longitude 0); rows 1.. become the items.

    Raises
    ------
    MissionFileError
        On the first problem found, with the 1-based line number as
        ``location``: wrong header, wrong column count, a non-numeric field,
        an index out of sequence, a row 0 that is not a home position, or
        any item problem that :func:`validate` reports.
    """
    lines = text.splitlines()
    header = lines[0].lstrip("\ufeff").strip() if lines else ""
    if header != WPL_HEADER:
        if header.startswith("QGC WPL"):
            msg = f"unsupported waypoint file version {header!r}; only {WPL_HEADER!r} is supported"
        else:
            msg = f"expected first line {WPL_HEADER!r}, got {header[:40]!r}"
        raise MissionFileError(path, 1, "header", msg)

    home: Home | None = None
    items: list[MissionItem] = []
    seq = 0
    for lineno, raw in enumerate(lines[1:], start=2):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        cols = line.split()
        if len(cols) != len(_WPL_COLUMNS):
            raise MissionFileError(
                path, lineno, "row", f"expected {len(_WPL_COLUMNS)} tab-separated columns, got {len(cols)}"
            )
        values: dict[str, Any] = {}
        for col, ((name, kind), token) in enumerate(zip(_WPL_COLUMNS, cols, strict=True), start=1):
            if kind is int:
                if not _INT_RE.match(token):
                    raise MissionFileError(path, lineno, name, f"column {col}: expected an integer, got {token!r}")
                values[name] = int(token)
            else:
                if not _FLOAT_RE.match(token):
                    raise MissionFileError(path, lineno, name, f"column {col}: expected a number, got {token!r}")
                values[name] = float(token)
        if values["index"] != seq:
            raise MissionFileError(path, lineno, "index", f"expected index {seq}, got {values['index']}")
        for name in ("current", "autocontinue"):
            if values[name] not in (0, 1):
                raise MissionFileError(path, lineno, name, f"must be 0 or 1, got {values[name]}")

        if seq == 0:
            # Home row.  Mission Planner once wrote command 0 there; pymavlink
            # accepts that too.
            if values["command"] not in (0, NAV_WAYPOINT):
                raise MissionFileError(
                    path,
                    lineno,
                    "command",
                    f"row 0 must be the home position (command 16, NAV_WAYPOINT), got command {values['command']}",
                )
            if values["frame"] not in GLOBAL_FRAMES:
                raise MissionFileError(
                    path, lineno, "frame", f"row 0 (home) must be in a global frame (0, 3, 5 or 6), got {values['frame']}"
                )
            lat, lon, alt = values["x"], values["y"], values["z"]
            for field, v, limit, label in (("x", lat, 90.0, "latitude"), ("y", lon, 180.0, "longitude")):
                if not math.isfinite(v):
                    raise MissionFileError(path, lineno, field, f"home {label} must be finite, got {v!r}")
                if not -limit <= v <= limit:
                    raise MissionFileError(
                        path, lineno, field, f"home {label} {v!r} out of range [-{limit:g}, {limit:g}] degrees"
                    )
            if not math.isfinite(alt):
                raise MissionFileError(path, lineno, "z", f"home altitude must be finite, got {alt!r}")
            home = home_or_none(lat, lon, alt)
        else:
            item = MissionItem(
                command=values["command"],
                frame=values["frame"],
                param1=values["param1"],
                param2=values["param2"],
                param3=values["param3"],
                param4=values["param4"],
                x=values["x"],
                y=values["y"],
                z=values["z"],
                autocontinue=bool(values["autocontinue"]),
            )
            if item.command == DO_JUMP and item.param1 < 1:
                raise MissionFileError(path, lineno, "param1", f"DO_JUMP to row {item.param1:g}: row 0 is the home "
                                       "position, the mission's items are rows 1 and on")  # fmt: skip
            item = jump_from_file(item)  # the file counts home as row 0; a Mission, as PX4, the first item
            problems = item_problems(item)
            if problems:
                field, message = problems[0]
                raise MissionFileError(path, lineno, field, message)
            items.append(item)
        seq += 1
    return Mission(tuple(items), home)


def format_wpl(mission: Mission, home: Home | None = None) -> str:
    """Format a mission as ``QGC WPL 110`` text.

    Parameters
    ----------
    mission : Mission
        The mission.  It is not validated here (see :func:`write_mission`).
    home : Home, optional
        Home to write in row 0 instead of ``mission.home``.

    Returns
    -------
    str
        Header, a home row 0 (``0 1 0 16 0 0 0 0 lat lon alt 1``, all zero
        when there is no home, as Mission Planner writes it) and one
        tab-separated row per item, each ending in ``\\n``.
    """
    home = home if home is not None else mission.home
    lines = [WPL_HEADER]
    lat, lon, alt = (home.latitude_deg, home.longitude_deg, home.altitude_m) if home else (0.0, 0.0, 0.0)
    rows: list[tuple[Any, ...]] = [(0, 1, FRAME_GLOBAL, NAV_WAYPOINT, 0.0, 0.0, 0.0, 0.0, lat, lon, alt, 1)]
    for seq, it in enumerate(mission.items, start=1):
        it = jump_to_file(it)  # DO_JUMP targets as rows (home is row 0)
        rows.append((seq, 0, it.frame, it.command, *it.params, int(it.autocontinue)))
    for row in rows:
        ints = "\t".join(str(v) for v in row[:4])
        floats = "\t".join(_fmt_float(v) for v in row[4:11])
        lines.append(f"{ints}\t{floats}\t{row[11]}")
    return "\n".join(lines) + "\n"
