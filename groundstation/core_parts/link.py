"""Link bookkeeping of the adopted vehicle: packets received and lost, heartbeat age, link lost and regained, restarts.

Losses come from each component's 8-bit sequence numbers; a restart of the
autopilot shows as its ``time_boot_ms`` going back by more than 2 s, and
the jump to the new process's sequence numbers is then no loss.
"""

from __future__ import annotations

from collections.abc import Callable
from types import MappingProxyType

from autopilot.wire._dialect import mavlink
from groundstation.telemetry import LinkHealth

__all__ = ["LinkTracker"]

M = mavlink

_RESTART_BACKSTEP_MS = 2000  # time_boot_ms going back by more than this: the autopilot restarted
_LARGE_GAP = 16  # a sequence gap this large may be a restart (undone if one is detected)
_MAX_SENDERS = 64  # a hostile sender inventing components: stop tracking new ones


class _SequenceTracker:
    """Packets lost, from one sender's 8-bit MAVLink sequence numbers."""

    __slots__ = ("last",)

    def __init__(self) -> None:
        self.last: int | None = None

    def gap(self, seq: int) -> int:
        """Packets missing before ``seq`` (0 for a duplicate or a late packet, which are not counted)."""
        if self.last is None:
            self.last = seq
            return 0
        gap = (seq - self.last - 1) & 0xFF
        if gap >= 128:  # behind us: a duplicate or reordered packet
            return 0
        self.last = seq
        return gap


class LinkTracker:
    """The link's counters and state; link events go to ``event(now_s, kind, severity, text)``."""

    def __init__(self, event: Callable[[float, str, int, str], None]):
        self._event = event
        self.connected = False
        self.last_heartbeat_s: float | None = None
        self.last_vehicle_msg_s: float | None = None  # any message from the vehicle keeps the link alive
        self.received = 0
        self.lost = 0
        self.restarts = 0
        self.link_losses = 0
        self._seq: dict[tuple[int, int], _SequenceTracker] = {}
        self._recent_large_gap: tuple[int, float] | None = None
        self._boot_ms: int | None = None

    def count(self, src: tuple[int, int], seq: int, now_s: float, vehicle: tuple[int, int] | None) -> None:
        """One packet from ``src`` with sequence number ``seq``."""
        self.received += 1
        tracker = self._seq.get(src)
        if tracker is None:
            if len(self._seq) >= _MAX_SENDERS:
                return
            tracker = self._seq[src] = _SequenceTracker()
        gap = tracker.gap(seq)
        self.lost += gap
        if gap >= _LARGE_GAP and src == vehicle:
            self._recent_large_gap = (gap, now_s)

    def restart(self, msg, now_s: float) -> tuple[int, int] | None:
        """``(last, new)`` ``time_boot_ms`` when ``msg`` (from the vehicle) shows a restart, else None.

        A restart resets the sequence tracking to the sender of ``msg`` and
        takes back the large gap its new sequence numbers made.
        """
        boot_ms = getattr(msg, "time_boot_ms", None)
        if not isinstance(boot_ms, int):
            return None
        last = self._boot_ms
        if last is None or boot_ms + _RESTART_BACKSTEP_MS >= last:
            self._boot_ms = boot_ms if last is None else max(last, boot_ms)  # a late packet does not move it back
            return None
        self._boot_ms = boot_ms
        self.restarts += 1
        gap = self._recent_large_gap
        if gap is not None and now_s - gap[1] <= 5.0:
            self.lost -= gap[0]  # the jump to the new process's sequence numbers was no loss
        self._recent_large_gap = None
        self._seq = {k: v for k, v in self._seq.items() if k == (msg.get_srcSystem(), msg.get_srcComponent())}
        return last, boot_ms

    def heartbeat(self, now_s: float) -> None:
        """The vehicle's HEARTBEAT: the link is up (regained, if it was lost)."""
        self.last_heartbeat_s = now_s
        if not self.connected:
            self.connected = True
            if self.link_losses:
                self._event(now_s, "link", M.MAV_SEVERITY_NOTICE, "Vehicle link regained")

    def check_lost(self, now_s: float, lost_after_s: float) -> None:
        """Count the link lost when nothing came from the vehicle for ``lost_after_s``."""
        if self.connected and self.last_vehicle_msg_s is not None and now_s - self.last_vehicle_msg_s > lost_after_s:
            self.connected = False
            self.link_losses += 1
            self._event(now_s, "link", M.MAV_SEVERITY_WARNING,
                        f"Vehicle link lost (nothing heard for {now_s - self.last_vehicle_msg_s:.1f} s)")  # fmt: skip

    def health(self, now: float, lost_after_s: float, vehicle, codec) -> LinkHealth:
        """The link's figures at ``now`` (the codec's parse and signing counters with them)."""
        age = None if self.last_heartbeat_s is None else max(0.0, now - self.last_heartbeat_s)
        silence = None if self.last_vehicle_msg_s is None else now - self.last_vehicle_msg_s
        connected = self.connected and silence is not None and silence <= lost_after_s
        signing = {} if codec.signing is None else codec.signing.counters.as_dict()
        counters = codec.counters
        return LinkHealth(vehicle, connected, age, self.received, self.lost, counters.errors, self.restarts,
                          self.link_losses, MappingProxyType(counters.as_dict()), MappingProxyType(signing))  # fmt: skip

    def key(self) -> tuple:
        """What a state snapshot of the link depends on (besides the time and the codec's errors)."""
        return self.received, self.lost, self.restarts, self.link_losses, self.connected
