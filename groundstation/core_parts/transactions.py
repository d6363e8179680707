"""The transactions running (commands, parameters, missions): each message, text and tick handed to each."""

from __future__ import annotations

__all__ = ["TransactionRunner"]


class TransactionRunner:
    """Runs `groundstation.transactions.Transaction` objects until they are done; collects what they send."""

    def __init__(self) -> None:
        self._running: list = []

    def submit(self, core, transaction, now_s: float) -> list:
        """Start ``transaction``; its first messages."""
        out = transaction.start(core, now_s)
        if not transaction.done:
            self._running.append(transaction)
        return out

    def cancel(self, transaction, error: Exception) -> list:
        """Abandon ``transaction``; what to tell the vehicle."""
        out = transaction.cancel(error) if not transaction.done else []
        self._reap()
        return out

    @property
    def pending(self) -> tuple:
        """The transactions running."""
        return tuple(self._running)

    def handle(self, core, msg, now_s: float) -> list:
        """Hand a message from the vehicle's system to every running transaction."""
        return self._each(lambda t: t.handle(core, msg, now_s))

    def on_text(self, text: str, now_s: float) -> list:
        """Hand a whole STATUSTEXT to every running transaction."""
        return self._each(lambda t: t.on_text(text, now_s))

    def tick(self, core, now_s: float) -> list:
        """Drive every running transaction's timers (retries, time-outs)."""
        return self._each(lambda t: t.tick(core, now_s))

    def _each(self, call) -> list:
        """``call(t)`` for every transaction not yet done (in start order); what they send, in that order."""
        out: list = []
        for t in list(self._running):
            if not t.done:
                out += call(t)
        self._reap()
        return out

    def _reap(self) -> None:
        if any(t.done for t in self._running):
            self._running = [t for t in self._running if not t.done]
