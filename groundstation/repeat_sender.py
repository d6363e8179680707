"""A thread that sends the client's repeated messages on time, whatever its event loop is doing.

The streams a vehicle times out without (RC override: COM_RC_LOSS_T 0.5 s;
offboard setpoints: COM_OF_LOSS_T) used to be sent by the client's asyncio
ticker, on the loop that also draws the Textual UI: a slow redraw held them
back, and under load the vehicle declared the RC override lost in flight.
`RepeatSender` drives :meth:`ClientCore.due_repeats` from its own thread on
deadlines (the repeats keep their grid; after a stall it restarts from now,
without a burst), encodes under the core's lock (one sequence, one signing
timestamp for both threads) and writes through a duplicate of the link's own
socket descriptor, so the vehicle sees the same source address.  A UDP
``sendto`` is one datagram per system call: the two threads' datagrams
never interleave.  Python switches threads every few milliseconds even while
the loop runs pure-Python drawing code, so the sender keeps its rate.
"""

from __future__ import annotations

import logging
import socket
import threading
import time
from collections.abc import Callable

__all__ = ["RepeatSender"]

_log = logging.getLogger(__name__)

#: Longest sleep between checks (the repeats' periods are 50-100 ms; `wake` cuts it short).
_MAX_WAIT_S = 0.05


class RepeatSender:
    """Send ``core``'s due repeats through a duplicate of socket ``fileno`` to the current destinations.

    Parameters
    ----------
    core : groundstation.core.ClientCore
        Its ``due_repeats`` and ``encode`` are thread-safe; ``repeats_sent_elsewhere``
        is set while the sender runs, so the loop's ``tick`` no longer sends them.
    fileno : int
        The link's UDP socket descriptor (duplicated; the original stays the loop's).
    clock : callable
        Monotonic seconds, the clock the repeats' deadlines are on.
    """

    def __init__(self, core, fileno: int, clock: Callable[[], float] = time.monotonic) -> None:
        self.core = core
        self._sock = socket.socket(fileno=socket.dup(fileno))
        self._clock = clock
        self.destinations: tuple = ()  # set by the loop thread (a tuple: replaced whole, read whole)
        self.sent = 0
        self.send_errors = 0
        self._wake = threading.Event()
        self._stop = False
        self._thread = threading.Thread(target=self._run, name="quadpilot repeat sender", daemon=True)

    def start(self) -> None:
        self.core.repeats_sent_elsewhere = True
        self._thread.start()

    def wake(self) -> None:
        """A repeat was set or changed: send it now rather than at the next check."""
        self._wake.set()

    def stop(self) -> None:
        """Stop the thread (the loop's `tick` takes the repeats back) and close the duplicate socket."""
        self._stop = True
        self._wake.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        self.core.repeats_sent_elsewhere = False
        self._sock.close()

    def _run(self) -> None:
        while not self._stop:
            try:
                next_due = self._send_due()
            except Exception:  # noqa: BLE001 - the stream must outlive one bad message
                _log.exception("repeat sender")
                next_due = self._clock() + _MAX_WAIT_S
            wait = min(max(next_due - self._clock(), 0.0), _MAX_WAIT_S)
            if wait > 0.0:
                self._wake.wait(wait)
            self._wake.clear()

    def _send_due(self) -> float:
        core = self.core
        with core.lock:  # encode and send in one piece: datagrams leave in sequence order
            msgs, next_due = core.due_repeats(self._clock())
            for msg in msgs:
                data = core.encode(msg)
                for addr in self.destinations:
                    try:
                        self._sock.sendto(data, addr)
                        self.sent += 1
                    except OSError:  # buffer full, no route: counted, never raised (as the link)
                        self.send_errors += 1
        return next_due
