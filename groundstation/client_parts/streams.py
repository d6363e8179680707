"""Telemetry as the client's user sees it: the state, the event log, message and event streams, waits.

It is a part of `groundstation.client.VehicleClient`, which supplies
``core``, ``_loop``, ``_closed`` and the subscriber and waiter lists; it is
not used on its own.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator, Callable

from groundstation.core import Event
from groundstation.errors import NotConnected, WaitTimeout
from groundstation.telemetry import VehicleState

__all__ = ["Streams", "put_dropping"]


class Streams:
    """The latest state, streams of messages and events, and waits on a condition."""

    # ================================================================ telemetry
    @property
    def state(self) -> VehicleState:
        """The latest of everything (frozen; see `groundstation.telemetry.VehicleState`)."""
        return self.core.state

    @property
    def events(self) -> list[Event]:
        """The event log so far (oldest first)."""
        return list(self.core.events)

    async def messages(self, *types: str, maxsize: int = 1000) -> AsyncIterator:
        """Every message of ``types`` (all when none given) from the vehicle, as it arrives.

        The queue holds ``maxsize`` messages; a consumer that falls behind
        loses the oldest.  The iteration ends when the client closes.
        """
        q: asyncio.Queue = asyncio.Queue(maxsize)
        entry = (frozenset(types) if types else None, q)
        self._subscribers.append(entry)
        try:
            while True:
                msg = await q.get()
                if msg is None:
                    return
                yield msg
        finally:
            with contextlib.suppress(ValueError):
                self._subscribers.remove(entry)

    async def event_stream(self, maxsize: int = 1000) -> AsyncIterator[Event]:
        """Every new event (STATUSTEXT, COMMAND_ACK, link), as it happens; ends when the client closes."""
        q: asyncio.Queue = asyncio.Queue(maxsize)
        self._event_subscribers.append(q)
        try:
            while True:
                ev = await q.get()
                if ev is None:
                    return
                yield ev
        finally:
            with contextlib.suppress(ValueError):
                self._event_subscribers.remove(q)

    async def wait_message(self, kind: str, cond: Callable | None = None, timeout_s: float = 5.0):
        """The next message of type ``kind`` (satisfying ``cond(msg)``) within ``timeout_s``.

        Raises
        ------
        WaitTimeout
        """

        async def first():
            async for msg in self.messages(kind):
                if cond is None or cond(msg):
                    return msg
            raise NotConnected("client closed")

        try:
            return await asyncio.wait_for(first(), timeout_s)
        except TimeoutError:
            raise WaitTimeout(f"{kind} message", timeout_s) from None

    async def wait_for(self, predicate: Callable[[VehicleState], bool], timeout_s: float, what: str = "condition",
                       detail: Callable[[VehicleState], str] | None = None) -> VehicleState:  # fmt: skip
        """Wait until ``predicate(state)`` is true (checked on every message and timer tick).

        Parameters
        ----------
        predicate : callable
            ``predicate(VehicleState) -> bool``.
        timeout_s : float
        what : str
            The condition in words, for the error.
        detail : callable, optional
            ``detail(state) -> str``: the value to report on timeout.

        Returns
        -------
        VehicleState
            The state that satisfied it.

        Raises
        ------
        WaitTimeout
        """
        state = self.core.state
        if predicate(state):
            return state
        if self._closed:
            raise NotConnected("client closed")
        fut = self._loop.create_future()
        entry = (predicate, fut)
        self._waiters.append(entry)
        try:
            return await asyncio.wait_for(fut, timeout_s)
        except TimeoutError:
            extra = ""
            if detail is not None:
                with contextlib.suppress(Exception):
                    extra = detail(self.core.state)
            raise WaitTimeout(what, timeout_s, extra) from None
        finally:
            with contextlib.suppress(ValueError):
                self._waiters.remove(entry)

    # ------------------------------------------------------------ dispatch (the core's listeners)
    def _on_message(self, msg, now_s: float) -> None:
        kind = msg.get_type()
        for types, q in self._subscribers:
            if types is None or kind in types:
                put_dropping(q, msg)

    def _on_event(self, event: Event) -> None:
        for q in self._event_subscribers:
            put_dropping(q, event)

    def _check_waiters(self) -> None:
        state = self.core.state
        keep = []
        for pred, fut in self._waiters:
            if fut.done():
                continue
            try:
                ok = pred(state)
            except Exception as exc:  # noqa: BLE001 - the waiter's own bug goes to the waiter
                fut.set_exception(exc)
                continue
            if ok:
                fut.set_result(state)
            else:
                keep.append((pred, fut))
        self._waiters = keep


def put_dropping(q: asyncio.Queue, item) -> None:
    """Put without blocking: a full queue loses its oldest item."""
    if q.full():
        with contextlib.suppress(asyncio.QueueEmpty):
            q.get_nowait()
    q.put_nowait(item)
