"""Fly a MAVLink vehicle from Python: the asyncio client that scripts, ``quad-mission`` and ``quad-gcs`` use.

`VehicleClient` is a thin asyncio shell: the socket is the autopilot's own
transport (`autopilot.wire.link.Link`) and everything else the sans-IO
`groundstation.core.ClientCore` (``client.core``), so recorded traffic can be
replayed without a socket.  It speaks only standard MAVLink and hides what
differs between PX4, ArduPilot and quadpilot (README, "Scripted flights").
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
import time
from collections.abc import Callable

from autopilot.wire.link import Link
from autopilot.wire.urls import GROUND_STATION_URL, parse_url
from groundstation.client_parts.commands import Commands
from groundstation.client_parts.missions import Missions
from groundstation.client_parts.params import Params
from groundstation.client_parts.setpoints import Setpoints
from groundstation.client_parts.streams import Streams, put_dropping
from groundstation.client_parts.waits import Waits
from groundstation.core import ClientCore
from groundstation.errors import (
    CommandError,
    CommandTimeout,
    ConnectionTimeout,
    MissionError,
    MissionTimeout,
    NotConnected,
    ParamError,
    ParamTimeout,
    VehicleError,
    WaitTimeout,
)
from groundstation.repeat_sender import RepeatSender
from groundstation.telemetry import VehicleState
from groundstation.transactions import Transaction

__all__ = [
    "CommandError",
    "CommandTimeout",
    "ConnectionTimeout",
    "MissionError",
    "MissionTimeout",
    "NotConnected",
    "ParamError",
    "ParamTimeout",
    "VehicleClient",
    "VehicleError",
    "WaitTimeout",
]


def _class_or_instance_method(func):
    """``func(cls, self_or_None, ...)``: callable on the class (self None) or on an instance."""

    class _Descriptor:
        __doc__ = func.__doc__

        def __get__(self, obj, owner):
            @functools.wraps(func)
            def bound(*args, **kwargs):
                return func(owner, obj, *args, **kwargs)

            return bound

    return _Descriptor()


class VehicleClient(Streams, Waits, Commands, Setpoints, Params, Missions):
    """One vehicle over MAVLink: telemetry, commands, parameters, missions.

    Build it with `connect` or `listen`; the constructor wires an existing
    core and is for tests.  This class holds the life cycle, the IO and the
    telemetry streams; each other concern is a part in
    `groundstation.client_parts` (streams, waits, commands, setpoints, params,
    missions).

    Parameters
    ----------
    core : ClientCore
    url : str
        Where to listen or send (see ``autopilot.wire.urls.parse_url``).
    tick_s : float
        Period of the timer task (heartbeat, retries, streams).
    """

    def __init__(self, core: ClientCore | None = None, url: str = GROUND_STATION_URL, *,
                 tick_s: float = 0.02) -> None:  # fmt: skip
        parse_url(url)  # a bad URL fails here, naming itself
        self.core = core if core is not None else ClientCore()
        self.url = url
        self.tick_s = tick_s
        self._link: Link | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._ticker: asyncio.Task | None = None
        self._sender: RepeatSender | None = None  # RC override and offboard streams, off the event loop
        self._subscribers: list[tuple[frozenset | None, asyncio.Queue]] = []
        self._event_subscribers: list[asyncio.Queue] = []
        self._waiters: list[tuple[Callable[[VehicleState], bool], asyncio.Future]] = []
        self._rc_channels_used: set[int] = set()
        self._boot_s = time.monotonic()
        self._closed = False
        self.core.listeners.append(self._on_message)
        self.core.event_listeners.append(self._on_event)

    # ================================================================ life cycle
    @classmethod
    async def listen(cls, url: str = GROUND_STATION_URL, *, sysid: int = 255, compid: int = 190,
                     target_system: int | None = None, signing_key: bytes | None = None, lost_after_s: float = 3.0,
                     tick_s: float = 0.02) -> VehicleClient:  # fmt: skip
        """Open the link without waiting for a vehicle (see `connect` for the parameters)."""
        client = cls(ClientCore(sysid, compid), url, tick_s=tick_s)
        client._configure(target_system, signing_key, lost_after_s)
        await client._open()
        return client

    def _configure(self, target_system, signing_key, lost_after_s) -> None:
        core = self.core
        if target_system is not None and not 1 <= target_system <= 255:
            raise ValueError(f"target_system must be 1..255, got {target_system!r}")
        core.target_system = target_system
        core.lost_after_s = lost_after_s
        if signing_key is not None:
            core.set_signing(signing_key)

    @_class_or_instance_method
    async def connect(cls, self, url: str = GROUND_STATION_URL, *, sysid: int = 255, compid: int = 190,
                      target_system: int | None = None, timeout_s: float = 10.0, signing_key: bytes | None = None,
                      lost_after_s: float = 3.0, tick_s: float = 0.02) -> VehicleClient:  # fmt: skip
        """Open the link and wait for the vehicle's first HEARTBEAT.

        ``await VehicleClient.connect(url, ...)`` builds a client (closed
        again if no vehicle answers); ``await client.connect(url, ...)`` on a
        client made with ``VehicleClient()`` opens that one (whose ``core``
        a UI may already watch) and keeps it listening after a timeout, so
        it can be called again.

        Parameters
        ----------
        url : str
            ``udpin:HOST:PORT`` (listen; the default is where PX4 and
            quadpilot send) or ``udpout:HOST:PORT``.
        sysid, compid : int
            Our MAVLink address.
        target_system : int, optional
            Adopt only the vehicle with this system id.
        timeout_s : float
            How long to wait for the heartbeat.
        signing_key : bytes, optional
            32-byte MAVLink 2 signing key: sign what we send.
        lost_after_s : float
            Heartbeat silence that counts as link lost.
        tick_s : float
            Timer period.

        Returns
        -------
        VehicleClient

        Raises
        ------
        ConnectionTimeout
            No vehicle heartbeat within ``timeout_s`` (a `TimeoutError`).
        ValueError
            A bad URL or argument.
        OSError
            The socket cannot be opened (e.g. the port is taken); names the URL.
        """
        if self is None:
            client = await cls.listen(url, sysid=sysid, compid=compid, target_system=target_system,
                                      signing_key=signing_key, lost_after_s=lost_after_s, tick_s=tick_s)  # fmt: skip
            try:
                await client.wait_heartbeat(timeout_s)
            except BaseException:
                await client.close()
                raise
            return client
        if self._closed:
            raise NotConnected("client closed")
        if self._link is None:
            parse_url(url)
            self.url, self.tick_s = url, tick_s
            self.core.set_address(sysid, compid)
            self._configure(target_system, signing_key, lost_after_s)
            await self._open()
        await self.wait_heartbeat(timeout_s)
        return self

    async def _open(self) -> None:
        self._loop = asyncio.get_running_loop()
        self._link = Link([self.url], on_receive=self._on_datagram)
        await self._link.open()
        endpoint = self._link.endpoints[0]
        if hasattr(endpoint, "fileno"):  # a datagram socket: the repeats go out from a thread of their own
            self._sender = RepeatSender(self.core, endpoint.fileno(), clock=self._loop.time)
            self._sender.start()
        # on a TCP stream the repeats stay with the ticker (core.tick sends them when no thread does): a second
        # writer would interleave bytes of two frames
        self._ticker = self._loop.create_task(self._tick_forever(), name=f"VehicleClient tick {self.url}")

    async def wait_heartbeat(self, timeout_s: float = 10.0) -> None:
        """Wait until a vehicle has been heard (at once if it has); then ask for its capabilities.

        Raises
        ------
        ConnectionTimeout
        """
        if self.core.vehicle is None:
            try:
                await self.wait_for(lambda s: s.heartbeat is not None, timeout_s, "vehicle heartbeat")
            except WaitTimeout:
                c = self.core.codec.counters
                details = []
                if self.core.other_traffic:
                    details.append(f"{self.core.other_traffic} messages from other systems")
                refused = c.unsigned + c.bad_signature + c.replayed
                if refused:
                    details.append(f"{refused} packets refused by signing (unsigned {c.unsigned}, bad signature "
                                   f"{c.bad_signature}, replayed {c.replayed}): does the vehicle use this key?")  # fmt: skip
                raise ConnectionTimeout(self.url, timeout_s, "; ".join(details)) from None
            self._send(self.core.request_capabilities(self._now()))

    async def close(self) -> None:
        """Release RC override, stop the streams and close the socket (idempotent)."""
        if self._closed:
            return
        with contextlib.suppress(Exception):
            if self._rc_channels_used and self.core.vehicle is not None:
                self.release_rc()
        self._closed = True
        for name in self.core.repeats:
            self.core.clear_repeat(name)
        if self._sender is not None:
            self._sender.stop()
        if self._ticker is not None:
            self._ticker.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await self._ticker
        for t in self.core.pending:
            self.core.cancel(t, NotConnected("client closed"))
        for _, fut in self._waiters:
            if not fut.done():
                fut.set_exception(NotConnected("client closed"))
        self._waiters.clear()
        for _, q in self._subscribers:
            put_dropping(q, None)
        for q in self._event_subscribers:
            put_dropping(q, None)
        if self._link is not None:
            self._link.close()
            for _ in range(2):  # the transport closes its socket on a later loop iteration: let it, so the port is free
                await asyncio.sleep(0)

    async def __aenter__(self) -> VehicleClient:
        return self

    async def __aexit__(self, *exc) -> None:
        await self.close()

    @property
    def closed(self) -> bool:
        return self._closed

    @property
    def local_address(self) -> tuple | None:
        """The socket's own address (the port, when listening on port 0)."""
        return None if self._link is None else self._link.endpoints[0].local_address

    # ================================================================ IO plumbing
    def _now(self) -> float:
        return self._loop.time() if self._loop is not None else time.monotonic()

    def _send(self, msgs) -> None:
        if self._link is None or self._closed:
            return
        with self.core.lock:  # the repeat sender thread encodes and sends too
            for msg in msgs:
                self._link.send(self.core.encode(msg))

    def _wake_sender(self) -> None:
        if self._sender is not None:
            self._sender.wake()

    def send(self, *msgs) -> None:
        """Send pymavlink messages as they are (our address and sequence; signed if signing is on).

        For what the client has no method for; fill the target fields from ``core.target``.
        """
        for msg in msgs:
            self._send(msg if isinstance(msg, list | tuple) else [msg])

    def _on_datagram(self, data: bytes, endpoint_id: int, addr) -> None:
        self._send(self.core.receive(data, self._now()))
        if self._sender is not None:
            self._sender.destinations = tuple(self._link.endpoints[0].peers)
        if self._waiters:
            self._check_waiters()

    async def _tick_forever(self) -> None:
        while not self._closed:
            self._send(self.core.tick(self._now()))
            if self._sender is not None:  # peers expire on the loop's clock: refresh where the sender sends
                self._sender.destinations = tuple(self._link.endpoints[0].peers)
            if self._waiters:
                self._check_waiters()
            await asyncio.sleep(self.tick_s)

    async def _run(self, transaction: Transaction):
        """Start a transaction and wait for its outcome (its own timeouts bound the wait)."""
        if self._closed:
            raise NotConnected("client closed")
        fut = self._loop.create_future()
        transaction.add_done_callback(lambda t: fut.done() or fut.set_result(None))
        self._send(self.core.submit(transaction, self._now()))
        try:
            await fut
        except asyncio.CancelledError:
            self._send(self.core.cancel(transaction, NotConnected("cancelled")))
            raise
        if transaction.error is not None:
            raise transaction.error
        return transaction.result
