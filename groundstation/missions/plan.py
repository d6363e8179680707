"""QGroundControl ``.plan`` JSON files.

``{"fileType": "Plan", "version": 1, "groundStation": ..., "mission": {...},
"geoFence": {...}, "rallyPoints": {...}}``; ``mission`` has ``version`` 2,
``firmwareType``, ``vehicleType``, ``cruiseSpeed``, ``hoverSpeed``,
``plannedHomePosition`` ``[lat, lon, AMSL alt]`` and ``items``.  A
``SimpleItem`` has ``autoContinue``, ``command``, ``doJumpId``, ``frame``,
``params`` (seven numbers; ``null`` stands for NaN) and ``type``.
``ComplexItem`` entries (survey, corridor scan, structure scan) are
rejected: they are QGroundControl-side generators, not MAVLink items.
Non-empty geofence and rally points are ignored with a `UserWarning`.  As
in WPL files, a home at latitude 0, longitude 0 means "no home".
"""

from __future__ import annotations

import json
import math
import warnings
from typing import Any

from autopilot.wire._dialect import mavlink
from groundstation.missions.errors import MissionFileError
from groundstation.missions.model import DO_JUMP, Home, Mission, MissionItem, home_or_none, jump_from_file, jump_to_file
from groundstation.missions.validation import item_problems

__all__ = ["format_plan", "parse_plan"]


_DEFAULT_CRUISE_SPEED = 15.0  # QGroundControl's defaults
_DEFAULT_HOVER_SPEED = 5.0


_PARAM_FIELDS = ("param1", "param2", "param3", "param4", "x", "y", "z")
_PLAN_FIELD_KEYS = {"command": "command", "frame": "frame", "autocontinue": "autoContinue"}


def _reject_constant(name: str) -> Any:
    raise ValueError(f"{name} is not valid JSON")


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _is_integer(v: Any) -> bool:
    return (isinstance(v, int) and not isinstance(v, bool)) or (isinstance(v, float) and v.is_integer())


def _json_type(v: Any) -> str:
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "a boolean"
    if isinstance(v, (int, float)):
        return "a number"
    if isinstance(v, str):
        return "a string"
    if isinstance(v, list):
        return "an array"
    return "an object"


class _PlanReader:
    def __init__(self, path: str):
        self.path = path

    def error(self, location: str, field: str, message: str) -> MissionFileError:
        return MissionFileError(self.path, location, field, message)

    def require(self, obj: dict[str, Any], key: str, where: str, check, expected: str) -> Any:
        loc = f"{where}.{key}" if where else key
        if key not in obj:
            raise self.error(loc, key, f"missing required key {key!r}")
        value = obj[key]
        if not check(value):
            raise self.error(loc, key, f"expected {expected}, got {_json_type(value)} {value!r}"[:200])
        return value

    def optional(self, obj: dict[str, Any], key: str, where: str, check, expected: str) -> None:
        if key in obj and not check(obj[key]):
            raise self.error(f"{where}.{key}", key, f"expected {expected}, got {_json_type(obj[key])}")

    def read(self, text: str) -> Mission:
        try:
            doc = json.loads(text, parse_constant=_reject_constant)
        except json.JSONDecodeError as exc:
            raise self.error(f"line {exc.lineno}, column {exc.colno}", "json", f"not valid JSON: {exc.msg}") from None
        except ValueError as exc:
            raise self.error("<root>", "json", f"not valid JSON: {exc}") from None
        if not isinstance(doc, dict):
            raise self.error("<root>", "json", f"expected a JSON object, got {_json_type(doc)}")

        file_type = self.require(doc, "fileType", "", lambda v: isinstance(v, str), "a string")
        if file_type != "Plan":
            raise self.error("fileType", "fileType", f"expected 'Plan', got {file_type!r}")
        version = self.require(doc, "version", "", _is_number, "a number")
        if version != 1:
            raise self.error("version", "version", f"unsupported Plan file version {version!r}; expected 1")
        self.require(doc, "groundStation", "", lambda v: isinstance(v, str), "a string")
        mission = self.require(doc, "mission", "", lambda v: isinstance(v, dict), "an object")
        for key in ("geoFence", "rallyPoints"):
            self.optional(doc, key, "", lambda v: isinstance(v, dict), "an object")
        self._warn_ignored(doc)

        mversion = self.require(mission, "version", "mission", _is_number, "a number")
        if mversion != 2:
            raise self.error("mission.version", "version", f"unsupported mission version {mversion!r}; expected 2")
        self.require(mission, "firmwareType", "mission", _is_integer, "an integer (MAV_AUTOPILOT)")
        self.optional(mission, "vehicleType", "mission", _is_integer, "an integer (MAV_TYPE)")
        self.optional(mission, "cruiseSpeed", "mission", _is_number, "a number")
        self.optional(mission, "hoverSpeed", "mission", _is_number, "a number")
        home = self._home(mission)
        raw_items = self.require(mission, "items", "mission", lambda v: isinstance(v, list), "an array")
        items = tuple(self._item(raw, f"mission.items[{i}]") for i, raw in enumerate(raw_items))
        return Mission(items, home)

    def _warn_ignored(self, doc: dict[str, Any]) -> None:
        fence = doc.get("geoFence") or {}
        rally = doc.get("rallyPoints") or {}
        if fence.get("polygons") or fence.get("circles") or fence.get("polygon"):
            warnings.warn(f"{self.path}: geoFence is not supported and was ignored", UserWarning, stacklevel=4)
        if rally.get("points"):
            warnings.warn(f"{self.path}: rallyPoints are not supported and were ignored", UserWarning, stacklevel=4)

    def _home(self, mission: dict[str, Any]) -> Home | None:
        where = "mission.plannedHomePosition"
        php = self.require(
            mission,
            "plannedHomePosition",
            "mission",
            lambda v: isinstance(v, list) and len(v) == 3,
            "an array [latitude, longitude, altitude]",
        )
        for j, (v, label, limit) in enumerate(
            zip(php, ("latitude", "longitude", "altitude"), (90.0, 180.0, None), strict=True)
        ):
            if not _is_number(v):
                raise self.error(f"{where}[{j}]", label, f"home {label} must be a number, got {_json_type(v)}")
            if limit is not None and not -limit <= v <= limit:
                raise self.error(f"{where}[{j}]", label, f"home {label} {v!r} out of range [-{limit:g}, {limit:g}]")
        return home_or_none(float(php[0]), float(php[1]), float(php[2]))

    def _item(self, raw: Any, where: str) -> MissionItem:
        if not isinstance(raw, dict):
            raise self.error(where, "item", f"expected an object, got {_json_type(raw)}")
        kind = self.require(raw, "type", where, lambda v: isinstance(v, str), "a string")
        if kind == "ComplexItem":
            sub = raw.get("complexItemType", "?")
            raise self.error(
                f"{where}.type",
                "type",
                f"ComplexItem ({sub!r}) is not supported; only SimpleItem. "
                "Convert it in QGroundControl or export the mission as a QGC WPL 110 .waypoints file",
            )
        if kind != "SimpleItem":
            raise self.error(f"{where}.type", "type", f"unknown item type {kind!r}; expected 'SimpleItem'")
        auto = self.require(raw, "autoContinue", where, lambda v: isinstance(v, bool), "true or false")
        command = self.require(raw, "command", where, _is_integer, "an integer (MAV_CMD)")
        frame = self.require(raw, "frame", where, _is_integer, "an integer (MAV_FRAME)")
        self.optional(raw, "doJumpId", where, _is_integer, "an integer")
        params = self.require(
            raw, "params", where, lambda v: isinstance(v, list) and len(v) == 7, "an array of 7 numbers or nulls"
        )
        values: list[float] = []
        for j, v in enumerate(params):
            if v is None:
                values.append(math.nan)
            elif _is_number(v):
                values.append(float(v))
            else:
                raise self.error(
                    f"{where}.params[{j}]", _PARAM_FIELDS[j], f"expected a number or null, got {_json_type(v)} {v!r}"
                )
        item = MissionItem(int(command), int(frame), *values, autocontinue=auto)
        if item.command == DO_JUMP and item.param1 < 1:
            raise self.error(f"{where}.params[0]", "param1", f"DO_JUMP to item {item.param1:g}: QGroundControl "
                             "numbers the items from 1 (doJumpId; 0 is the planned home)")  # fmt: skip
        item = jump_from_file(item)  # the plan counts from 1 (doJumpId); a Mission, as PX4, from 0
        problems = item_problems(item)
        if problems:
            field, message = problems[0]
            if field in _PARAM_FIELDS:
                loc = f"{where}.params[{_PARAM_FIELDS.index(field)}]"
            else:
                loc = f"{where}.{_PLAN_FIELD_KEYS.get(field, field)}"
            raise self.error(loc, field, message)
        return item


def parse_plan(text: str, path: str = "<string>") -> Mission:
    """Parse a QGroundControl ``.plan`` file.

    Parameters
    ----------
    text : str
        The file's content.
    path : str, optional
        Name used in error messages.

    Returns
    -------
    Mission
        Items from ``mission.items`` (``null`` params read as NaN), home from
        ``mission.plannedHomePosition`` (None at latitude 0, longitude 0).
        ``cruiseSpeed``, ``hoverSpeed``, ``firmwareType``, ``vehicleType``,
        QGroundControl's display-only item keys (``Altitude``,
        ``AltitudeMode``, ``AMSLAltAboveTerrain``) and ``doJumpId`` are
        checked for type but not kept.

    Raises
    ------
    MissionFileError
        On the first problem found, with a JSON path such as
        ``"mission.items[3].params[4]"`` as ``location``: invalid JSON (then
        the location is ``"line L, column C"``), ``fileType`` not
        ``"Plan"``, unsupported versions, missing or mistyped keys, a
        ``ComplexItem``, or any item problem that :func:`validate` reports.

    Warns
    -----
    UserWarning
        If the plan has a non-empty geofence or rally points, which are
        ignored.
    """
    return _PlanReader(path).read(text)


def _json_float(v: float) -> float | None:
    return None if math.isnan(v) else v


def format_plan(
    mission: Mission,
    home: Home | None = None,
    *,
    firmware_type: int = mavlink.MAV_AUTOPILOT_GENERIC,
    vehicle_type: int = mavlink.MAV_TYPE_QUADROTOR,
    cruise_speed: float = _DEFAULT_CRUISE_SPEED,
    hover_speed: float = _DEFAULT_HOVER_SPEED,
    ground_station: str = "quadpilot",
) -> str:
    """Format a mission as a QGroundControl ``.plan`` JSON document.

    Parameters
    ----------
    mission : Mission
        The mission.  It is not validated here (see :func:`write_mission`).
    home : Home, optional
        Home to write as ``plannedHomePosition`` instead of ``mission.home``;
        with neither, ``[0, 0, 0]`` is written.
    firmware_type : int, optional
        ``MAV_AUTOPILOT`` for ``firmwareType`` (default generic, 0).
    vehicle_type : int, optional
        ``MAV_TYPE`` for ``vehicleType`` (default quadrotor, 2).
    cruise_speed, hover_speed : float, optional
        Default speeds in m/s (QGroundControl's defaults, 15 and 5).
    ground_station : str, optional
        Value of ``groundStation``.

    Returns
    -------
    str
        JSON with keys sorted and 4-space indentation, as QGroundControl
        writes it; NaN params as ``null``; ``doJumpId`` numbered from 1;
        empty ``geoFence`` and ``rallyPoints`` (version 2).

    Raises
    ------
    ValueError
        If a value is infinite (JSON has no infinity).
    """
    home = home if home is not None else mission.home
    php = [home.latitude_deg, home.longitude_deg, home.altitude_m] if home else [0.0, 0.0, 0.0]
    items = [
        {
            "autoContinue": it.autocontinue,
            "command": it.command,
            "doJumpId": i,
            "frame": it.frame,
            "params": [_json_float(p) for p in jump_to_file(it).params],  # DO_JUMP's target as a doJumpId
            "type": "SimpleItem",
        }
        for i, it in enumerate(mission.items, start=1)
    ]
    doc = {
        "fileType": "Plan",
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "groundStation": ground_station,
        "mission": {
            "cruiseSpeed": cruise_speed,
            "firmwareType": firmware_type,
            "hoverSpeed": hover_speed,
            "items": items,
            "plannedHomePosition": php,
            "vehicleType": vehicle_type,
            "version": 2,
        },
        "rallyPoints": {"points": [], "version": 2},
        "version": 1,
    }
    return json.dumps(doc, indent=4, sort_keys=True, allow_nan=False) + "\n"
