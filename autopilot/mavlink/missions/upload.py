"""The upload transaction (GCS -> vehicle) of the mission protocol, without IO.

MISSION_COUNT starts it; we request every item in order with
MISSION_REQUEST_INT and accept MISSION_ITEM_INT or the deprecated
MISSION_ITEM in reply.  The old plan stays active until the last item has
arrived and passed validation ("a new mission should be fully uploaded and
accepted before the old mission is replaced"); then MISSION_ACK ACCEPTED.
Any error ends the upload with a MISSION_ACK carrying the error and leaves
the old plan untouched.

* Lost messages: a request not answered within ``item_timeout_s`` (spec:
  250 ms for mission items; PX4 retries at the same 250 ms) is sent again;
  after ``max_retries`` unanswered re-sends the upload is cancelled with
  MISSION_ACK MAV_MISSION_OPERATION_CANCELLED and a STATUSTEXT.  The default
  of 20 re-sends gives up after 5 s of silence, PX4's behaviour (it
  re-requests every 250 ms until its 5 s protocol timeout), rather than the
  spec's suggested 5 retries (1.5 s): on a link losing half its datagrams the
  spec's numbers restart the whole upload so often that it takes ~2.7x
  longer (measured with the lossy link of
  ``tests/autopilot/mavlink/test_integration.py``).  The spec's 1500 ms
  default timeout is the client's wait, not ours.
* Out-of-sequence items are dropped and the expected item re-requested at
  once (spec); a repeat of the item just received is dropped silently (the
  request for the next one is already out, and re-requesting would make
  every duplicate cascade).  Re-requests count as retries, so a client stuck
  on a wrong item cannot keep the upload open forever.
* MISSION_COUNT again from the same client restarts the upload (a lost first
  request, or a client starting over: ArduPilot does the same); from another
  client while one is uploading: MISSION_ACK DENIED.
* The last item again after the final ACK (our ACK was lost): the ACK is
  repeated (PX4).  Other items outside an upload get MISSION_ACK ERROR.
* If the client answers a request with MISSION_ACK UNSUPPORTED we fall back
  to the deprecated MISSION_REQUEST (as PX4 does); any other error ACK from
  the client cancels the upload.
* MISSION_COUNT of 0 is the same as clearing (spec).
* A plan type the vehicle does not store: any item of it is refused with
  MAV_MISSION_UNSUPPORTED; uploading 0 fence or rally items is ACCEPTED,
  like PX4 with an empty fence.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from autopilot.mavlink.missions.common import (
    ACCEPTED,
    MISSION,
    PLAN_TYPES,
    MissionCounters,
    Partner,
    ack,
    result_name,
    type_name,
)
from autopilot.mavlink.missions.store import PlanStore
from autopilot.mavlink.missions.validation import Validators
from autopilot.wire._dialect import mavlink
from autopilot.wire.mission_item import MissionItem, MissionItemError


@dataclass
class _Upload:
    partner: Partner
    mission_type: int
    count: int
    items: list[MissionItem] = field(default_factory=list)
    last_sent_s: float = 0.0
    retries: int = 0
    use_int: bool = True

    @property
    def expected(self) -> int:
        return len(self.items)


class UploadTransaction:
    """At most one upload at a time, from one client, into ``store`` once the whole plan passed ``validators``."""

    def __init__(
        self,
        store: PlanStore,
        validators: Validators,
        counters: MissionCounters,
        statustext: Callable[[str, int], list],
        *,
        max_items: int,
        item_timeout_s: float,
        max_retries: int,
    ) -> None:
        self._store = store
        self._validators = validators
        self.counters = counters
        self._statustext = statustext
        self.max_items = max_items
        self.item_timeout_s = item_timeout_s
        self.max_retries = max_retries
        self._upload: _Upload | None = None
        self._last_upload: tuple[Partner, int, int] | None = None  # partner, type, count

    @property
    def active(self) -> bool:
        """Whether an upload is in progress."""
        return self._upload is not None

    @property
    def partner(self) -> Partner | None:
        """The client uploading, if any."""
        return None if self._upload is None else self._upload.partner

    @property
    def mission_type(self) -> int | None:
        """The plan type being uploaded, if any."""
        return None if self._upload is None else self._upload.mission_type

    def abandon(self) -> None:
        """Drop the upload in progress (a clear of its type), counted as failed."""
        if self._upload is not None:
            self._upload = None
            self.counters.uploads_failed += 1

    def tick(self, now_s: float) -> list:
        """Re-send an unanswered item request; give up after ``max_retries``."""
        up = self._upload
        if up is not None and now_s - up.last_sent_s >= self.item_timeout_s:
            return self._resend_request(up, now_s, "timed out")
        return []

    # ------------------------------------------------------------ messages
    def on_count(self, msg, partner: Partner, now_s: float) -> list:
        mission_type = getattr(msg, "mission_type", MISSION)
        count = msg.count
        up = self._upload
        if up is not None and up.partner != partner:
            return [ack(partner, mavlink.MAV_MISSION_DENIED, mission_type)] + self._statustext(
                "Mission upload refused: another upload in progress", mavlink.MAV_SEVERITY_WARNING
            )
        if up is not None:  # same partner: restart (a resend of COUNT, or starting over)
            self.abandon()
        self._last_upload = None
        if not self._store.stores(mission_type):
            if count == 0 and mission_type in PLAN_TYPES:
                return [ack(partner, ACCEPTED, mission_type)]
            return [ack(partner, mavlink.MAV_MISSION_UNSUPPORTED, mission_type)] + self._statustext(
                f"{type_name(mission_type)} upload not supported", mavlink.MAV_SEVERITY_WARNING
            )
        self.counters.uploads_started += 1
        if count > self.max_items:
            self.counters.uploads_failed += 1
            return [ack(partner, mavlink.MAV_MISSION_NO_SPACE, mission_type)] + self._statustext(
                f"Mission too long: {count} items, max {self.max_items}", mavlink.MAV_SEVERITY_WARNING
            )
        if count == 0:
            return self._complete(partner, mission_type, ())
        self._upload = _Upload(partner, mission_type, count, last_sent_s=now_s)
        return [self._request(self._upload)]

    def on_item(self, msg, partner: Partner, now_s: float) -> list:
        mission_type = getattr(msg, "mission_type", MISSION)
        up = self._upload
        if up is None or up.partner != partner:
            last = self._last_upload
            if up is None and last == (partner, mission_type, msg.seq + 1):
                # the last item again: our final ACK was lost
                return [ack(partner, ACCEPTED, mission_type)]
            result = mavlink.MAV_MISSION_DENIED if up is not None else mavlink.MAV_MISSION_ERROR
            return [ack(partner, result, mission_type)]
        if mission_type != up.mission_type or msg.seq != up.expected:
            self.counters.out_of_sequence += 1
            if mission_type == up.mission_type and msg.seq == up.expected - 1:
                return []  # a repeat of the item just taken; its successor is requested already
            return self._resend_request(up, now_s, "out of sequence")
        try:
            item = MissionItem.from_message(msg)
        except MissionItemError as exc:
            return self._fail(exc.result, f"Mission item {msg.seq} refused: {exc}")
        if up.mission_type == MISSION:
            result, reason = self._validators.check_item(item)
            if result != ACCEPTED:
                return self._fail(result, f"Mission refused: {reason or result_name(result)}")
        up.items.append(item)
        up.retries = 0
        self.counters.items_received += 1
        if up.expected < up.count:
            up.last_sent_s = now_s
            return [self._request(up)]
        items = tuple(up.items)
        result, reason = self._validators.check_plan(items, up.mission_type)
        if result != ACCEPTED:
            what = "Mission" if up.mission_type == MISSION else type_name(up.mission_type)
            return self._fail(result, f"{what} refused: {reason or result_name(result)}")
        self._upload = None
        return self._complete(partner, mission_type, items)

    def on_ack(self, msg, partner: Partner, now_s: float) -> list:
        """The client's MISSION_ACK during our upload: a legacy client's UNSUPPORTED, or it cancels."""
        up = self._upload
        if up is None or up.partner != partner or msg.type == ACCEPTED:
            return []
        if msg.type == mavlink.MAV_MISSION_UNSUPPORTED and up.use_int:
            up.use_int = False  # legacy client: fall back to MISSION_REQUEST
            up.last_sent_s = now_s
            return [self._request(up)]
        # the client cancelled or gave up
        self.abandon()
        return []

    # ------------------------------------------------------------ internals
    def _request(self, up: _Upload):
        cls = mavlink.MAVLink_mission_request_int_message if up.use_int else mavlink.MAVLink_mission_request_message
        return cls(up.partner[0], up.partner[1], up.expected, up.mission_type)

    def _fail(self, result: int, reason: str, severity: int = mavlink.MAV_SEVERITY_WARNING) -> list:
        up = self._upload
        assert up is not None
        self._upload = None
        self.counters.uploads_failed += 1
        out = [ack(up.partner, result, up.mission_type)]
        if reason:
            out += self._statustext(reason, severity)
        return out

    def _resend_request(self, up: _Upload, now_s: float, why: str) -> list:
        up.retries += 1
        if up.retries > self.max_retries:
            return self._fail(mavlink.MAV_MISSION_OPERATION_CANCELLED, f"Mission upload {why} at item {up.expected}")
        self.counters.retries += 1
        up.last_sent_s = now_s
        return [self._request(up)]

    def _complete(self, partner: Partner, mission_type: int, items: tuple[MissionItem, ...]) -> list:
        self._store.commit(mission_type, items)
        self.counters.uploads_completed += 1
        self._last_upload = (partner, mission_type, len(items))
        return [ack(partner, ACCEPTED, mission_type)]
