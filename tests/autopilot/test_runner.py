"""The scheduler (`autopilot.sitl.loop.Runner`) on a stub link: datagram packing, and what reaches the tlog."""

from __future__ import annotations

import asyncio

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as M

from autopilot.wire.framing import DATAGRAM_PACK_BYTES, split_frames
from autopilot.sitl.loop import Runner
from autopilot.sitl.tlog import TlogWriter
from autopilot.autopilot import AutopilotOptions
from autopilot.sitl.simulated_vehicle import SimulatedVehicle
from sim.params import load_vehicle


class _StubLink:
    """What the Runner uses of a `Link`: a receive queue and send."""

    radio = None

    def __init__(self) -> None:
        self.received: asyncio.Queue = asyncio.Queue()
        self.sent: list[bytes] = []

    def send(self, data: bytes, priority=None) -> None:
        self.sent.append(bytes(data))


@pytest.fixture(scope="module")
def vehicle():
    return load_vehicle("default")


def _run(ap: SimulatedVehicle, link: _StubLink, seconds: float, tlog=None) -> None:
    asyncio.run(Runner(ap, link, speedup=None, duration_s=ap.time_s + seconds, tlog=tlog).run())


def test_lockstep_packs_frames_into_few_datagrams_and_every_message_arrives(vehicle):
    ap = SimulatedVehicle(vehicle, AutopilotOptions(controller="lqg"))
    link = _StubLink()
    _run(ap, link, 2.0)
    frames = [f for d in link.sent for f in split_frames(d)]
    assert all(len(d) <= DATAGRAM_PACK_BYTES for d in link.sent)
    assert len(link.sent) < len(frames) / 3  # several messages a datagram
    reader = M.MAVLink(None)
    msgs = [m for d in link.sent for m in reader.parse_buffer(d) or []]
    assert len(msgs) == len(frames) and reader.total_receive_errors == 0
    types = {m.get_type() for m in msgs}
    assert {"HEARTBEAT", "ATTITUDE", "SYS_STATUS", "HIGHRES_IMU"} <= types
    seqs = [m.get_seq() for m in msgs]
    assert all((b - a) % 256 == 1 for a, b in zip(seqs, seqs[1:], strict=False))  # in order, none lost


def test_a_flood_dropped_by_the_receive_budget_stays_out_of_the_tlog(vehicle, tmp_path):
    sim = SimulatedVehicle(vehicle, AutopilotOptions(controller="lqg"))
    ap = sim.autopilot
    link = _StubLink()
    gcs = M.MAVLink(None, 255, 190)
    n = 3000
    for _ in range(n):  # all queued before the first sample: one period's budget serves a few
        link.received.put_nowait((gcs.heartbeat_encode(6, 8, 0, 0, 4).pack(gcs), 0, ("127.0.0.1", 1)))
    path = tmp_path / "flood.tlog"
    tlog = TlogWriter(path)
    _run(sim, link, 0.1, tlog=tlog)
    tlog.close()
    decoded = ap.rx_datagrams - ap.rx_flood_dropped
    assert ap.rx_datagrams == n and 0 < decoded < n / 10  # the budget did drop most of it
    log = mavutil.mavlink_connection(str(path))
    incoming = 0
    while (m := log.recv_match()) is not None:
        if m.get_srcSystem() == 255:
            incoming += 1
    assert incoming == decoded  # what was read is logged, what was dropped unread is only counted
