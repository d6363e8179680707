"""`MissionServer`: the vehicle side of the MAVLink mission protocol, one dispatcher over its parts.

Messages in, messages out; `MissionServer.tick` drives the timers.  The
upload (`upload`), the download (`download`), the stored plans and the
current item (`store`) each live in their own module; MISSION_CLEAR_ALL is
handled here, as it touches an upload in progress and the store: clearing
one type clears that type, MAV_MISSION_TYPE_ALL all of them, and a type the
vehicle does not store is ACCEPTED (nothing to clear).

Sources: mavlink.io/en/services/mission.html, PX4's ``mavlink_mission.cpp``,
ArduPilot's ``MissionItemProtocol.cpp``.  Items are
`autopilot.wire.mission_item.MissionItem` (MISSION_ITEM_INT's
representation), the model the ground station converts its mission files to.

Timers use the ``now_s`` passed in.  They are link timeouts: when the
simulation runs faster than real time, feed them a clock the ground station
shares (wall-clock seconds), or they expire too early.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

from autopilot.mavlink.commands import Command, CommandResult
from autopilot.mavlink.missions.common import (
    ACCEPTED,
    ALL,
    FENCE,
    MISSION,
    RALLY,
    UINT16_MAX,
    MissionCounters,
    Partner,
    ack,
)
from autopilot.mavlink.missions.download import DownloadSessions
from autopilot.mavlink.missions.store import PlanStore
from autopilot.mavlink.missions.upload import UploadTransaction
from autopilot.mavlink.missions.validation import ItemValidator, MissionValidator, Validators
from autopilot.mavlink.util import addressed_to, statustext
from autopilot.wire._dialect import mavlink
from autopilot.wire.mission_item import MissionItem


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
    mission_state, mission_mode : int
        MISSION_CURRENT's state and mode, set by the autopilot (see `PlanStore`).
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
        if max_items < 0 or max_items > UINT16_MAX - 1:
            raise ValueError("max_items must be within 0..65534")
        self.system_id = system_id
        self.component_id = component_id
        self._validators = Validators(item_validator, mission_validator, dict(plan_validators or {}))
        self._statustext = statustext
        self.counters = MissionCounters()
        self.store = PlanStore(self._validators.plans, statustext, on_new_mission, on_new_plan)
        self.upload = UploadTransaction(self.store, self._validators, self.counters, statustext, max_items=max_items,
                                        item_timeout_s=item_timeout_s, max_retries=max_retries)  # fmt: skip
        self.download = DownloadSessions(self.store, self.counters, protocol_timeout_s=protocol_timeout_s)

    # ------------------------------------------------------------ settings and state for the autopilot
    max_items = property(lambda self: self.upload.max_items, doc="Larger uploads are refused (NO_SPACE).")
    item_timeout_s = property(lambda self: self.upload.item_timeout_s, doc="An item request's re-send time.")
    max_retries = property(lambda self: self.upload.max_retries, doc="Re-sends before an upload is cancelled.")
    protocol_timeout_s = property(lambda self: self.download.protocol_timeout_s, doc="An idle download's life.")

    @property
    def mission(self) -> tuple[MissionItem, ...]:
        """The active mission (seq = index)."""
        return self.store.mission

    def plan(self, mission_type: int) -> tuple[MissionItem, ...]:
        """The stored plan of ``mission_type`` (the mission, the fence or the rally points)."""
        return self.store.plan(mission_type)

    @property
    def current_seq(self) -> int:
        """The current item's seq (0 when the mission is empty)."""
        return self.store.current_seq

    @property
    def uploading(self) -> bool:
        """Whether an upload is in progress."""
        return self.upload.active

    @property
    def mission_state(self) -> int:
        return self.store.mission_state

    @mission_state.setter
    def mission_state(self, value: int) -> None:
        self.store.mission_state = value

    @property
    def mission_mode(self) -> int:
        return self.store.mission_mode

    @mission_mode.setter
    def mission_mode(self, value: int) -> None:
        self.store.mission_mode = value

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
            result, reason = self._validators.check_item(item)
            if result != ACCEPTED:
                raise ValueError(reason or f"item {item.seq} refused ({result})")
        result, reason = self._validators.check_plan(items)
        if result != ACCEPTED:
            raise ValueError(reason or f"mission refused ({result})")
        self.store.commit(MISSION, items)

    def set_current(self, seq: int) -> list:
        """Make ``seq`` the current item; returns the MISSION_CURRENT to broadcast (ValueError if no such item)."""
        return self.store.set_current(seq)

    def item_reached(self, seq: int) -> list:
        """The MISSION_ITEM_REACHED to broadcast when item ``seq`` is reached (ValueError if no such item)."""
        return self.store.item_reached(seq)

    def mission_current_msg(self):
        """MISSION_CURRENT for the current state (also meant for periodic streaming)."""
        return self.store.mission_current_msg()

    def handle_set_mission_current(self, cmd: Command, now_s: float) -> CommandResult:
        """Handler for MAV_CMD_DO_SET_MISSION_CURRENT (see `PlanStore.handle_set_mission_current`)."""
        return self.store.handle_set_mission_current(cmd, now_s)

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
            return self.upload.on_count(msg, partner, now_s)
        if kind in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            return self.upload.on_item(msg, partner, now_s)
        if kind == "MISSION_REQUEST_LIST":
            return self.download.on_request_list(msg, partner, now_s)
        if kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            return self.download.on_request(msg, partner, now_s)
        if kind == "MISSION_ACK":
            self.download.end(partner)
            return self.upload.on_ack(msg, partner, now_s)
        if kind == "MISSION_CLEAR_ALL":
            return self._on_clear(msg, partner)
        return self.store.on_set_current(msg)

    @property
    def timing(self) -> bool:
        """An upload or a download is in progress: `tick` has timers to drive (else it does nothing)."""
        return self.upload.active or self.download.active

    def tick(self, now_s: float) -> list:
        """Drive the timers: re-send a lost item request, give up, expire downloads.

        Call regularly (e.g. every loop iteration) with a non-decreasing ``now_s``.
        """
        out = self.upload.tick(now_s)
        self.download.tick(now_s)
        return out

    def _on_clear(self, msg, partner: Partner) -> list:
        mission_type = getattr(msg, "mission_type", MISSION)
        up = self.upload
        if up.active and up.partner != partner:
            return [ack(partner, mavlink.MAV_MISSION_DENIED, mission_type)] + self._statustext(
                "Mission clear refused: upload in progress", mavlink.MAV_SEVERITY_WARNING
            )
        if mission_type not in (MISSION, FENCE, RALLY, ALL):
            return [ack(partner, mavlink.MAV_MISSION_UNSUPPORTED, mission_type)]
        if up.active and mission_type in (up.mission_type, ALL):
            up.abandon()
        self.store.clear(mission_type)
        return [ack(partner, ACCEPTED, mission_type)]  # a type not stored: nothing to clear
