"""The RC override stream survives a blocked event loop (issue 13 item 10).

Under load the ground station's 20 Hz RC override tripped the vehicle's
``RC override lost for 0.5 s`` (COM_RC_LOSS_T): the repeat was sent by the
client's asyncio ticker, on the loop that also draws the Textual UI, so a slow
redraw stopped it.  Here a stand-in vehicle (a plain UDP socket on loopback)
counts the RC_CHANNELS_OVERRIDE it receives *while* the loop is blocked for
longer than COM_RC_LOSS_T: the old ticker sends none then, whatever the load.
"""

from __future__ import annotations

import asyncio
import socket
import time

from pymavlink.dialects.v20 import common as M

from groundstation.client import VehicleClient

BLOCK_S = 0.6  # longer than COM_RC_LOSS_T (0.5 s)


class FakeVehicle:
    """A UDP socket speaking MAVLink as system 1: sends HEARTBEATs, counts what arrives by type."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.mav = M.MAVLink(None, 1, 1)
        self.parser = M.MAVLink(None)
        self.parser.robust_parsing = True
        self.counts: dict[str, int] = {}

    def heartbeat(self, port: int) -> None:
        msg = M.MAVLink_heartbeat_message(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4, 0, 0, M.MAV_STATE_STANDBY, 3)
        self.sock.sendto(msg.pack(self.mav), ("127.0.0.1", port))

    def drain(self) -> None:
        while True:
            try:
                data = self.sock.recv(4096)
            except BlockingIOError:
                return
            for m in self.parser.parse_buffer(data) or ():
                self.counts[m.get_type()] = self.counts.get(m.get_type(), 0) + 1

    def rc(self) -> int:
        return self.counts.get("RC_CHANNELS_OVERRIDE", 0)


def block_the_loop(vehicle: FakeVehicle, seconds: float) -> int:
    """What a slow redraw does: hold the event loop for ``seconds``; the RC overrides the vehicle got meanwhile."""
    vehicle.drain()
    before = vehicle.rc()
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        time.sleep(0.01)
        vehicle.drain()
    return vehicle.rc() - before


async def test_rc_override_is_sent_while_the_event_loop_is_blocked():
    vehicle = FakeVehicle()
    client = await VehicleClient.listen("udpin:127.0.0.1:0")
    try:
        port = client.local_address[1]
        vehicle.heartbeat(port)
        await client.wait_heartbeat(10.0)
        client.rc_sticks(0.0, 0.0, 0.5, 0.0, rate_hz=20.0)  # the TUI's RC_RATE_HZ
        for _ in range(200):  # the stream is running (loop free)
            await asyncio.sleep(0.01)
            vehicle.drain()
            if vehicle.rc() >= 2:
                break
        assert vehicle.rc() >= 2
        during = block_the_loop(vehicle, BLOCK_S)
        # 12 at 20 Hz; the old ticker sent 0.  At least 3 means the sender ran through the block
        assert during >= 3, f"{during} RC overrides reached the vehicle while the loop was blocked for {BLOCK_S} s"
        await asyncio.sleep(0.1)
        client.release_rc()
    finally:
        await client.close()
        vehicle.sock.close()
