"""Telemetry stream timing: which messages are due now, at what interval.

`StreamScheduler` decides *when*; the autopilot builds the messages.  Each
stream runs on a fixed time grid anchored at its first emission, so rates do
not drift with the loop's jitter, and when the loop falls behind a stream
skips the slots it missed instead of bursting to catch up.  Time is kept in
integer microseconds internally (the unit of MAV_CMD_SET_MESSAGE_INTERVAL),
so grids are exact.

Interval semantics follow MAV_CMD_SET_MESSAGE_INTERVAL (param2, µs):
``-1`` disables the stream, ``0`` restores its default rate, ``> 0`` sets the
interval.  MESSAGE_INTERVAL / `StreamScheduler.get_interval` report ``-1``
for a disabled stream, ``0`` for a message we cannot send, else the interval.

The scheduler also provides ready-made command handlers for
MAV_CMD_SET_MESSAGE_INTERVAL, MAV_CMD_GET_MESSAGE_INTERVAL (deprecated but
still sent by some clients) and MAV_CMD_REQUEST_MESSAGE; register them on a
`~autopilot.mavlink.commands.CommandDispatcher`.  ``param7`` (response
target) of SET_MESSAGE_INTERVAL is ignored: streams go wherever the
transport sends telemetry.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from autopilot.wire._dialect import mavlink
from autopilot.mavlink.commands import Command, CommandResult

__all__ = ["StreamScheduler"]

DISABLED = -1
NOT_AVAILABLE = 0


_NEVER_US = 1 << 62  # later than any simulated time


def _to_us(seconds: float) -> int:
    return round(seconds * 1_000_000)


def _first_s_at(us: int) -> float:
    """The earliest time, s, that `_to_us` gives ``us`` or later: every time before it rounds to fewer µs.

    (``round(s * 1e6)`` never decreases as ``s`` grows, so one float
    comparison of the seconds decides what the µs comparison would.)
    """
    s = (us - 0.5) / 1_000_000
    while _to_us(s) >= us:
        s = math.nextafter(s, -math.inf)
    while _to_us(s) < us:
        s = math.nextafter(s, math.inf)
    return s


def _rate_to_interval_us(rate_hz: float) -> int:
    if rate_hz <= 0:
        return DISABLED
    return max(1, round(1_000_000 / rate_hz))


@dataclass
class _Stream:
    default_us: int  # -1: off by default
    interval_us: int  # -1: disabled
    anchor_us: int | None = None  # time of the first emission on the current grid
    next_slot: int = 0  # index of the next grid slot


class StreamScheduler:
    """Emission timing of periodic messages, per MAVLink message id.

    Parameters
    ----------
    defaults : mapping of int to float
        ``{message_id: default_rate_hz}`` for every message the autopilot
        can produce.  A rate of 0 means "available, but not streamed unless
        asked" (e.g. AUTOPILOT_VERSION, sent on request only).
    max_rate_hz : float, optional
        Requests for a faster rate are clamped to this.

    Examples
    --------
    >>> s = StreamScheduler({mavlink.MAVLINK_MSG_ID_HEARTBEAT: 1.0})
    >>> [s.due(t) for t in (0.0, 0.5, 1.0, 3.7)]
    [[0], [], [0], [0]]
    """

    def __init__(self, defaults: Mapping[int, float], *, max_rate_hz: float | None = None) -> None:
        if max_rate_hz is not None and not max_rate_hz > 0:
            raise ValueError("max_rate_hz must be > 0")
        self._min_interval_us = _rate_to_interval_us(max_rate_hz) if max_rate_hz else 1
        self._streams: dict[int, _Stream] = {}
        for msg_id, rate_hz in defaults.items():
            if not (isinstance(rate_hz, (int, float)) and math.isfinite(rate_hz) and rate_hz >= 0):
                raise ValueError(f"default rate of message {msg_id} must be a finite number >= 0, got {rate_hz!r}")
            default_us = self._clamp(_rate_to_interval_us(rate_hz))
            self._streams[int(msg_id)] = _Stream(default_us, default_us)
        self._once: dict[int, None] = {}
        # earliest time any stream is due, µs (and the earliest time, s, that rounds to it): most control samples
        # send nothing, and `due` returns at once on one comparison of the seconds
        self._set_next_due(0)

    def _set_next_due(self, next_due_us: int) -> None:
        self._next_due_us = next_due_us
        #: no stream is due before this time, s (a one-shot request makes it -inf): `due` returns [] until then
        self.next_due_s = _first_s_at(next_due_us)

    def _clamp(self, interval_us: int) -> int:
        return interval_us if interval_us <= 0 else max(interval_us, self._min_interval_us)

    # ------------------------------------------------------------ queries
    @property
    def message_ids(self) -> tuple[int, ...]:
        """All messages we can produce, in the order given."""
        return tuple(self._streams)

    def available(self, msg_id: int) -> bool:
        """Whether ``msg_id`` is a message we can produce."""
        return msg_id in self._streams

    def get_interval(self, msg_id: int) -> int:
        """The interval of ``msg_id`` as MESSAGE_INTERVAL reports it.

        Returns
        -------
        int
            Microseconds if streamed, -1 if disabled, 0 if not available.
        """
        stream = self._streams.get(msg_id)
        if stream is None:
            return NOT_AVAILABLE
        return stream.interval_us

    def interval_message(self, msg_id: int):
        """The MESSAGE_INTERVAL message for ``msg_id``."""
        return mavlink.MAVLink_message_interval_message(msg_id, self.get_interval(msg_id))

    # ------------------------------------------------------------ changes
    def set_interval(self, msg_id: int, interval_us: int) -> bool:
        """Change a stream's interval, as MAV_CMD_SET_MESSAGE_INTERVAL does.

        Parameters
        ----------
        msg_id : int
            The message id.
        interval_us : int
            -1 disables, 0 restores the default rate, > 0 is the interval in
            µs (clamped to ``max_rate_hz``).  A new interval starts a new grid
            at the next `due` call (the message is sent then).

        Returns
        -------
        bool
            False if the message is not one we can produce (or the interval
            is < -1); nothing changes then.
        """
        stream = self._streams.get(msg_id)
        if stream is None or interval_us < -1:
            return False
        if interval_us == 0:
            new = stream.default_us
        elif interval_us == -1:
            new = DISABLED
        else:
            new = self._clamp(int(interval_us))
        if new != stream.interval_us:
            stream.interval_us = new
            stream.anchor_us = None
            self._set_next_due(0)
        return True

    def reset(self) -> None:
        """All streams back to their default rates (e.g. when the GCS link is lost)."""
        for stream in self._streams.values():
            stream.interval_us = stream.default_us
            stream.anchor_us = None
        self._once.clear()
        self._set_next_due(0)

    def request_once(self, msg_id: int) -> bool:
        """Have ``msg_id`` included once in the next `due` result (MAV_CMD_REQUEST_MESSAGE).

        Returns
        -------
        bool
            False if the message is not one we can produce.
        """
        if msg_id not in self._streams:
            return False
        self._once[msg_id] = None
        self.next_due_s = -math.inf  # due at the next call
        return True

    # ------------------------------------------------------------ timing
    def due(self, now_s: float) -> list[int]:
        """The message ids to send now.

        Call it once per loop iteration with a non-decreasing time.  A
        stream emits at ``anchor + k * interval``; if several of its slots
        have passed since the last call it emits once and continues on the
        grid (missed slots are skipped, never bursted).  One-shot requests
        (`request_once`) are appended, without duplicates.

        Parameters
        ----------
        now_s : float
            Current time in seconds.

        Returns
        -------
        list of int
            Message ids, in the order of ``defaults``.
        """
        if now_s < self.next_due_s:
            return []  # (exactly when ``_to_us(now_s) < self._next_due_us`` and no one-shot waits: `_first_s_at`)
        now_us = _to_us(now_s)
        if now_us < self._next_due_us and not self._once:
            return []
        out: list[int] = []
        next_due = _NEVER_US
        for msg_id, stream in self._streams.items():
            if stream.interval_us <= 0:
                continue
            if stream.anchor_us is None:
                stream.anchor_us = now_us
                stream.next_slot = 1
                out.append(msg_id)
            else:
                elapsed = now_us - stream.anchor_us
                if elapsed >= stream.next_slot * stream.interval_us:
                    out.append(msg_id)
                    stream.next_slot = elapsed // stream.interval_us + 1
            slot_us = stream.anchor_us + stream.next_slot * stream.interval_us
            next_due = slot_us if slot_us < next_due else next_due  # min(next_due, slot_us)
        self._set_next_due(next_due)
        for msg_id in self._once:
            if msg_id not in out:
                out.append(msg_id)
        self._once.clear()
        return out

    # ------------------------------------------------------------ command handlers
    def handle_set_message_interval(self, cmd: Command, now_s: float) -> CommandResult:
        """Handler for MAV_CMD_SET_MESSAGE_INTERVAL (param1 message id, param2 interval µs)."""
        msg_id = _as_int(cmd.param1)
        interval = _as_int(cmd.param2)
        if msg_id is None or msg_id < 0:
            return CommandResult.denied(f"bad message id {cmd.param1!r}")
        if interval is None or interval < -1:
            return CommandResult.denied(f"bad interval {cmd.param2!r}")
        if not self.available(msg_id):
            return CommandResult.denied(f"cannot stream message {msg_id}")
        self.set_interval(msg_id, interval)
        return CommandResult.accepted()

    def handle_get_message_interval(self, cmd: Command, now_s: float) -> CommandResult:
        """Handler for MAV_CMD_GET_MESSAGE_INTERVAL: ACK, then MESSAGE_INTERVAL."""
        msg_id = _as_int(cmd.param1)
        if msg_id is None or msg_id < 0:
            return CommandResult.denied(f"bad message id {cmd.param1!r}")
        return CommandResult.accepted(followups=(self.interval_message(msg_id),))

    def handle_request_message(self, cmd: Command, now_s: float) -> CommandResult:
        """Handler for MAV_CMD_REQUEST_MESSAGE (param1 message id).

        MESSAGE_INTERVAL (param2 = the message asked about) is answered here;
        any other available message is queued with `request_once` and comes
        out of the next `due` call, i.e. after the ACK.
        """
        msg_id = _as_int(cmd.param1)
        if msg_id is None or msg_id < 0:
            return CommandResult.denied(f"bad message id {cmd.param1!r}")
        if msg_id == mavlink.MAVLINK_MSG_ID_MESSAGE_INTERVAL:
            about = _as_int(cmd.param2)
            if about is None or about < 0:
                return CommandResult.denied(f"bad message id {cmd.param2!r}")
            return CommandResult.accepted(followups=(self.interval_message(about),))
        if not self.request_once(msg_id):
            # routine when ground stations probe optional messages: no STATUSTEXT
            return CommandResult(mavlink.MAV_RESULT_DENIED, f"cannot send message {msg_id}", announce=False)
        return CommandResult.accepted()


def _as_int(value: float) -> int | None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and float(value).is_integer()):
        return None
    return int(value)
