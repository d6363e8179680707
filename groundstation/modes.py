"""Flight-mode names from HEARTBEAT, and the DO_SET_MODE parameters for a name.

MAVLink leaves ``custom_mode`` to the autopilot.  We decode it by the
HEARTBEAT's ``autopilot`` field, as MAVSDK and MAVProxy do:

* ``MAV_AUTOPILOT_ARDUPILOTMEGA``: ArduCopter's mode numbers (``GUIDED`` is 4,
  ``AUTO`` 3, ``LOITER`` 5...).
* anything else (PX4, generic, and quadpilot's autopilot in either
  ``--identity``): PX4's layout, main mode in bits 16-23 and sub mode in bits
  24-31, named as PX4 and QGroundControl name them (``POSCTL``,
  ``AUTO.MISSION``...): the table of :mod:`autopilot.wire.modes`, which the
  autopilot reports its modes by.

`mode_name` turns a HEARTBEAT into a name; `set_mode_params` turns a name
(or a generic alias such as ``"HOLD"``) into DO_SET_MODE's param1-3 for the
autopilot at hand.
"""

from __future__ import annotations

from autopilot.wire._dialect import mavlink
from autopilot.wire.modes import PX4_AUTO, PX4_MODES, px4_main_sub

__all__ = [
    "ARDUCOPTER_MODES",
    "PX4_MODES",
    "UnknownModeError",
    "is_ardupilot",
    "mode_name",
    "mode_names",
    "set_mode_params",
]

_PX4_BY_NUMBERS = {v: k for k, v in PX4_MODES.items()}

#: ArduCopter mode name -> custom_mode number.
ARDUCOPTER_MODES: dict[str, int] = {
    "STABILIZE": 0,
    "ACRO": 1,
    "ALT_HOLD": 2,
    "AUTO": 3,
    "GUIDED": 4,
    "LOITER": 5,
    "RTL": 6,
    "CIRCLE": 7,
    "LAND": 9,
    "DRIFT": 11,
    "SPORT": 13,
    "FLIP": 14,
    "AUTOTUNE": 15,
    "POSHOLD": 16,
    "BRAKE": 17,
    "THROW": 18,
    "AVOID_ADSB": 19,
    "GUIDED_NOGPS": 20,
    "SMART_RTL": 21,
}
_ARDU_BY_NUMBER = {v: k for k, v in ARDUCOPTER_MODES.items()}

#: Generic names a script may use whatever flies: alias -> (PX4 name, ArduCopter name).
_ALIASES: dict[str, tuple[str, str]] = {
    "HOLD": ("AUTO.LOITER", "LOITER"),
    "LOITER": ("AUTO.LOITER", "LOITER"),
    "MISSION": ("AUTO.MISSION", "AUTO"),
    "RETURN": ("AUTO.RTL", "RTL"),
    "RTL": ("AUTO.RTL", "RTL"),
    "LAND": ("AUTO.LAND", "LAND"),
    "TAKEOFF": ("AUTO.TAKEOFF", "GUIDED"),
    "POSITION": ("POSCTL", "LOITER"),
    "ALTITUDE": ("ALTCTL", "ALT_HOLD"),
    "STABILIZED": ("STABILIZED", "STABILIZE"),
    "MANUAL": ("MANUAL", "STABILIZE"),
    "OFFBOARD": ("OFFBOARD", "GUIDED"),
    "GUIDED": ("OFFBOARD", "GUIDED"),
}


class UnknownModeError(ValueError):
    """A mode name the vehicle's autopilot type does not know; the message lists the names it does."""


def is_ardupilot(autopilot: int | None) -> bool:
    """Whether a HEARTBEAT ``autopilot`` value means ArduPilot (its own mode numbers)."""
    return autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA


def mode_name(autopilot: int, base_mode: int, custom_mode: int) -> str:
    """The flight mode a HEARTBEAT reports, by name.

    Parameters
    ----------
    autopilot : int
        HEARTBEAT ``autopilot`` (MAV_AUTOPILOT).
    base_mode : int
        HEARTBEAT ``base_mode`` (MAV_MODE_FLAG bits).
    custom_mode : int
        HEARTBEAT ``custom_mode``.

    Returns
    -------
    str
        E.g. ``"POSCTL"``, ``"AUTO.MISSION"`` (PX4 layout), ``"GUIDED"``
        (ArduPilot); ``"UNKNOWN(0x...)"`` for numbers without a name, and
        ``"NONE"`` when the custom-mode flag is not set.
    """
    if not base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        return "NONE" if custom_mode == 0 else f"UNKNOWN({custom_mode:#x})"
    if is_ardupilot(autopilot):
        return _ARDU_BY_NUMBER.get(int(custom_mode), f"UNKNOWN({custom_mode})")
    main, sub = px4_main_sub(custom_mode)
    name = _PX4_BY_NUMBERS.get((main, sub))
    if name is None and main != PX4_AUTO:
        name = _PX4_BY_NUMBERS.get((main, 0))  # PX4 ignores the sub mode outside AUTO
    return name if name is not None else f"UNKNOWN({custom_mode:#x})"


def mode_names(autopilot: int | None) -> tuple[str, ...]:
    """The mode names `set_mode_params` accepts for this autopilot type (aliases included)."""
    own = ARDUCOPTER_MODES if is_ardupilot(autopilot) else PX4_MODES
    return tuple(sorted(set(own) | set(_ALIASES)))


def set_mode_params(name: str, autopilot: int | None) -> tuple[float, float, float]:
    """MAV_CMD_DO_SET_MODE's param1, param2, param3 for the mode ``name``.

    Parameters
    ----------
    name : str
        A PX4 name (``"POSCTL"``, ``"AUTO.LOITER"``), an ArduCopter name
        (``"GUIDED"``), or a generic alias (``"HOLD"``, ``"MISSION"``,
        ``"RTL"``, ``"LAND"``...), case-insensitive.
    autopilot : int or None
        The vehicle's HEARTBEAT ``autopilot``; None means PX4's layout.

    Returns
    -------
    (float, float, float)
        PX4 layout: ``(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, main, sub)``;
        ArduPilot: ``(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, number, 0)``.

    Raises
    ------
    UnknownModeError
        If the name means nothing for this autopilot type.
    """
    if not isinstance(name, str):
        raise UnknownModeError(f"mode name must be a string, got {name!r}")
    key = name.strip().upper()
    flag = float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
    if is_ardupilot(autopilot):
        if key not in ARDUCOPTER_MODES and key in _ALIASES:
            key = _ALIASES[key][1]
        if key in ARDUCOPTER_MODES:
            return flag, float(ARDUCOPTER_MODES[key]), 0.0
    else:
        if key not in PX4_MODES and key in _ALIASES:
            key = _ALIASES[key][0]
        if key in PX4_MODES:
            main, sub = PX4_MODES[key]
            return flag, float(main), float(sub)
    raise UnknownModeError(f"unknown flight mode {name!r}; known: {', '.join(mode_names(autopilot))}")
