"""Argument checks the client's methods share: each names the bad argument."""

from __future__ import annotations

import math

__all__ = ["check_finite", "check_param_name"]


def check_finite(**values: float) -> None:
    for name, v in values.items():
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise ValueError(f"{name} must be a finite number, got {v!r}")


def check_param_name(name: str) -> None:
    if not isinstance(name, str) or not 1 <= len(name) <= 16 or not name.isascii():
        raise ValueError(f"parameter name must be 1-16 ASCII characters, got {name!r}")
