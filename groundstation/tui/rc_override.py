"""RC override from the keyboard: sticks on keys, sent by the client at 20 Hz while on, released when off."""

from __future__ import annotations

import contextlib
import time

from autopilot.wire._dialect import mavlink
from groundstation.errors import VehicleError
from groundstation.tui.widgets import RcBar

__all__ = ["RC_RATE_HZ", "RcOverride"]

#: RC override send rate (the autopilot releases the sticks after COM_RC_LOSS_T, 0.5 s by default).
RC_RATE_HZ = 20.0


class RcOverride:
    """`groundstation.tui.app.GcsApp`'s RC override (its ``sticks``, ``rc_on``, ``client`` and ``log_line``)."""

    def action_rc_toggle(self) -> None:
        if self.rc_on:
            self.rc_off()
            return
        client = self._vehicle_or_none()
        if client is None:
            return
        state = self.core.state
        in_air = state.landed_state_value not in (None, mavlink.MAV_LANDED_STATE_ON_GROUND)
        self.sticks.reset(throttle=0.5 if in_air else 0.0)  # hover in the air, idle on the ground
        self.sticks.tick(time.monotonic())
        self.rc_on = True
        self._send_sticks(force=True)
        self.main.add_class("rc-on")
        self.refresh_bindings()
        self.log_line(f"RC override ON ({RC_RATE_HZ:g} Hz): w/x throttle, q/e yaw, arrows pitch/roll", "warning")
        self.refresh_views()

    def _send_sticks(self, force: bool = False) -> None:
        """Hand the sticks to the client, which repeats them at RC_RATE_HZ until they change or are released."""
        channels = self.sticks.state.channels_us()
        if self.client is None or (channels == self._rc_channels and not force):
            return
        self._rc_channels = channels
        try:
            self.client.rc_override(dict(enumerate(channels, start=1)), rate_hz=RC_RATE_HZ)
        except VehicleError as exc:  # the vehicle went away: stop overriding
            self.log_line(f"RC override: {exc}", "refusal")
            self.rc_off()

    def rc_off(self) -> None:
        """Stop overriding: the client releases channels 1-8 (0 = back to the radio), three times."""
        self.rc_on = False
        self._rc_channels = None
        if self.client is not None and self.client.rc_override_active:
            with contextlib.suppress(VehicleError):
                self.client.release_rc()
        self.main.remove_class("rc-on")
        self.refresh_bindings()
        self.log_line("RC override OFF: channels released", "info")
        self.refresh_views()

    def action_stick(self, axis: str, direction: int) -> None:
        self.sticks.nudge(axis, direction, time.monotonic())
        self._send_sticks()
        self.main.query_one(RcBar).channels_us = self.sticks.state.channels_us()

    def action_centre_sticks(self) -> None:
        self.sticks.centre()
        self._send_sticks()
