"""Telling a Ctrl-C from a numerical failure.

A signal handler runs between two bytecodes of the main thread; when that
falls inside a numba kernel's call, CPython reports ``SystemError:
CPUDispatcher(...) returned a result with an exception set`` with the
KeyboardInterrupt as its cause.  Code that falls back on a numerical error
must not take that for one: it re-raises it as the KeyboardInterrupt it is.
"""

from __future__ import annotations


def caused_by_interrupt(err: BaseException | None) -> bool:
    """Whether ``err`` is a KeyboardInterrupt or was raised because of (or while handling) one."""
    seen = set()
    while err is not None and id(err) not in seen:
        if isinstance(err, KeyboardInterrupt):
            return True
        seen.add(id(err))
        err = err.__cause__ or err.__context__
    return False


def raise_if_interrupt(err: BaseException) -> None:
    """Raise KeyboardInterrupt (from ``err``) when ``err`` came from one; otherwise return."""
    if caused_by_interrupt(err):
        raise KeyboardInterrupt from err
