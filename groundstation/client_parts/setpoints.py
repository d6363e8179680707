"""Streams the vehicle follows: offboard position setpoints and RC override.

It is a part of `groundstation.client.VehicleClient`, which supplies
``core``, ``state``, ``_run``, ``_send``, ``_now``, ``wait_for`` and the
other parts' methods; it is not used on its own.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Mapping, Sequence

from autopilot.wire._dialect import mavlink
from groundstation.client_parts.checks import check_finite

M = mavlink
_UINT16_MAX = 65535
# SET_POSITION_TARGET_LOCAL_NED type_mask bits
_IGNORE_VELOCITY = 0b111 << 3
_IGNORE_ACCEL = 0b111 << 6
_IGNORE_YAW = 1 << 10
_IGNORE_YAW_RATE = 1 << 11

__all__ = ["Setpoints"]


class Setpoints:
    """Offboard and RC override streams, repeated by the core (and the sender thread)."""

    # ------------------------------------------------------------ offboard
    def _position_target(self, north_m, east_m, down_m, yaw_rad, velocity_m_s):
        ts, tc = self.core.target
        mask = _IGNORE_ACCEL | _IGNORE_YAW_RATE
        vx = vy = vz = 0.0
        if velocity_m_s is None:
            mask |= _IGNORE_VELOCITY
        else:
            vx, vy, vz = (float(v) for v in velocity_m_s)
        if yaw_rad is None:
            mask |= _IGNORE_YAW
        boot_ms = int((time.monotonic() - self._boot_s) * 1000) & 0xFFFFFFFF
        return M.MAVLink_set_position_target_local_ned_message(
            boot_ms, ts, tc, M.MAV_FRAME_LOCAL_NED, mask, float(north_m), float(east_m), float(down_m),
            vx, vy, vz, 0.0, 0.0, 0.0, 0.0 if yaw_rad is None else float(yaw_rad), 0.0,
        )  # fmt: skip

    def send_position_target(self, north_m: float, east_m: float, down_m: float, yaw_rad: float | None = None,
                             velocity_m_s: Sequence[float] | None = None) -> None:  # fmt: skip
        """Send one SET_POSITION_TARGET_LOCAL_NED (position in m NED, yaw rad, optional velocity m/s NED)."""
        check_finite(north_m=north_m, east_m=east_m, down_m=down_m)
        self._send([self._position_target(north_m, east_m, down_m, yaw_rad, velocity_m_s)])

    def update_offboard(self, north_m: float, east_m: float, down_m: float, yaw_rad: float | None = None,
                        velocity_m_s: Sequence[float] | None = None, *, rate_hz: float = 20.0) -> None:  # fmt: skip
        """Stream this setpoint at ``rate_hz`` from now on (starting or retargeting the stream)."""
        check_finite(north_m=north_m, east_m=east_m, down_m=down_m)
        if yaw_rad is not None:
            check_finite(yaw_rad=yaw_rad)
        _ = self.core.target
        target = (north_m, east_m, down_m, yaw_rad, None if velocity_m_s is None else tuple(velocity_m_s))
        self.core.set_repeat("offboard", lambda: self._position_target(*target), 1.0 / rate_hz)
        self._wake_sender()
        self._send(self.core.tick(self._now()))  # the first setpoint now

    async def start_offboard(self, north_m: float, east_m: float, down_m: float, yaw_rad: float | None = None, *,
                             rate_hz: float = 20.0):  # fmt: skip
        """Stream a setpoint, then switch to OFFBOARD (ArduPilot: GUIDED); returns the mode change's ACK."""
        self.update_offboard(north_m, east_m, down_m, yaw_rad, rate_hz=rate_hz)
        await asyncio.sleep(max(0.1, 3.0 / rate_hz))  # PX4 wants the stream running before the switch
        return await self.set_mode("OFFBOARD")

    def stop_offboard(self) -> None:
        """Stop the setpoint stream (the vehicle holds after its offboard timeout)."""
        self.core.clear_repeat("offboard")

    @property
    def offboard_active(self) -> bool:
        """Whether a setpoint stream is running."""
        return "offboard" in self.core.repeats

    # ------------------------------------------------------------ RC override
    def _rc_message(self, values: Mapping[int, int]):
        ts, tc = self.core.target
        ch = [_UINT16_MAX] * 8 + [0] * 10  # not overridden: "ignore this field"
        for number, value in values.items():
            ch[number - 1] = value
        return M.MAVLink_rc_channels_override_message(ts, tc, *ch)

    def rc_override(self, channels: Mapping[int, int] | Sequence[int], *, rate_hz: float = 10.0) -> None:
        """Override RC channels (µs), repeated at ``rate_hz`` until changed or released.

        Parameters
        ----------
        channels : mapping or sequence
            ``{channel number (1-18): µs}``, or a sequence for channels 1, 2...
            Values 800-2200 µs; channels not given are left to the radio.
        """
        items = dict(enumerate(channels, start=1)) if not isinstance(channels, Mapping) else dict(channels)
        for number, value in items.items():
            if not (isinstance(number, int) and 1 <= number <= 18):
                raise ValueError(f"RC channel numbers are 1..18, got {number!r}")
            if isinstance(value, bool) or not isinstance(value, int) or not 800 <= value <= 2200:
                raise ValueError(f"RC channel {number}: value must be an integer 800..2200 µs, got {value!r}")
        if not 1 <= rate_hz <= 100:
            raise ValueError(f"rate_hz must be 1..100, got {rate_hz!r}")
        _ = self.core.target
        self._rc_channels_used |= set(items)
        self.core.set_repeat("rc_override", lambda: self._rc_message(items), 1.0 / rate_hz)
        self._wake_sender()
        self._send(self.core.tick(self._now()))

    def rc_sticks(self, roll: float = 0.0, pitch: float = 0.0, throttle: float = 0.5, yaw: float = 0.0, *,
                  rate_hz: float = 10.0) -> None:  # fmt: skip
        """Override the four sticks, normalised: roll/pitch/yaw in [-1, 1] (+1 right / forward / clockwise), throttle in [0, 1].

        Mapped as ArduPilot and MAVProxy (and quadpilot) read RC: ch1 roll,
        ch2 pitch (stick forward = 1000 µs), ch3 throttle (1000 + 1000 x),
        ch4 yaw; 1500 µs centre.
        """
        check_finite(roll=roll, pitch=pitch, throttle=throttle, yaw=yaw)

        def us(v: float) -> int:
            return int(round(1500 + 500 * max(-1.0, min(1.0, v))))

        self.rc_override({1: us(roll), 2: us(-pitch), 3: int(round(1000 + 1000 * max(0.0, min(1.0, throttle)))),
                          4: us(yaw)}, rate_hz=rate_hz)  # fmt: skip

    def release_rc(self) -> None:
        """Stop overriding: channels 1-8 get 0 and 9-18 UINT16_MAX-1 ("release"), sent three times (no ACK exists)."""
        self.core.clear_repeat("rc_override")
        used, self._rc_channels_used = self._rc_channels_used or set(range(1, 9)), set()
        release = {n: (0 if n <= 8 else _UINT16_MAX - 1) for n in used}
        msg = self._rc_message({})
        for n, v in release.items():
            setattr(msg, f"chan{n}_raw", v)
        self._send([msg, msg, msg])

    @property
    def rc_override_active(self) -> bool:
        return "rc_override" in self.core.repeats
