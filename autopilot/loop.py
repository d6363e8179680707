"""The scheduler: runs the autopilot's control samples in real time, N x faster, or lockstep.

All MAVLink timestamps follow simulated time.  At ``speedup`` S the k-th
sample is due at wall time ``start + k dt / S``; a sample that ends after the
next one was due is a deadline miss (the paper's worry for embedded
processing), counted and telemetered.  ``speedup=None`` (``max``) runs the
samples back to back, yielding to the event loop every few samples so the
link is served.  IO happens here only: datagrams in, datagrams out, the tlog.
"""

from __future__ import annotations

import asyncio
import logging
import math
import signal
import time

from autopilot.link import Link
from autopilot.tlog import TlogWriter
from autopilot.vehicle import Autopilot

_log = logging.getLogger(__name__)

RADIO_STATUS_REFRESH_S = 1.0  # simulated seconds between refreshes of the RADIO_STATUS fields
# asyncio's sleeps end up to a millisecond late (epoll rounds the timeout up to whole ms): wake this much
# early, or at a 1 ms period (500 Hz at 2 x) nearly every sample would start late and count as a miss.
_TIMER_SLACK_S = 0.001


class Runner:
    """Paces an :class:`Autopilot` and connects it to a :class:`Link`.

    Parameters
    ----------
    autopilot : Autopilot
    link : Link (opened by :meth:`run`)
    speedup : float or None
        None runs as fast as possible (lockstep).
    duration_s : float or None
        Simulated seconds to run; None runs until stopped.
    tlog : TlogWriter or None
    flight_log : object with ``write(autopilot)`` and ``maybe_flush(now_s)`` or None
    """

    def __init__(self, autopilot: Autopilot, link: Link, speedup: float | None = 1.0,
                 duration_s: float | None = None, tlog: TlogWriter | None = None, flight_log=None):  # fmt: skip
        if speedup is not None and not (math.isfinite(speedup) and speedup > 0):
            raise ValueError(f"speedup: must be a finite number > 0 or None (max), got {speedup!r}")
        self.autopilot = autopilot
        self.link = link
        self.speedup = speedup
        self.duration_s = duration_s
        self.tlog = tlog
        self.flight_log = flight_log
        self._stop = asyncio.Event()
        self.wall_s = 0.0
        self._radio_refresh_s = -math.inf

    def _refresh_radio(self) -> None:
        """Keep RADIO_STATUS live: the radio's counters (txbuf, rxerrors) move as traffic flows."""
        radio = getattr(self.link, "radio", None)
        if radio is None or self.autopilot.time_s < self._radio_refresh_s:
            return
        self.autopilot.radio_fields = radio.radio_status_fields()
        self._radio_refresh_s = self.autopilot.time_s + RADIO_STATUS_REFRESH_S

    def stop(self) -> None:
        self._stop.set()

    def _send(self, frames: list[bytes]) -> None:
        for frame in frames:
            self.link.send(frame)
            if self.tlog is not None:
                self.tlog.write_datagram(frame)

    def _serve_link(self) -> None:
        q = self.link.received
        while not q.empty():
            data, _endpoint, _addr = q.get_nowait()
            if self.tlog is not None:
                self.tlog.write_datagram(data)
            self._send(self.autopilot.receive(data, time.monotonic()))

    async def run(self) -> None:
        """Run until the duration is reached or :meth:`stop` is called (SIGINT/SIGTERM)."""
        ap = self.autopilot
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                loop.add_signal_handler(sig, self.stop)
            except (NotImplementedError, RuntimeError):  # not the main thread
                pass
        began = start = time.monotonic()
        first_sample = ap.samples
        dt = ap.dt_s
        try:
            while not self._stop.is_set():
                if self.duration_s is not None and ap.time_s >= self.duration_s - 1e-9:
                    break
                self._serve_link()
                self._refresh_radio()
                wall = time.monotonic()
                self._send(ap.step(wall))
                if self.flight_log is not None:
                    self.flight_log.write(ap)
                    self.flight_log.maybe_flush(wall)
                if self.tlog is not None:
                    self.tlog.maybe_flush(wall)
                if ap.dt_s != dt:  # the control rate changed (QP_CTRL_RATE): a new grid from this sample on
                    dt, start, first_sample = ap.dt_s, wall, ap.samples - 1
                k = ap.samples - first_sample
                if self.speedup is None:
                    if k % 10 == 0:
                        await asyncio.sleep(0)
                    continue
                due_next = start + k * dt / self.speedup
                now = time.monotonic()
                if now > due_next:
                    ap.deadline_misses += 1  # this sample finished after the next one was due
                if due_next - now > _TIMER_SLACK_S:
                    await asyncio.sleep(due_next - now - _TIMER_SLACK_S)
                elif k % 10 == 0:
                    await asyncio.sleep(0)
        finally:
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
