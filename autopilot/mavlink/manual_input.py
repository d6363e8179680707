"""RC_CHANNELS_OVERRIDE and MANUAL_CONTROL to sticks.

RC_CHANNELS_OVERRIDE: ch1 roll, ch2 pitch (1000 = stick forward, nose down,
as ArduPilot and MAVProxy), ch3 throttle (1500 = hover), ch4 yaw; 0 releases
a channel, UINT16_MAX leaves it unchanged (channels 9-18: 0 and UINT16_MAX
leave it, UINT16_MAX - 1 releases); a channel outside 800...2200 us refuses
the whole message (counted, not flown), as does a MANUAL_CONTROL axis outside
-1000...1000 (INT16_MAX: axis unused).  Both are taken from any system
addressing us unless ``MAV_GCS_SYSID`` names one, and both are GCS-link activity.
"""

from __future__ import annotations

from autopilot.flight.mode_interfaces import StickHost
from autopilot.flight.modes import Sticks
from autopilot.mavlink.gcs_link import GcsLink
from autopilot.mavlink.input_counters import InputCounters

UINT16_MAX = 65535
INT16_MAX = 32767
RC_MIN_US, RC_MAX_US = 800, 2200  # a plausible RC pulse; anything else is not a stick position
MANUAL_AXIS_MAX = 1000
RC_CHANNELS = 18


class ManualInput:
    """The ground station's sticks: the overridden RC channels (µs, 0 = released) and their use by the modes."""

    MESSAGE_TYPES = frozenset({"RC_CHANNELS_OVERRIDE", "MANUAL_CONTROL"})

    def __init__(self, modes: StickHost, gcs: GcsLink, counters: InputCounters, system_id: int):
        self.modes = modes
        self.gcs = gcs
        self.counters = counters
        self.system_id = system_id
        self.channels = [0] * RC_CHANNELS

    @property
    def sticks_us(self) -> tuple[int, ...]:
        return tuple(self.channels)

    def handle(self, msg, now_s: float, link_now_s: float | None = None) -> list:
        if msg.get_type() == "MANUAL_CONTROL":
            return self._manual_control(msg, now_s, link_now_s)
        return self._rc_override(msg, now_s, link_now_s)

    def _rc_override(self, msg, now_s: float, link_now_s: float | None) -> list:
        if not self.gcs.allowed(msg):
            self.counters.rc_refused_sysid += 1
            return []
        new = {}
        for i in range(RC_CHANNELS):
            v = getattr(msg, f"chan{i + 1}_raw", UINT16_MAX)
            if i < 8:
                if v == UINT16_MAX:
                    continue
                new[i] = 0 if v == 0 else int(v)
            else:
                if v in (0, UINT16_MAX):
                    continue
                new[i] = 0 if v == UINT16_MAX - 1 else int(v)
        if any(v and not RC_MIN_US <= v <= RC_MAX_US for v in new.values()):
            self.counters.bad_values += 1
            return []
        self.counters.rc_override += 1
        self.gcs.heard(now_s, link_now_s)
        ch = self.channels
        for i, v in new.items():
            ch[i] = v
        if not any(ch[:4]):
            self.modes.sticks(None, now_s)
            return []

        def norm(v, default=1500):
            v = v or default
            return max(-1.0, min(1.0, (v - 1500) / 500.0))

        throttle = (ch[2] - 1000) / 1000.0 if ch[2] else 0.5
        self.modes.sticks(Sticks(roll=norm(ch[0]), pitch=-norm(ch[1]), yaw=norm(ch[3]),
                                 throttle=max(0.0, min(1.0, throttle))), now_s)  # fmt: skip
        return []

    def _manual_control(self, msg, now_s: float, link_now_s: float | None) -> list:
        # MANUAL_CONTROL's target field is not named target_system, so addressed_to lets it through: PX4
        # drops it unless it names this system (mavlink_receiver.cpp)
        if msg.target != self.system_id or not self.gcs.allowed(msg):
            self.counters.rc_refused_sysid += 1
            return []
        axes = (msg.x, msg.y, msg.z, msg.r)
        if any(v != INT16_MAX and abs(v) > MANUAL_AXIS_MAX for v in axes):
            self.counters.bad_values += 1
            return []
        self.counters.manual_control += 1
        self.gcs.heard(now_s, link_now_s)

        def axis(v, scale=1000.0):
            return 0.0 if v == INT16_MAX else max(-1.0, min(1.0, v / scale))

        throttle = 0.5 if msg.z == INT16_MAX else max(0.0, min(1.0, msg.z / 1000.0))
        self.modes.sticks(Sticks(roll=axis(msg.y), pitch=axis(msg.x), yaw=axis(msg.r), throttle=throttle), now_s)
        return []
