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


class _TimedLink(_StubLink):
    """A stub link that notes the vehicle's simulated time of every datagram sent."""

    def __init__(self, sim: SimulatedVehicle) -> None:
        super().__init__()
        self.sim = sim
        self.sent_at: list[float] = []

    def send(self, data: bytes, priority=None) -> None:
        super().send(data, priority)
        self.sent_at.append(self.sim.time_s)


def test_lockstep_gathers_telemetry_into_full_datagrams_and_sends_replies_at_the_next_yield(vehicle):
    from autopilot.sitl.loop import LOCKSTEP_FLUSH_SAMPLES, LOCKSTEP_YIELD_SAMPLES

    sim = SimulatedVehicle(vehicle, AutopilotOptions(controller="lqg"))
    link = _TimedLink(sim)
    dt = sim.autopilot.dt_s
    _run(sim, link, 1.0)
    gaps = [b - a for a, b in zip(link.sent_at, link.sent_at[1:], strict=False)]
    assert max(gaps) <= LOCKSTEP_FLUSH_SAMPLES * dt + 1e-9  # telemetry held at most that long
    assert len(link.sent) < len(gaps) + 2 and sum(map(len, link.sent)) / len(link.sent) > DATAGRAM_PACK_BYTES / 3
    # a command arriving now is answered within one yield's samples, not held with the telemetry
    gcs = M.MAVLink(None, 255, 190)
    cmd = gcs.command_long_encode(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, M.MAVLINK_MSG_ID_HOME_POSITION, 0, 0, 0, 0, 0, 0)
    link.received.put_nowait((cmd.pack(gcs), 0, ("127.0.0.1", 1)))
    asked_at, before = sim.time_s, len(link.sent)
    _run(sim, link, 1.0)
    reader = M.MAVLink(None)
    acks = [t for t, d in zip(link.sent_at[before:], link.sent[before:], strict=True)
            if any(m.get_type() == "COMMAND_ACK" for m in reader.parse_buffer(d) or [])]  # fmt: skip
    assert acks and acks[0] - asked_at <= LOCKSTEP_YIELD_SAMPLES * dt + 1e-9


def test_a_paced_loop_sleeps_once_a_batch_and_answers_a_command_while_it_sleeps(vehicle):
    """At ``--speedup 2`` over real loopback UDP: the loop wakes about once per `PACE_AHEAD_S` of its schedule
    (not at each of the 1,000 samples), and a command is answered before another sample runs, whether it
    arrives while the loop sleeps or between two samples (counted in samples, not timed)."""
    import socket

    from autopilot.sitl.loop import PACE_AHEAD_S
    from autopilot.wire.link import Link

    sim = SimulatedVehicle(vehicle, AutopilotOptions(controller="lqg"))
    gcs_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs_sock.bind(("127.0.0.1", 0))
    gcs_sock.setblocking(False)
    gcs = M.MAVLink(None, 255, 190)
    speedup, seconds = 2.0, 2.0
    sleeps, received_at, acked_at = [], [], []

    async def main():
        link = Link(f"udpout:127.0.0.1:{gcs_sock.getsockname()[1]}")
        wait_received, send, receive = link.wait_received, link.send, sim.receive

        async def counted_wait(timeout_s):
            sleeps.append(timeout_s)
            return await wait_received(timeout_s)

        def noted_send(data, priority=None):
            if any(m.get_type() == "COMMAND_ACK" for m in M.MAVLink(None).parse_buffer(data) or []):
                acked_at.append(sim.autopilot.samples)
            send(data, priority)

        def noted_receive(data, link_now_s=None):
            received_at.append(sim.autopilot.samples)
            return receive(data, link_now_s)

        link.wait_received, link.send, sim.receive = counted_wait, noted_send, noted_receive
        async with link:
            runner = asyncio.create_task(Runner(sim, link, speedup=speedup, duration_s=seconds).run())
            vehicle_addr = None
            while vehicle_addr is None and not runner.done():  # the vehicle has sent: it knows where we are
                try:
                    _, vehicle_addr = gcs_sock.recvfrom(4096)
                except BlockingIOError:
                    await asyncio.sleep(0.002)
            cmd = gcs.command_long_encode(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, M.MAVLINK_MSG_ID_HOME_POSITION,
                                          0, 0, 0, 0, 0, 0)  # fmt: skip
            gcs_sock.sendto(cmd.pack(gcs), vehicle_addr)
            await runner

    asyncio.run(main())
    gcs_sock.close()
    assert sim.autopilot.samples == round(seconds / sim.autopilot.dt_s)
    schedule_s = seconds / speedup
    assert len(sleeps) <= schedule_s / PACE_AHEAD_S + len(received_at) + 2  # ~100 wake-ups, not 1,000
    assert received_at and acked_at and acked_at[0] == received_at[0]  # answered with no sample in between
