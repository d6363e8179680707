"""The MAVLink command protocol, vehicle side: COMMAND_LONG / COMMAND_INT in, COMMAND_ACK out.

The autopilot registers one handler per MAV_CMD id; `CommandDispatcher`
normalises both command messages into a frozen `Command`, calls the handler
and answers with exactly one COMMAND_ACK addressed to the sender (plus a
STATUSTEXT with the reason whenever the command is refused, plus any
follow-up messages the handler asks for, e.g. the message requested by
MAV_CMD_REQUEST_MESSAGE, which the spec wants sent after the ACK).

Rules (command protocol spec, mavlink.io/en/services/command.html):

* Unknown commands are answered ``MAV_RESULT_UNSUPPORTED``.
* Commands for another system or component are ignored (no ACK); target 0
  is broadcast and accepted.
* A command re-sent by the client (``confirmation`` > 0 after a lost ACK) is
  executed and answered again: handlers must be idempotent, as on PX4.
* A parameter of ±infinity is ``MAV_RESULT_DENIED`` before any handler runs:
  the spec gives NaN a meaning ("use the default") but never infinity.
* A handler that raises produces ``MAV_RESULT_FAILED`` with the exception as
  the reason; the exception is logged and counted, never propagated.
* Long-running commands may answer ``MAV_RESULT_IN_PROGRESS``; the autopilot
  then sends the final result later with `CommandDispatcher.ack`.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass

from autopilot.wire._dialect import mavlink
from autopilot.mavlink.util import addressed_to, command_name, statustext

__all__ = ["Command", "CommandCounters", "CommandDispatcher", "CommandResult", "Handler"]

_log = logging.getLogger(__name__)

_UNKNOWN_PROGRESS = 255


@dataclass(frozen=True)
class Command:
    """One received command, the same shape whether it came as COMMAND_LONG or COMMAND_INT.

    Attributes
    ----------
    command : int
        The MAV_CMD id.
    param1, param2, param3, param4, param5, param6, param7 : float
        The parameters as floats.  For COMMAND_INT, ``param5``/``param6`` are
        ``float(x)``/``float(y)`` (still scaled, e.g. degrees * 1e7) and
        ``param7`` is ``z``; use `x`, `y` and `frame` for exact values.
    source_system, source_component : int
        Who sent it (the ACK goes back to them).
    target_system, target_component : int
        Whom it was addressed to (0 = broadcast).
    frame : int or None
        MAV_FRAME of a COMMAND_INT; None for COMMAND_LONG.
    x, y : int or None
        The integer parameters 5 and 6 of a COMMAND_INT; None for COMMAND_LONG.
    confirmation : int
        COMMAND_LONG's retransmission counter (0 on first send; always 0 for
        COMMAND_INT, which has none).
    """

    command: int
    param1: float = math.nan
    param2: float = math.nan
    param3: float = math.nan
    param4: float = math.nan
    param5: float = math.nan
    param6: float = math.nan
    param7: float = math.nan
    source_system: int = 0
    source_component: int = 0
    target_system: int = 0
    target_component: int = 0
    frame: int | None = None
    x: int | None = None
    y: int | None = None
    confirmation: int = 0

    @classmethod
    def from_message(cls, msg) -> Command:
        """Build a Command from a COMMAND_LONG or COMMAND_INT message.

        Raises
        ------
        TypeError
            For any other message type.
        """
        kind = msg.get_type()
        common = dict(
            command=msg.command,
            param1=float(msg.param1),
            param2=float(msg.param2),
            param3=float(msg.param3),
            param4=float(msg.param4),
            source_system=msg.get_srcSystem(),
            source_component=msg.get_srcComponent(),
            target_system=msg.target_system,
            target_component=msg.target_component,
        )
        if kind == "COMMAND_LONG":
            return cls(
                param5=float(msg.param5),
                param6=float(msg.param6),
                param7=float(msg.param7),
                confirmation=msg.confirmation,
                **common,
            )
        if kind == "COMMAND_INT":
            return cls(
                param5=float(msg.x),
                param6=float(msg.y),
                param7=float(msg.z),
                frame=msg.frame,
                x=msg.x,
                y=msg.y,
                **common,
            )
        raise TypeError(f"not a command message: {kind}")

    @property
    def is_int(self) -> bool:
        """True when the command came as COMMAND_INT."""
        return self.frame is not None

    @property
    def params(self) -> tuple[float, float, float, float, float, float, float]:
        """``(param1, ..., param7)``."""
        return (self.param1, self.param2, self.param3, self.param4, self.param5, self.param6, self.param7)

    @property
    def name(self) -> str:
        """Short name of the command, e.g. ``"COMPONENT_ARM_DISARM"``."""
        return command_name(self.command)


_REFUSAL_WORDS = {
    mavlink.MAV_RESULT_TEMPORARILY_REJECTED: "temporarily rejected",
    mavlink.MAV_RESULT_DENIED: "denied",
    mavlink.MAV_RESULT_UNSUPPORTED: "unsupported",
    mavlink.MAV_RESULT_FAILED: "failed",
}


@dataclass(frozen=True)
class CommandResult:
    """What a handler answers.

    Attributes
    ----------
    result : int
        A MAV_RESULT value.
    reason : str or None
        Why the command was refused, for the STATUSTEXT (and logs).
    progress : int or None
        COMMAND_ACK.progress: percent for IN_PROGRESS (None: unknown, sent
        as 255), or a command-specific reason code on refusal.
    result_param2 : int or None
        COMMAND_ACK.result_param2 (command specific).
    followups : tuple of messages
        Messages to send right after the ACK (e.g. the one asked for by
        MAV_CMD_REQUEST_MESSAGE).
    announce : bool
        Whether a refusal is also announced by STATUSTEXT (default True).
        False suits refusals that are routine for clients, e.g. a ground
        station probing for optional messages at connect.
    """

    result: int
    reason: str | None = None
    progress: int | None = None
    result_param2: int | None = None
    followups: tuple = ()
    announce: bool = True

    @property
    def refused(self) -> bool:
        """Anything but ACCEPTED and IN_PROGRESS."""
        return self.result not in (mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_IN_PROGRESS)

    @classmethod
    def accepted(cls, followups=()) -> CommandResult:
        """MAV_RESULT_ACCEPTED, optionally with follow-up messages."""
        return cls(mavlink.MAV_RESULT_ACCEPTED, followups=tuple(followups))

    @classmethod
    def in_progress(cls, progress: int | None = None) -> CommandResult:
        """MAV_RESULT_IN_PROGRESS with a percentage (None = unknown)."""
        return cls(mavlink.MAV_RESULT_IN_PROGRESS, progress=progress)

    @classmethod
    def denied(cls, reason: str) -> CommandResult:
        """MAV_RESULT_DENIED: supported, but not with these parameters / in this state."""
        return cls(mavlink.MAV_RESULT_DENIED, reason)

    @classmethod
    def temporarily_rejected(cls, reason: str) -> CommandResult:
        """MAV_RESULT_TEMPORARILY_REJECTED: valid, but not now (retry later)."""
        return cls(mavlink.MAV_RESULT_TEMPORARILY_REJECTED, reason)

    @classmethod
    def failed(cls, reason: str) -> CommandResult:
        """MAV_RESULT_FAILED: tried and failed."""
        return cls(mavlink.MAV_RESULT_FAILED, reason)

    @classmethod
    def unsupported(cls, reason: str | None = None) -> CommandResult:
        """MAV_RESULT_UNSUPPORTED: not implemented (e.g. for this parameter value)."""
        return cls(mavlink.MAV_RESULT_UNSUPPORTED, reason)


Handler = Callable[[Command, float], CommandResult]


@dataclass
class CommandCounters:
    """What `CommandDispatcher` has handled.

    Attributes
    ----------
    received : int
        Commands addressed to us.
    accepted, in_progress, refused : int
        By the first ACK's result (refused: anything else, incl. unsupported).
    unsupported : int
        Of the refused, those with no handler.
    handler_errors : int
        Handlers that raised or returned something that is not a CommandResult.
    bad_params : int
        Of the refused, those denied for an infinite parameter.
    ignored : int
        Commands addressed to another system or component.
    """

    received: int = 0
    accepted: int = 0
    in_progress: int = 0
    refused: int = 0
    unsupported: int = 0
    handler_errors: int = 0
    bad_params: int = 0
    ignored: int = 0


class CommandDispatcher:
    """Routes commands to handlers and acknowledges every one of them.

    Parameters
    ----------
    system_id, component_id : int
        Our address.
    statustext : callable
        ``statustext(text, severity) -> list of messages`` (module helper by
        default).
    announce_unsupported : bool
        Send a STATUSTEXT for commands without a handler too (default True,
        per "STATUSTEXT on any refusal").  Ground stations probe for many
        optional commands at connect; set False to keep their message
        panels quiet.

    Examples
    --------
    >>> d = CommandDispatcher(1, 1)
    >>> d.register(mavlink.MAV_CMD_COMPONENT_ARM_DISARM,
    ...            lambda cmd, now_s: CommandResult.denied("not ready"))
    >>> msg = mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
    >>> [m.get_type() for m in d.handle(msg, 0.0)]
    ['COMMAND_ACK', 'STATUSTEXT']
    """

    #: The message types `handle` acts on.
    MESSAGE_TYPES = frozenset({"COMMAND_LONG", "COMMAND_INT"})

    def __init__(
        self,
        system_id: int,
        component_id: int,
        *,
        statustext: Callable[[str, int], list] = statustext,
        announce_unsupported: bool = True,
    ) -> None:
        self.system_id = system_id
        self.component_id = component_id
        self._statustext = statustext
        self.announce_unsupported = announce_unsupported
        self._handlers: dict[int, Handler] = {}
        self.counters = CommandCounters()

    # ------------------------------------------------------------ registry
    def register(self, command_id: int, handler: Handler, *, replace: bool = False) -> None:
        """Handle MAV_CMD ``command_id`` with ``handler(cmd, now_s) -> CommandResult``.

        Raises
        ------
        ValueError
            If a handler is already registered and ``replace`` is False.
        """
        if command_id in self._handlers and not replace:
            raise ValueError(f"a handler for {command_name(command_id)} is already registered")
        self._handlers[command_id] = handler

    def unregister(self, command_id: int) -> None:
        """Forget the handler of ``command_id`` (no error if there is none)."""
        self._handlers.pop(command_id, None)

    @property
    def registered(self) -> frozenset[int]:
        """The MAV_CMD ids with a handler."""
        return frozenset(self._handlers)

    # ------------------------------------------------------------ handling
    def handle(self, msg, now_s: float) -> list:
        """React to one incoming message.

        Parameters
        ----------
        msg : pymavlink message
            Any message; only COMMAND_LONG and COMMAND_INT are acted on.
        now_s : float
            Current time in seconds, passed to the handler.

        Returns
        -------
        list of pymavlink messages
            For a command addressed to us: the COMMAND_ACK, then a STATUSTEXT
            if refused, then the handler's follow-ups.  Otherwise empty.
        """
        if msg.get_type() not in self.MESSAGE_TYPES:
            return []
        if not addressed_to(msg, self.system_id, self.component_id):
            self.counters.ignored += 1
            return []
        return self.execute(Command.from_message(msg), now_s)

    def execute(self, cmd: Command, now_s: float) -> list:
        """Run the handler for ``cmd`` and return the ACK (and friends).

        Parameters
        ----------
        cmd : Command
        now_s : float

        Returns
        -------
        list of pymavlink messages
        """
        self.counters.received += 1
        if any(math.isinf(p) for p in cmd.params):
            self.counters.bad_params += 1
            return self.ack(cmd, CommandResult.denied(f"{cmd.name}: infinite parameter"))
        handler = self._handlers.get(cmd.command)
        if handler is None:
            self.counters.unsupported += 1
            result = CommandResult.unsupported(f"{cmd.name} not supported")
            return self.ack(cmd, result, announce=self.announce_unsupported)
        try:
            result = handler(cmd, now_s)
        except Exception as exc:  # noqa: BLE001 - a handler bug must not kill the link
            self.counters.handler_errors += 1
            _log.exception("handler for %s raised", cmd.name)
            result = CommandResult.failed(f"{type(exc).__name__}: {exc}")
        else:
            if not isinstance(result, CommandResult):
                self.counters.handler_errors += 1
                _log.error("handler for %s returned %r, not a CommandResult", cmd.name, result)
                result = CommandResult.failed("internal error (bad handler result)")
        return self.ack(cmd, result)

    def ack(self, cmd: Command, result: CommandResult, *, announce: bool = True) -> list:
        """The COMMAND_ACK for ``cmd`` with ``result`` (+ STATUSTEXT on refusal, + follow-ups).

        Also the way to send the final ACK of a command that first answered
        IN_PROGRESS.  Counts the outcome.

        Parameters
        ----------
        cmd : Command
            The command being answered (its sender is the ACK's target).
        result : CommandResult
        announce : bool
            Whether a refusal gets a STATUSTEXT.

        Returns
        -------
        list of pymavlink messages
        """
        if result.result == mavlink.MAV_RESULT_ACCEPTED:
            self.counters.accepted += 1
        elif result.result == mavlink.MAV_RESULT_IN_PROGRESS:
            self.counters.in_progress += 1
        else:
            self.counters.refused += 1
        if result.progress is not None:
            progress = int(result.progress)
        elif result.result == mavlink.MAV_RESULT_IN_PROGRESS:
            progress = _UNKNOWN_PROGRESS
        else:
            progress = 0
        ack = mavlink.MAVLink_command_ack_message(
            cmd.command,
            result.result,
            max(0, min(255, progress)),
            int(result.result_param2 or 0),
            cmd.source_system,
            cmd.source_component,
        )
        out = [ack]
        if result.refused and announce and result.announce:
            word = _REFUSAL_WORDS.get(result.result, "refused")
            text = result.reason or f"{cmd.name} {word}"
            if not text.startswith(cmd.name):
                text = f"{cmd.name}: {text}"
            severity = (
                mavlink.MAV_SEVERITY_ERROR
                if result.result == mavlink.MAV_RESULT_FAILED
                else mavlink.MAV_SEVERITY_WARNING
            )
            out += self._statustext(text, severity)
        out += list(result.followups)
        return out
