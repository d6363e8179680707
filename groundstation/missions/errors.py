"""The error a mission file reader raises: which file, where in it, which field, what is wrong."""

from __future__ import annotations

__all__ = ["MissionFileError"]


class MissionFileError(ValueError):
    """A mission file cannot be read.

    Attributes
    ----------
    path : str
        The file (or ``"<string>"`` for text parsed directly).
    location : int or str
        Where in the file: a 1-based line number for ``QGC WPL`` files, a
        JSON path such as ``"mission.items[3].params[4]"`` for ``.plan``
        files (or ``"line L, column C"`` for a JSON syntax error).
    field : str
        The offending field, e.g. ``"param1"``, ``"x"``, ``"command"``,
        ``"header"``, ``"fileType"``.
    message : str
        What is wrong, in words.

    Notes
    -----
    ``str(err)`` holds all four: ``"path: line 3: param1: ..."``, or
    ``"path: mission.items[2].command: ..."`` when the JSON path ends with the field.
    """

    def __init__(self, path: str, location: int | str, field: str, message: str):
        self.path = str(path)
        self.location = location
        self.field = field
        self.message = message
        where = f"line {location}" if isinstance(location, int) else str(location)
        if where != field and not where.endswith(f".{field}"):  # a JSON path already ends with its field
            where = f"{where}: {field}"
        super().__init__(f"{self.path}: {where}: {message}")
