"""A frozen dataclass built from its fields without its generated ``__init__``: for records built many times a second.

A frozen dataclass's ``__init__`` assigns each field through
``object.__setattr__``, one call a field: for the telemetry snapshot (some
fifty fields, built at every sample some stream is due) that is half of
building it.  :func:`build_frozen` gives the same object (equal, same
fields, same defaults, still frozen) by filling its ``__dict__`` at once,
and refuses a missing or unknown field as the constructor does.  Only for
dataclasses without ``__post_init__``, ``InitVar`` s or slots.
"""

from __future__ import annotations

import dataclasses
from typing import TypeVar

T = TypeVar("T")

_SPECS: dict[type, tuple[tuple[str, ...], frozenset[str], frozenset[str], dict, tuple]] = {}


def _spec(cls: type) -> tuple[tuple[str, ...], frozenset[str], frozenset[str], dict, tuple]:
    """(field names in order, as a set, required names, plain defaults, (name, default factory) pairs), cached."""
    spec = _SPECS.get(cls)
    if spec is None:
        if not dataclasses.is_dataclass(cls) or hasattr(cls, "__post_init__") or hasattr(cls, "__slots__"):
            raise TypeError(f"cls: must be a dataclass without __post_init__ or slots, got {cls!r}")
        fields = [f for f in dataclasses.fields(cls) if f.init]
        defaults = {f.name: f.default for f in fields if f.default is not dataclasses.MISSING}
        factories = tuple((f.name, f.default_factory) for f in fields if f.default_factory is not dataclasses.MISSING)
        required = {f.name for f in fields} - defaults.keys() - {name for name, _ in factories}
        order = tuple(f.name for f in fields)
        spec = _SPECS[cls] = (order, frozenset(order), frozenset(required), defaults, factories)
    return spec


def build_frozen(cls: type[T], fields: dict) -> T:
    """``cls(**fields)`` for a (frozen) dataclass ``cls``, its ``__dict__`` filled at once (see the module).

    Raises
    ------
    TypeError
        A field of ``cls`` without a default is missing from ``fields``, or ``fields`` names one ``cls`` has not.
    """
    order, names, required, defaults, factories = _spec(cls)
    keys = fields.keys()
    if not keys <= names or not required <= keys:
        unknown, missing = sorted(keys - names), sorted(required - keys)
        raise TypeError(f"{cls.__name__}: " + (f"unknown fields {unknown}" if unknown else f"missing fields {missing}"))
    obj = object.__new__(cls)
    d = obj.__dict__
    d.update(defaults)
    for name, factory in factories:
        if name not in fields:
            d[name] = factory()
    d.update(fields)  # (the order of __dict__ is not the fields': equality, repr and asdict go by the fields)
    return obj
