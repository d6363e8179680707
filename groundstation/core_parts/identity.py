"""Who is who on the link: our MAVLink address and signing, the vehicle's address, autopilot and parameter encoding."""

from __future__ import annotations

import time as _time
from collections.abc import Callable

from autopilot.wire._dialect import mavlink
from autopilot.wire.signing import DEFAULT_ALLOW_UNSIGNED, MessageSigning
from groundstation.errors import NotConnected
from groundstation.modes import is_ardupilot
from groundstation.params import encoding_from_capabilities

__all__ = ["Identity"]


class Identity:
    """`groundstation.core.ClientCore`'s addressing and signing (its ``codec``, ``vehicle``, ``telemetry``)."""

    def set_address(self, system_id: int, component_id: int) -> None:
        """Change our own MAVLink address (before the link is in use)."""
        if not (1 <= system_id <= 255 and 0 <= component_id <= 255):
            raise ValueError(f"system/component id out of range: {system_id}/{component_id}")
        self.system_id, self.component_id = system_id, component_id
        self.codec.mav.srcSystem, self.codec.mav.srcComponent = system_id, component_id

    # ------------------------------------------------------------ signing
    def set_signing(self, key: bytes, *, link_id: int = 0, clock: Callable[[], float] = _time.time,
                    accept_unsigned: bool = False) -> MessageSigning:  # fmt: skip
        """Sign what we send with ``key`` and verify what arrives (``autopilot.wire.signing``).

        Parameters
        ----------
        key : bytes
            The 32-byte secret (``load_signing_key`` reads key files).
        link_id : int
            Our signing link id (0-255).
        clock : callable
            Unix seconds for the signing timestamps (``time.time``).
        accept_unsigned : bool
            Also accept unsigned packets (counted); by default only RADIO_STATUS
            (injected by radio modems) may come unsigned, and unsigned, badly
            signed or replayed packets are dropped and counted in the link's
            parse errors (``unsigned``, ``bad_signature``, ``replayed``).

        Returns
        -------
        MessageSigning
            The signing state (its ``counters`` are in `link_health`).
        """
        allow = frozenset(mavlink.mavlink_map) if accept_unsigned else DEFAULT_ALLOW_UNSIGNED
        signing = MessageSigning(bytes(key), link_id, clock, allow_unsigned=allow)
        self.codec.enable_signing(signing)
        return signing

    # ------------------------------------------------------------ addressing
    @property
    def target(self) -> tuple[int, int]:
        """The vehicle's (system id, component id); `NotConnected` before it is heard."""
        if self.vehicle is None:
            raise NotConnected("no vehicle heard yet")
        return self.vehicle

    @property
    def autopilot(self) -> int | None:
        """The vehicle's MAV_AUTOPILOT (from its HEARTBEAT)."""
        hb = self.telemetry.heartbeat
        return None if hb is None else hb.autopilot

    @property
    def is_ardupilot(self) -> bool:
        return is_ardupilot(self.autopilot)

    @property
    def param_encoding(self) -> str:
        """How the vehicle puts integers into PARAM_VALUE's float (``"bytewise"`` or ``"c_cast"``)."""
        return encoding_from_capabilities(self.capabilities, self.is_ardupilot)
