"""The vehicle's STATUSTEXTs: queued announcements, the modes' events, and the rate limit on refusals.

STATUSTEXTs that answer refused input (bad setpoints, refused commands) are
limited to `REFUSAL_TEXTS_PER_S` a second (bursts of `REFUSAL_TEXT_BURST`),
so a flood of bad packets cannot turn the vehicle into an amplifier; the
first signing refusal of each kind (unsigned, bad signature, replay) is
announced, the rest only counted.
"""

from __future__ import annotations

from autopilot.wire._dialect import mavlink as M
from autopilot.mavlink.input_counters import InputCounters
from autopilot.mavlink.util import statustext

#: At most this many STATUSTEXTs a second answer refused input, in bursts of up to `REFUSAL_TEXT_BURST`.
REFUSAL_TEXTS_PER_S = 10.0
REFUSAL_TEXT_BURST = 20.0
SEVERITY = {"INFO": M.MAV_SEVERITY_INFO, "WARNING": M.MAV_SEVERITY_WARNING, "ERROR": M.MAV_SEVERITY_ERROR,
            "CRITICAL": M.MAV_SEVERITY_CRITICAL, "NOTICE": M.MAV_SEVERITY_NOTICE}  # fmt: skip
_SIGNING_WHAT = {"unsigned": "unsigned", "bad_signature": "badly signed", "replay": "replayed (old timestamp)"}


class Announcements:
    """Messages produced outside a reply (announcements, events, mission progress), sent at the next tick."""

    def __init__(self, counters: InputCounters):
        self.counters = counters
        self.pending: list = []
        self._tokens = REFUSAL_TEXT_BURST
        self._refill_s: float | None = None
        self._signing_announced: set[str] = set()

    def announce(self, text: str, severity: int = M.MAV_SEVERITY_INFO) -> None:
        """Queue a STATUSTEXT for the next tick."""
        self.pending.extend(statustext(text, severity))

    def queue(self, msgs) -> None:
        """Queue messages (not only texts) for the next tick."""
        self.pending.extend(msgs)

    def drain(self, events) -> list:
        """The queued messages, then ``events`` ((severity name, text) pairs) as STATUSTEXTs; the queue empties."""
        if not self.pending and not events:
            return []  # most control samples: nothing to say
        msgs = list(self.pending)
        self.pending.clear()
        for severity, text in events:
            msgs.extend(statustext(text, SEVERITY.get(severity, M.MAV_SEVERITY_INFO)))
        return msgs

    def reply_allowed(self, reply, now_s: float) -> bool:
        """A reply goes out unless it is a STATUSTEXT over the rate limit (then it is counted as suppressed)."""
        if reply.get_type() != "STATUSTEXT" or self._refusal_text_allowed(now_s):
            return True
        self.counters.texts_suppressed += 1
        return False

    def _refusal_text_allowed(self, now_s: float) -> bool:
        """Token bucket: `REFUSAL_TEXTS_PER_S` a second, bursts of `REFUSAL_TEXT_BURST`."""
        if self._refill_s is not None:
            self._tokens = min(REFUSAL_TEXT_BURST, self._tokens + (now_s - self._refill_s) * REFUSAL_TEXTS_PER_S)
        self._refill_s = now_s
        if self._tokens < 1.0:
            return False
        self._tokens -= 1.0
        return True

    def signing_refusal(self, signing) -> None:
        """The first refusal of each kind (unsigned, bad signature, replay) is announced; the rest are counted."""
        if signing is None or signing.last_rejection is None:
            return
        kind, msgid, sysid, compid = signing.last_rejection
        if kind in self._signing_announced:
            return
        self._signing_announced.add(kind)
        name = M.mavlink_map[msgid].msgname if msgid in M.mavlink_map else f"message {msgid}"
        self.announce(f"Signing: ignored a {_SIGNING_WHAT[kind]} {name} from {sysid}/{compid} (more are only counted)",
                      M.MAV_SEVERITY_WARNING)  # fmt: skip
