"""argparse types and the parser shared by every command-line tool (autopilot, study, ground station).

Each type raises ``argparse.ArgumentTypeError`` with a message that says what
is wrong, so argparse reports ``argument --NAME: must be ...`` and exits 2.
:class:`Parser` prints that one line (and a pointer to ``--help``), not the
usage block first.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Callable
from pathlib import Path


class Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line: ``PROG: error: REASON (see PROG --help)``, exit 2.

    Its sub-commands' parsers (``add_subparsers``) are of this class too.
    """

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")

    def exit(self, status: int = 0, message: str | None = None):
        if message:
            sys.stderr.write(message if message.endswith("\n") else message + "\n")
        raise SystemExit(status)


def finite_float(text: str) -> float:
    """A finite float."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite: {text!r}")
    return value


def positive_float(text: str) -> float:
    """A finite float > 0."""
    value = _number(text)
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return value


def non_negative_float(text: str) -> float:
    """A finite float >= 0."""
    value = _number(text)
    if not (math.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got {text!r}")
    return value


def probability(text: str) -> float:
    """A probability of loss: in [0, 1)."""
    value = _number(text)
    if not 0 <= value < 1:
        raise argparse.ArgumentTypeError(f"must be in [0, 1), got {text!r}")
    return value


def int_in_range(low: int, high: int | None = None) -> Callable[[str], int]:
    """The type of an integer in ``low..high`` (``high`` None: no upper bound)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
        if value < low or (high is not None and value > high):
            bounds = f">= {low}" if high is None else f"in {low}..{high}"
            raise argparse.ArgumentTypeError(f"must be {bounds}, got {text!r}")
        return value

    parse.__name__ = f"integer {low}..{'' if high is None else high}"  # argparse names a type in some errors
    return parse


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None


def writable_file(text: str) -> Path:
    """A file path that can be written: not a directory, in an existing directory we may write to."""
    path = Path(text)
    if not text:
        raise argparse.ArgumentTypeError("empty path")
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a directory, not a file")
    parent = path.parent
    if not parent.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: no such directory {str(parent)!r}")
    if (path.exists() and not os.access(path, os.W_OK)) or not os.access(parent, os.W_OK | os.X_OK):
        raise argparse.ArgumentTypeError(f"cannot write {text}: permission denied")
    return path


def creatable_dir(text: str) -> Path:
    """A directory that exists or can be created (its nearest existing ancestor is a directory we may write to)."""
    path = Path(text)
    if not text:
        raise argparse.ArgumentTypeError("empty path")
    if path.exists():
        if not path.is_dir():
            raise argparse.ArgumentTypeError(f"{text} exists and is not a directory")
        if not os.access(path, os.W_OK | os.X_OK):
            raise argparse.ArgumentTypeError(f"cannot write into {text}: permission denied")
        return path
    ancestor = path.absolute().parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise argparse.ArgumentTypeError(f"cannot create {text}: {ancestor} is not a directory")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise argparse.ArgumentTypeError(f"cannot create {text}: {ancestor} is not writable")
    return path


def readable_file(text: str) -> Path:
    """An existing regular file we may read."""
    path = Path(text)
    if not path.exists():
        raise argparse.ArgumentTypeError(f"no such file: {text!r}")
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a directory, not a file")
    if not os.access(path, os.R_OK):
        raise argparse.ArgumentTypeError(f"cannot read {text}: permission denied")
    return path


def mavlink_url(text: str) -> str:
    """A MAVLink link URL ``udpin:HOST:PORT`` or ``udpout:HOST:PORT`` (:func:`autopilot.wire.urls.parse_url`)."""
    from autopilot.wire.urls import parse_url

    try:
        parse_url(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def option_message(message: str, options: dict[str, str]) -> str:
    """A ``field: reason`` message (a dataclass's check) with the command-line option that set the field.

    ``options`` maps field names to options, e.g. ``{"duration_s": "--duration"}``; other messages pass unchanged.
    """
    field, _, rest = message.partition(":")
    option = options.get(field.strip())
    return f"{option} ({field.strip()}):{rest}" if option else message
