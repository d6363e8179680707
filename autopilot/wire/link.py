"""The thin IO layer: MAVLink over UDP (and TCP, `autopilot.wire.tcp_link`), and the emulated radio between the two ends.

Three pieces, from the outside in:

* **URLs** (`parse_url`, `offset_url`): pymavlink-style connection strings.
  ``udpout:HOST:PORT`` sends to ``HOST:PORT`` from one socket bound to an
  ephemeral local port and receives the answers on that same socket (the
  ground station replies to the vehicle's source port); for a loopback
  destination that socket is bound to loopback too, so nothing off the
  machine can reach it (`LinkUrl.is_loopback`).  ``udpin:HOST:PORT``
  binds ``HOST:PORT``, accepts datagrams from anyone and answers every peer it
  has heard from, like ``mavutil``'s ``udpin`` with its ``clients`` set.
  ``udp:`` is an alias of ``udpin:`` (as in ``mavutil``).  ``tcpin:HOST:PORT``
  listens and ``tcpout:HOST:PORT`` (``tcp:``, as in ``mavutil``) connects;
  their endpoints (`autopilot.wire.tcp_link.TcpEndpoint`) cut the byte stream
  into whole frames, so the rest of the stack sees datagrams either way.
* **Sockets** (`UdpEndpoint`, `Link`): one asyncio datagram socket per URL,
  unconnected and used with ``sendto`` only, so that nobody listening yet
  (ICMP port unreachable) never turns into ``ConnectionRefusedError``; send
  errors are counted, never raised.  `Link` bundles several endpoints,
  broadcasts every outgoing packet to all of them and funnels what they
  receive into one queue (or callback) of ``(data, endpoint_id, addr)``.
* **The radio** (`Radio`, `RadioChannel`): the paper's duplex radio
  transceiver, as a sans-IO model with time passed in.  Each direction drops
  packets with probability ``loss``, delays them by ``latency_s`` plus their
  air time, and limits throughput to ``baud`` bits per second (10 bits per
  byte, 8N1).  When the transmit queue is full, packets are dropped **by
  priority** (lowest first; see `Priority` and `priority_of`) instead of
  delaying everything, so a 57600-baud radio carries the default telemetry
  trimmed rather than minutes late.  `Link` drives a `Radio` from the event
  loop; a lock-step scheduler can drive it itself through `Link.pump`.

Nothing here decodes messages beyond peeking at frame headers (the message id,
for priorities, and the frame length, for splitting datagrams); decoding is
the codec's business (`autopilot.wire.codec`).
"""

from __future__ import annotations

import asyncio
import heapq
import ipaddress
import logging
import math
import socket
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields
from enum import IntEnum

import numpy as np

from autopilot.wire._dialect import mavlink

__all__ = [
    "DEFAULT_PEER_TIMEOUT_S",
    "INSTANCE_PORT_STRIDE",
    "MESSAGE_PRIORITY",
    "ChannelStats",
    "EndpointStats",
    "Link",
    "LinkUrl",
    "Priority",
    "Radio",
    "RadioChannel",
    "UdpEndpoint",
    "frame_length",
    "frame_msgid",
    "offset_url",
    "parse_url",
    "priority_of",
    "split_frames",
]

_log = logging.getLogger(__name__)

#: Seconds without traffic after which a ``udpin`` peer stops receiving our packets.
DEFAULT_PEER_TIMEOUT_S = 10.0

#: Port offset per ``--instance`` step (ArduPilot SITL's ``-I N`` convention).
INSTANCE_PORT_STRIDE = 10

#: Largest UDP payload we will try to send.
_MAX_DATAGRAM = 65507

#: Bytes the kernel may hold for a socket before we start dropping (never buffer unboundedly).
_MAX_WRITE_BUFFER = 256 * 1024


# ====================================================================== URLs
_SCHEMES = {"udpin": "udpin", "udp": "udpin", "udpout": "udpout", "tcpin": "tcpin", "tcp": "tcpout",
            "tcpout": "tcpout"}  # fmt: skip


@dataclass(frozen=True)
class LinkUrl:
    """A parsed connection string.

    Attributes
    ----------
    scheme : str
        ``"udpin"`` (bind and answer every peer), ``"udpout"`` (send to one
        address), ``"tcpin"`` (listen) or ``"tcpout"`` (connect).  ``udp:`` is
        normalised to ``"udpin"``, ``tcp:`` to ``"tcpout"``.
    host : str
        Host name or address, without IPv6 brackets.  Empty only for
        ``udpin``, where it means every local address.
    port : int
        UDP port.  ``udpin`` accepts 0 (an ephemeral port, for tests).
    url : str
        The string as given.
    """

    scheme: str
    host: str
    port: int
    url: str

    def __str__(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"{self.scheme}:{host}:{self.port}"

    @property
    def is_server(self) -> bool:
        """True for ``udpin`` and ``tcpin`` (answer whoever talks to them)."""
        return self.scheme in ("udpin", "tcpin")

    @property
    def is_tcp(self) -> bool:
        """True for ``tcpin`` and ``tcpout``."""
        return self.scheme in ("tcpin", "tcpout")

    @property
    def is_loopback(self) -> bool:
        """Whether this link stays on the machine: a loopback address (or ``localhost``) to bind or send to.

        ``udpin`` with an empty host or ``0.0.0.0`` / ``::`` listens on every
        interface and is not loopback; a host name other than ``localhost``
        is taken as reaching the network (it is not resolved here).
        """
        host = self.host.lower()
        if host == "localhost":
            return True
        try:
            return ipaddress.ip_address(host).is_loopback
        except ValueError:
            return False


def parse_url(url: str) -> LinkUrl:
    """Parse a pymavlink-style connection string.

    Parameters
    ----------
    url : str
        ``udpout:HOST:PORT``, ``udpin:HOST:PORT``, ``udp:HOST:PORT`` (same
        as ``udpin``), ``tcpin:HOST:PORT``, ``tcpout:HOST:PORT`` or
        ``tcp:HOST:PORT`` (same as ``tcpout``).  IPv6 hosts go in brackets:
        ``udpin:[::1]:14550``.

    Returns
    -------
    LinkUrl

    Raises
    ------
    ValueError
        With a message naming the URL and what is wrong with it (unknown or
        unsupported scheme, missing host or port, port out of range).

    Examples
    --------
    >>> parse_url("udpout:127.0.0.1:14550")
    LinkUrl(scheme='udpout', host='127.0.0.1', port=14550, url='udpout:127.0.0.1:14550')
    >>> str(parse_url("udp::14550"))
    'udpin::14550'
    """
    if not isinstance(url, str):
        raise ValueError(f"connection URL must be a string, got {url!r}")

    def bad(why: str) -> ValueError:
        return ValueError(f"bad connection URL {url!r}: {why}")

    text = url.strip()
    scheme, sep, rest = text.partition(":")
    scheme = scheme.lower()
    if not sep:
        raise bad("expected SCHEME:HOST:PORT, e.g. udpout:127.0.0.1:14550, udpin:0.0.0.0:14550 or tcpin:0.0.0.0:5760")
    if scheme not in _SCHEMES:
        raise bad(f"unknown scheme {scheme!r}; expected one of udpin, udpout, udp, tcpin, tcpout, tcp")
    scheme = _SCHEMES[scheme]
    host, sep, port_text = rest.rpartition(":")
    if not sep:
        raise bad("missing port; expected HOST:PORT after the scheme")
    if host.startswith("[") and host.endswith("]"):
        host = host[1:-1]
        try:
            ipaddress.IPv6Address(host)
        except ValueError:
            raise bad(f"{host!r} in brackets is not an IPv6 address") from None
    elif ":" in host:
        raise bad("too many ':'; write IPv6 addresses in brackets, e.g. udpin:[::1]:14550")
    if any(c.isspace() for c in host):
        raise bad(f"host {host!r} contains whitespace")
    if host and all(c.isdigit() or c == "." for c in host):  # dotted digits: an IPv4 address, or nothing
        try:
            ipaddress.IPv4Address(host)
        except ValueError:
            raise bad(f"{host!r} is not an IPv4 address") from None
    if not port_text.isdigit():
        raise bad(f"port {port_text!r} is not a number")
    port = int(port_text)
    if port > 65535:
        raise bad(f"port {port} is out of range 0..65535")
    if scheme in ("udpout", "tcpout"):
        if not host:
            raise bad(f"{scheme} needs a destination host")
        if port == 0:
            raise bad(f"{scheme} needs a destination port (1..65535), not 0")
    return LinkUrl(scheme, host, port, url)


def check_listen(url: str) -> None:
    """Bind and release the address a ``udpin`` URL listens on, as its link will (nothing for ``udpout``).

    A program checks this before it opens a full-screen UI, so a busy port is
    refused with one line instead of a screen waiting for nothing.

    Raises
    ------
    ValueError
        A malformed URL (:func:`parse_url`).
    OSError
        The address cannot be bound (the port is taken, the host is not ours); the message names the URL.
    """
    parsed = parse_url(url)
    if not parsed.is_server:
        return
    host = parsed.host or "0.0.0.0"
    try:
        family, _, _, _, sockaddr = socket.getaddrinfo(host, parsed.port, type=socket.SOCK_DGRAM)[0]
        with socket.socket(family, socket.SOCK_DGRAM) as s:
            s.bind(sockaddr)
    except OSError as exc:
        raise OSError(exc.errno, f"{url}: cannot listen on UDP port {parsed.port}: {exc.strerror or exc}") from exc


def offset_url(url: str, n: int) -> str:
    """The URL for vehicle instance ``n``: the port plus ``10 * n``.

    Several emulated vehicles on one machine need distinct ports.  We follow
    ArduPilot's SITL, whose ``-I N`` adds ``10 * N`` to every port (PX4's
    SITL adds ``N`` to its base ports instead; a stride of 10 leaves room for
    several ports per vehicle).  Port 0 (ephemeral) stays 0.

    Parameters
    ----------
    url : str
        A connection string accepted by `parse_url`.
    n : int
        Instance number, 0 or more; 0 returns the URL unchanged (normalised).

    Returns
    -------
    str
        The normalised URL with the offset port.

    Raises
    ------
    ValueError
        If the URL is bad, ``n`` is negative, or the port would exceed 65535.

    Examples
    --------
    >>> offset_url("udpout:127.0.0.1:14550", 2)
    'udpout:127.0.0.1:14570'
    """
    parsed = parse_url(url)
    if isinstance(n, bool) or not isinstance(n, int) or n < 0:
        raise ValueError(f"instance number must be an integer >= 0, got {n!r}")
    if parsed.port == 0:
        return str(parsed)
    port = parsed.port + INSTANCE_PORT_STRIDE * n
    if port > 65535:
        raise ValueError(f"instance {n} moves {url!r} to port {port}, beyond 65535")
    return str(LinkUrl(parsed.scheme, parsed.host, port, url))


# ====================================================================== frames and priorities
_V1 = mavlink.PROTOCOL_MARKER_V1  # 0xFE
_V2 = mavlink.PROTOCOL_MARKER_V2  # 0xFD
_SIGNED = mavlink.MAVLINK_IFLAG_SIGNED
_V1_BYTE, _V2_BYTE = bytes((_V1,)), bytes((_V2,))


def frame_length(data: bytes | bytearray | memoryview, i: int) -> int:
    """Length of the frame starting at ``data[i]`` (0 if no magic byte there, -1 if cut short)."""
    n = len(data)
    magic = data[i]
    if magic == _V2:
        if i + 3 > n:
            return -1
        length = 12 + data[i + 1] + (13 if data[i + 2] & _SIGNED else 0)
    elif magic == _V1:
        if i + 2 > n:
            return -1
        length = 8 + data[i + 1]
    else:
        return 0
    return length if i + length <= n else -1


def split_frames(data: bytes) -> list[bytes]:
    """Split a datagram into its MAVLink frames, by the length fields in their headers.

    Bytes before a frame marker are skipped, and an incomplete frame at the
    end is dropped.  No checksum is verified (that needs the codec): this is
    for framing (tlog records, priorities), not for trusting content.

    Parameters
    ----------
    data : bytes
        One datagram.

    Returns
    -------
    list of bytes
        The complete-looking frames, in order.
    """
    out: list[bytes] = []
    i, n = 0, len(data)
    while i < n:
        length = frame_length(data, i)
        if length == 0:  # not a frame marker: resynchronise on the next one
            hits = [k for k in (data.find(_V2_BYTE, i + 1), data.find(_V1_BYTE, i + 1)) if k >= 0]
            i = min(hits, default=n)
            continue
        if length < 0:
            break
        out.append(bytes(data[i : i + length]))
        i += length
    return out


#: Frames are packed into datagrams of at most this many bytes (under Ethernet's 1500-byte MTU, as PX4
#: and ArduPilot pack theirs): one sendto, and one wake-up of each client, for several messages.
DATAGRAM_PACK_BYTES = 1400


def pack_frames(frames: Sequence[bytes], max_bytes: int = DATAGRAM_PACK_BYTES) -> list[bytes]:
    """Join whole MAVLink frames into as few datagrams as fit ``max_bytes`` each, in order.

    The inverse of `split_frames`.  A frame longer than ``max_bytes`` goes
    alone; no frame is ever split.  Every MAVLink client parses a datagram
    as a byte stream, so several frames in one are read as if sent apart.

    Parameters
    ----------
    frames : sequence of bytes
    max_bytes : int

    Returns
    -------
    list of bytes
    """
    if max_bytes < 1:
        raise ValueError(f"max_bytes: must be >= 1, got {max_bytes!r}")
    out: list[bytes] = []
    batch: list[bytes] = []
    size = 0
    for frame in frames:
        if batch and size + len(frame) > max_bytes:
            out.append(b"".join(batch))
            batch, size = [], 0
        batch.append(frame)
        size += len(frame)
    if batch:
        out.append(b"".join(batch))
    return out


def frame_msgid(frame: bytes) -> int | None:
    """The message id in a frame's header, or None if ``frame`` does not start with one.

    Parameters
    ----------
    frame : bytes
        Bytes starting with a MAVLink 1 (0xFE) or 2 (0xFD) frame marker.

    Returns
    -------
    int or None
    """
    if len(frame) >= 10 and frame[0] == _V2:
        return frame[7] | (frame[8] << 8) | (frame[9] << 16)
    if len(frame) >= 6 and frame[0] == _V1:
        return frame[5]
    return None


class Priority(IntEnum):
    """How much a packet matters when the radio has no room for everything.

    Under congestion the radio evicts ``BULK`` before ``TELEMETRY`` before
    ``STATUS``, and never evicts a packet to make room for one of equal or
    lower priority.  It also transmits higher priorities first (FIFO within a
    level), so a command acknowledgement does not wait behind a queue of
    attitude samples.
    """

    #: High-rate raw data a ground station can live without (IMU, servo, RC echo, debug).
    BULK = 0
    #: The state telemetry a pilot watches (attitude, position, VFR_HUD, GPS).
    TELEMETRY = 1
    #: Low-rate health and liveness (HEARTBEAT, SYS_STATUS, STATUSTEXT, battery, home).
    STATUS = 2
    #: Protocol transactions and pilot input: commands, acks, params, missions, RC/manual/offboard setpoints.
    CONTROL = 3


def _ids(*names: str) -> set[int]:
    out = set()
    for name in names:
        value = getattr(mavlink, f"MAVLINK_MSG_ID_{name}", None)
        if value is not None:  # tolerate dialect differences
            out.add(value)
    return out


_CONTROL = _ids(
    "COMMAND_LONG", "COMMAND_INT", "COMMAND_ACK", "COMMAND_CANCEL",
    "PARAM_REQUEST_READ", "PARAM_REQUEST_LIST", "PARAM_SET", "PARAM_VALUE",
    "PARAM_EXT_REQUEST_READ", "PARAM_EXT_REQUEST_LIST", "PARAM_EXT_SET", "PARAM_EXT_VALUE", "PARAM_EXT_ACK",
    "MISSION_COUNT", "MISSION_ITEM", "MISSION_ITEM_INT", "MISSION_REQUEST", "MISSION_REQUEST_INT",
    "MISSION_REQUEST_LIST", "MISSION_REQUEST_PARTIAL_LIST", "MISSION_WRITE_PARTIAL_LIST", "MISSION_ACK",
    "MISSION_CLEAR_ALL", "MISSION_SET_CURRENT", "MISSION_CURRENT", "MISSION_ITEM_REACHED",
    "SET_MODE", "MANUAL_CONTROL", "RC_CHANNELS_OVERRIDE",
    "SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT", "SET_ATTITUDE_TARGET",
    "SET_HOME_POSITION", "SET_GPS_GLOBAL_ORIGIN", "AUTOPILOT_VERSION", "PROTOCOL_VERSION",
    "REQUEST_DATA_STREAM", "SETUP_SIGNING", "CHANGE_OPERATOR_CONTROL", "CHANGE_OPERATOR_CONTROL_ACK",
    "FILE_TRANSFER_PROTOCOL", "LOG_REQUEST_LIST", "LOG_ENTRY", "LOG_REQUEST_DATA", "LOG_DATA",
    "LOG_ERASE", "LOG_REQUEST_END", "PING",
)  # fmt: skip
_STATUS = _ids(
    "HEARTBEAT", "SYS_STATUS", "STATUSTEXT", "EXTENDED_SYS_STATE", "RADIO_STATUS", "HOME_POSITION",
    "GPS_GLOBAL_ORIGIN", "BATTERY_STATUS", "SYSTEM_TIME", "TIMESYNC", "MESSAGE_INTERVAL",
    "ESTIMATOR_STATUS", "EVENT", "CURRENT_EVENT_SEQUENCE", "COMPONENT_INFORMATION", "COMPONENT_METADATA",
)  # fmt: skip
_TELEMETRY = _ids(
    "ATTITUDE", "ATTITUDE_QUATERNION", "GLOBAL_POSITION_INT", "LOCAL_POSITION_NED", "VFR_HUD",
    "GPS_RAW_INT", "GPS2_RAW", "ALTITUDE", "POSITION_TARGET_LOCAL_NED", "POSITION_TARGET_GLOBAL_INT",
    "ATTITUDE_TARGET", "NAV_CONTROLLER_OUTPUT", "ODOMETRY", "DISTANCE_SENSOR", "WIND_COV",
    "CONTROL_SYSTEM_STATE",
)  # fmt: skip

#: Message id -> `Priority`; ids not listed are `Priority.BULK`.
MESSAGE_PRIORITY: dict[int, Priority] = {}
for _group, _prio in ((_TELEMETRY, Priority.TELEMETRY), (_STATUS, Priority.STATUS), (_CONTROL, Priority.CONTROL)):
    for _msgid in _group:
        MESSAGE_PRIORITY[_msgid] = _prio
del _group, _prio, _msgid

#: Priority for a message id the table does not know.
_UNLISTED = Priority.BULK
#: Priority for bytes that are not a MAVLink frame at all.
_NOT_MAVLINK = Priority.BULK


def priority_of(data: bytes) -> Priority:
    """The priority of a datagram: the highest of its frames, by message id.

    Commands, acknowledgements, parameter and mission traffic and pilot input
    are `Priority.CONTROL`; liveness and health messages `Priority.STATUS`;
    the state a pilot watches `Priority.TELEMETRY`; everything else (raw
    sensor data, servo and RC echo, debug, unknown ids) `Priority.BULK`.

    Parameters
    ----------
    data : bytes
        One datagram of one or more MAVLink frames.

    Returns
    -------
    Priority
    """
    best = None
    for frame in split_frames(data):
        msgid = frame_msgid(frame)
        p = MESSAGE_PRIORITY.get(msgid, _UNLISTED) if msgid is not None else _NOT_MAVLINK
        if best is None or p > best:
            best = p
    return _NOT_MAVLINK if best is None else best


# ====================================================================== the radio
@dataclass
class ChannelStats:
    """Counters of one radio direction.

    Attributes
    ----------
    offered, offered_bytes : int
        Packets (bytes) handed to the channel.
    delivered, delivered_bytes : int
        Packets (bytes) that came out of the far end.
    lost : int
        Packets transmitted but lost on the air (probability ``loss``).
    dropped_queue : dict of int to int
        Packets dropped for lack of bandwidth (queue full), by priority: new
        packets refused and queued ones evicted for a higher priority.
    """

    offered: int = 0
    offered_bytes: int = 0
    delivered: int = 0
    delivered_bytes: int = 0
    lost: int = 0
    dropped_queue: dict[int, int] = field(default_factory=dict)

    @property
    def dropped(self) -> int:
        """All packets that did not arrive: lost on the air plus dropped from the queue."""
        return self.lost + sum(self.dropped_queue.values())


class RadioChannel:
    """One direction of the emulated radio: loss, latency, bandwidth, priority queue.

    Sans-IO: every method takes the current time ``now_s`` (any monotonic
    clock in seconds, never decreasing between calls) and nothing sleeps.

    The model: a transmitter sends one packet at a time, each taking
    ``len * bits_per_byte / baud`` seconds of air time, and arrives
    ``latency_s`` after its last byte left.  Packets offered while it is busy
    wait in a queue of at most ``queue_s`` seconds of air time
    (``baud / bits_per_byte * queue_s`` bytes), served highest priority
    first, FIFO within a priority.  A packet that does not fit evicts queued
    packets of strictly lower priority (lowest, then oldest, first) if that
    makes room, and is itself dropped otherwise; so high-priority traffic is
    never dropped while it alone fits in the bandwidth.  Independently, each
    packet is lost on the air with probability ``loss`` (it still uses its
    air time).  With ``baud=None`` there is no bandwidth limit, no queue and
    no air time: packets arrive ``latency_s`` after being offered.

    Parameters
    ----------
    loss : float
        Probability in [0, 1] that a transmitted packet is lost.
    latency_s : float
        Propagation and processing delay in seconds, >= 0.
    baud : int or None
        Air data rate in bits per second, or None for unlimited.
    rng : numpy.random.Generator
        Source of the loss draws (one draw per offered packet when
        ``loss > 0``, in the order offered: deterministic given the seed and
        the calls).
    queue_s : float
        Transmit queue capacity, in seconds of air time.  At least two
        maximum-size frames (2 x 280 bytes) are always allowed.
    bits_per_byte : int
        10 for 8N1 serial framing.

    Attributes
    ----------
    stats : ChannelStats
    """

    _MIN_QUEUE_BYTES = 2 * 280

    def __init__(
        self,
        loss: float = 0.0,
        latency_s: float = 0.0,
        baud: int | None = None,
        rng: np.random.Generator | None = None,
        *,
        queue_s: float = 0.25,
        bits_per_byte: int = 10,
    ) -> None:
        if not (isinstance(loss, int | float) and 0.0 <= loss <= 1.0):
            raise ValueError(f"radio loss must be a probability in [0, 1], got {loss!r}")
        if not (isinstance(latency_s, int | float) and math.isfinite(latency_s) and latency_s >= 0.0):
            raise ValueError(f"radio latency must be a finite number of seconds >= 0, got {latency_s!r}")
        if baud is not None and not (isinstance(baud, int | float) and math.isfinite(baud) and baud > 0):
            raise ValueError(f"radio baud must be a positive bit rate or None, got {baud!r}")
        if not (math.isfinite(queue_s) and queue_s > 0):
            raise ValueError(f"radio queue_s must be positive, got {queue_s!r}")
        if bits_per_byte <= 0:
            raise ValueError(f"bits_per_byte must be positive, got {bits_per_byte!r}")
        if loss > 0 and rng is None:
            raise ValueError("a lossy radio needs an rng (numpy.random.Generator) for its loss draws")
        self.loss = float(loss)
        self.latency_s = float(latency_s)
        self.baud = None if baud is None else float(baud)
        self.bits_per_byte = int(bits_per_byte)
        self._rng = rng
        if self.baud is None:
            self.queue_capacity = 0
        else:
            self.queue_capacity = max(self._MIN_QUEUE_BYTES, int(self.baud / self.bits_per_byte * queue_s))
        self.stats = ChannelStats()
        self._queues: dict[int, deque] = {}  # priority -> deque of (data, meta, lost)
        self._bytes_by_priority: dict[int, int] = {}
        self._queued_bytes = 0
        self._queued_packets = 0
        self._free_at = -math.inf  # when the transmitter finishes its current packet
        self._arrivals: list = []  # heap of (due_s, seq, data, meta)
        self._seq = 0

    # ------------------------------------------------------------ properties
    @property
    def queued_bytes(self) -> int:
        """Bytes waiting for the transmitter (not counting the one on the air)."""
        return self._queued_bytes

    @property
    def queue_free_percent(self) -> int:
        """Free transmit queue, 0...100 (100 with unlimited bandwidth)."""
        if not self.queue_capacity:
            return 100
        return max(0, min(100, round(100 * (1 - self._queued_bytes / self.queue_capacity))))

    def airtime_s(self, nbytes: int) -> float:
        """Seconds the transmitter needs for ``nbytes`` (0 with unlimited bandwidth)."""
        return 0.0 if self.baud is None else nbytes * self.bits_per_byte / self.baud

    # ------------------------------------------------------------ the model
    def offer(self, data: bytes, priority: int, now_s: float, meta=None) -> bool:
        """Hand a packet to the transmitter.

        Parameters
        ----------
        data : bytes
            The packet (one datagram).
        priority : int
            Higher is more important; see `Priority`.
        now_s : float
            Current time.
        meta : object, optional
            Returned with the packet on delivery (e.g. where it came from).

        Returns
        -------
        bool
            False if the packet was dropped at once for lack of queue space
            (a packet lost on the air is only known at delivery, and returns
            True here).
        """
        self._advance(now_s)
        n = len(data)
        self.stats.offered += 1
        self.stats.offered_bytes += n
        lost = self.loss > 0 and self._rng.random() < self.loss
        if self.baud is None:
            self._launch(data, meta, lost, now_s)
            return True
        if self._free_at <= now_s and not self._queued_packets:  # idle transmitter: straight on the air
            self._launch(data, meta, lost, now_s)
            return True
        if self._queued_bytes + n > self.queue_capacity and not self._evict_for(n, priority):
            self._count_drop(priority)
            return False
        p = int(priority)
        self._queues.setdefault(p, deque()).append((data, meta, lost))
        self._bytes_by_priority[p] = self._bytes_by_priority.get(p, 0) + n
        self._queued_bytes += n
        self._queued_packets += 1
        return True

    def poll(self, now_s: float) -> list[tuple[bytes, object]]:
        """Packets that have arrived at the far end by ``now_s``.

        Parameters
        ----------
        now_s : float
            Current time.

        Returns
        -------
        list of (bytes, meta)
            In arrival order.
        """
        self._advance(now_s)
        out = []
        arrivals = self._arrivals
        while arrivals and arrivals[0][0] <= now_s:
            _, _, data, meta = heapq.heappop(arrivals)
            self.stats.delivered += 1
            self.stats.delivered_bytes += len(data)
            out.append((data, meta))
        return out

    def next_event_s(self) -> float | None:
        """When `poll` next has something to do (an arrival, or a queued packet to start), or None."""
        times = []
        if self._arrivals:
            times.append(self._arrivals[0][0])
        if self._queued_packets:
            times.append(self._free_at)
        return min(times) if times else None

    def _launch(self, data: bytes, meta, lost: bool, start_s: float) -> None:
        end = start_s + self.airtime_s(len(data))
        if self.baud is not None:
            self._free_at = end
        if lost:
            self.stats.lost += 1
            return
        self._seq += 1
        heapq.heappush(self._arrivals, (end + self.latency_s, self._seq, data, meta))

    def _advance(self, now_s: float) -> None:
        """Start every queued packet whose turn came by ``now_s``.

        Every packet in the queue was offered while the transmitter was busy,
        i.e. before the current ``_free_at``, so choosing among all of them
        at ``_free_at`` never picks one from the future.
        """
        while self._queued_packets and self._free_at <= now_s:
            prio = max(p for p, q in self._queues.items() if q)
            data, meta, lost = self._dequeue(prio)
            self._launch(data, meta, lost, self._free_at)

    def _evict_for(self, n: int, priority: int) -> bool:
        """Make room for ``n`` bytes by dropping queued packets of lower priority; False if impossible."""
        need = self._queued_bytes + n - self.queue_capacity
        if n > self.queue_capacity:
            return False
        lower = sorted(p for p, q in self._queues.items() if q and p < priority)
        if sum(self._bytes_by_priority[p] for p in lower) < need:
            return False
        for p in lower:
            while self._queues[p] and need > 0:
                data, _, _ = self._dequeue(p)
                need -= len(data)
                self._count_drop(p)
            if need <= 0:
                break
        return True

    def _dequeue(self, priority: int) -> tuple:
        item = self._queues[priority].popleft()
        n = len(item[0])
        self._bytes_by_priority[priority] -= n
        self._queued_bytes -= n
        self._queued_packets -= 1
        return item

    def _count_drop(self, priority: int) -> None:
        d = self.stats.dropped_queue
        d[int(priority)] = d.get(int(priority), 0) + 1


class Radio:
    """The emulated duplex radio between the vehicle and the ground.

    Two independent `RadioChannel` s with the same settings: `downlink`
    (vehicle to ground: `send` / `poll_sent`) and `uplink` (ground to
    vehicle: `receive` / `poll_received`).  Each gets its own random stream,
    spawned from ``rng``, so the losses in one direction do not depend on the
    traffic in the other.

    Parameters
    ----------
    loss : float
        Packet loss probability in [0, 1], each direction.
    latency_s : float
        One-way delay in seconds.
    baud : int or None
        Air data rate in bits per second, each direction (full duplex), or
        None for unlimited.  10 bits per byte (8N1).
    rng : numpy.random.Generator, optional
        Seed source; required when ``loss > 0``.
    queue_s : float
        Transmit queue per direction, in seconds of air time.

    Attributes
    ----------
    uplink, downlink : RadioChannel

    Examples
    --------
    >>> radio = Radio(loss=0.0, latency_s=0.1, baud=57600, rng=np.random.default_rng(1))
    >>> radio.send(b"x" * 72, Priority.STATUS, now_s=0.0)
    True
    >>> radio.poll_sent(0.11), len(radio.poll_sent(0.12))  # 12.5 ms of air time + 100 ms
    ([], 1)
    """

    def __init__(
        self,
        loss: float = 0.0,
        latency_s: float = 0.0,
        baud: int | None = None,
        rng: np.random.Generator | None = None,
        *,
        queue_s: float = 0.25,
    ) -> None:
        if rng is None:
            if loss > 0:
                raise ValueError("a lossy radio needs an rng (numpy.random.Generator) for its loss draws")
            up_rng = down_rng = None
        else:
            up_rng, down_rng = rng.spawn(2)
        self.loss = float(loss)
        self.uplink = RadioChannel(loss, latency_s, baud, up_rng, queue_s=queue_s)
        self.downlink = RadioChannel(loss, latency_s, baud, down_rng, queue_s=queue_s)

    def send(self, data: bytes, priority: int, now_s: float, meta=None) -> bool:
        """Transmit a packet from the vehicle (see `RadioChannel.offer`)."""
        return self.downlink.offer(data, priority, now_s, meta)

    def receive(self, data: bytes, priority: int, now_s: float, meta=None) -> bool:
        """A packet transmitted by the ground towards the vehicle (see `RadioChannel.offer`)."""
        return self.uplink.offer(data, priority, now_s, meta)

    def poll_sent(self, now_s: float) -> list[tuple[bytes, object]]:
        """Vehicle packets that have reached the ground by ``now_s``."""
        return self.downlink.poll(now_s)

    def poll_received(self, now_s: float) -> list[tuple[bytes, object]]:
        """Ground packets that have reached the vehicle by ``now_s``."""
        return self.uplink.poll(now_s)

    def next_event_s(self) -> float | None:
        """The earliest time either direction has something to do, or None."""
        times = [t for t in (self.uplink.next_event_s(), self.downlink.next_event_s()) if t is not None]
        return min(times) if times else None

    def rssi(self) -> int:
        """Signal quality on MAVLink's 0...254 scale: ``round(254 * (1 - loss))``.

        The model has no signal strength, only a loss probability, so this is
        a quality figure, not dBm: 254 is a perfect link, 0 a dead one (255
        would mean "unknown" in RADIO_STATUS).
        """
        return int(round(254 * (1.0 - self.loss)))

    def radio_status_fields(self) -> dict[str, int]:
        """The fields of a MAVLink RADIO_STATUS message, as the vehicle's radio would report them.

        * ``rssi``, ``remrssi``: `rssi` (the loss is the same both ways).
        * ``noise``, ``remnoise``: 0, the floor of the same scale (noise is not
          modelled), so a ground station's fade margin ``rssi - noise`` is the
          quality itself.
        * ``txbuf``: percent of the vehicle's transmit (downlink) queue free.
        * ``rxerrors``: packets towards the vehicle that did not arrive (lost
          plus dropped for bandwidth), modulo 2**16.
        * ``fixed``: 0 (no error correction is modelled).

        Returns
        -------
        dict of str to int
            Keys ``rssi, remrssi, txbuf, noise, remnoise, rxerrors, fixed``,
            ready for ``MAVLink_radio_status_message(**fields)``.
        """
        q = self.rssi()
        return {
            "rssi": q,
            "remrssi": q,
            "txbuf": self.downlink.queue_free_percent,
            "noise": 0,
            "remnoise": 0,
            "rxerrors": self.uplink.stats.dropped % 65536,
            "fixed": 0,
        }


# ====================================================================== sockets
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


class Link:
    """Several endpoints as one link, optionally behind an emulated `Radio`.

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
    radio : Radio, optional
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
        radio: Radio | None = None,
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
        from autopilot.wire.tcp_link import TcpEndpoint  # it builds on this module

        self.endpoints = [
            (TcpEndpoint if u.is_tcp else UdpEndpoint)(
                u, on_datagram=self._from_endpoint, endpoint_id=i, peer_timeout_s=peer_timeout_s, clock=self._now
            )
            for i, u in enumerate(parsed)
        ]
        self._loop: asyncio.AbstractEventLoop | None = None
        self._timer: asyncio.TimerHandle | None = None
        self._timer_at = math.inf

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
