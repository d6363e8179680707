"""The client side of MAVLink's request/response protocols, sans IO: commands, parameters, missions.

Each protocol exchange is a `Transaction`: started once, then fed every
message from the vehicle (`Transaction.handle`), every complete STATUSTEXT
(`Transaction.on_text`) and the clock (`Transaction.tick`); each call returns
the messages to send.  It ends with a result or an exception from
`groundstation.errors` (`Transaction.done`, `result`, `error`, and done
callbacks).  The `groundstation.core.ClientCore` runs them; nothing here reads
a clock or touches a socket.

Timeouts and retries (mavlink.io, "Command Protocol", "Mission Protocol",
"Parameter Protocol"):

* Commands: COMMAND_LONG re-sent after ``timeout_s`` without a COMMAND_ACK,
  ``confirmation`` incremented each time (COMMAND_INT has no such field and
  is re-sent as is).  MAV_RESULT_IN_PROGRESS stops the retries: the final
  ACK may take ``in_progress_timeout_s`` (each progress ACK restarts it).
* Parameters: PARAM_SET and PARAM_REQUEST_READ re-sent until the PARAM_VALUE
  with that name comes back.  A PARAM_VALUE with another value than the one
  written means refused (the spec: the vehicle answers with the value in
  effect).
* Missions: the spec's 1500 ms protocol timeout for MISSION_COUNT /
  MISSION_REQUEST_LIST / MISSION_CLEAR_ALL and 250 ms per item are the
  defaults of `MissionUpload`, `MissionDownload` and `MissionClear` (items:
  ``item_timeout_s``), with 10 retries instead of the spec's suggested 5: at
  20 % loss each way one exchange fails 36 % of the time, and 5 retries lose
  a 30-item transfer about one time in 16 (10 retries: one in 2500).

Refusals: when the vehicle refuses (a COMMAND_ACK or MISSION_ACK error, a
PARAM_VALUE with the old value) the transaction waits ``reason_grace_s``
(0.3 s) for the STATUSTEXT in which the vehicle says why (quadpilot's
autopilot always sends one; PX4 and ArduPilot usually do), and puts it in the
exception's ``reason``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

from autopilot.wire._dialect import mavlink
from autopilot.wire.mission_item import scale_coordinate
from groundstation.errors import (
    CommandError,
    CommandTimeout,
    MissionError,
    MissionTimeout,
    ParamError,
    ParamTimeout,
    enum_name,
)
from groundstation.params import BYTEWISE, ParamValue, decode_param_value, param_set_message, values_equal

__all__ = [
    "CommandTransaction",
    "MissionClear",
    "MissionDownload",
    "MissionUpload",
    "ParamList",
    "ParamRead",
    "ParamSet",
    "Transaction",
]

M = mavlink
_INT32_MAX = 2**31 - 1
_REFUSAL_WORDS = ("denied", "rejected", "refused", "fail", "not ", "unknown", "unsupported", "error", "cannot")
_MISSION = M.MAV_MISSION_TYPE_MISSION


class Transaction:
    """One request/response exchange with the vehicle.

    Subclasses implement `start`, `handle`, `tick` (and maybe `on_text`);
    the core calls them with itself as ``core`` (for addresses: ``core.target``,
    ``core.system_id``, ``core.component_id``).

    Attributes
    ----------
    done : bool
    result : Any
        The outcome, once done without error.
    error : Exception or None
        The failure, once done with one.
    """

    #: What the transaction is, for logs ("command NAV_TAKEOFF", "mission upload", ...).
    label = "transaction"

    def __init__(self, *, reason_grace_s: float = 0.3) -> None:
        self.done = False
        self.result: Any = None
        self.error: Exception | None = None
        self.reason_grace_s = reason_grace_s
        self._callbacks: list[Callable[[Transaction], None]] = []
        self._refusal: Callable[[str], Exception] | None = None
        self._refusal_deadline = math.inf

    # ------------------------------------------------------------ life cycle
    def add_done_callback(self, fn: Callable[[Transaction], None]) -> None:
        """Call ``fn(self)`` once the transaction is done (at once if it already is)."""
        if self.done:
            fn(self)
        else:
            self._callbacks.append(fn)

    def finish(self, result: Any = None, error: Exception | None = None) -> None:
        """End the transaction (idempotent: only the first call counts)."""
        if self.done:
            return
        self.done, self.result, self.error = True, result, error
        callbacks, self._callbacks = self._callbacks, []
        for fn in callbacks:
            fn(self)

    def cancel(self, error: Exception) -> list:
        """Give up (the caller stopped waiting); returns what to send the vehicle, if anything."""
        self.finish(error=error)
        return []

    # ------------------------------------------------------------ refusals with their reason
    def _refused(self, now_s: float, make_error: Callable[[str], Exception]) -> None:
        """Refused: wait up to ``reason_grace_s`` for the STATUSTEXT that says why."""
        if self._refusal is None:
            self._refusal = make_error
            self._refusal_deadline = now_s + self.reason_grace_s

    def _text_explains(self, text: str) -> bool:
        return any(word in text.lower() for word in _REFUSAL_WORDS)

    def on_text(self, text: str, now_s: float) -> list:
        """A complete STATUSTEXT from the vehicle."""
        if self._refusal is not None and not self.done and self._text_explains(text):
            self.finish(error=self._refusal(text))
        return []

    def _refusal_due(self, now_s: float) -> bool:
        """Finish a pending refusal whose grace time is over; True if it was pending."""
        if self._refusal is None:
            return False
        if now_s >= self._refusal_deadline:
            self.finish(error=self._refusal(""))
        return True

    # ------------------------------------------------------------ to override
    def start(self, core, now_s: float) -> list:
        raise NotImplementedError

    def handle(self, core, msg, now_s: float) -> list:
        return []

    def tick(self, core, now_s: float) -> list:
        return []


def _for_us(core, msg) -> bool:
    """Whether a reply is addressed to us (or broadcast)."""
    return getattr(msg, "target_system", 0) in (0, core.system_id) and getattr(msg, "target_component", 0) in (
        0,
        core.component_id,
    )


def _strip_prefix(text: str, prefix: str) -> str:
    return text[len(prefix) + 1 :].strip() if text.startswith(prefix + ":") else text


# ====================================================================== commands
class CommandTransaction(Transaction):
    """One command: COMMAND_LONG (or COMMAND_INT), retried until its COMMAND_ACK.

    Parameters
    ----------
    command : int
        MAV_CMD.
    params : sequence of float
        param1..param7 (shorter is padded with 0).  For COMMAND_INT, param5
        and param6 are ignored in favour of ``x`` and ``y``.
    use_int : bool
        Send COMMAND_INT (with ``frame``, ``x``, ``y``; ``z`` = param7).
    frame : int
        MAV_FRAME of a COMMAND_INT.
    x, y : int
        COMMAND_INT's integer params 5/6 (degrees * 1e7, or INT32_MAX for "not set").
    timeout_s : float
        Wait for the ACK before re-sending.
    retries : int
        Re-sends after the first attempt.
    in_progress_timeout_s : float
        After an IN_PROGRESS ACK, how long the final ACK may take.

    Result: the final COMMAND_ACK message (result ACCEPTED).  Errors:
    `CommandError` (refused, with the MAV_RESULT), `CommandTimeout`.
    """

    def __init__(self, command: int, params: Sequence[float] = (), *, use_int: bool = False, frame: int = 0,
                 x: int = 0, y: int = 0, timeout_s: float = 1.5, retries: int = 4,
                 in_progress_timeout_s: float = 30.0, reason_grace_s: float = 0.3):  # fmt: skip
        super().__init__(reason_grace_s=reason_grace_s)
        p = [float(v) for v in params] + [0.0] * (7 - len(params))
        if len(p) != 7:
            raise ValueError(f"a command has 7 params, got {len(params)}")
        self.command = int(command)
        self.params = tuple(p)
        self.use_int, self.frame, self.x, self.y = use_int, int(frame), int(x), int(y)
        self.timeout_s, self.retries, self.in_progress_timeout_s = timeout_s, retries, in_progress_timeout_s
        self.name = enum_name("MAV_CMD", command)
        self.label = f"command {self.name}"
        self.attempts = 0
        self.progress: int | None = None
        self._sent_s = 0.0
        self._started_s = 0.0
        self._deadline = math.inf

    def _message(self, core):
        ts, tc = core.target
        p = self.params
        if self.use_int:
            return M.MAVLink_command_int_message(ts, tc, self.frame, self.command, 0, 0, p[0], p[1], p[2], p[3],
                                                 self.x, self.y, p[6])  # fmt: skip
        confirmation = min(self.attempts, 255)
        return M.MAVLink_command_long_message(ts, tc, self.command, confirmation, *p)

    def _send(self, core, now_s: float) -> list:
        msg = self._message(core)
        self.attempts += 1
        self._sent_s = now_s
        self._deadline = now_s + self.timeout_s
        return [msg]

    def start(self, core, now_s: float) -> list:
        self._started_s = now_s
        return self._send(core, now_s)

    def handle(self, core, msg, now_s: float) -> list:
        if msg.get_type() != "COMMAND_ACK" or msg.command != self.command or not _for_us(core, msg):
            return []
        result = msg.result
        if result == M.MAV_RESULT_IN_PROGRESS:
            self.progress = msg.progress
            self._deadline = now_s + self.in_progress_timeout_s
            return []
        if result == M.MAV_RESULT_ACCEPTED:
            self.finish(result=msg)
        else:
            self._refused(now_s, lambda text: CommandError(self.command, result, _strip_prefix(text, self.name)))
        return []

    def _text_explains(self, text: str) -> bool:
        return text.startswith(self.name) or super()._text_explains(text)

    def tick(self, core, now_s: float) -> list:
        if self.done or self._refusal_due(now_s):
            return []
        if now_s < self._deadline:
            return []
        if self.progress is not None or self.attempts > self.retries:
            self.finish(error=CommandTimeout(self.command, self.attempts, now_s - self._started_s))
            return []
        return self._send(core, now_s)


# ====================================================================== parameters
class _ParamTransaction(Transaction):
    def __init__(self, name: str, *, encoding: str = BYTEWISE, timeout_s: float = 1.0, retries: int = 5,
                 reason_grace_s: float = 0.3):  # fmt: skip
        super().__init__(reason_grace_s=reason_grace_s)
        self.name = name
        self.encoding = encoding
        self.timeout_s, self.retries = timeout_s, retries
        self.attempts = 0
        self._deadline = math.inf

    def _request(self, core):
        raise NotImplementedError

    def _send(self, core, now_s: float) -> list:
        self.attempts += 1
        self._deadline = now_s + self.timeout_s
        return [self._request(core)]

    def start(self, core, now_s: float) -> list:
        return self._send(core, now_s)

    def _decode(self, msg) -> ParamValue | None:
        if msg.get_type() != "PARAM_VALUE":
            return None
        try:
            return decode_param_value(msg, self.encoding)
        except ValueError:
            return None

    def on_text(self, text: str, now_s: float) -> list:
        low = text.lower()
        if not self.done and "unknown param" in low and self.name.lower() in low:
            self.finish(error=ParamError(self.name, "no such parameter on the vehicle", reason=text))
            return []
        if self._refusal is not None and not self.done and self.name.lower() in low:
            self.finish(error=self._refusal(text))
        return []

    def tick(self, core, now_s: float) -> list:
        if self.done or self._refusal_due(now_s) or now_s < self._deadline:
            return []
        if self.attempts > self.retries:
            self.finish(error=ParamTimeout(self.name, f"no PARAM_VALUE after {self.attempts} attempts"))
            return []
        return self._send(core, now_s)


class ParamRead(_ParamTransaction):
    """PARAM_REQUEST_READ by name, retried until the PARAM_VALUE.  Result: `ParamValue`."""

    label = "parameter read"

    def _request(self, core):
        ts, tc = core.target
        return M.MAVLink_param_request_read_message(ts, tc, self.name.encode("ascii"), -1)

    def handle(self, core, msg, now_s: float) -> list:
        value = self._decode(msg)
        if value is not None and value.name == self.name:
            self.finish(result=value)
        return []


class ParamSet(_ParamTransaction):
    """PARAM_SET, retried until a PARAM_VALUE with that name; result `ParamValue`.

    A PARAM_VALUE with another value means the vehicle refused the write
    (`ParamError` with ``actual`` = the value in effect), unless the value
    written comes back within the grace time (a stale PARAM_VALUE overtaken).
    """

    label = "parameter write"

    def __init__(self, name: str, value: int | float, param_type: int, **kwargs):
        super().__init__(name, **kwargs)
        self.value = value
        self.param_type = param_type
        param_set_message(0, 0, name, value, param_type, self.encoding)  # a bad value: ValueError now, nothing sent

    def _request(self, core):
        ts, tc = core.target
        return param_set_message(ts, tc, self.name, self.value, self.param_type, self.encoding)

    def handle(self, core, msg, now_s: float) -> list:
        value = self._decode(msg)
        if value is None or value.name != self.name:
            return []
        if values_equal(value.value, self.value, self.param_type):
            self.finish(result=value)
        else:
            self._refused(now_s, lambda text: ParamError(
                self.name, f"write of {self.value!r} refused, value stays {value.value!r}", value=self.value,
                actual=value.value, reason=text))  # fmt: skip
        return []


class ParamList(Transaction):
    """PARAM_REQUEST_LIST, then PARAM_REQUEST_READ by index for whatever did not arrive.

    Result: dict name -> `ParamValue`, in index order.

    Parameters
    ----------
    gap_timeout_s : float
        Silence after which the missing values are requested one by one.
    retries : int
        Rounds of re-requests without progress before giving up (`ParamTimeout`).
    batch : int
        At most this many PARAM_REQUEST_READ per round.
    """

    label = "parameter list"

    def __init__(self, *, encoding: str = BYTEWISE, gap_timeout_s: float = 0.5, retries: int = 8, batch: int = 20):
        super().__init__()
        self.encoding = encoding
        self.gap_timeout_s, self.retries, self.batch = gap_timeout_s, retries, batch
        self.count: int | None = None
        self.values: dict[int, ParamValue] = {}
        self._rounds_without_progress = 0
        self._deadline = math.inf

    def start(self, core, now_s: float) -> list:
        ts, tc = core.target
        self._deadline = now_s + self.gap_timeout_s * 3  # the first value may take a while
        return [M.MAVLink_param_request_list_message(ts, tc)]

    def handle(self, core, msg, now_s: float) -> list:
        if msg.get_type() != "PARAM_VALUE":
            return []
        try:
            value = decode_param_value(msg, self.encoding)
        except ValueError:
            return []
        if self.count is None and value.count > 0:
            self.count = value.count
        if self.count is None or not 0 <= value.index < self.count:
            return []
        if value.index not in self.values:
            self._rounds_without_progress = 0
        self.values[value.index] = value
        self._deadline = now_s + self.gap_timeout_s
        if len(self.values) == self.count:
            self.finish(result={v.name: v for _, v in sorted(self.values.items())})
        return []

    def tick(self, core, now_s: float) -> list:
        if self.done or now_s < self._deadline:
            return []
        self._rounds_without_progress += 1
        if self._rounds_without_progress > self.retries:
            got = len(self.values)
            self.finish(error=ParamTimeout("*", f"list incomplete: {got} of {self.count or '?'} values"))
            return []
        self._deadline = now_s + self.gap_timeout_s
        ts, tc = core.target
        if self.count is None:
            return [M.MAVLink_param_request_list_message(ts, tc)]
        missing = [i for i in range(self.count) if i not in self.values][: self.batch]
        return [M.MAVLink_param_request_read_message(ts, tc, b"", i) for i in missing]


# ====================================================================== missions
def _mission_result(msg) -> int:
    return int(getattr(msg, "type", M.MAV_MISSION_ERROR))


class _MissionTransaction(Transaction):
    operation = "?"

    def __init__(self, *, mission_type: int = _MISSION, timeout_s: float = 1.5, item_timeout_s: float = 0.25,
                 retries: int = 10, reason_grace_s: float = 0.3):  # fmt: skip
        super().__init__(reason_grace_s=reason_grace_s)
        self.mission_type = mission_type
        self.timeout_s, self.item_timeout_s, self.retries = timeout_s, item_timeout_s, retries
        self.label = f"mission {self.operation}"
        self.resends = 0  # every re-send, for the counters
        self._attempt = 0  # re-sends of the current message
        self._last = None
        self._last_timeout = timeout_s
        self._cancel = None  # the MISSION_ACK that tells the vehicle we gave up (upload, download)
        self._deadline = math.inf

    def _matches(self, core, msg) -> bool:
        return _for_us(core, msg) and getattr(msg, "mission_type", _MISSION) == self.mission_type

    def _send(self, msg, now_s: float, timeout_s: float, *, fresh: bool = True) -> list:
        if fresh:
            self._attempt = 0
        self._last = msg
        self._deadline = now_s + timeout_s
        self._last_timeout = timeout_s
        return [msg]

    def _text_explains(self, text: str) -> bool:
        return "mission" in text.lower() or super()._text_explains(text)

    def _fail_ack(self, core, msg, now_s: float, seq: int | None) -> None:
        result = _mission_result(msg)
        self._refused(now_s, lambda text: MissionError(self.operation, result, text, seq=seq))

    def _cancel_message(self, core):
        ts, tc = core.target
        return M.MAVLink_mission_ack_message(ts, tc, M.MAV_MISSION_OPERATION_CANCELLED, self.mission_type)

    def cancel(self, error: Exception) -> list:
        out = [self._cancel] if not self.done and self._cancel is not None else []
        self.finish(error=error)
        return out

    def tick(self, core, now_s: float) -> list:
        if self.done or self._refusal_due(now_s) or now_s < self._deadline:
            return []
        if self._attempt >= self.retries:
            self.finish(error=MissionTimeout(self.operation, self._timeout_detail()))
            return [self._cancel_message(core)] if self.operation != "clear" else []
        self._attempt += 1
        self.resends += 1
        return self._send(self._last, now_s, self._last_timeout, fresh=False)

    def _timeout_detail(self) -> str:
        return f"no answer after {self._attempt + 1} attempts"


class MissionUpload(_MissionTransaction):
    """Upload: MISSION_COUNT, then each MISSION_ITEM_INT the vehicle requests, until its MISSION_ACK.

    Parameters
    ----------
    items : sequence of MAVLink_mission_item_int_message
        The items, ``seq`` 0..n-1 (their target fields are set when sent).

    Result: the number of items.  Errors: `MissionError` with the vehicle's
    MAV_MISSION_RESULT and the item concerned, `MissionTimeout`.
    """

    operation = "upload"

    def __init__(self, items: Sequence, **kwargs):
        super().__init__(**kwargs)
        self.items = list(items)
        for i, item in enumerate(self.items):
            if item.seq != i:
                raise ValueError(f"mission item {i} has seq {item.seq}")
        self.requested: int | None = None  # the highest seq requested so far
        self._probed_final_ack = False

    def start(self, core, now_s: float) -> list:
        ts, tc = core.target
        self._cancel = self._cancel_message(core)
        return self._send(M.MAVLink_mission_count_message(ts, tc, len(self.items), self.mission_type), now_s,
                          self.timeout_s)  # fmt: skip

    def _item(self, core, seq: int):
        ts, tc = core.target
        item = self.items[seq]
        item.target_system, item.target_component = ts, tc
        item.mission_type = self.mission_type
        return item

    def handle(self, core, msg, now_s: float) -> list:
        if self.done:
            return []
        kind = msg.get_type()
        if kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST") and self._matches(core, msg):
            seq = int(msg.seq)
            if not 0 <= seq < len(self.items):
                self.finish(error=MissionError(self.operation, M.MAV_MISSION_INVALID_SEQUENCE, seq=seq,
                                               message=f"mission upload: vehicle requested item {seq} of "
                                                       f"{len(self.items)}"))  # fmt: skip
                return [self._cancel_message(core)]
            self.requested = seq if self.requested is None else max(self.requested, seq)
            # the vehicle drives the upload: its next request (or the ACK) is the answer we wait for
            timeout = self.timeout_s if seq == len(self.items) - 1 else max(self.timeout_s, self.item_timeout_s)
            return self._send(self._item(core, seq), now_s, timeout)
        if kind == "MISSION_ACK" and self._matches(core, msg):
            result = _mission_result(msg)
            sent_last = self.requested == len(self.items) - 1 or not self.items
            if result == M.MAV_MISSION_ACCEPTED:
                if sent_last:
                    self.finish(result=len(self.items))
                return []
            if result == M.MAV_MISSION_ERROR and sent_last and not self._probed_final_ack and self.items:
                # an item of ours arrived after the vehicle had completed the upload (its ACCEPTED lost):
                # the last item again makes it repeat that ACK
                self._probed_final_ack = True
                return self._send(self._item(core, len(self.items) - 1), now_s, self.timeout_s)
            self._fail_ack(core, msg, now_s, self.requested)
        return []

    def _timeout_detail(self) -> str:
        where = "MISSION_COUNT" if self.requested is None else f"item {self.requested}"
        return f"no answer to {where} after {self._attempt + 1} attempts"


def _wire_coordinate(frame: int, value: float) -> int:
    try:
        return scale_coordinate(frame, value)
    except ValueError:
        return _INT32_MAX  # not finite, or beyond int32: "not set"


def _item_int_from_item(msg):
    """A deprecated MISSION_ITEM (float x/y) as the MISSION_ITEM_INT for the same item."""
    return M.MAVLink_mission_item_int_message(
        msg.target_system, msg.target_component, msg.seq, msg.frame, msg.command, msg.current, msg.autocontinue,
        msg.param1, msg.param2, msg.param3, msg.param4, _wire_coordinate(msg.frame, msg.x),
        _wire_coordinate(msg.frame, msg.y), msg.z, getattr(msg, "mission_type", _MISSION),
    )  # fmt: skip


class MissionDownload(_MissionTransaction):
    """Download: MISSION_REQUEST_LIST, MISSION_COUNT, then each item with MISSION_REQUEST_INT; MISSION_ACK at the end.

    Result: list of MAVLink_mission_item_int_message, ``seq`` 0..n-1
    (deprecated MISSION_ITEM answers converted).
    """

    operation = "download"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.count: int | None = None
        self.items: list = []

    def start(self, core, now_s: float) -> list:
        ts, tc = core.target
        self._cancel = self._cancel_message(core)
        return self._send(M.MAVLink_mission_request_list_message(ts, tc, self.mission_type), now_s, self.timeout_s)

    def _request_next(self, core, now_s: float) -> list:
        ts, tc = core.target
        req = M.MAVLink_mission_request_int_message(ts, tc, len(self.items), self.mission_type)
        return self._send(req, now_s, self.item_timeout_s)

    def _complete(self, core) -> list:
        ts, tc = core.target
        self.finish(result=list(self.items))
        return [M.MAVLink_mission_ack_message(ts, tc, M.MAV_MISSION_ACCEPTED, self.mission_type)]

    def handle(self, core, msg, now_s: float) -> list:
        if self.done:
            return []
        kind = msg.get_type()
        if kind == "MISSION_COUNT" and self._matches(core, msg):
            if self.count is None:
                self.count = int(msg.count)
                if self.count == 0:
                    return self._complete(core)
                return self._request_next(core, now_s)
            return []
        if kind in ("MISSION_ITEM_INT", "MISSION_ITEM") and self._matches(core, msg) and self.count is not None:
            if int(msg.seq) != len(self.items):
                return []  # a duplicate (or an answer to an earlier request): the current request stands
            self.items.append(msg if kind == "MISSION_ITEM_INT" else _item_int_from_item(msg))
            if len(self.items) == self.count:
                return self._complete(core)
            return self._request_next(core, now_s)
        if kind == "MISSION_ACK" and self._matches(core, msg) and _mission_result(msg) != M.MAV_MISSION_ACCEPTED:
            self._fail_ack(core, msg, now_s, len(self.items) if self.count is not None else None)
        return []

    def _timeout_detail(self) -> str:
        where = "MISSION_REQUEST_LIST" if self.count is None else f"the request for item {len(self.items)}"
        return f"no answer to {where} after {self._attempt + 1} attempts"


class MissionClear(_MissionTransaction):
    """MISSION_CLEAR_ALL, retried until the MISSION_ACK.  Result: None."""

    operation = "clear"

    def start(self, core, now_s: float) -> list:
        ts, tc = core.target
        return self._send(M.MAVLink_mission_clear_all_message(ts, tc, self.mission_type), now_s, self.timeout_s)

    def handle(self, core, msg, now_s: float) -> list:
        if self.done or msg.get_type() != "MISSION_ACK" or not self._matches(core, msg):
            return []
        if _mission_result(msg) == M.MAV_MISSION_ACCEPTED:
            self.finish(result=None)
        else:
            self._fail_ack(core, msg, now_s, None)
        return []
