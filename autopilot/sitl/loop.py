"""The scheduler: runs the autopilot's control samples in real time, N x faster, or lockstep.

All MAVLink timestamps follow simulated time.  At ``speedup`` S the k-th
sample is due at wall time ``start + k dt / S``; a sample that ends after the
next one was due is a deadline miss (the paper's worry for embedded
processing), counted and telemetered.  When the loop has lost whole periods
(the host did not run the process for a while), those periods are skipped,
as a real-time timer drops expirations it missed, rather than caught up in a
burst of back-to-back samples: one stall is one miss, and the wall time
skipped is counted as the schedule's slip (``Autopilot.schedule_slip_s``;
simulated time then trails the wall clock by S times that).
A paced loop does not sleep after every sample: it runs samples until the
simulation is `PACE_AHEAD_S` ahead of the schedule's wall clock, sends their
frames, then sleeps until the wall clock has caught up, serving (and
answering) any datagram that arrives meanwhile at once; so a sample runs at
most `PACE_AHEAD_S` early and never later than it would otherwise, and the
process wakes 100 times a second instead of at every sample.
``speedup=None`` (``max``) runs the samples back to back, yielding to the
event loop every few samples so the link is served.  IO happens here only:
datagrams in, datagrams out, the tlog.

Without an emulated radio, the frames of one sample leave packed into as few
datagrams as fit `DATAGRAM_PACK_BYTES`, as PX4 and ArduPilot send theirs:
each sendto wakes every client, which costs more than the message.  In
lockstep the telemetry of several yields is gathered until it fills a
datagram or `LOCKSTEP_FLUSH_SAMPLES` samples have gone by (a few milliseconds
of wall time), and replies to what arrived go out at the next yield.  The radio emulates its
traffic frame by frame (priorities, airtime), so it gets them one by one.
"""

from __future__ import annotations

import asyncio
import logging
import math
import signal
import time

from autopilot.wire.framing import DATAGRAM_PACK_BYTES, pack_frames
from autopilot.wire.link import Link
from autopilot.sitl.tlog import TlogWriter
from autopilot.sitl.simulated_vehicle import SimulatedVehicle

_log = logging.getLogger(__name__)

RADIO_STATUS_REFRESH_S = 1.0  # simulated seconds between refreshes of the RADIO_STATUS fields
# asyncio's sleeps end up to a millisecond late (epoll rounds the timeout up to whole ms): wake this much
# early, or at a 1 ms period (500 Hz at 2 x) nearly every sample would start late and count as a miss.
TIMER_SLACK_S = 0.001
# paced: samples run back to back until the simulation is this far ahead of the wall clock, then the loop sleeps
# until the wall clock has caught up (answering what arrives meanwhile): a wake-up costs more CPU than a sample
PACE_AHEAD_S = 0.01
LOCKSTEP_YIELD_SAMPLES = 10  # lockstep: samples between two yields to the event loop (the link is served)
LOCKSTEP_FLUSH_SAMPLES = 50  # lockstep: at most this many samples' telemetry held before it is sent


class Pacer:
    """The real-time schedule of a periodic loop: when each sample is due, and which were late.

    Sample k (counting from 1) is due to finish by ``start_s + k period_s``.
    One that finishes later is a miss.  When whole periods went by unrun (the
    host did not schedule the process), they are skipped: the schedule moves
    on by those periods instead of running the samples back to back to catch
    up, and the time moved is ``skipped_s``.  Sans-IO: the caller reads the
    clock and sleeps.

    Parameters
    ----------
    period_s : float
        Wall seconds per sample (> 0).
    start_s : float
        Clock reading when sample 1 began.

    Attributes
    ----------
    misses : int
        Samples that finished after their deadline.
    slip_s : float
        Wall seconds skipped so far.
    missed : bool
        The last sample was a miss.
    skipped_s : float
        Wall seconds the last sample's miss skipped (0 if none).
    """

    def __init__(self, period_s: float, start_s: float) -> None:
        if not (math.isfinite(period_s) and period_s > 0):
            raise ValueError(f"period_s: must be a finite number > 0, got {period_s!r}")
        self.period_s = period_s
        self._start_s = start_s
        self._k = 0
        self.misses = 0
        self.slip_s = 0.0
        self.missed = False
        self.skipped_s = 0.0

    def sample_done(self, now_s: float) -> float:
        """Account a sample finished at ``now_s``; seconds until the next one is due (<= 0: start it now)."""
        self._k += 1
        due_s = self._start_s + self._k * self.period_s
        self.missed = now_s > due_s
        self.skipped_s = 0.0
        if self.missed:
            self.misses += 1
            lost = math.floor((now_s - due_s) / self.period_s) * self.period_s
            if lost > 0:
                self._start_s += lost
                due_s += lost
                self.skipped_s = lost
                self.slip_s += lost
        return due_s - now_s


class Runner:
    """Paces a :class:`SimulatedVehicle` and connects it to a :class:`Link`.

    Parameters
    ----------
    vehicle : SimulatedVehicle
    link : Link (opened by :meth:`run`)
    speedup : float or None
        None runs as fast as possible (lockstep).
    duration_s : float or None
        Simulated seconds to run; None runs until stopped.
    tlog : TlogWriter or None
    flight_log : object with ``write(vehicle)`` and ``maybe_flush(now_s)`` or None
    """

    def __init__(self, vehicle: SimulatedVehicle, link: Link, speedup: float | None = 1.0,
                 duration_s: float | None = None, tlog: TlogWriter | None = None, flight_log=None):  # fmt: skip
        if speedup is not None and not (math.isfinite(speedup) and speedup > 0):
            raise ValueError(f"speedup: must be a finite number > 0 or None (max), got {speedup!r}")
        self.vehicle = vehicle
        self.link = link
        self.speedup = speedup
        self.duration_s = duration_s
        self.tlog = tlog
        self.flight_log = flight_log
        self._stop = asyncio.Event()
        self._outbox: list[bytes] = []  # frames waiting to be packed into datagrams (no radio)
        self._outbox_bytes = 0
        self._replies_waiting = False  # the outbox holds replies to received datagrams (sent at the next yield)
        self.wall_s = 0.0
        self._radio_refresh_s = -math.inf

    def _refresh_radio(self) -> None:
        """Keep RADIO_STATUS live: the radio's counters (txbuf, rxerrors) move as traffic flows."""
        radio = getattr(self.link, "radio", None)
        if radio is None or self.vehicle.time_s < self._radio_refresh_s:
            return
        self.vehicle.radio_fields = radio.radio_status_fields()
        self._radio_refresh_s = self.vehicle.time_s + RADIO_STATUS_REFRESH_S

    def stop(self) -> None:
        self._stop.set()

    def _send(self, frames: list[bytes]) -> None:
        if self.tlog is not None:
            for frame in frames:
                self.tlog.write_datagram(frame)
        if getattr(self.link, "radio", None) is None:
            self._outbox.extend(frames)
            self._outbox_bytes += sum(map(len, frames))
            return
        for frame in frames:
            self.link.send(frame)

    def _flush(self) -> None:
        """Send what the samples since the last flush produced."""
        if self._outbox:
            for datagram in pack_frames(self._outbox):
                self.link.send(datagram)
            self._outbox.clear()
        self._outbox_bytes = 0
        self._replies_waiting = False

    def _serve_link(self) -> None:
        q = self.link.received
        vehicle, ap = self.vehicle, self.vehicle.autopilot
        while not q.empty():
            data, _endpoint, _addr = q.get_nowait()
            dropped = ap.rx_flood_dropped + ap.blackout_dropped
            replies = vehicle.receive(data, time.monotonic())
            self._replies_waiting = self._replies_waiting or bool(replies)
            # what a flood or a blackout made the vehicle drop unread stays out of the tlog too (only counted):
            # a flood must not fill the disk
            if self.tlog is not None and ap.rx_flood_dropped + ap.blackout_dropped == dropped:
                self.tlog.write_datagram(data)
            self._send(replies)

    async def _idle(self, until_s: float) -> None:
        """Sleep until the monotonic clock reads ``until_s``, answering each datagram as it arrives."""
        while (left_s := until_s - time.monotonic()) > 0 and await self.link.wait_received(left_s):
            self._serve_link()
            self._flush()

    async def run(self) -> None:
        """Run until the duration is reached or :meth:`stop` is called (SIGINT/SIGTERM)."""
        vehicle, ap = self.vehicle, self.vehicle.autopilot
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                loop.add_signal_handler(sig, self.stop)
            except (NotImplementedError, RuntimeError):  # not the main thread
                pass
        began = time.monotonic()
        dt = ap.dt_s
        pacer = None if self.speedup is None else Pacer(dt / self.speedup, began)
        k = 0
        try:
            while not self._stop.is_set():
                if self.duration_s is not None and ap.time_s >= self.duration_s - 1e-9:
                    break
                self._serve_link()
                if pacer is not None and self._replies_waiting:  # paced: a reply waits for no sample
                    self._flush()
                self._refresh_radio()
                wall = time.monotonic()
                self._send(vehicle.step(wall))
                k += 1
                if self.flight_log is not None:
                    self.flight_log.write(vehicle)
                    self.flight_log.maybe_flush(wall)
                if self.tlog is not None:
                    self.tlog.maybe_flush(wall)
                if pacer is None:
                    if k % LOCKSTEP_YIELD_SAMPLES == 0:
                        if (self._replies_waiting or self._outbox_bytes >= DATAGRAM_PACK_BYTES
                                or k % LOCKSTEP_FLUSH_SAMPLES == 0):  # fmt: skip
                            self._flush()
                        await asyncio.sleep(0)
                    continue
                if ap.dt_s != dt:  # the control rate changed (QP_CTRL_RATE): a new grid from this sample on
                    dt = ap.dt_s
                    pacer = Pacer(dt / self.speedup, wall)
                wait_s = pacer.sample_done(time.monotonic())
                if pacer.missed:
                    ap.deadline_misses += 1
                    ap.schedule_slip_s += pacer.skipped_s
                if wait_s > PACE_AHEAD_S:  # a batch ahead of the wall clock: its frames out, then sleep
                    self._flush()
                    await self._idle(time.monotonic() + wait_s - TIMER_SLACK_S)
                elif self._outbox_bytes >= DATAGRAM_PACK_BYTES or k % 10 == 0:  # (replies left at the top)
                    self._flush()
                    if k % 10 == 0:
                        await asyncio.sleep(0)
        finally:
            self._flush()
            self.wall_s = time.monotonic() - began
            for sig in (signal.SIGINT, signal.SIGTERM):
                try:
                    loop.remove_signal_handler(sig)
                except (NotImplementedError, RuntimeError):
                    pass
            if self.tlog is not None:
                self.tlog.flush()
            if self.flight_log is not None:
                self.flight_log.close()
