"""An in-memory wire between a ground station and the vehicle's protocol core.

Every message in these tests crosses real MAVLink 2 bytes: the ground side is
a plain pymavlink ``MAVLink`` object (a different codec instance from the
vehicle's `Codec`), so what the vehicle produces must decode with pymavlink's
own parser, and what it consumes arrives exactly as it would from a socket.
"""

from __future__ import annotations

import pytest

from autopilot.wire._dialect import mavlink
from autopilot.wire.codec import Codec

VEHICLE = (1, 1)
GCS = (255, 190)


class _Collect:
    def __init__(self) -> None:
        self.frames: list[bytes] = []

    def write(self, data: bytes) -> None:
        self.frames.append(bytes(data))


class Wire:
    """A GCS (pymavlink ``MAVLink``) and a vehicle `Codec`, connected by bytes."""

    def __init__(self, gcs: tuple[int, int] = GCS, vehicle: tuple[int, int] = VEHICLE) -> None:
        self.vehicle = Codec(*vehicle)
        self._gcs_out = _Collect()
        self.gcs = mavlink.MAVLink(self._gcs_out, *gcs)
        self.gcs.robust_parsing = True
        self.gcs_parser = mavlink.MAVLink(None)  # the ground's parser, separate from all encoders
        self.gcs_parser.robust_parsing = True

    def up(self, msg):
        """Send ``msg`` from the GCS; return it as the vehicle decodes it."""
        self.gcs.send(msg)
        data = self._gcs_out.frames.pop()
        decoded = self.vehicle.decode(data)
        assert len(decoded) == 1, (msg, decoded, self.vehicle.counters)
        return decoded[0]

    def down(self, msgs) -> list:
        """Encode the vehicle's replies and decode them on the GCS side."""
        out = []
        for m in msgs:
            data = self.vehicle.encode(m)
            got = self.gcs_parser.parse_buffer(data) or []
            assert len(got) == 1 and got[0].get_type() == m.get_type(), (m, got)
            out.append(got[0])
        return out

    def exchange(self, handler, msg, now_s: float = 0.0) -> list:
        """GCS -> vehicle ``handler(msg, now_s)`` -> GCS; the replies as the GCS sees them."""
        return self.down(handler(self.up(msg), now_s))


def types(msgs) -> list[str]:
    """Message type names, for compact assertions."""
    return [m.get_type() for m in msgs]


@pytest.fixture
def wire() -> Wire:
    return Wire()
