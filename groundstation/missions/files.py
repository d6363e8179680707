"""Mission files on disk in either format: read by content, written by suffix after validation."""

from __future__ import annotations

import os
from pathlib import Path

from groundstation.missions.model import Home, Mission
from groundstation.missions.plan import format_plan, parse_plan
from groundstation.missions.validation import validate
from groundstation.missions.wpl import format_wpl, parse_wpl

__all__ = ["read_mission", "write_mission"]


_WPL_SUFFIXES = (".waypoints", ".txt")
_PLAN_SUFFIXES = (".plan",)


def read_mission(path: str | os.PathLike[str]) -> Mission:
    """Read a mission file in either format.

    Parameters
    ----------
    path : str or path-like
        The file.

    Returns
    -------
    Mission

    Raises
    ------
    MissionFileError
        If the file is malformed or holds something unsupported.
    OSError
        If the file cannot be read.

    Notes
    -----
    The format is chosen by content: a first line starting ``QGC WPL`` is a
    waypoint file, a first non-blank character ``{`` a plan.  Otherwise the
    suffix decides (``.plan`` → plan, anything else → waypoint file), so the
    error names what that format expected.
    """
    p = Path(path)
    text = p.read_text(encoding="utf-8-sig")
    head = text.lstrip()
    if head.startswith("QGC WPL"):
        return parse_wpl(text, str(p))
    if head.startswith("{") or p.suffix.lower() in _PLAN_SUFFIXES:
        return parse_plan(text, str(p))
    return parse_wpl(text, str(p))


def write_mission(
    mission: Mission,
    path: str | os.PathLike[str],
    format: str | None = None,
    *,
    home: Home | None = None,
) -> None:
    """Validate a mission and write it to a file.

    Parameters
    ----------
    mission : Mission
        The mission.
    path : str or path-like
        Destination; overwritten.
    format : {None, "wpl", "plan"}, optional
        File format.  None picks it by suffix: ``.waypoints`` or ``.txt``
        → ``QGC WPL 110``, ``.plan`` → QGroundControl plan.
    home : Home, optional
        Home to write instead of ``mission.home``.

    Raises
    ------
    ValueError
        If the format is unknown or cannot be inferred, or the mission (with
        ``home``, if given) fails :func:`validate`; nothing is written then.
    """
    p = Path(path)
    if format is None:
        suffix = p.suffix.lower()
        if suffix in _WPL_SUFFIXES:
            format = "wpl"
        elif suffix in _PLAN_SUFFIXES:
            format = "plan"
        else:
            raise ValueError(
                f"cannot infer mission format from suffix {p.suffix!r} of {str(p)!r}; "
                "use .waypoints/.txt or .plan, or pass format='wpl' or 'plan'"
            )
    if format not in ("wpl", "plan"):
        raise ValueError(f"unknown mission format {format!r}; expected 'wpl' or 'plan'")
    effective = Mission(mission.items, home if home is not None else mission.home)
    problems = validate(effective)
    if problems:
        listing = "; ".join(str(pr) for pr in problems[:10])
        more = f" (and {len(problems) - 10} more)" if len(problems) > 10 else ""
        raise ValueError(f"not writing invalid mission to {str(p)!r}: {listing}{more}")
    text = format_wpl(effective) if format == "wpl" else format_plan(effective)
    with open(p, "w", encoding="utf-8", newline="\n") as fh:
        fh.write(text)
