"""Telemetry logs (``.tlog``): every MAVLink packet in and out, with its time.

The format is the one QGroundControl, MAVProxy and pymavlink's
``mavutil.mavlogfile`` use: a plain concatenation of records, each

* 8 bytes: microseconds since the Unix epoch, unsigned, big-endian (``>Q``),
* then one raw MAVLink frame (MAVLink 1 or 2, signature included).

There is no header and no index, so a file cut anywhere loses only its last
record.  Readers parse one frame after each timestamp, so a record must hold
exactly one frame: `TlogWriter.write_datagram` splits datagrams that carry
several.  (``mavlogfile`` reads the two lowest bits of the timestamp as a link
number; we leave them as they are, as MAVProxy does.)

Writes are buffered and pushed to the kernel by `TlogWriter.maybe_flush`
once per ``flush_interval_s`` (1 s by default), so a ``kill -9`` loses at most
the last interval; each flush is followed by an ``fsync`` on a worker thread
(for power loss, not needed for ``kill -9``), so the caller never waits for
the disk.
"""

from __future__ import annotations

import logging
import os
import struct
import time
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path

from autopilot.wire.framing import split_frames

__all__ = ["TlogWriter", "sim_epoch_clock", "wall_clock_us"]

_log = logging.getLogger(__name__)

_STAMP = struct.Struct(">Q")
_MAX_US = 2**64 - 1


def wall_clock_us() -> int:
    """Microseconds since the Unix epoch, from the system clock."""
    return time.time_ns() // 1000


def sim_epoch_clock(sim_time_s: Callable[[], float], epoch_start_us: int | None = None) -> Callable[[], int]:
    """A tlog clock that maps simulated time onto epoch microseconds.

    Parameters
    ----------
    sim_time_s : callable
        Returns the current simulated time in seconds.
    epoch_start_us : int, optional
        The epoch time that simulated time 0 maps to.  By default, chosen so
        that the simulated time *now* maps to the wall clock now.

    Returns
    -------
    callable
        ``clock() -> int``: ``epoch_start_us + round(sim_time_s() * 1e6)``.
    """
    if epoch_start_us is None:
        epoch_start_us = wall_clock_us() - round(sim_time_s() * 1e6)
    start = int(epoch_start_us)

    def clock() -> int:
        return start + round(sim_time_s() * 1e6)

    return clock


class TlogWriter:
    """Append MAVLink frames to a ``.tlog`` file, flushing on a fixed cadence.

    Parameters
    ----------
    path : str or os.PathLike
        The file; created (with its directory) or truncated, or appended to
        with ``append=True``.
    clock_us : callable, optional
        ``clock_us() -> int``, microseconds since the Unix epoch, read for
        every record written without an explicit timestamp.  The autopilot
        passes simulated time mapped onto the epoch (`sim_epoch_clock`); the
        default is the wall clock.
    flush_interval_s : float
        Seconds between flushes in `maybe_flush`.
    fsync : bool
        After each flush, ``os.fsync`` the file on a worker thread.
    append : bool
        Append to an existing file instead of truncating it.
    buffer_size : int
        Size of the write buffer in bytes (it also flushes when full).

    Raises
    ------
    OSError
        If the file cannot be opened.

    Attributes
    ----------
    records : int
        Records written (frames, not datagrams).
    bytes_written : int
        Bytes written, timestamps included.
    errors : int
        Write or flush failures after opening.  The first is logged as a
        warning and the writer stops writing: a full disk must not stop the
        vehicle.

    Examples
    --------
    ::

        with TlogWriter("flight.tlog", clock_us=sim_epoch_clock(sim.time_s)) as tlog:
            tlog.write_datagram(data)     # every datagram in and out
            tlog.maybe_flush(time.monotonic())
    """

    def __init__(
        self,
        path: str | os.PathLike,
        clock_us: Callable[[], int] = wall_clock_us,
        *,
        flush_interval_s: float = 1.0,
        fsync: bool = True,
        append: bool = False,
        buffer_size: int = 64 * 1024,
    ) -> None:
        if not flush_interval_s > 0:
            raise ValueError(f"flush_interval_s must be positive, got {flush_interval_s!r}")
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "ab" if append else "wb", buffering=buffer_size)
        self._clock_us = clock_us
        self.flush_interval_s = float(flush_interval_s)
        self._fsync = fsync
        self._executor: ThreadPoolExecutor | None = None
        self._pending_sync: Future | None = None
        self._last_flush_s: float | None = None
        self._dirty = False
        self._failed = False
        self.records = 0
        self.bytes_written = 0
        self.errors = 0

    # ------------------------------------------------------------ writing
    def write(self, frame: bytes, timestamp_us: int | None = None) -> None:
        """Write one record: a timestamp and one MAVLink frame.

        Parameters
        ----------
        frame : bytes
            Exactly one complete frame (use `write_datagram` for datagrams
            that may hold several).
        timestamp_us : int, optional
            Microseconds since the Unix epoch; by default ``clock_us()``.
        """
        if self._failed or self._file.closed:
            return
        t = self._clock_us() if timestamp_us is None else timestamp_us
        t = min(max(int(t), 0), _MAX_US)
        try:
            self._file.write(_STAMP.pack(t))
            self._file.write(frame)
        except OSError as exc:
            self._fail("write", exc)
            return
        self.records += 1
        self.bytes_written += 8 + len(frame)
        self._dirty = True

    def write_datagram(self, data: bytes, timestamp_us: int | None = None) -> int:
        """Write every frame of a datagram, all with the same timestamp.

        Bytes that are not a frame (before a frame marker, or an incomplete
        frame at the end) are not logged: they would desynchronise readers.

        Parameters
        ----------
        data : bytes
            One datagram as sent or received.
        timestamp_us : int, optional
            As in `write`; read once for the whole datagram.

        Returns
        -------
        int
            Frames written.
        """
        frames = split_frames(data)
        if not frames:
            return 0
        t = self._clock_us() if timestamp_us is None else timestamp_us
        for frame in frames:
            self.write(frame, t)
        return len(frames)

    def write_message(self, msg, timestamp_us: int | None = None) -> None:
        """Write a pymavlink message as the frame it was packed or received as.

        Parameters
        ----------
        msg : pymavlink message
            A message that has been packed or decoded (``msg.get_msgbuf()``
            is its frame).
        timestamp_us : int, optional
            As in `write`.
        """
        buf = msg.get_msgbuf()
        if buf:
            self.write(bytes(buf), timestamp_us)

    # ------------------------------------------------------------ flushing
    def maybe_flush(self, now_s: float | None = None) -> bool:
        """Flush if ``flush_interval_s`` has passed since the last flush.

        Call it often (every loop iteration is fine: it is a comparison when
        there is nothing to do).  For the "at most one second lost after
        ``kill -9``" guarantee, ``now_s`` must be wall-clock seconds (any
        monotonic origin), not simulated time.

        Parameters
        ----------
        now_s : float, optional
            Current time in seconds; ``time.monotonic()`` by default.

        Returns
        -------
        bool
            True if it flushed.
        """
        now = time.monotonic() if now_s is None else now_s
        if self._last_flush_s is None:
            self._last_flush_s = now
        if not self._dirty or now - self._last_flush_s < self.flush_interval_s:
            return False
        self._last_flush_s = now
        self.flush(sync=False)
        if self._fsync:
            self._sync_in_background()
        return True

    def flush(self, sync: bool = True) -> None:
        """Push buffered records to the kernel now, and ``fsync`` them if ``sync``.

        Parameters
        ----------
        sync : bool
            Also ``os.fsync`` (blocking) before returning.
        """
        if self._failed or self._file.closed:
            return
        try:
            self._file.flush()
            if sync:
                os.fsync(self._file.fileno())
        except OSError as exc:
            self._fail("flush", exc)
            return
        self._dirty = False

    def close(self) -> None:
        """Flush, ``fsync`` (if enabled) and close (idempotent)."""
        if self._file.closed:
            return
        if self._pending_sync is not None:
            self._pending_sync.result()  # _fsync_quietly never raises
        self.flush(sync=self._fsync)
        self._file.close()
        if self._executor is not None:
            self._executor.shutdown(wait=True)
            self._executor = None

    @property
    def closed(self) -> bool:
        """True once `close` has run."""
        return self._file.closed

    def __enter__(self) -> TlogWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ------------------------------------------------------------ internals
    def _sync_in_background(self) -> None:
        if self._pending_sync is not None and not self._pending_sync.done():
            return  # a slow disk: the next cadence syncs what this one would have
        if self._executor is None:
            self._executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="tlog-fsync")
        self._pending_sync = self._executor.submit(self._fsync_quietly, self._file.fileno())

    def _fsync_quietly(self, fd: int) -> None:
        try:
            os.fsync(fd)
        except OSError as exc:  # reported on the next write/flush if persistent
            _log.debug("tlog fsync failed: %s", exc)

    def _fail(self, what: str, exc: OSError) -> None:
        self.errors += 1
        if not self._failed:
            _log.warning("tlog %s: %s failed (%s); no further records will be written", self.path, what, exc)
        self._failed = True
