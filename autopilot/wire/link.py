"""The transport: several UDP/TCP endpoints as one link, optionally behind the emulated radio.

`Link` broadcasts every outgoing packet to all its endpoints and funnels what
they receive into one queue (or callback) of ``(data, endpoint_id, addr)``.
With a radio (``sim.radio.Radio``, or anything with its ``send`` /
``receive`` / ``poll_sent`` / ``poll_received`` / ``next_event_s``), packets
pass through it and come out when it delivers them: the event loop drives it,
or a lock-step scheduler through `Link.pump`.  URLs are in
`autopilot.wire.urls`, framing in `autopilot.wire.framing`, priorities in
`autopilot.wire.priority`, the sockets in `autopilot.wire.udp_link` and
`autopilot.wire.tcp_link`.
"""

from __future__ import annotations

import asyncio
import math
import time
from collections.abc import Callable, Sequence
from typing import Protocol

from autopilot.wire.priority import priority_of
from autopilot.wire.tcp_link import TcpEndpoint
from autopilot.wire.udp_link import DEFAULT_PEER_TIMEOUT_S, DatagramCallback, EndpointStats, UdpEndpoint
from autopilot.wire.urls import LinkUrl, parse_url

__all__ = ["Link", "RadioModel"]


class RadioModel(Protocol):
    """What `Link` needs of a radio (``sim.radio.Radio``): packets in and out, with time passed in."""

    def send(self, data: bytes, priority: int, now_s: float, meta=None) -> bool: ...
    def receive(self, data: bytes, priority: int, now_s: float, meta=None) -> bool: ...
    def poll_sent(self, now_s: float) -> list[tuple[bytes, object]]: ...
    def poll_received(self, now_s: float) -> list[tuple[bytes, object]]: ...
    def next_event_s(self) -> float | None: ...


class Link:
    """Several endpoints as one link, optionally behind an emulated radio (`RadioModel`).

    Outgoing packets go to every endpoint (and through them every peer);
    incoming datagrams from all endpoints come out of one place: the
    ``on_receive`` callback if given, otherwise the `received` queue.

    With a radio, `send` hands the packet to ``radio.send`` and datagrams
    received are handed to ``radio.receive``; both come out when the radio
    delivers them.  The event loop schedules those deliveries on its own
    (``auto_pump=True``), using ``clock`` as the radio's time; a lock-step
    scheduler that keeps its own time passes ``auto_pump=False`` and calls
    `pump` with its time instead.

    Parameters
    ----------
    urls : sequence of str or LinkUrl
        Connection strings; endpoint ids are their indices.
    radio : RadioModel, optional
        The emulated radio, shared by all endpoints (one radio, one ground).
    on_receive : callable, optional
        ``on_receive(data, endpoint_id, addr)``; replaces the queue.
    peer_timeout_s : float
        See `UdpEndpoint`.
    clock : callable, optional
        Monotonic seconds for the radio and peer expiry; the event loop's
        ``time()`` by default.  It must run at wall-clock rate for
        ``auto_pump``.
    auto_pump : bool
        Schedule radio deliveries on the event loop.
    queue_size : int
        Capacity of `received`; when it is full, the oldest datagram is
        dropped and counted in `rx_dropped`.

    Attributes
    ----------
    endpoints : list of UdpEndpoint
    received : asyncio.Queue of (bytes, int, tuple)
        ``(data, endpoint_id, addr)`` for each datagram received (without
        ``on_receive``).
    rx_dropped : int
        Datagrams dropped because `received` was full.

    Examples
    --------
    ::

        async with Link(["udpout:127.0.0.1:14550"]) as link:
            link.send(frame, Priority.STATUS)
            data, endpoint_id, addr = await link.received.get()
    """

    def __init__(
        self,
        urls: Sequence[str | LinkUrl],
        *,
        radio: RadioModel | None = None,
        on_receive: DatagramCallback | None = None,
        peer_timeout_s: float = DEFAULT_PEER_TIMEOUT_S,
        clock: Callable[[], float] | None = None,
        auto_pump: bool = True,
        queue_size: int = 4096,
    ) -> None:
        if isinstance(urls, str | LinkUrl):
            urls = [urls]
        parsed = [u if isinstance(u, LinkUrl) else parse_url(u) for u in urls]
        if not parsed:
            raise ValueError("a link needs at least one connection URL")
        self.radio = radio
        self._on_receive = on_receive
        self._clock_arg = clock
        self.auto_pump = auto_pump
        self.received: asyncio.Queue = asyncio.Queue(maxsize=queue_size)
        self.rx_dropped = 0
        self.endpoints = [
            (TcpEndpoint if u.is_tcp else UdpEndpoint)(
                u, on_datagram=self._from_endpoint, endpoint_id=i, peer_timeout_s=peer_timeout_s, clock=self._now
            )
            for i, u in enumerate(parsed)
        ]
        self._loop: asyncio.AbstractEventLoop | None = None
        self._timer: asyncio.TimerHandle | None = None
        self._timer_at = math.inf
        self._arrival: asyncio.Future | None = None  # what `wait_received` awaits

    # ------------------------------------------------------------ lifecycle
    async def open(self) -> Link:
        """Open every endpoint; on failure, close those already open and re-raise.

        Returns
        -------
        Link
            self.
        """
        self._loop = asyncio.get_running_loop()
        try:
            for ep in self.endpoints:
                await ep.open()
        except BaseException:
            self.close()
            raise
        if self.radio is not None and self.auto_pump:
            self._schedule()  # anything handed to the radio before opening
        return self

    def close(self) -> None:
        """Close every endpoint and cancel pending radio deliveries (idempotent)."""
        if self._timer is not None:
            self._timer.cancel()
            self._timer, self._timer_at = None, math.inf
        for ep in self.endpoints:
            ep.close()

    async def __aenter__(self) -> Link:
        return await self.open()

    async def __aexit__(self, *exc) -> None:
        self.close()

    # ------------------------------------------------------------ traffic
    def send(self, data: bytes, priority: int | None = None) -> None:
        """Send a datagram to every endpoint (through the radio, if any).

        Parameters
        ----------
        data : bytes
            One or more MAVLink frames.
        priority : int, optional
            See `Priority`; by default `priority_of` ``(data)``.  Matters only
            with a bandwidth-limited radio.
        """
        if self.radio is None:
            self._broadcast(data)
            return
        if priority is None:
            priority = priority_of(data)
        self.radio.send(bytes(data), priority, self._now())
        self._after_radio_input()

    def pump(self, now_s: float | None = None) -> None:
        """Deliver whatever the radio has delivered by ``now_s`` (default: the clock).

        Called by the event loop with ``auto_pump``; call it yourself without.
        """
        if self.radio is None:
            return
        now = self._now() if now_s is None else now_s
        for data, _ in self.radio.poll_sent(now):
            self._broadcast(data)
        for data, (endpoint_id, addr) in self.radio.poll_received(now):
            self._deliver(data, endpoint_id, addr)

    async def wait_received(self, timeout_s: float) -> bool:
        """Wait until a datagram is in `received` or ``timeout_s`` has passed; whether one is.

        A sleep that a datagram ends early (as ``asyncio.sleep``, a future and a timer, no task): a paced
        loop sleeping between its samples answers what arrives meanwhile.
        """
        if not self.received.empty():
            return True
        loop = self._loop or asyncio.get_running_loop()
        arrival = self._arrival = loop.create_future()
        timer = loop.call_later(timeout_s, _resolve, arrival)
        try:
            await arrival
        finally:
            timer.cancel()
            self._arrival = None
        return not self.received.empty()

    @property
    def stats(self) -> EndpointStats:
        """The sum of the endpoints' counters (radio counters are on ``radio``)."""
        total = EndpointStats()
        for ep in self.endpoints:
            total += ep.stats
        return total

    def stats_by_endpoint(self) -> dict[str, EndpointStats]:
        """Each endpoint's counters, by its URL."""
        return {str(ep.url): ep.stats for ep in self.endpoints}

    # ------------------------------------------------------------ internals
    def _now(self) -> float:
        if self._clock_arg is not None:
            return self._clock_arg()
        if self._loop is not None:
            return self._loop.time()
        return time.monotonic()

    def _broadcast(self, data: bytes) -> None:
        for ep in self.endpoints:
            ep.send(data)

    def _from_endpoint(self, data: bytes, endpoint_id: int, addr) -> None:
        if self.radio is None:
            self._deliver(data, endpoint_id, addr)
            return
        self.radio.receive(data, priority_of(data), self._now(), (endpoint_id, addr))
        self._after_radio_input()

    def _deliver(self, data: bytes, endpoint_id: int, addr) -> None:
        if self._on_receive is not None:
            self._on_receive(data, endpoint_id, addr)
            return
        q = self.received
        if q.full():
            q.get_nowait()
            self.rx_dropped += 1
        q.put_nowait((data, endpoint_id, addr))
        if self._arrival is not None:
            _resolve(self._arrival)

    def _after_radio_input(self) -> None:
        if not self.auto_pump or self._loop is None:
            return
        self.pump()
        self._schedule()

    def _schedule(self) -> None:
        due = self.radio.next_event_s()
        if due is None or due >= self._timer_at:
            return
        if self._timer is not None:
            self._timer.cancel()
        delay = max(0.0, due - self._now())
        self._timer_at = due
        self._timer = self._loop.call_later(delay, self._on_timer)

    def _on_timer(self) -> None:
        self._timer, self._timer_at = None, math.inf
        if all(not ep.is_open for ep in self.endpoints):
            return
        self.pump()
        self._schedule()


def _resolve(future: asyncio.Future) -> None:
    if not future.done():
        future.set_result(None)
