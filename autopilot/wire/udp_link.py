"""One asyncio UDP socket per connection URL: send to the destination or the peers heard, count errors, never raise.

The socket is unconnected and used with ``sendto`` only, so that nobody
listening yet (ICMP port unreachable) never turns into
``ConnectionRefusedError``.  `autopilot.wire.link.Link` bundles endpoints;
`autopilot.wire.tcp_link.TcpEndpoint` has the same interface.
"""

from __future__ import annotations

import asyncio
import logging
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass, fields

from autopilot.wire.urls import LinkUrl, parse_url

__all__ = ["DEFAULT_PEER_TIMEOUT_S", "DatagramCallback", "EndpointStats", "UdpEndpoint"]

_log = logging.getLogger(__name__)


#: Seconds without traffic after which a ``udpin`` peer stops receiving our packets.
DEFAULT_PEER_TIMEOUT_S = 10.0

#: Largest UDP payload we will try to send.
_MAX_DATAGRAM = 65507

#: Bytes the kernel may hold for a socket before we start dropping (never buffer unboundedly).
_MAX_WRITE_BUFFER = 256 * 1024


@dataclass
class EndpointStats:
    """Traffic counters of an endpoint (or, summed, of a link).

    Attributes
    ----------
    packets_in, bytes_in : int
        Datagrams (bytes) received.
    packets_out, bytes_out : int
        Datagrams (bytes) handed to the kernel, counted once per destination.
    send_errors : int
        Failed sends (no route, ICMP errors reported by the kernel, socket
        buffer full, closed socket); never raised.
    unsent : int
        Packets not sent because nobody was there to send them to (``udpin``
        before any peer has spoken).
    """

    packets_in: int = 0
    bytes_in: int = 0
    packets_out: int = 0
    bytes_out: int = 0
    send_errors: int = 0
    unsent: int = 0

    def __iadd__(self, other: EndpointStats) -> EndpointStats:
        for f in fields(self):
            setattr(self, f.name, getattr(self, f.name) + getattr(other, f.name))
        return self

    def as_dict(self) -> dict[str, int]:
        """The counters as a plain dict."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


#: ``on_datagram(data, endpoint_id, addr)``.
DatagramCallback = Callable[[bytes, int, tuple], None]


class _Protocol(asyncio.DatagramProtocol):
    def __init__(self, endpoint: UdpEndpoint) -> None:
        self._endpoint = endpoint

    def datagram_received(self, data: bytes, addr) -> None:
        self._endpoint._on_datagram(data, addr)

    def error_received(self, exc: Exception) -> None:
        # ICMP errors on the socket and failed sendto calls land here; count, never raise.
        self._endpoint.stats.send_errors += 1
        _log.debug("%s: socket error %s", self._endpoint.url, exc)

    def connection_lost(self, exc: Exception | None) -> None:
        self._endpoint._closed = True


class UdpEndpoint:
    """One UDP socket for one URL: sends, receives from any address, never raises on send.

    ``udpout`` sends to its destination, from an ephemeral local port, and
    accepts datagrams from anyone on the same socket.  ``udpin`` binds its
    address and sends to every peer heard within ``peer_timeout_s``; the
    most recently heard peer is kept even when silent longer (as ``mavutil``
    keeps its last client), so a listener that only spoke once is not cut
    off.  The socket is never ``connect()`` ed: ``sendto`` on an unconnected
    socket does not surface ICMP port-unreachable as ``ConnectionRefusedError``.

    Parameters
    ----------
    url : str or LinkUrl
        The connection string.
    on_datagram : callable, optional
        ``on_datagram(data, endpoint_id, addr)`` for each datagram received,
        called from the event loop.
    endpoint_id : int
        Passed to ``on_datagram``; `Link` uses the index of the URL.
    peer_timeout_s : float
        ``udpin`` only: seconds of silence after which a peer is dropped.
    clock : callable, optional
        Monotonic seconds for peer expiry; ``time.monotonic`` by default.

    Attributes
    ----------
    stats : EndpointStats
    """

    def __init__(
        self,
        url: str | LinkUrl,
        *,
        on_datagram: DatagramCallback | None = None,
        endpoint_id: int = 0,
        peer_timeout_s: float = DEFAULT_PEER_TIMEOUT_S,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.url = url if isinstance(url, LinkUrl) else parse_url(url)
        self.endpoint_id = endpoint_id
        self.peer_timeout_s = float(peer_timeout_s)
        self._on_datagram_cb = on_datagram
        self._clock = clock
        self._transport: asyncio.DatagramTransport | None = None
        self._destination: tuple | None = None
        self._peers: dict[tuple, float] = {}  # addr -> last heard (insertion order = first heard)
        self._last_peer: tuple | None = None
        self._closed = False
        self.stats = EndpointStats()

    # ------------------------------------------------------------ lifecycle
    async def open(self) -> None:
        """Create the socket (and, for ``udpout``, resolve the destination once).

        Raises
        ------
        OSError
            If the host cannot be resolved or the address cannot be bound
            (e.g. the port is taken); the message names the URL.
        """
        if self._transport is not None:
            return
        loop = asyncio.get_running_loop()
        url = self.url
        try:
            if url.is_server:
                transport, _ = await loop.create_datagram_endpoint(
                    lambda: _Protocol(self), local_addr=(url.host or "0.0.0.0", url.port)
                )
            else:
                infos = await loop.getaddrinfo(url.host, url.port, type=socket.SOCK_DGRAM)
                family, _, _, _, sockaddr = infos[0]
                self._destination = sockaddr
                # a loopback destination gets a loopback socket: nobody on the network can reach it
                if url.is_loopback:
                    local = "::1" if family == socket.AF_INET6 else "127.0.0.1"
                else:
                    local = "::" if family == socket.AF_INET6 else "0.0.0.0"
                transport, _ = await loop.create_datagram_endpoint(
                    lambda: _Protocol(self), local_addr=(local, 0), family=family
                )
        except OSError as exc:
            raise OSError(exc.errno, f"{url.url}: cannot open UDP socket: {exc.strerror or exc}") from exc
        self._transport = transport
        self._closed = False

    def close(self) -> None:
        """Close the socket (idempotent)."""
        if self._transport is not None:
            self._transport.close()
        self._closed = True

    @property
    def is_open(self) -> bool:
        """True between `open` and `close`."""
        return self._transport is not None and not self._closed and not self._transport.is_closing()

    @property
    def local_address(self) -> tuple | None:
        """The socket's own ``(host, port, ...)``, or None before `open`."""
        return None if self._transport is None else self._transport.get_extra_info("sockname")

    def fileno(self) -> int:
        """The socket's descriptor (-1 before `open`), for a sender thread that must not wait for the loop."""
        if self._transport is None:
            return -1
        return self._transport.get_extra_info("socket").fileno()

    @property
    def peers(self) -> list[tuple]:
        """Where `send` currently sends: the destination (``udpout``) or the live peers (``udpin``)."""
        if not self.url.is_server:
            return [self._destination] if self._destination is not None else []
        self._expire_peers()
        return list(self._peers)

    # ------------------------------------------------------------ traffic
    def send(self, data: bytes) -> int:
        """Send one datagram to every destination; never raises for network trouble.

        Parameters
        ----------
        data : bytes
            The datagram.

        Returns
        -------
        int
            How many destinations it was handed to.
        """
        if not self.is_open:
            self.stats.send_errors += 1
            return 0
        targets = self.peers
        if not targets:
            self.stats.unsent += 1
            return 0
        if len(data) > _MAX_DATAGRAM:
            self.stats.send_errors += len(targets)
            return 0
        transport = self._transport
        sent = 0
        for addr in targets:
            if transport.get_write_buffer_size() > _MAX_WRITE_BUFFER:
                self.stats.send_errors += 1
                continue
            errors_before = self.stats.send_errors
            try:
                transport.sendto(data, addr)  # immediate errors go to error_received
            except (OSError, RuntimeError, ValueError) as exc:
                self.stats.send_errors += 1
                _log.debug("%s: sendto %s failed: %s", self.url.url, addr, exc)
                continue
            if self.stats.send_errors == errors_before:
                sent += 1
                self.stats.packets_out += 1
                self.stats.bytes_out += len(data)
        return sent

    def _on_datagram(self, data: bytes, addr) -> None:
        self.stats.packets_in += 1
        self.stats.bytes_in += len(data)
        if self.url.is_server:
            self._peers.pop(addr, None)
            self._peers[addr] = self._clock()
            self._last_peer = addr
        if self._on_datagram_cb is not None:
            self._on_datagram_cb(data, self.endpoint_id, addr)

    def _expire_peers(self) -> None:
        if not self._peers:
            return
        deadline = self._clock() - self.peer_timeout_s
        for addr in [a for a, t in self._peers.items() if t < deadline and a != self._last_peer]:
            del self._peers[addr]
