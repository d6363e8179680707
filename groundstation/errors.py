"""The exceptions of the vehicle client, each carrying what the vehicle answered.

Everything derives from `VehicleError`; the timeouts also derive from
`TimeoutError`, so ``except TimeoutError`` catches every "no answer in time".
Refusals carry the MAVLink result code and its name (``MAV_RESULT`` for
commands, ``MAV_MISSION_RESULT`` for missions) and, when the vehicle said why
in a STATUSTEXT, its reason.
"""

from __future__ import annotations

from autopilot.wire._dialect import mavlink

__all__ = [
    "CommandError",
    "CommandTimeout",
    "ConnectionTimeout",
    "MissionError",
    "MissionTimeout",
    "NotConnected",
    "ParamError",
    "ParamTimeout",
    "VehicleError",
    "WaitTimeout",
    "enum_name",
]


def enum_name(enum: str, value: int | None, prefix: str = "") -> str:
    """The name of a MAVLink enum value without its prefix, e.g. ``enum_name("MAV_RESULT", 2) == "DENIED"``.

    Parameters
    ----------
    enum : str
        The enum, e.g. ``"MAV_RESULT"``.
    value : int or None
    prefix : str
        What to strip; ``enum + "_"`` by default.

    Returns
    -------
    str
        ``"?"`` for None, ``"<enum> <value>"`` for a value the dialect does not define.
    """
    if value is None:
        return "?"
    entry = mavlink.enums.get(enum, {}).get(int(value))
    name = getattr(entry, "name", "") if entry is not None else ""
    if not name or name.endswith("ENUM_END"):
        return f"{enum} {value}"
    return name.removeprefix(prefix or f"{enum}_")


class VehicleError(Exception):
    """Base class of everything the client raises about the vehicle or the link."""


class ConnectionTimeout(VehicleError, TimeoutError):
    """No vehicle HEARTBEAT arrived within the connect timeout.

    Attributes
    ----------
    url : str
    timeout_s : float
    """

    def __init__(self, url: str, timeout_s: float, detail: str = ""):
        self.url = url
        self.timeout_s = timeout_s
        more = f" ({detail})" if detail else ""
        super().__init__(f"no vehicle heartbeat on {url} within {timeout_s:g} s{more}")


class NotConnected(VehicleError):
    """An operation that needs a vehicle before one has been heard (or after `close`)."""


class CommandError(VehicleError):
    """A command the vehicle refused.

    Attributes
    ----------
    command : int
        The MAV_CMD id.
    command_name : str
        E.g. ``"NAV_TAKEOFF"``.
    result : int or None
        The MAV_RESULT of the COMMAND_ACK (None for a timeout).
    result_name : str
        E.g. ``"DENIED"``.
    reason : str
        The vehicle's STATUSTEXT explaining it, if one came ("" otherwise).
    """

    def __init__(self, command: int, result: int | None, reason: str = "", *, message: str | None = None):
        self.command = int(command)
        self.command_name = enum_name("MAV_CMD", command)
        self.result = result
        self.result_name = enum_name("MAV_RESULT", result)
        self.reason = reason
        if message is None:
            message = f"{self.command_name}: {self.result_name}" + (f": {reason}" if reason else "")
        super().__init__(message)


class CommandTimeout(CommandError, TimeoutError):
    """No COMMAND_ACK after every retry (``result`` is None)."""

    def __init__(self, command: int, attempts: int, waited_s: float):
        self.attempts = attempts
        name = enum_name("MAV_CMD", command)
        super().__init__(command, None, message=f"{name}: no COMMAND_ACK after {attempts} attempts ({waited_s:.1f} s)")


class ParamError(VehicleError):
    """A parameter that does not exist, or a write the vehicle refused.

    Attributes
    ----------
    name : str
    value : int, float or None
        What we asked for (None for reads).
    actual : int, float or None
        The value the vehicle reported back (a refused write keeps the old one).
    reason : str
        The vehicle's STATUSTEXT, if one came.
    """

    def __init__(self, name: str, message: str, *, value=None, actual=None, reason: str = ""):
        self.name = name
        self.value = value
        self.actual = actual
        self.reason = reason
        super().__init__(f"parameter {name}: {message}" + (f": {reason}" if reason and reason not in message else ""))


class ParamTimeout(ParamError, TimeoutError):
    """No PARAM_VALUE after every retry."""


class MissionError(VehicleError):
    """A mission transfer the vehicle refused or cancelled.

    Attributes
    ----------
    operation : str
        ``"upload"``, ``"download"`` or ``"clear"``.
    result : int or None
        The MAV_MISSION_RESULT (None for a timeout).
    result_name : str
        E.g. ``"UNSUPPORTED_FRAME"``.
    seq : int or None
        The item concerned, when known.
    reason : str
        The vehicle's STATUSTEXT, if one came.
    """

    def __init__(self, operation: str, result: int | None, reason: str = "", *, seq: int | None = None,
                 message: str | None = None):  # fmt: skip
        self.operation = operation
        self.result = result
        self.result_name = enum_name("MAV_MISSION_RESULT", result, "MAV_MISSION_")
        self.seq = seq
        self.reason = reason
        if message is None:
            at = f" at item {seq}" if seq is not None else ""
            message = f"mission {operation} refused{at}: {self.result_name}" + (f": {reason}" if reason else "")
        super().__init__(message)


class MissionTimeout(MissionError, TimeoutError):
    """The vehicle stopped answering during a mission transfer."""

    def __init__(self, operation: str, detail: str):
        super().__init__(operation, None, message=f"mission {operation} timed out: {detail}")


class WaitTimeout(VehicleError, TimeoutError):
    """A condition (altitude reached, landed, ...) did not hold within its timeout.

    Attributes
    ----------
    what : str
        The condition, in words.
    timeout_s : float
    """

    def __init__(self, what: str, timeout_s: float, detail: str = ""):
        self.what = what
        self.timeout_s = timeout_s
        super().__init__(f"{what}: not within {timeout_s:g} s" + (f" ({detail})" if detail else ""))
