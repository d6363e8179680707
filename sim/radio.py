"""The radio's physics: the paper's duplex transceiver, sans-IO, with time passed in.

Each direction drops packets with probability ``loss`` (draws from an
``np.random.Generator``), delays them by ``latency_s`` plus their air time,
and limits throughput to ``baud`` bits per second (10 bits per byte, 8N1).
When the transmit queue is full, packets are dropped by priority (an
integer, higher is more important: the wire's ``Priority``), lowest first,
instead of delaying everything, so a 57600-baud radio carries the default
telemetry trimmed rather than minutes late.  Packets are opaque bytes here.
"""

from __future__ import annotations

import heapq
import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

__all__ = ["ChannelStats", "Radio", "RadioChannel"]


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
            Higher is more important (the wire's ``Priority``: 0 bulk ... 3 control).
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
    >>> radio.send(b"x" * 72, priority=2, now_s=0.0)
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
        up_rng, down_rng = (None, None) if rng is None else rng.spawn(2)
        self.uplink = RadioChannel(loss, latency_s, baud, up_rng, queue_s=queue_s)  # checks the settings
        self.downlink = RadioChannel(loss, latency_s, baud, down_rng, queue_s=queue_s)
        self.loss = float(loss)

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
