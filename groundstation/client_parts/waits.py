"""Waits on fresh telemetry: altitude, landed, armed, disarmed, mode.

It is a part of `groundstation.client.VehicleClient`, which supplies
``core``, ``state``, ``_run``, ``_send``, ``_now``, ``wait_for`` and the
other parts' methods; it is not used on its own.
"""

from __future__ import annotations

from collections.abc import Callable

from groundstation.client_parts.checks import check_finite
from groundstation.telemetry import VehicleState

__all__ = ["Waits"]


class Waits:
    """Waits satisfied only by telemetry that arrived after they began."""

    # The waits below are satisfied only by telemetry that arrived after they began: right after a command,
    # the last HEARTBEAT or EXTENDED_SYS_STATE may still describe the vehicle as it was before.
    async def wait_altitude(self, alt_m: float, tolerance_m: float = 0.15, timeout_s: float = 30.0) -> VehicleState:
        """Wait until the altitude above home, from a position received from now on, is within ``tolerance_m``."""
        check_finite(alt_m=alt_m, tolerance_m=tolerance_m)
        since = self._now()

        def fresh(s: VehicleState) -> bool:
            p = s.global_position or s.local_position
            return p is not None and p.time_s >= since and abs(s.altitude_m - alt_m) <= tolerance_m

        return await self.wait_for(fresh, timeout_s, f"altitude {alt_m:g} m (±{tolerance_m:g})",
                                   lambda s: f"altitude {s.altitude_m}")  # fmt: skip

    async def wait_landed(self, timeout_s: float = 60.0) -> VehicleState:
        """Wait until an EXTENDED_SYS_STATE received from now on says MAV_LANDED_STATE_ON_GROUND."""
        since = self._now()
        return await self.wait_for(
            lambda s: s.landed_state == "ON_GROUND" and s.landed_state_time_s >= since, timeout_s, "landed",
            lambda s: f"landed state {s.landed_state}",
        )  # fmt: skip

    @staticmethod
    def _heartbeat_since(since: float, cond: Callable[[VehicleState], bool]) -> Callable[[VehicleState], bool]:
        return lambda s: s.heartbeat is not None and s.heartbeat.time_s >= since and cond(s)

    async def wait_disarmed(self, timeout_s: float = 60.0) -> VehicleState:
        """Wait until a HEARTBEAT received from now on says disarmed."""
        return await self.wait_for(self._heartbeat_since(self._now(), lambda s: not s.armed), timeout_s, "disarmed")

    async def wait_armed(self, timeout_s: float = 10.0) -> VehicleState:
        """Wait until a HEARTBEAT received from now on says armed."""
        return await self.wait_for(self._heartbeat_since(self._now(), lambda s: s.armed), timeout_s, "armed")

    async def wait_mode(self, name: str, timeout_s: float = 10.0) -> VehicleState:
        """Wait until a HEARTBEAT received from now on reports flight mode ``name`` (as `VehicleState.mode` spells it)."""
        want = name.upper()
        return await self.wait_for(self._heartbeat_since(self._now(), lambda s: (s.mode or "").upper() == want),
                                   timeout_s, f"mode {name}", lambda s: f"mode {s.mode}")  # fmt: skip
