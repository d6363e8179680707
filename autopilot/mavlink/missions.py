"""The MAVLink mission protocol, vehicle side, without IO.

`MissionServer` receives missions (upload), serves them back (download),
clears them, and tracks the current item.  It works on messages in and
messages out; `MissionServer.tick` drives the retry timer.

Behaviour and its sources (mavlink.io/en/services/mission.html, PX4's
``mavlink_mission.cpp``, ArduPilot's ``MissionItemProtocol.cpp``):

Upload (GCS -> vehicle)
    MISSION_COUNT starts it; we request every item in order with
    MISSION_REQUEST_INT and accept MISSION_ITEM_INT or the deprecated
    MISSION_ITEM in reply.  The old mission stays active until the last item
    has arrived and passed validation ("a new mission should be fully
    uploaded and accepted before the old mission is replaced"); then
    MISSION_ACK ACCEPTED.  Any error ends the upload with a MISSION_ACK
    carrying the error and leaves the old mission untouched.

    * Lost messages: a request not answered within ``item_timeout_s``
      (spec: 250 ms for mission items; PX4 retries at the same 250 ms) is
      sent again; after ``max_retries`` unanswered re-sends the upload is
      cancelled with MISSION_ACK MAV_MISSION_OPERATION_CANCELLED and a
      STATUSTEXT.  The default of 20 re-sends gives up after 5 s of silence,
      PX4's behaviour (it re-requests every 250 ms until its 5 s protocol
      timeout), rather than the spec's suggested 5 retries (1.5 s): on a
      link losing half its datagrams the spec's numbers restart the whole
      upload so often that it takes ~2.7x longer (measured with the lossy
      link of ``tests/autopilot/mavlink/test_integration.py``).  The spec's
      1500 ms default timeout is the client's wait, not ours.
    * Out-of-sequence items are dropped and the expected item re-requested
      at once (spec); a repeat of the item just received is dropped silently
      (the request for the next one is already out, and re-requesting would
      make every duplicate cascade).  Re-requests count as retries, so a
      client stuck on a wrong item cannot keep the upload open forever.
    * MISSION_COUNT again from the same client restarts the upload (a lost
      first request, or a client starting over: ArduPilot does the same);
      from another client while one is uploading: MISSION_ACK DENIED.
    * The last item again after the final ACK (our ACK was lost): the ACK is
      repeated (PX4).  Other items outside an upload get MISSION_ACK ERROR.
    * If the client answers a request with MISSION_ACK UNSUPPORTED we fall
      back to the deprecated MISSION_REQUEST (as PX4 does); any other error
      ACK from the client cancels the upload.
    * MISSION_COUNT of 0 is the same as clearing (spec).

Download (vehicle -> GCS)
    MISSION_REQUEST_LIST -> MISSION_COUNT; then any MISSION_REQUEST_INT or
    deprecated MISSION_REQUEST for an existing ``seq`` is answered with
    MISSION_ITEM_INT (the spec says to answer MISSION_REQUEST with
    MISSION_ITEM_INT too).  Requests are served in any order (MAVProxy asks
    for several at once).  The list snapshot taken at MISSION_REQUEST_LIST
    is served until the client's MISSION_ACK, a new request list, or
    ``protocol_timeout_s`` (5 s, PX4's value) without a request.  The vehicle
    does not retry: the client drives a download.

Mission types
    MAV_MISSION_TYPE_MISSION is always stored.  MAV_MISSION_TYPE_FENCE and
    MAV_MISSION_TYPE_RALLY are stored when the autopilot gives a validator
    for them (``plan_validators``), each plan on its own, as PX4 keeps its
    mission, geofence and rally point plans (a fence upload leaves the
    mission alone; MISSION_CLEAR_ALL of one type clears that type, of
    MAV_MISSION_TYPE_ALL all of them); ``on_new_plan(type, items)`` hands a
    completed fence or rally plan to the autopilot.  A type without a
    validator reports 0 items on download, and uploading any item of it is
    refused with MAV_MISSION_UNSUPPORTED (clearing it, or uploading 0
    items, is ACCEPTED, like PX4 with an empty fence).

Current item
    MISSION_SET_CURRENT (and MAV_CMD_DO_SET_MISSION_CURRENT, via
    `MissionServer.handle_set_mission_current`) sets it and broadcasts
    MISSION_CURRENT; an invalid ``seq`` gets a STATUSTEXT (spec).

Items are `autopilot.wire.mission_item.MissionItem` (MISSION_ITEM_INT's
representation), the model the ground station converts its mission files to.

Timers use the ``now_s`` passed in.  They are link timeouts: when the
simulation runs faster than real time, feed them a clock the ground station
shares (wall-clock seconds), or they expire too early.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

from autopilot.wire._dialect import mavlink
from autopilot.mavlink.commands import Command, CommandResult
from autopilot.wire.mission_item import (
    AMSL_FRAMES,
    GLOBAL_FRAMES,
    GLOBAL_SCALE,
    LOCAL_FRAMES,
    MissionItem,
    MissionItemError,
)
from autopilot.mavlink.util import addressed_to, statustext

__all__ = [
    "GLOBAL_FRAMES",
    "LOCAL_FRAMES",
    "MissionCounters",
    "MissionItem",
    "MissionItemError",
    "MissionServer",
    "basic_item_validator",
    "land_start_seq",
]

_log = logging.getLogger(__name__)

MISSION = mavlink.MAV_MISSION_TYPE_MISSION
FENCE = mavlink.MAV_MISSION_TYPE_FENCE
RALLY = mavlink.MAV_MISSION_TYPE_RALLY
ALL = mavlink.MAV_MISSION_TYPE_ALL
ACCEPTED = mavlink.MAV_MISSION_ACCEPTED

_UINT16_MAX = 0xFFFF
_GLOBAL_SCALE = GLOBAL_SCALE


# ==================================================================== validation
ItemValidator = Callable[[MissionItem], "int | tuple[int, str] | None"]
MissionValidator = Callable[[tuple[MissionItem, ...]], "int | tuple[int, str] | None"]

_POSITIONAL = frozenset(
    {
        mavlink.MAV_CMD_NAV_TAKEOFF,
        mavlink.MAV_CMD_NAV_WAYPOINT,
        mavlink.MAV_CMD_NAV_LOITER_TIME,
        mavlink.MAV_CMD_NAV_LAND,
    }
)
_NON_POSITIONAL = frozenset(
    {mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, mavlink.MAV_CMD_DO_CHANGE_SPEED, mavlink.MAV_CMD_DO_LAND_START}
)
#: Commands `basic_item_validator` accepts.
SUPPORTED_COMMANDS = _POSITIONAL | _NON_POSITIONAL
#: Frames accepted for commands with a position.
POSITION_FRAMES = frozenset(
    {mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT}
) | AMSL_FRAMES


def basic_item_validator(item: MissionItem) -> tuple[int, str]:
    """The item check for the commands and frames the autopilot flies.

    * Commands: NAV_TAKEOFF, NAV_WAYPOINT, NAV_LOITER_TIME, NAV_LAND,
      NAV_RETURN_TO_LAUNCH, DO_CHANGE_SPEED, DO_LAND_START (a marker: its
      position is not flown); others MAV_MISSION_UNSUPPORTED.
    * Frames: LOCAL_NED, GLOBAL_RELATIVE_ALT(_INT) and the AMSL frames
      GLOBAL(_INT) (what MAVProxy and Mission Planner files use for their
      home row) for commands with a position; RTL, DO_CHANGE_SPEED and
      DO_LAND_START also accept MAV_FRAME_MISSION (what QGC and MAVSDK send
      for them).  Others MAV_MISSION_UNSUPPORTED_FRAME.
    * Positions: latitude within +-90 deg, longitude within +-180 deg
      (INVALID_PARAM5_X / PARAM6_Y); z finite (INVALID_PARAM7).
    * NAV_LOITER_TIME: param1 (seconds) finite and >= 0 (INVALID_PARAM1).
    * DO_CHANGE_SPEED: param2 (speed, m/s) > 0, or -1 / -2 (no change /
      default) (INVALID_PARAM2).

    Parameters
    ----------
    item : MissionItem

    Returns
    -------
    (int, str)
        MAV_MISSION_ACCEPTED and "" when fine, else the error and a reason.
    """
    name = item.name
    if item.command not in SUPPORTED_COMMANDS:
        return mavlink.MAV_MISSION_UNSUPPORTED, f"item {item.seq}: {name} not supported"
    allowed = POSITION_FRAMES if item.command in _POSITIONAL else POSITION_FRAMES | {mavlink.MAV_FRAME_MISSION}
    if item.frame not in allowed:
        return mavlink.MAV_MISSION_UNSUPPORTED_FRAME, f"item {item.seq}: frame {item.frame} not supported for {name}"
    if item.command in _POSITIONAL:
        if item.frame in GLOBAL_FRAMES:
            if abs(item.x) > 90 * _GLOBAL_SCALE:
                return mavlink.MAV_MISSION_INVALID_PARAM5_X, f"item {item.seq}: latitude out of range"
            if abs(item.y) > 180 * _GLOBAL_SCALE:
                return mavlink.MAV_MISSION_INVALID_PARAM6_Y, f"item {item.seq}: longitude out of range"
        if not math.isfinite(item.z):
            return mavlink.MAV_MISSION_INVALID_PARAM7, f"item {item.seq}: altitude must be finite"
    if item.command == mavlink.MAV_CMD_NAV_LOITER_TIME and not (math.isfinite(item.param1) and item.param1 >= 0):
        return mavlink.MAV_MISSION_INVALID_PARAM1, f"item {item.seq}: loiter time must be >= 0 s"
    if item.command == mavlink.MAV_CMD_DO_CHANGE_SPEED:
        speed = item.param2
        if not (math.isfinite(speed) and (speed > 0 or speed in (-1.0, -2.0))):
            return mavlink.MAV_MISSION_INVALID_PARAM2, f"item {item.seq}: speed must be > 0 m/s"
    return ACCEPTED, ""


def land_start_seq(items: Iterable[MissionItem]) -> int | None:
    """Where MAV_CMD_DO_LAND_START jumps to: the first DO_LAND_START marker, else the first NAV_LAND.

    PX4's ``Mission::find_mission_land_start`` (its fallback to the landing
    item itself when there is no marker); None when the mission has neither,
    which PX4 answers with "planned mission landing not available".
    """
    items = tuple(items)
    for command in (mavlink.MAV_CMD_DO_LAND_START, mavlink.MAV_CMD_NAV_LAND):
        seq = next((i.seq for i in items if i.command == command), None)
        if seq is not None:
            return seq
    return None


def _run_validator(validator, arg, what: str) -> tuple[int, str]:
    try:
        outcome = validator(arg)
    except Exception as exc:  # noqa: BLE001 - a validator bug refuses the mission, never crashes
        _log.exception("mission validator raised on %s", what)
        return mavlink.MAV_MISSION_ERROR, f"{what}: check failed ({type(exc).__name__})"
    if outcome is None:
        return ACCEPTED, ""
    if isinstance(outcome, tuple):
        result, reason = outcome
        return int(result), str(reason or "")
    return int(outcome), ""


# ==================================================================== server
@dataclass
class MissionCounters:
    """What `MissionServer` has done.

    Attributes
    ----------
    uploads_started, uploads_completed, uploads_failed : int
        Upload outcomes (failed: refused, invalid, cancelled or timed out).
    downloads : int
        MISSION_REQUEST_LIST answered.
    items_received, items_sent : int
        Mission items taken during uploads / served during downloads.
    retries : int
        Requests sent again (after a timeout or an out-of-sequence item).
    out_of_sequence : int
        Items dropped because they were not the one expected.
    ignored : int
        Mission messages addressed to another system or component.
    """

    uploads_started: int = 0
    uploads_completed: int = 0
    uploads_failed: int = 0
    downloads: int = 0
    items_received: int = 0
    items_sent: int = 0
    retries: int = 0
    out_of_sequence: int = 0
    ignored: int = 0


@dataclass
class _Upload:
    partner: tuple[int, int]
    mission_type: int
    count: int
    items: list[MissionItem] = field(default_factory=list)
    last_sent_s: float = 0.0
    retries: int = 0
    use_int: bool = True

    @property
    def expected(self) -> int:
        return len(self.items)


@dataclass
class _Download:
    items: tuple[MissionItem, ...]
    current_seq: int
    last_rx_s: float
    mission_type: int = MISSION


class MissionServer:
    """Vehicle-side mission protocol: upload, download, clear, current item.

    Parameters
    ----------
    system_id, component_id : int
        Our address.  Messages for other targets are ignored (0 = broadcast).
    item_validator : callable, optional
        ``item_validator(item) -> MAV_MISSION_RESULT`` or ``(result, reason)``
        (or None = accepted), run on every uploaded item as it arrives; an
        error ends the upload with that result.  E.g. `basic_item_validator`.
        Default: accept everything.
    mission_validator : callable, optional
        Same, on the complete mission (tuple of items) before it replaces
        the active one, for rules across items.
    plan_validators : dict, optional
        ``{MAV_MISSION_TYPE_FENCE or _RALLY: validator(items)}``: the types
        stored besides the mission, each checked whole (its items
        typed alike) before it replaces the stored plan of that type.
    on_new_plan : callable, optional
        ``on_new_plan(mission_type, items)`` after a fence or rally plan was
        replaced (upload completed or cleared).
    on_new_mission : callable, optional
        ``on_new_mission(items)`` after a mission was replaced (upload
        completed, cleared, or set with `replace_mission`).  Exceptions are
        logged, not propagated.
    max_items : int
        Larger uploads are refused with MAV_MISSION_NO_SPACE.
    item_timeout_s : float
        Re-send an unanswered item request after this long (spec and PX4:
        0.25 s).
    max_retries : int
        Give up after this many re-sends without progress (default 20, i.e.
        5 s of silence as on PX4; the spec suggests 5).
    protocol_timeout_s : float
        Forget a download after this long without a request (PX4: 5 s).
    statustext : callable
        ``statustext(text, severity) -> list of messages``.

    Attributes
    ----------
    mission_state : int
        MISSION_STATE reported in MISSION_CURRENT, set by the autopilot
        (reset to NOT_STARTED when a new mission arrives, NO_MISSION is
        reported whenever the mission is empty).
    mission_mode : int
        MISSION_CURRENT.mission_mode (0 unknown, 1 in mission mode,
        2 suspended), set by the autopilot.
    counters : MissionCounters
    """

    #: The message types `handle` acts on.
    MESSAGE_TYPES = frozenset(
        {
            "MISSION_COUNT",
            "MISSION_ITEM_INT",
            "MISSION_ITEM",
            "MISSION_REQUEST_LIST",
            "MISSION_REQUEST_INT",
            "MISSION_REQUEST",
            "MISSION_ACK",
            "MISSION_CLEAR_ALL",
            "MISSION_SET_CURRENT",
        }
    )

    def __init__(
        self,
        system_id: int,
        component_id: int,
        *,
        item_validator: ItemValidator | None = None,
        mission_validator: MissionValidator | None = None,
        on_new_mission: Callable[[tuple[MissionItem, ...]], None] | None = None,
        plan_validators: dict[int, MissionValidator] | None = None,
        on_new_plan: Callable[[int, tuple[MissionItem, ...]], None] | None = None,
        max_items: int = 500,
        item_timeout_s: float = 0.25,
        max_retries: int = 20,
        protocol_timeout_s: float = 5.0,
        statustext: Callable[[str, int], list] = statustext,
    ) -> None:
        if max_items < 0 or max_items > _UINT16_MAX - 1:
            raise ValueError("max_items must be within 0..65534")
        self.system_id = system_id
        self.component_id = component_id
        self._item_validator = item_validator
        self._mission_validator = mission_validator
        self._on_new_mission = on_new_mission
        self._plan_validators = dict(plan_validators or {})
        unknown = set(self._plan_validators) - {FENCE, RALLY}
        if unknown:
            raise ValueError(f"plan_validators: only FENCE ({FENCE}) and RALLY ({RALLY}) plans, got {sorted(unknown)}")
        self._on_new_plan = on_new_plan
        self._plans: dict[int, tuple[MissionItem, ...]] = {t: () for t in self._plan_validators}
        self.max_items = max_items
        self.item_timeout_s = item_timeout_s
        self.max_retries = max_retries
        self.protocol_timeout_s = protocol_timeout_s
        self._statustext = statustext
        self._mission: tuple[MissionItem, ...] = ()
        self._current_seq = 0
        self._upload: _Upload | None = None
        self._last_upload: tuple[tuple[int, int], int, int] | None = None  # partner, type, count
        self._downloads: dict[tuple[int, int], _Download] = {}
        self.mission_state = mavlink.MISSION_STATE_NO_MISSION
        self.mission_mode = 0
        self.counters = MissionCounters()

    # ------------------------------------------------------------ state for the autopilot
    @property
    def mission(self) -> tuple[MissionItem, ...]:
        """The active mission (seq = index)."""
        return self._mission

    def plan(self, mission_type: int) -> tuple[MissionItem, ...]:
        """The stored plan of ``mission_type`` (the mission, the fence or the rally points)."""
        if mission_type == MISSION:
            return self._mission
        return self._plans.get(mission_type, ())

    @property
    def current_seq(self) -> int:
        """The current item's seq (0 when the mission is empty)."""
        return self._current_seq

    @property
    def uploading(self) -> bool:
        """Whether an upload is in progress."""
        return self._upload is not None

    def replace_mission(self, items: Iterable[MissionItem]) -> None:
        """Make ``items`` the active mission (e.g. restored from disk at start-up).

        Items are renumbered 0..n-1 and typed MISSION; validators run.

        Raises
        ------
        ValueError
            If a validator refuses an item or the mission, or there are too many.
        """
        items = tuple(item.replace(seq=i, mission_type=MISSION) for i, item in enumerate(items))
        if len(items) > self.max_items:
            raise ValueError(f"{len(items)} items exceed the maximum of {self.max_items}")
        for item in items:
            result, reason = self._check_item(item)
            if result != ACCEPTED:
                raise ValueError(reason or f"item {item.seq} refused ({result})")
        result, reason = self._check_mission(items)
        if result != ACCEPTED:
            raise ValueError(reason or f"mission refused ({result})")
        self._commit(items)

    def set_current(self, seq: int) -> list:
        """Make ``seq`` the current item; returns the MISSION_CURRENT to broadcast.

        Raises
        ------
        ValueError
            If ``seq`` is not an item of the mission.
        """
        if not 0 <= seq < len(self._mission):
            raise ValueError(f"mission item {seq} does not exist ({len(self._mission)} items)")
        self._current_seq = seq
        return [self.mission_current_msg()]

    def item_reached(self, seq: int) -> list:
        """The MISSION_ITEM_REACHED to broadcast when item ``seq`` is reached.

        Raises
        ------
        ValueError
            If ``seq`` is not an item of the mission.
        """
        if not 0 <= seq < len(self._mission):
            raise ValueError(f"mission item {seq} does not exist ({len(self._mission)} items)")
        return [mavlink.MAVLink_mission_item_reached_message(seq)]

    def mission_current_msg(self):
        """MISSION_CURRENT for the current state (also meant for periodic streaming)."""
        if self._mission:
            total, state = len(self._mission), self.mission_state
        else:
            total, state = _UINT16_MAX, mavlink.MISSION_STATE_NO_MISSION
        return mavlink.MAVLink_mission_current_message(self._current_seq, total, state, self.mission_mode)

    def handle_set_mission_current(self, cmd: Command, now_s: float) -> CommandResult:
        """Handler for MAV_CMD_DO_SET_MISSION_CURRENT (param1 = seq, -1 = keep).

        Accepted: ACK then MISSION_CURRENT.  An invalid seq is DENIED.
        param2 (reset mission) is left to the autopilot.
        """
        value = cmd.param1
        if not (math.isfinite(value) and float(value).is_integer()):
            return CommandResult.denied(f"bad mission seq {value!r}")
        seq = int(value)
        if seq == -1:
            return CommandResult.accepted(followups=(self.mission_current_msg(),))
        if not 0 <= seq < len(self._mission):
            return CommandResult.denied(f"mission item {seq} does not exist ({len(self._mission)} items)")
        return CommandResult.accepted(followups=tuple(self.set_current(seq)))

    # ------------------------------------------------------------ messages
    def handle(self, msg, now_s: float) -> list:
        """React to one incoming message.

        Parameters
        ----------
        msg : pymavlink message
            Any message; those not in `MESSAGE_TYPES` are ignored.
        now_s : float
            Current time in seconds (link timers).

        Returns
        -------
        list of pymavlink messages
            Replies in sending order.
        """
        kind = msg.get_type()
        if kind not in self.MESSAGE_TYPES:
            return []
        if not addressed_to(msg, self.system_id, self.component_id):
            self.counters.ignored += 1
            return []
        partner = (msg.get_srcSystem(), msg.get_srcComponent())
        if kind == "MISSION_COUNT":
            return self._on_count(msg, partner, now_s)
        if kind in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            return self._on_item(msg, partner, now_s)
        if kind == "MISSION_REQUEST_LIST":
            return self._on_request_list(msg, partner, now_s)
        if kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            return self._on_request(msg, partner, now_s)
        if kind == "MISSION_ACK":
            return self._on_ack(msg, partner, now_s)
        if kind == "MISSION_CLEAR_ALL":
            return self._on_clear(msg, partner)
        return self._on_set_current(msg)

    def tick(self, now_s: float) -> list:
        """Drive the timers: re-send a lost item request, give up, expire downloads.

        Call regularly (e.g. every loop iteration).

        Parameters
        ----------
        now_s : float
            Current time in seconds (non-decreasing).

        Returns
        -------
        list of pymavlink messages
        """
        out: list = []
        up = self._upload
        if up is not None and now_s - up.last_sent_s >= self.item_timeout_s:
            out += self._resend_request(up, now_s, "timed out")
        for partner, session in list(self._downloads.items()):
            if now_s - session.last_rx_s >= self.protocol_timeout_s:
                del self._downloads[partner]
        return out

    # ------------------------------------------------------------ upload
    def _ack(self, partner: tuple[int, int], result: int, mission_type: int):
        return mavlink.MAVLink_mission_ack_message(partner[0], partner[1], result, mission_type)

    def _request(self, up: _Upload):
        cls = mavlink.MAVLink_mission_request_int_message if up.use_int else mavlink.MAVLink_mission_request_message
        return cls(up.partner[0], up.partner[1], up.expected, up.mission_type)

    def _fail_upload(self, result: int, reason: str, severity: int = mavlink.MAV_SEVERITY_WARNING) -> list:
        up = self._upload
        assert up is not None
        self._upload = None
        self.counters.uploads_failed += 1
        out = [self._ack(up.partner, result, up.mission_type)]
        if reason:
            out += self._statustext(reason, severity)
        return out

    def _resend_request(self, up: _Upload, now_s: float, why: str) -> list:
        up.retries += 1
        if up.retries > self.max_retries:
            return self._fail_upload(
                mavlink.MAV_MISSION_OPERATION_CANCELLED,
                f"Mission upload {why} at item {up.expected}",
            )
        self.counters.retries += 1
        up.last_sent_s = now_s
        return [self._request(up)]

    def _on_count(self, msg, partner: tuple[int, int], now_s: float) -> list:
        mission_type = getattr(msg, "mission_type", MISSION)
        count = msg.count
        up = self._upload
        if up is not None and up.partner != partner:
            return [self._ack(partner, mavlink.MAV_MISSION_DENIED, mission_type)] + self._statustext(
                "Mission upload refused: another upload in progress", mavlink.MAV_SEVERITY_WARNING
            )
        if up is not None:  # same partner: restart (a resend of COUNT, or starting over)
            self._upload = None
            self.counters.uploads_failed += 1
        self._last_upload = None
        if mission_type != MISSION and mission_type not in self._plans:
            if count == 0 and mission_type in (FENCE, RALLY):
                return [self._ack(partner, ACCEPTED, mission_type)]
            return [self._ack(partner, mavlink.MAV_MISSION_UNSUPPORTED, mission_type)] + self._statustext(
                f"{_type_name(mission_type)} upload not supported", mavlink.MAV_SEVERITY_WARNING
            )
        self.counters.uploads_started += 1
        if count > self.max_items:
            self.counters.uploads_failed += 1
            return [self._ack(partner, mavlink.MAV_MISSION_NO_SPACE, mission_type)] + self._statustext(
                f"Mission too long: {count} items, max {self.max_items}", mavlink.MAV_SEVERITY_WARNING
            )
        if count == 0:
            return self._complete(partner, mission_type, ())
        self._upload = _Upload(partner, mission_type, count, last_sent_s=now_s)
        return [self._request(self._upload)]

    def _on_item(self, msg, partner: tuple[int, int], now_s: float) -> list:
        mission_type = getattr(msg, "mission_type", MISSION)
        up = self._upload
        if up is None or up.partner != partner:
            last = self._last_upload
            if up is None and last == (partner, mission_type, msg.seq + 1):
                # the last item again: our final ACK was lost
                return [self._ack(partner, ACCEPTED, mission_type)]
            result = mavlink.MAV_MISSION_DENIED if up is not None else mavlink.MAV_MISSION_ERROR
            return [self._ack(partner, result, mission_type)]
        if mission_type != up.mission_type or msg.seq != up.expected:
            self.counters.out_of_sequence += 1
            if mission_type == up.mission_type and msg.seq == up.expected - 1:
                return []  # a repeat of the item just taken; its successor is requested already
            return self._resend_request(up, now_s, "out of sequence")
        try:
            item = MissionItem.from_message(msg)
        except MissionItemError as exc:
            return self._fail_upload(exc.result, f"Mission item {msg.seq} refused: {exc}")
        if up.mission_type == MISSION:
            result, reason = self._check_item(item)
            if result != ACCEPTED:
                return self._fail_upload(result, f"Mission refused: {reason or _result_name(result)}")
        up.items.append(item)
        up.retries = 0
        self.counters.items_received += 1
        if up.expected < up.count:
            up.last_sent_s = now_s
            return [self._request(up)]
        items = tuple(up.items)
        result, reason = self._check_mission(items, up.mission_type)
        if result != ACCEPTED:
            what = "Mission" if up.mission_type == MISSION else _type_name(up.mission_type)
            return self._fail_upload(result, f"{what} refused: {reason or _result_name(result)}")
        self._upload = None
        return self._complete(partner, mission_type, items)

    def _complete(self, partner: tuple[int, int], mission_type: int, items: tuple[MissionItem, ...]) -> list:
        if mission_type == MISSION:
            self._commit(items)
        else:
            self._commit_plan(mission_type, items)
        self.counters.uploads_completed += 1
        self._last_upload = (partner, mission_type, len(items))
        return [self._ack(partner, ACCEPTED, mission_type)]

    def _check_item(self, item: MissionItem) -> tuple[int, str]:
        if self._item_validator is None:
            return ACCEPTED, ""
        return _run_validator(self._item_validator, item, f"item {item.seq}")

    def _check_mission(self, items: tuple[MissionItem, ...], mission_type: int = MISSION) -> tuple[int, str]:
        if mission_type != MISSION:
            return _run_validator(self._plan_validators[mission_type], items, _type_name(mission_type).lower())
        if self._mission_validator is None:
            return ACCEPTED, ""
        return _run_validator(self._mission_validator, items, "mission")

    def _commit_plan(self, mission_type: int, items: tuple[MissionItem, ...]) -> None:
        self._plans[mission_type] = items
        if self._on_new_plan is not None:
            try:
                self._on_new_plan(mission_type, items)
            except Exception:  # noqa: BLE001
                _log.exception("on_new_plan callback raised")

    def _commit(self, items: tuple[MissionItem, ...]) -> None:
        self._mission = items
        self._current_seq = next((i.seq for i in items if i.current), 0)
        self.mission_state = mavlink.MISSION_STATE_NOT_STARTED if items else mavlink.MISSION_STATE_NO_MISSION
        if self._on_new_mission is not None:
            try:
                self._on_new_mission(items)
            except Exception:  # noqa: BLE001
                _log.exception("on_new_mission callback raised")

    # ------------------------------------------------------------ download
    def _on_request_list(self, msg, partner: tuple[int, int], now_s: float) -> list:
        mission_type = getattr(msg, "mission_type", MISSION)
        if mission_type in (FENCE, RALLY) and mission_type not in self._plans:
            return [mavlink.MAVLink_mission_count_message(partner[0], partner[1], 0, mission_type)]
        if mission_type not in (MISSION, FENCE, RALLY):
            return [self._ack(partner, mavlink.MAV_MISSION_UNSUPPORTED, mission_type)]
        self.counters.downloads += 1
        items = self.plan(mission_type)
        if items:
            current = self._current_seq if mission_type == MISSION else -1
            self._downloads[partner] = _Download(items, current, now_s, mission_type)
        else:
            self._downloads.pop(partner, None)
        return [mavlink.MAVLink_mission_count_message(partner[0], partner[1], len(items), mission_type)]

    def _on_request(self, msg, partner: tuple[int, int], now_s: float) -> list:
        mission_type = getattr(msg, "mission_type", MISSION)
        if mission_type in (FENCE, RALLY) and mission_type not in self._plans:
            return [self._ack(partner, mavlink.MAV_MISSION_INVALID_SEQUENCE, mission_type)]
        if mission_type not in (MISSION, FENCE, RALLY):
            return [self._ack(partner, mavlink.MAV_MISSION_UNSUPPORTED, mission_type)]
        session = self._downloads.get(partner)
        if session is not None and session.mission_type == mission_type:
            session.last_rx_s = now_s
            items, current = session.items, session.current_seq
        else:
            items = self.plan(mission_type)
            current = self._current_seq if mission_type == MISSION else -1
        seq = msg.seq
        if not 0 <= seq < len(items):
            self._downloads.pop(partner, None)
            return [self._ack(partner, mavlink.MAV_MISSION_INVALID_SEQUENCE, mission_type)]
        self.counters.items_sent += 1
        return [items[seq].to_message(partner[0], partner[1], current=int(seq == current))]

    def _on_ack(self, msg, partner: tuple[int, int], now_s: float) -> list:
        self._downloads.pop(partner, None)  # the client ends its download (whatever the result)
        up = self._upload
        if up is None or up.partner != partner or msg.type == ACCEPTED:
            return []
        if msg.type == mavlink.MAV_MISSION_UNSUPPORTED and up.use_int:
            up.use_int = False  # legacy client: fall back to MISSION_REQUEST
            up.last_sent_s = now_s
            return [self._request(up)]
        # the client cancelled or gave up
        self._upload = None
        self.counters.uploads_failed += 1
        return []

    # ------------------------------------------------------------ clear / current
    def _on_clear(self, msg, partner: tuple[int, int]) -> list:
        mission_type = getattr(msg, "mission_type", MISSION)
        up = self._upload
        if up is not None and up.partner != partner:
            return [self._ack(partner, mavlink.MAV_MISSION_DENIED, mission_type)] + self._statustext(
                "Mission clear refused: upload in progress", mavlink.MAV_SEVERITY_WARNING
            )
        if mission_type in (MISSION, FENCE, RALLY, ALL):
            if up is not None and mission_type in (up.mission_type, ALL):
                self._upload = None
                self.counters.uploads_failed += 1
            if mission_type in (MISSION, ALL):
                self._commit(())
            for t in self._plans:
                if mission_type in (t, ALL) and self._plans[t]:
                    self._commit_plan(t, ())
            return [self._ack(partner, ACCEPTED, mission_type)]  # a type not stored: nothing to clear
        return [self._ack(partner, mavlink.MAV_MISSION_UNSUPPORTED, mission_type)]

    def _on_set_current(self, msg) -> list:
        seq = msg.seq
        if not 0 <= seq < len(self._mission):
            return self._statustext(
                f"Mission item {seq} does not exist ({len(self._mission)} items)", mavlink.MAV_SEVERITY_WARNING
            )
        return self.set_current(seq)


def _type_name(mission_type: int) -> str:
    entry = mavlink.enums["MAV_MISSION_TYPE"].get(mission_type)
    name = getattr(entry, "name", "") if entry is not None else ""
    return name.removeprefix("MAV_MISSION_TYPE_").capitalize() if name else f"Mission type {mission_type}"


def _result_name(result: int) -> str:
    entry = mavlink.enums["MAV_MISSION_RESULT"].get(result)
    name = getattr(entry, "name", "") if entry is not None else ""
    return name.removeprefix("MAV_MISSION_") if name else f"error {result}"
