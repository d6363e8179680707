"""Ctrl-C and SIGTERM in a study: counted, raised as KeyboardInterrupt, and never stored as a result.

A signal handler runs between two bytecodes of whatever the main thread is
doing; inside a numba kernel it surfaces as ``SystemError: CPUDispatcher(...)
returned a result with an exception set`` (its ``__cause__`` the
KeyboardInterrupt), which a handler of numerical errors may take for one.  So
the study does not rely on the exception reaching it: :class:`InterruptGuard`
counts every signal, a trial flown while the count moved is discarded (its
result may be a fallback or an error the signal caused), and the store's
appends run with the signal deferred so that a line is never cut short.
"""

from __future__ import annotations

import signal
from contextlib import contextmanager

from autopilot.sitl.interrupts import caused_by_interrupt

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class InterruptGuard:
    """The study process's SIGINT/SIGTERM handler (install with ``with``; the previous handlers come back).

    Attributes
    ----------
    count : int
        Signals received since installed.
    """

    def __init__(self):
        self.count = 0
        self._deferring = 0
        self._pending = False
        self._raising = True
        self._previous = {}

    def __enter__(self) -> InterruptGuard:
        for signum in SIGNALS:
            self._previous[signum] = signal.signal(signum, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        self.restore()

    def restore(self) -> None:
        """Put the previous handlers back."""
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
        self._previous.clear()

    def ignore_from_now(self) -> None:
        """Ignore both signals from now on, past the block (the process is about to exit)."""
        for signum in SIGNALS:
            signal.signal(signum, signal.SIG_IGN)
        self._previous.clear()

    def _handle(self, signum, frame) -> None:
        self.count += 1
        if self._deferring:
            self._pending = True
        elif self._raising:
            raise KeyboardInterrupt

    def stop_raising(self) -> None:
        """Count later signals without raising (the study is already stopping: let it finish saying so)."""
        self._raising = False

    @contextmanager
    def deferred(self):
        """A section a signal must not cut (a store append): the KeyboardInterrupt is raised at its end."""
        self._deferring += 1
        try:
            yield
        finally:
            self._deferring -= 1
            if not self._deferring and self._pending:
                self._pending = False
                if self._raising:
                    raise KeyboardInterrupt

    @contextmanager
    def trial(self):
        """Around a trial flown in this process: KeyboardInterrupt if a signal came during it, whatever it returned."""
        before = self.count
        try:
            yield
        except Exception as err:
            if self.count != before or caused_by_interrupt(err):
                raise KeyboardInterrupt from err
            raise
        if self.count != before:
            raise KeyboardInterrupt


#: The guard of this process while a study runs (None otherwise: trials then run unguarded, e.g. in a worker).
_active: InterruptGuard | None = None


@contextmanager
def guarding():
    """Install an :class:`InterruptGuard` for this process for the block; yields it."""
    global _active
    with InterruptGuard() as guard:
        previous, _active = _active, guard
        try:
            yield guard
        finally:
            _active = previous


@contextmanager
def deferred():
    """:meth:`InterruptGuard.deferred` of the active guard (nothing without one)."""
    if _active is None:
        yield
    else:
        with _active.deferred():
            yield


@contextmanager
def trial():
    """:meth:`InterruptGuard.trial` of the active guard; without one, an exception caused by an interrupt."""
    if _active is None:
        try:
            yield
        except Exception as err:
            if caused_by_interrupt(err):
                raise KeyboardInterrupt from err
            raise
    else:
        with _active.trial():
            yield
