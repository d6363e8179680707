"""MAVLink over TCP: ``tcpin`` (a server, like ArduPilot SITL's port 5760) and ``tcpout`` (a client).

A TCP stream carries MAVLink frames cut anywhere: one read may end in the
middle of a frame and the next start there.  `StreamFramer` (sans-IO)
reassembles the byte stream into whole frames by their header's length
field, per connection, and skips bytes that do not start a frame; what it
delivers is whole frames joined, so the rest of the stack sees exactly what
a UDP datagram gives it.  Writes are whole frames too (the scheduler packs
the frames of one control sample into one write).

`TcpEndpoint` has `~autopilot.wire.udp_link.UdpEndpoint`'s interface, so `Link`
mixes both:

* ``tcpin:HOST:PORT`` listens and serves one client at a time, as
  ArduPilot SITL's TCP ports do: a client that connects while another is
  served waits (connected, but neither read nor written) until the first
  leaves, then is served.
* ``tcpout:HOST:PORT`` (``tcp:`` in pymavlink's spelling) connects, and
  reconnects every `RECONNECT_S` after a refusal or when the peer goes away.

A slow reader never blocks the control loop: `send` hands bytes to the
kernel without waiting, and once `MAX_WRITE_BUFFER` bytes wait unsent for a
connection, further packets to it are dropped and counted
(``EndpointStats.send_errors``) until it drains.
"""

from __future__ import annotations

import asyncio
import logging
from collections import deque
from collections.abc import Callable

from autopilot.wire.framing import frame_length
from autopilot.wire.udp_link import DatagramCallback, EndpointStats
from autopilot.wire.urls import LinkUrl, parse_url

__all__ = ["MAX_WRITE_BUFFER", "RECONNECT_S", "StreamFramer", "TcpEndpoint"]

_log = logging.getLogger(__name__)

#: Seconds between connection attempts of a ``tcpout`` endpoint.
RECONNECT_S = 1.0
#: Unsent bytes a connection may hold before packets to it are dropped (about 0.2 s of default telemetry).
MAX_WRITE_BUFFER = 64 * 1024
_MAGICS = (0xFD, 0xFE)


class StreamFramer:
    """Whole MAVLink frames out of a byte stream cut anywhere.

    Attributes
    ----------
    skipped_bytes : int
        Bytes dropped because no frame started there (line noise, a stream
        joined mid-frame).
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self.skipped_bytes = 0

    def feed(self, data: bytes) -> list[bytes]:
        """Append ``data``; the frames it completed, in order (an incomplete one waits for more)."""
        buf = self._buf
        buf += data
        out: list[bytes] = []
        i = 0
        n = len(buf)
        while i < n:
            if buf[i] not in _MAGICS:
                starts = [k for k in (buf.find(0xFD, i), buf.find(0xFE, i)) if k >= 0]
                j = min(starts, default=n)
                self.skipped_bytes += j - i
                i = j
                continue
            length = frame_length(buf, i)
            if length < 0:  # cut short: the rest comes with the next read
                break
            out.append(bytes(buf[i : i + length]))
            i += length
        del buf[:i]
        return out

    @property
    def pending_bytes(self) -> int:
        """Bytes of an incomplete frame held for the next read (at most one frame's length)."""
        return len(self._buf)


class _Connection(asyncio.Protocol):
    """One TCP connection: frames in through a `StreamFramer`, bytes out without waiting."""

    def __init__(self, endpoint: TcpEndpoint) -> None:
        self._endpoint = endpoint
        self.framer = StreamFramer()
        self.transport: asyncio.Transport | None = None
        self.peer: tuple | None = None

    def connection_made(self, transport) -> None:
        self.transport = transport
        self.peer = transport.get_extra_info("peername")
        self._endpoint._connected(self)

    def data_received(self, data: bytes) -> None:
        frames = self.framer.feed(data)
        if frames:
            self._endpoint._received(b"".join(frames), self.peer)

    def connection_lost(self, exc: Exception | None) -> None:
        self._endpoint._disconnected(self)

    def write(self, data: bytes) -> bool:
        t = self.transport
        if t is None or t.is_closing() or t.get_write_buffer_size() + len(data) > MAX_WRITE_BUFFER:
            return False
        t.write(data)
        return True


class TcpEndpoint:
    """One ``tcpin`` or ``tcpout`` URL, with `UdpEndpoint`'s interface (see the module docstring).

    Parameters
    ----------
    url : str or LinkUrl
    on_datagram : callable, optional
        ``on_datagram(frames, endpoint_id, peer)``: whole frames, joined, per read.
    endpoint_id : int
    clock : callable, optional
        Unused (kept for the common interface).
    """

    def __init__(self, url: str | LinkUrl, *, on_datagram: DatagramCallback | None = None, endpoint_id: int = 0,
                 clock: Callable[[], float] | None = None, **_ignored) -> None:  # fmt: skip
        self.url = url if isinstance(url, LinkUrl) else parse_url(url)
        if self.url.scheme not in ("tcpin", "tcpout"):
            raise ValueError(f"{self.url.url}: not a TCP URL")
        self.endpoint_id = endpoint_id
        self._on_datagram_cb = on_datagram
        self.stats = EndpointStats()
        self._server: asyncio.base_events.Server | None = None
        self._active: _Connection | None = None
        self._waiting: deque[_Connection] = deque()
        self._retry: asyncio.Task | None = None
        self._closed = True

    # ------------------------------------------------------------ lifecycle
    async def open(self) -> None:
        """Listen (``tcpin``) or start connecting (``tcpout``; a refused first attempt is retried, not raised).

        Raises
        ------
        OSError
            ``tcpin`` only: the address cannot be bound; the message names the URL.
        """
        if not self._closed:
            return
        self._closed = False
        loop = asyncio.get_running_loop()
        if self.url.scheme == "tcpin":
            try:
                self._server = await loop.create_server(lambda: _Connection(self), self.url.host or None,
                                                        self.url.port)  # fmt: skip
            except OSError as exc:
                self._closed = True
                raise OSError(exc.errno, f"{self.url.url}: cannot listen: {exc.strerror or exc}") from exc
        else:
            self._retry = loop.create_task(self._connect_loop())

    async def _connect_loop(self) -> None:
        loop = asyncio.get_running_loop()
        while not self._closed:
            if self._active is None:
                try:
                    await loop.create_connection(lambda: _Connection(self), self.url.host, self.url.port)
                except OSError as exc:
                    _log.debug("%s: connect failed: %s", self.url.url, exc)
            await asyncio.sleep(RECONNECT_S)

    def close(self) -> None:
        """Stop listening or connecting and close every connection (idempotent)."""
        self._closed = True
        if self._retry is not None:
            self._retry.cancel()
            self._retry = None
        if self._server is not None:
            self._server.close()
            self._server = None
        for conn in [self._active, *self._waiting]:
            if conn is not None and conn.transport is not None:
                conn.transport.close()
        self._active = None
        self._waiting.clear()

    @property
    def is_open(self) -> bool:
        return not self._closed

    @property
    def local_address(self) -> tuple | None:
        """The listening socket's address (``tcpin``), or the connection's own end (``tcpout``)."""
        if self._server is not None and self._server.sockets:
            return self._server.sockets[0].getsockname()
        if self._active is not None and self._active.transport is not None:
            return self._active.transport.get_extra_info("sockname")
        return None

    @property
    def peers(self) -> list[tuple]:
        """The peer being served, if any."""
        return [self._active.peer] if self._active is not None else []

    @property
    def waiting(self) -> int:
        """``tcpin``: clients connected and waiting for the served one to leave."""
        return len(self._waiting)

    # ------------------------------------------------------------ traffic
    def send(self, data: bytes) -> int:
        """Write whole frames to the served connection; never blocks or raises. 1 if handed over, else 0."""
        conn = self._active
        if conn is None:
            self.stats.unsent += 1
            return 0
        if not conn.write(data):
            self.stats.send_errors += 1  # a slow reader: dropped, not queued without bound
            return 0
        self.stats.packets_out += 1
        self.stats.bytes_out += len(data)
        return 1

    # ------------------------------------------------------------ connection events
    def _connected(self, conn: _Connection) -> None:
        if self._closed:
            conn.transport.close()
            return
        if self._active is None:
            self._active = conn
            _log.info("%s: serving %s", self.url.url, conn.peer)
        else:  # one client at a time, as ArduPilot SITL: the next waits, unread, until this one leaves
            conn.transport.pause_reading()
            self._waiting.append(conn)

    def _disconnected(self, conn: _Connection) -> None:
        if conn in self._waiting:
            self._waiting.remove(conn)
            return
        if conn is not self._active:
            return
        self._active = None
        while self._waiting:
            nxt = self._waiting.popleft()
            if nxt.transport is not None and not nxt.transport.is_closing():
                self._active = nxt
                nxt.transport.resume_reading()
                break

    def _received(self, data: bytes, peer) -> None:
        self.stats.packets_in += 1
        self.stats.bytes_in += len(data)
        if self._on_datagram_cb is not None:
            self._on_datagram_cb(data, self.endpoint_id, peer)
