"""A switch that makes parts built inside a block take their reference (uncompiled) path.

The compiled control samples (:mod:`autopilot.control.sample`) and the compiled
estimator (:mod:`autopilot.estimation.compiled`) each keep one, so a benchmark or
a test can fly a whole flight, built by the flight's own code, on the reference
path and compare it with the compiled one.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["ReferenceSwitch"]


class ReferenceSwitch:
    """What a part built now gets for ``compiled=True``: the compiled path, unless inside :meth:`reference`."""

    def __init__(self) -> None:
        self._compiled = [True]

    @contextmanager
    def reference(self) -> Iterator[None]:
        """Parts built inside the block take the reference path (blocks nest)."""
        self._compiled.append(False)
        try:
            yield
        finally:
            self._compiled.pop()

    def builds_compiled(self) -> bool:
        """False inside :meth:`reference`."""
        return self._compiled[-1]
