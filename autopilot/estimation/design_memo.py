"""A per-process memo of the estimators' designs (discretisations, steady-state gains).

Every flight of a study builds its estimator anew, and building it solves
the same matrix exponentials and discrete Riccati equations for the same
model each time (about a third of a short flight's cost with the steady
filter).  The designs are keyed by the values they are computed from
(matrices by their bytes), so a memoised design is the one that would be
computed: a flight's result does not depend on what was flown before it.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Any

__all__ = ["DesignMemo"]


class DesignMemo:
    """The last ``size`` values of ``compute()`` by key (least recently used dropped first).

    Callers get the stored object: they copy what they may change.
    """

    def __init__(self, size: int = 64):
        if not isinstance(size, int) or size < 1:
            raise ValueError(f"size: must be an integer >= 1, got {size!r}")
        self.size = size
        self._items: OrderedDict[Hashable, Any] = OrderedDict()

    def get(self, key: Hashable, compute: Callable[[], Any]) -> Any:
        """The value stored under ``key``, computing and storing it on a miss."""
        try:
            self._items.move_to_end(key)
            return self._items[key]
        except KeyError:
            pass
        value = compute()
        self._items[key] = value
        if len(self._items) > self.size:
            self._items.popitem(last=False)
        return value

    def clear(self) -> None:
        self._items.clear()

    def __len__(self) -> int:
        return len(self._items)
