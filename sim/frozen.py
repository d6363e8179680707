"""Fast positional construction of frozen, slotted dataclasses, for per-sample records on hot paths.

A frozen dataclass's ``__init__`` sets each field through
``object.__setattr__`` (the class's own ``__setattr__`` refuses); at a few
hundred nanoseconds a field, a 12-field :class:`sim.plant.Truth` or a 7-field
control output costs more than the arithmetic that fills it.
:func:`positional_constructor` makes a function that writes the slots through
their descriptors instead: the object is the same (equal, frozen, of the same
class), for classes whose ``__init__`` does nothing else.
"""

from __future__ import annotations

import dataclasses

__all__ = ["positional_constructor"]


def positional_constructor(cls: type):
    """``make(*values) -> cls``: ``cls(*values)`` with every field given in field order, built faster.

    Parameters
    ----------
    cls : type
        A frozen dataclass with ``slots=True``, no ``__post_init__`` and every field in ``__init__``.

    Raises
    ------
    TypeError
        ``cls`` is not such a dataclass (its ``__init__`` might do what this skips).
    """
    params = getattr(cls, "__dataclass_params__", None)
    if params is None or not params.frozen or "__slots__" not in cls.__dict__:
        raise TypeError(f"cls: must be a frozen dataclass with slots, got {cls!r}")
    if hasattr(cls, "__post_init__"):
        raise TypeError(f"cls: {cls.__name__} has a __post_init__, which this would skip")
    fields = dataclasses.fields(cls)
    if not all(f.init for f in fields):
        raise TypeError(f"cls: every field of {cls.__name__} must be an __init__ argument")
    names = [f"a{i}" for i in range(len(fields))]
    namespace = {"_new": object.__new__, "_cls": cls}
    body = [f"def make({', '.join(names)}):", "    o = _new(_cls)"]
    for i, f in enumerate(fields):
        namespace[f"_s{i}"] = cls.__dict__[f.name].__set__  # the slot's member descriptor
        body.append(f"    _s{i}(o, a{i})")
    body.append("    return o")
    exec("\n".join(body), namespace)  # unrolled, as dataclasses builds its own __init__
    make = namespace["make"]
    make.__doc__ = f"``{cls.__name__}(*values)``, all {len(fields)} fields in order (sim.frozen)."
    return make
