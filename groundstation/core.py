"""The ground station's MAVLink core, sans IO: bytes or messages in with a time, messages out.

`ClientCore` is everything `groundstation.client.VehicleClient` does except
the socket and the event loop, so that it can be tested, fuzzed and driven
from recorded traffic (a ``.tlog``) deterministically::

    core = ClientCore()
    for msg in messages_from_a_tlog:           # pymavlink messages, or raw datagrams
        core.receive(msg, now_s=msg._timestamp)
    core.state.mode, core.state.altitude_m, core.state.link.packets_lost

What it does with traffic:

* **Vehicle discovery.** The first HEARTBEAT from something that is not a
  ground station (and is ``target_system``, if given) is the vehicle; from
  then on only its system's messages count.  Our own echoes are ignored.
* **Telemetry.** A `groundstation.telemetry.TelemetryTracker` keeps the latest
  of each message; `state` is a frozen `VehicleState` of it all.
* **Link health.** Packets received and lost (from each component's
  sequence numbers), bad frames (the codec's counters), heartbeat age, link
  lost/regained, and autopilot restarts (``time_boot_ms`` going back by more
  than 2 s): a restart resets the sequence tracking, the parameter cache and
  the capabilities, and is logged.
* **Event log.** STATUSTEXT (long texts joined from their MAVLink 2 chunks)
  and COMMAND_ACK (with the result's name), plus link events, as `Event` in
  `events` and to `event_listeners`.
* **Transactions.** Commands, parameters and missions
  (`groundstation.transactions`) run here: `submit` starts one, `receive`
  and `tick` drive them.
* **Periodic output.** `tick` sends our GCS HEARTBEAT at 1 Hz (and
  `receive` one at once when it finds the vehicle, before any command) and any
  repeated message (`set_repeat`: offboard setpoints, RC override).

Nothing here raises on what arrives: malformed frames are counted by the
codec, a message that trips a handler is counted in `handler_errors`.
"""

from __future__ import annotations

import logging
import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from autopilot.wire._dialect import mavlink
from autopilot.wire.codec import Codec
from groundstation.core_parts.identity import Identity
from groundstation.core_parts.link import LinkTracker
from groundstation.core_parts.repeats import Repeats
from groundstation.core_parts.statustext import StatusTexts
from groundstation.core_parts.transactions import TransactionRunner
from groundstation.errors import enum_name
from groundstation.params import ParamValue, decode_param_value
from groundstation.telemetry import LinkHealth, TelemetryTracker, VehicleState
from groundstation.transactions import CommandTransaction, Transaction

__all__ = ["ClientCore", "Event"]

_log = logging.getLogger(__name__)
M = mavlink


@dataclass(frozen=True)
class Event:
    """One entry of the event log.

    Attributes
    ----------
    time_s : float
        Receiver clock.
    kind : str
        ``"text"`` (STATUSTEXT), ``"ack"`` (COMMAND_ACK) or ``"link"``
        (vehicle found, lost, regained, restarted).
    severity : int
        MAV_SEVERITY (0 emergency ... 7 debug); ACKs: INFO when accepted,
        WARNING when refused.
    text : str
        What to show, e.g. ``"NAV_TAKEOFF: DENIED"`` or the STATUSTEXT.
    command, result : int or None
        For ACKs: the MAV_CMD and MAV_RESULT.
    """

    time_s: float
    kind: str
    severity: int
    text: str
    command: int | None = None
    result: int | None = None

    @property
    def severity_name(self) -> str:
        """E.g. ``"WARNING"``."""
        return enum_name("MAV_SEVERITY", self.severity)

    @property
    def result_name(self) -> str | None:
        """For ACKs, e.g. ``"ACCEPTED"``, ``"DENIED"``."""
        return None if self.result is None else enum_name("MAV_RESULT", self.result)

    @property
    def refused(self) -> bool:
        """An ACK with a result other than ACCEPTED or IN_PROGRESS."""
        return self.kind == "ack" and self.result not in (M.MAV_RESULT_ACCEPTED, M.MAV_RESULT_IN_PROGRESS)


class ClientCore(Identity):
    """The ground station's MAVLink protocol, without IO.

    Parameters
    ----------
    system_id, component_id : int
        Our address (255/190: QGroundControl's, which quadpilot's autopilot
        accepts RC override from).
    target_system : int, optional
        Only a vehicle with this system id is adopted (default: the first heard).
    lost_after_s : float
        Silence from the vehicle (no message of any kind) after which the link counts as lost.  Any message,
        not only HEARTBEAT, keeps it alive: behind a lossy radio (30 % loss) three 1 Hz heartbeats in a row go
        missing every few tens of seconds while the 50 Hz telemetry still flows.
    heartbeat_period_s : float
        Our GCS HEARTBEAT period.
    event_log_size : int
        Events kept in `events`.

    Attributes
    ----------
    codec : Codec
        Encoder/decoder (with its parse counters; signing lives on ``codec.mav``).
    telemetry : TelemetryTracker
    events : deque of Event
    vehicle : (int, int) or None
        The vehicle's (system id, component id) once adopted.
    capabilities : int or None
        AUTOPILOT_VERSION ``capabilities``, once received.
    params : dict of str to ParamValue
        Every PARAM_VALUE seen, by name (cleared when the autopilot restarts).
    listeners : list of callable
        ``fn(msg, now_s)`` for every message from the vehicle's system.
    event_listeners : list of callable
        ``fn(event)`` for every new event.
    """

    def __init__(self, system_id: int = 255, component_id: int = 190, *, target_system: int | None = None,
                 lost_after_s: float = 3.0, heartbeat_period_s: float = 1.0, event_log_size: int = 500):  # fmt: skip
        if target_system is not None and not 1 <= target_system <= 255:
            raise ValueError(f"target_system must be 1..255, got {target_system!r}")
        self.codec = Codec(system_id, component_id)
        self.system_id, self.component_id = system_id, component_id
        self.target_system = target_system
        self.lost_after_s = lost_after_s
        self.heartbeat_period_s = heartbeat_period_s
        self.telemetry = TelemetryTracker()
        self.events: deque[Event] = deque(maxlen=event_log_size)
        self.listeners: list[Callable] = []
        self.event_listeners: list[Callable[[Event], None]] = []
        self.vehicle: tuple[int, int] | None = None
        self.capabilities: int | None = None
        self.params: dict[str, ParamValue] = {}
        self.handler_errors = 0
        self.other_traffic = 0  # messages from systems other than the vehicle
        self._now = 0.0
        self._transactions = TransactionRunner()
        # encoding (sequence numbers, signing) and the repeats may be driven from a sender thread
        self.lock = threading.RLock()
        self._repeats = Repeats(self.lock)
        self.repeats_sent_elsewhere = False  # True: `tick` leaves the repeats to `due_repeats` (a sender thread)
        self._next_heartbeat_s: float | None = None
        self._link = LinkTracker(self._event)
        self._texts = StatusTexts()
        self._state_cache: tuple[tuple, VehicleState] | None = None

    # ------------------------------------------------------------ input
    def receive(self, data, now_s: float) -> list:
        """Take a datagram (bytes) or one decoded pymavlink message.

        Parameters
        ----------
        data : bytes or pymavlink message
            Raw bytes are decoded (bad frames counted); a message (e.g. from
            a ``.tlog`` read with pymavlink) is taken as is.
        now_s : float
            Receiver clock, seconds (non-decreasing).

        Returns
        -------
        list of pymavlink messages
            What to send in reply (transactions reacting).
        """
        if isinstance(data, bytes | bytearray | memoryview):
            msgs = self.codec.decode(bytes(data))
        else:
            msgs = [data]
        out: list = []
        for msg in msgs:
            try:
                out += self._handle(msg, now_s)
            except Exception:  # noqa: BLE001 - nothing a vehicle sends may take the ground station down
                self.handler_errors += 1
                _log.debug("error handling %s", msg, exc_info=True)
        return out

    def _handle(self, msg, now_s: float) -> list:
        self._now = max(self._now, now_s)
        kind = msg.get_type()
        if kind in ("BAD_DATA", "UNKNOWN") or kind.startswith("UNKNOWN_"):
            self.codec.counters.other_errors += 1  # bad frames handed in by a reader that parsed them itself
            return []
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if src == (self.system_id, self.component_id):
            return []  # our own echo
        adopted = False
        if self.vehicle is None:
            if not self._adopt(msg, src, now_s):
                self.other_traffic += 1
                return []
            adopted = True
        elif src[0] != self.vehicle[0]:
            self.other_traffic += 1
            return []
        # our HEARTBEAT goes out the moment a vehicle is found, before anything we could send it: a listening
        # socket has nowhere to send the one of the first tick, and a command reaching a vehicle that has not
        # heard its GCS for COM_DL_LOSS_T would be refused, or armed into the GCS-link failsafe
        out: list = [self._heartbeat(now_s)] if adopted else []
        link = self._link
        link.count(src, msg.get_seq(), now_s, self.vehicle)
        from_vehicle = src == self.vehicle
        if from_vehicle:
            out += self._check_restart(msg, now_s)
            link.last_vehicle_msg_s = now_s
        if kind == "HEARTBEAT":
            if not from_vehicle:
                return out  # another component's heartbeat (camera, gimbal): not the vehicle's mode
            link.heartbeat(now_s)
        self.telemetry.update(msg, now_s)
        if kind == "STATUSTEXT":
            text = self._texts.add(msg, src, now_s)
            if text is not None:
                out += self._text(text, msg.severity, now_s)
        elif kind == "COMMAND_ACK":
            if getattr(msg, "target_system", 0) in (0, self.system_id):
                refused = msg.result not in (M.MAV_RESULT_ACCEPTED, M.MAV_RESULT_IN_PROGRESS)
                name = enum_name("MAV_CMD", msg.command)
                self._event(now_s, "ack", M.MAV_SEVERITY_WARNING if refused else M.MAV_SEVERITY_INFO,
                            f"{name}: {enum_name('MAV_RESULT', msg.result)}", msg.command, msg.result)  # fmt: skip
        elif kind == "AUTOPILOT_VERSION" and from_vehicle:
            self.capabilities = int(msg.capabilities)
        elif kind == "PARAM_VALUE":
            try:
                value = decode_param_value(msg, self.param_encoding)
            except ValueError:
                pass
            else:
                if len(self.params) < 10000 or value.name in self.params:
                    self.params[value.name] = value
        out += self._transactions.handle(self, msg, now_s)
        for fn in list(self.listeners):
            fn(msg, now_s)
        return out

    def _adopt(self, msg, src: tuple[int, int], now_s: float) -> bool:
        if msg.get_type() != "HEARTBEAT" or msg.type == M.MAV_TYPE_GCS or msg.autopilot == M.MAV_AUTOPILOT_INVALID:
            return False
        if self.target_system is not None and src[0] != self.target_system:
            return False
        self.vehicle = src
        self._event(now_s, "link", M.MAV_SEVERITY_INFO, f"Vehicle {src[0]}/{src[1]} found")
        return True

    def _check_restart(self, msg, now_s: float) -> list:
        """A restart forgets the parameters and capabilities and asks for the capabilities again."""
        restart = self._link.restart(msg, now_s)
        if restart is None:
            return []
        last, boot_ms = restart
        self.params.clear()
        self.capabilities = None
        self._event(now_s, "link", M.MAV_SEVERITY_WARNING,
                    f"Vehicle restarted (its clock went from {last / 1000:.1f} s to {boot_ms / 1000:.1f} s)")  # fmt: skip
        return self.request_capabilities(now_s)

    def _text(self, text: str, severity: int, now_s: float) -> list:
        self._event(now_s, "text", int(severity), text)
        return self._transactions.on_text(text, now_s)

    def _event(self, now_s: float, kind: str, severity: int, text: str, command=None, result=None) -> None:
        event = Event(now_s, kind, severity, text, command, result)
        self.events.append(event)
        for fn in list(self.event_listeners):
            fn(event)

    # ------------------------------------------------------------ output
    def _heartbeat(self, now_s: float):
        """Our GCS HEARTBEAT (MAV_TYPE_GCS), the next one due a period from now."""
        self._next_heartbeat_s = now_s + self.heartbeat_period_s
        return M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, M.MAV_STATE_ACTIVE, 3)

    def tick(self, now_s: float) -> list:
        """Drive timers: our heartbeat, repeated messages, transaction retries, link-loss detection.

        Call often (every 20-50 ms).

        Returns
        -------
        list of pymavlink messages
        """
        self._now = max(self._now, now_s)
        out: list = []
        if self._next_heartbeat_s is None or now_s >= self._next_heartbeat_s:
            out.append(self._heartbeat(now_s))
        if not self.repeats_sent_elsewhere:
            out += self.due_repeats(now_s)[0]
        out += self._transactions.tick(self, now_s)
        self._link.check_lost(now_s, self.lost_after_s)
        for text in self._texts.expired(now_s):
            out += self._text(text, M.MAV_SEVERITY_INFO, now_s)
        return out

    def set_repeat(self, name: str, build: Callable[[], object], period_s: float) -> None:
        """Send ``build()`` every ``period_s`` from the next `tick` on (replacing a repeat of that name).

        Used for streams the vehicle times out without: offboard setpoints
        (COM_OF_LOSS_T), RC override (COM_RC_LOSS_T).  Repeats pause while no
        vehicle is known.
        """
        self._repeats.set(name, build, period_s)

    def clear_repeat(self, name: str) -> bool:
        """Stop a repeat; whether there was one."""
        return self._repeats.clear(name)

    def due_repeats(self, now_s: float) -> tuple[list, float]:
        """The repeated messages due at ``now_s`` and when the next one is due (inf: none; thread-safe).

        `tick` calls it unless ``repeats_sent_elsewhere``; a sender thread
        (`groundstation.repeat_sender`) calls it on its own clock instead.
        """
        with self.lock:
            if self.vehicle is None:
                return [], float("inf")
            return self._repeats.due(now_s)

    @property
    def repeats(self) -> tuple[str, ...]:
        """Names of the active repeats."""
        return self._repeats.names

    # ------------------------------------------------------------ transactions
    def submit(self, transaction: Transaction, now_s: float) -> list:
        """Start a transaction; returns its first messages.  `NotConnected` without a vehicle."""
        _ = self.target
        return self._transactions.submit(self, transaction, now_s)

    def cancel(self, transaction: Transaction, error: Exception) -> list:
        """Abandon a transaction (its waiter gave up); returns what to tell the vehicle."""
        return self._transactions.cancel(transaction, error)

    @property
    def pending(self) -> tuple[Transaction, ...]:
        """The transactions running."""
        return self._transactions.pending

    def request_capabilities(self, now_s: float) -> list:
        """Ask for AUTOPILOT_VERSION (parameter encoding, MISSION_INT...); the answer lands in `capabilities`."""
        if self.vehicle is None:
            return []
        return self.submit(CommandTransaction(M.MAV_CMD_REQUEST_MESSAGE, (M.MAVLINK_MSG_ID_AUTOPILOT_VERSION,),
                                              retries=2), now_s)  # fmt: skip

    # ------------------------------------------------------------ state
    def link_health(self, now_s: float | None = None) -> LinkHealth:
        """The link's figures at ``now_s`` (default: the latest time seen)."""
        now = self._now if now_s is None else now_s
        return self._link.health(now, self.lost_after_s, self.vehicle, self.codec)

    @property
    def state(self) -> VehicleState:
        """A frozen snapshot of everything known, at the latest time seen."""
        counters = self.codec.counters
        key = (self.telemetry.version, self._now, counters.errors, *self._link.key())
        cached = self._state_cache
        if cached is not None and cached[0] == key:
            return cached[1]
        state = self.telemetry.snapshot(self._now, self.link_health())
        self._state_cache = (key, state)
        return state

    @property
    def now_s(self) -> float:
        """The latest time given to `receive` or `tick`."""
        return self._now

    def encode(self, msg) -> bytes:
        """Pack one outgoing message (our sequence number; signed if signing is on; thread-safe)."""
        with self.lock:
            return self.codec.encode(msg)
